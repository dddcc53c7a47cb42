"""The V-type cable unit (issue 13): a passive unit with its ends at the foci keeps the
length 2a, and its bisector is the ellipse normal, perpendicular to the `tangent`
model's platform axis, along the whole cycle."""

import numpy as np
import pytest

from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.vunit import bisector, equivalence, foci, unit_length

GEOMETRIES = [Geometry(), Geometry(m=0.3, n=0.1, center=(0.2, -0.1))]
ALPHA = np.linspace(0.0, 2 * np.pi, 1001)


@pytest.mark.parametrize('geometry', GEOMETRIES)
def test_foci(geometry):
    a, b = geometry.m + geometry.n, geometry.n
    f = foci(geometry)
    # Focal property, independently: |F1 F2| = 2√(a² − b²) on the major axis through c.
    assert np.linalg.norm(f[1] - f[0]) == pytest.approx(2 * np.sqrt(a * a - b * b), rel=1e-15)
    np.testing.assert_allclose(f.mean(0), geometry.center, atol=1e-15)


@pytest.mark.parametrize('geometry', GEOMETRIES)
def test_passive_pair_keeps_its_length(geometry):
    a = geometry.m + geometry.n
    assert np.max(np.abs(unit_length(geometry, ALPHA) - 2 * a)) < 1e-15 * 2 * a * 4


@pytest.mark.parametrize('geometry', GEOMETRIES)
def test_bisector_is_the_ellipse_normal_and_perpendicular_to_the_platform(geometry):
    a, b = geometry.m + geometry.n, geometry.n
    cx, cy = geometry.center
    x, y = a * np.cos(ALPHA), -b * np.sin(ALPHA)
    normal = np.stack((x / a**2, y / b**2), -1)        # gradient of x²/a² + y²/b²
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    v = bisector(geometry, ALPHA)
    # The bisector points inwards (towards the foci): minus the outward normal.
    np.testing.assert_allclose(v, -normal, atol=1e-14)
    # The tangent model's platform axis B1 -> B2, from the cable model's attachment points.
    points = CableModel(geometry.with_orientation('tangent')).attachment_points(ALPHA)
    axis = points[:, 1] - points[:, 0]
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    assert np.max(np.abs(np.sum(v * axis, -1))) < 1e-14
    # The rigid-rod platform is not the pulley's frame: the check has teeth.
    rod = CableModel(geometry.with_orientation('rod')).attachment_points(ALPHA)
    rod_axis = rod[:, 1] - rod[:, 0]
    rod_axis /= np.linalg.norm(rod_axis, axis=-1, keepdims=True)
    assert np.max(np.abs(np.sum(v * rod_axis, -1))) > 0.1


def test_the_deviations_docs_model_md_states():
    """docs/model.md §7: over 1001 phases, length within 2.2e-16 m of 2a (one ulp of
    1 m), |cos| ≤ 3.9e-16."""
    worst = equivalence(Geometry())
    assert worst.length <= 2.3e-16
    assert worst.cosine <= 4e-16
