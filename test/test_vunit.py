"""The V-type cable unit (issue 13): a passive unit with its ends at the foci keeps the
length 2a, and its bisector is the ellipse normal, perpendicular to the `tangent`
model's platform axis, along the whole cycle."""

import numpy as np
import pytest

from support.rounding import roundings
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.vunit import _pulley, bisector, equivalence, foci, unit_length

GEOMETRIES = [Geometry(), Geometry(m=0.3, n=0.1, center=(0.2, -0.1))]
ALPHA = np.linspace(0.0, 2 * np.pi, 1001)


def rounding_bounds(geometry):
    """(|unit length − 2a|, |cos(bisector, tangent axis)|) bounds from rounding alone.

    P = c + (a cos α, −b sin α): sin, cos (2u), the product and the sum leave per component
    ≤ u(4a + |cx|), u(4b + |cy|), and move l₁ + l₂ by ≤ |ρ₁ + ρ₂| ≤ 2 times |δP|.  The foci
    c ± (√(a² − b²), 0) are off by ≤ u(e(a² + b²)/(2(a² − b²)) + e + |c| + e), each moving
    the sum by that.  Each leg P − F (u) and its norm (2u) are 3u of l ≤ 2a, the sum 2a·u.
    The bisector: the unit legs (4u of 1 each), their sum s, its normalising (3u), over
    |s| ≥ s_min; P's error turns each leg by |δP|/l; the tangent axis (a sin α, b cos α)/√d
    is within 9u; the cosine's own dot product 2u.
    """
    a, b = geometry.semi_axes
    cx, cy = np.abs(geometry.center)
    e = np.sqrt(a * a - b * b)
    point = roundings(1, np.hypot(4 * a + cx, 4 * b + cy))
    focus = roundings(1, e * (a * a + b * b) / (2 * (a * a - b * b)) + 2 * e + np.hypot(cx, cy))
    length = 2 * point + 2 * focus + roundings(8, a)
    _, directions, lengths = _pulley(geometry, ALPHA)
    s_min = np.min(np.linalg.norm(directions.sum(-2), axis=-1))
    turn = point * np.max(np.sum(1 / lengths, -1))
    cosine = (roundings(8, 1.0) + turn) / s_min + roundings(1 + 3 + 9 + 2, 1.0)
    return length, cosine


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
    assert np.max(np.abs(unit_length(geometry, ALPHA) - 2 * a)) <= rounding_bounds(geometry)[0]


@pytest.mark.parametrize('geometry', GEOMETRIES)
def test_bisector_is_the_ellipse_normal_and_perpendicular_to_the_platform(geometry):
    a, b = geometry.m + geometry.n, geometry.n
    cx, cy = geometry.center
    x, y = a * np.cos(ALPHA), -b * np.sin(ALPHA)
    normal = np.stack((x / a**2, y / b**2), -1)        # gradient of x²/a² + y²/b²
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    v = bisector(geometry, ALPHA)
    _, cosine = rounding_bounds(geometry)
    # The bisector points inwards (towards the foci): minus the outward normal, which is
    # within the tangent axis' 9u (the same formula, a and b swapped) plus 3u of normalising.
    np.testing.assert_allclose(v, -normal, rtol=0, atol=cosine + roundings(12, 1.0))
    # The tangent model's platform axis B1 -> B2, from the cable model's attachment points:
    # R(γ) b (each component ≤ 3u of |b|), + p, the difference and its normalising (4u).
    points = CableModel(geometry.with_orientation('tangent')).attachment_points(ALPHA)
    axis = points[:, 1] - points[:, 0]
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    spread = np.linalg.norm(np.subtract(*geometry.attachments))
    magnitude = np.max(np.abs(points)) / spread
    assert np.max(np.abs(np.sum(v * axis, -1))) <= cosine + roundings(10 * magnitude + 4, 1.0)
    # The rigid-rod platform is not the pulley's frame: the check has teeth.
    rod = CableModel(geometry.with_orientation('rod')).attachment_points(ALPHA)
    rod_axis = rod[:, 1] - rod[:, 0]
    rod_axis /= np.linalg.norm(rod_axis, axis=-1, keepdims=True)
    assert np.max(np.abs(np.sum(v * rod_axis, -1))) > 0.1


def test_the_deviations_docs_model_md_states():
    """docs/model.md §7: over 1001 phases of the default geometry, rounding bounds the
    length's deviation from 2a by 1.2·10⁻¹⁵ m and |cos| by 6.5·10⁻¹⁵, on any machine."""
    worst = equivalence(Geometry())
    length, cosine = rounding_bounds(Geometry())
    assert (round(length, 16), round(cosine, 16)) == (1.2e-15, 6.5e-15)
    assert worst.length <= length and worst.cosine <= cosine
