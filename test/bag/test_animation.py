"""vcable_plot --animate's GIF: frame count and size, and the mechanism drawn where the
model puts it (pixels read back from the GIF, positions from test/reference_model.py)."""

import math

import numpy as np
import pytest
from PIL import Image

from support import reference_model as ref
from vcable_ros.bag.animation import DPI, FIGURE_INCHES, animate, frame_phases
from vcable_ros.kinematics import CableModel, Geometry

RED = np.array([214, 39, 40])      # tab:red, the platform
BLACK = np.array([0, 0, 0])        # the anchors


def colour_distance(frame, pixel, colour, radius=1):
    """Smallest RGB distance to `colour` within `radius` pixels of (column, row)."""
    column, row = np.round(pixel).astype(int)
    patch = frame[row - radius:row + radius + 1, column - radius:column + radius + 1]
    return float(np.linalg.norm(patch.reshape(-1, 3) - colour, axis=-1).min())


def frames_of(path):
    with Image.open(path) as image:
        assert image.format == 'GIF'
        size, count = image.size, image.n_frames
        frames = []
        for k in range(count):
            image.seek(k)
            frames.append(np.asarray(image.convert('RGB'), dtype=float))
    return size, frames


def test_frame_phases_take_the_latest_phase_at_or_before_each_frame():
    stamps = np.array([0, 10, 20, 30, 40]) * 1_000_000_000
    times, phases = frame_phases(stamps, [0.0, 1.0, 2.0, 3.0, 4.0], 9)
    assert times == pytest.approx(np.arange(9) * 5.0)
    assert list(phases) == [0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0]


def test_the_gif_draws_the_platform_and_anchors_where_the_model_puts_them(tmp_path):
    geometry = Geometry()
    stamps = (np.arange(401) * 0.05e9).astype(np.int64) + 1_700_000_000 * 10**9
    phases = np.linspace(0.3, 0.3 + 2 * math.pi, len(stamps))
    output = tmp_path / 'run.gif'
    drawn = animate(CableModel(geometry), stamps, phases, output, frames=24, fps=12)
    size, frames = frames_of(output)
    assert len(frames) == 24
    assert size == (FIGURE_INCHES[0] * DPI, FIGURE_INCHES[1] * DPI)
    assert drawn.phases[0] == phases[0] and drawn.phases[-1] == phases[-1]
    p, _, _, _, _, _ = ref.pose(drawn.phases)          # the platform centre of each frame
    anchors = drawn.to_pixels(geometry.anchors)
    for k, frame in enumerate(frames):
        assert colour_distance(frame, drawn.to_pixels(p[k])[0], RED) < 60, k
        for pixel in anchors:
            assert colour_distance(frame, pixel, BLACK) < 60, k
    # The frames differ where the platform moved: frame 0 is not red where a later frame's
    # platform centre is, across the ellipse (frame 0's platform bar, near-vertical at
    # α = 0.3, stays at x > 0.2 m; no other part is red).
    moved = [k for k in range(len(frames)) if p[k][0] < -0.2]
    assert len(moved) > 5
    for k in moved:
        assert colour_distance(frames[0], drawn.to_pixels(p[k])[0], RED) > 100, k
