"""scene.py: every drawn point against an independent computation (support/scene_reference)."""

import numpy as np
import pytest

from support import reference_model as ref
from support.scene_reference import GEOMETRIES, PHASES, expected, geometry_of
from vcable_ros.kinematics import CableModel
from vcable_ros.scene import scene


@pytest.mark.parametrize('g', GEOMETRIES)
def test_scene_equals_the_reference_model(g):
    model = CableModel(geometry_of(g))
    worst = 0.0
    for alpha in PHASES:
        drawn = scene(model, alpha)
        for part, points in expected(g, alpha).items():
            got = getattr(drawn, part).reshape(-1, 2)
            assert got.shape == points.shape, part
            worst = max(worst, float(np.abs(got - points).max()))
        # The drawn cables are as long as the reference model's cables at that phase (its
        # ellipse is centred on the origin: the anchors move by -centre instead).
        anchors = np.asarray(g['anchors']) - g['center']
        lengths = ref.cables([alpha], [0.0], [0.0], anchors, g['attachments'], g['m'],
                             g['n'], g['orientation'])[0][0]
        assert np.linalg.norm(drawn.cables[:, 1] - drawn.cables[:, 0], axis=-1) == \
            pytest.approx(lengths, abs=1e-12)
        # The rods are one straight bar: m between the sliders, n on to P.
        rods = drawn.rods
        assert np.linalg.norm(rods[1] - rods[0]) == pytest.approx(g['m'], abs=1e-12)
        assert np.linalg.norm(rods[2] - rods[1]) == pytest.approx(g['n'], abs=1e-12)
    assert worst < 1e-12, worst


def test_the_drawn_ellipse_is_the_closed_path_of_the_platform():
    g = GEOMETRIES[1]
    drawn = scene(CableModel(geometry_of(g)), 0.0).ellipse
    a, b = g['m'] + g['n'], g['n']
    x, y = (drawn - g['center']).T
    assert (x / a) ** 2 + (y / b) ** 2 == pytest.approx(1.0, abs=1e-12)
    assert drawn[0] == pytest.approx(drawn[-1], abs=1e-12)

