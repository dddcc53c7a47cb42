"""A run's motion as an animated GIF (vcable_plot --animate): the mechanism of scene.py
drawn at the recorded phases, with matplotlib's PillowWriter (no rclpy).

Frames are evenly spaced in the run's time; each shows the latest phase at or before it,
so the GIF plays the motion at `seconds / frames * fps` times real time.
"""

from typing import NamedTuple

import numpy as np

from ..scene import ellipse_path, scene

FIGURE_INCHES = (4.8, 3.6)
DPI = 100
# (Scene field, matplotlib style) in drawing order: the platform on top.
STYLE = (
    ('ellipse', dict(color='0.6', lw=1.0, ls='--')),
    ('rails', dict(color='0.4', lw=1.5)),
    ('rods', dict(color='tab:orange', lw=3.0)),
    ('sliders', dict(color='tab:orange', marker='s', ms=8, ls='none')),
    ('cables', dict(color='tab:blue', lw=1.5)),
    ('anchors', dict(color='k', marker='o', ms=6, ls='none')),
    ('platform', dict(color='tab:red', lw=4.0, marker='o', ms=7)),
)
# Parts drawn as separate segments (a NaN row breaks a matplotlib line).
SEGMENTED = ('rails', 'cables')


class Animation(NamedTuple):
    """What was written: per frame its time (s from the first phase) and phase (rad), and
    the map from base-frame points (N, 2) to pixel (column, row) in every frame."""

    times: np.ndarray
    phases: np.ndarray
    to_pixels: object


def frame_phases(stamps_ns, phases, frames):
    """(times, phases) of `frames` frames evenly spaced over the run: at each frame time the
    latest phase at or before it.  Stamps must be sorted."""
    stamps_ns = np.asarray(stamps_ns)
    times = np.linspace(0, stamps_ns[-1] - stamps_ns[0], frames) + stamps_ns[0]
    index = np.searchsorted(stamps_ns, times, side='right') - 1
    return (times - stamps_ns[0]) * 1e-9, np.asarray(phases, dtype=float)[index]


def _polyline(points, field):
    points = np.asarray(points, dtype=float)
    if field in SEGMENTED:   # (k, 2, 2) segments -> one line with NaN breaks
        points = points.reshape(-1, 2, 2)
        points = np.concatenate([np.vstack((s, (np.nan, np.nan))) for s in points])
    return points.reshape(-1, 2)


def animate(model, stamps_ns, phases, output, frames=60, fps=12, title=''):
    """Write the GIF; returns an Animation.  `model` is the run's CableModel."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    times, alphas = frame_phases(stamps_ns, phases, frames)
    ellipse = ellipse_path(model.geometry)
    scenes = [scene(model, alpha, ellipse) for alpha in alphas]
    everything = np.concatenate([np.concatenate([np.asarray(getattr(s, f)).reshape(-1, 2)
                                                 for f, _ in STYLE]) for s in scenes])
    low, high = everything.min(axis=0), everything.max(axis=0)
    margin = 0.08 * (high - low).max()
    fig, ax = plt.subplots(figsize=FIGURE_INCHES, dpi=DPI)
    ax.set_xlim(low[0] - margin, high[0] + margin)
    ax.set_ylim(low[1] - margin, high[1] + margin)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    ax.grid(True, alpha=0.3)
    lines = {field: ax.plot([], [], **style)[0] for field, style in STYLE}
    label = ax.set_title('')
    fig.tight_layout()
    height = fig.canvas.get_width_height()[1]

    def to_pixels(points):
        xy = ax.transData.transform(np.asarray(points, dtype=float).reshape(-1, 2))
        return np.column_stack((xy[:, 0], height - xy[:, 1]))

    writer = PillowWriter(fps=fps)
    with writer.saving(fig, output, dpi=DPI):
        for t, alpha, drawn in zip(times, alphas, scenes):
            for field, line in lines.items():
                line.set_data(*_polyline(getattr(drawn, field), field).T)
            label.set_text(f'{title}  t = {t:5.2f} s, α = {alpha:6.3f} rad'.strip())
            writer.grab_frame()
    plt.close(fig)
    return Animation(times, alphas, to_pixels)
