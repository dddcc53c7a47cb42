"""scene.py: every drawn point against an independent computation (support/scene_reference)."""

import numpy as np
import pytest

from support import reference_model as ref
from support.rounding import cable_length, roundings
from support.scene_reference import GEOMETRIES, PHASES, expected, geometry_of, point_rounding
from vcable_ros.kinematics import CableModel
from vcable_ros.profiles import WRAP_TURNS
from vcable_ros.scene import scene


@pytest.mark.parametrize('g', GEOMETRIES)
def test_scene_equals_the_reference_model(g):
    model = CableModel(geometry_of(g))
    # A drawn cable's length is the norm of a difference of two points (3 more roundings)
    # against the reference's length (`cable_length`).
    error, magnitude = cable_length(model.geometry)
    point = point_rounding(g)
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
            pytest.approx(lengths, abs=2 * point + roundings(3, magnitude) + error)
        # The rods are one straight bar: m between the sliders, n on to P.
        rods = drawn.rods
        assert np.linalg.norm(rods[1] - rods[0]) == pytest.approx(
            g['m'], abs=2 * point + roundings(3, magnitude))
        assert np.linalg.norm(rods[2] - rods[1]) == pytest.approx(
            g['n'], abs=2 * point + roundings(3, magnitude))
    assert worst <= point, worst


def test_the_drawn_ellipse_is_the_closed_path_of_the_platform():
    g = GEOMETRIES[1]
    drawn = scene(CableModel(geometry_of(g)), 0.0).ellipse
    a, b = g['m'] + g['n'], g['n']
    x, y = (drawn - g['center']).T
    # c + (a cos θ, −b sin θ) and back: ≤ 6 roundings of |c| + a per coordinate, which the
    # equation's terms take over a and b, twice; θ = 2π is 2π to 2.5e-16, its sine that small.
    coordinate = roundings(6, np.max(np.abs(g['center'])) + a)
    assert (x / a) ** 2 + (y / b) ** 2 == pytest.approx(
        1.0, abs=2 * coordinate * (1 / a + 1 / b) + roundings(5, 1.0))
    assert drawn[0] == pytest.approx(drawn[-1], abs=2 * coordinate + b * 2.5e-16)


@pytest.mark.parametrize('g', GEOMETRIES)
def test_a_phase_wrapped_by_whole_turns_draws_the_same_mechanism(g):
    """Issue 25: markers_node draws the latest phase as it comes; an endless trajectory's
    α wraps by 64 turns (profiles.WRAP_TURNS), and the scene of α − 2π·64 is the scene of
    α: the phases differ by the rounding of 2π·64 and of the difference (≤ 4u of 500 rad),
    which moves each point by at most its distance from the centre per radian."""
    model = CableModel(geometry_of(g))
    turns = 2 * np.pi * WRAP_TURNS
    reach = cable_length(model.geometry)[1]     # bounds every point's arm about the centre
    for alpha in PHASES:
        for wrapped in (alpha - turns, alpha + turns):
            for part in ('platform', 'cables', 'rods', 'sliders'):
                np.testing.assert_allclose(
                    getattr(scene(model, wrapped), part), getattr(scene(model, alpha), part),
                    rtol=0, atol=2 * point_rounding(g) + reach * roundings(4, 500.0))
