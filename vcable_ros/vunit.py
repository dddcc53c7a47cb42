"""The V-type cable unit of the paper (§3), checked against the `tangent` model (docs/model.md §7).

A V-unit is one cable from a winch exit W over a pulley at the platform centre P
to an anchor A: its length is |P − W| + |P − A|.  With W and A at the foci of
the trajectory ellipse, c ± (√(a² − b²), 0), the pulley on the ellipse keeps
the length 2a (a passive unit), and the V's bisector at P is the ellipse
normal: the `tangent` orientation is the pulley's frame.  Nothing here imports
rclpy.
"""

from typing import NamedTuple

import numpy as np

from .kinematics import CableModel


def foci(geometry):
    """The ellipse's foci c ± (√(a² − b²), 0), shape (2, 2): where a passive unit's ends sit."""
    a, b = geometry.semi_axes
    e = np.sqrt(a * a - b * b)
    c = np.asarray(geometry.center)
    return np.stack((c - (e, 0.0), c + (e, 0.0)))


def _pulley(geometry, alpha):
    """P on the ellipse and the unit vectors from P to both foci, each (..., 2)."""
    model = CableModel(geometry)
    px, py, *_ = model._pose(np.cos, np.sin, np.sqrt, np.asarray(alpha, dtype=float))
    p = np.stack((px, py), -1)
    legs = foci(geometry) - p[..., None, :]
    lengths = np.linalg.norm(legs, axis=-1)
    return p, legs / lengths[..., None], lengths


def unit_length(geometry, alpha):
    """|P − W| + |P − A| of the passive unit with its ends at the foci, shape (...)."""
    return _pulley(geometry, alpha)[2].sum(-1)


def bisector(geometry, alpha):
    """Unit bisector of the V at P (between the legs towards both foci), shape (..., 2)."""
    _, directions, _ = _pulley(geometry, alpha)
    sum_ = directions.sum(-2)
    return sum_ / np.linalg.norm(sum_, axis=-1, keepdims=True)


class Equivalence(NamedTuple):
    """Worst deviations of the V-unit from the `tangent` model over a cycle."""

    length: float       # max |unit length − 2a| (m)
    cosine: float       # max |cos(bisector, platform axis)|: 0 when they are perpendicular


def equivalence(geometry, samples=1001):
    """The V-unit against the `tangent` platform axis (cos γ, sin γ), over evenly spaced
    phases of one cycle (endpoints included)."""
    alpha = np.linspace(0.0, 2.0 * np.pi, samples)
    tangent = CableModel(geometry.with_orientation('tangent'))
    *_, cg, sg, _, _ = tangent._pose(np.cos, np.sin, np.sqrt, alpha)
    axis = np.stack((cg, sg), -1)
    a, _ = geometry.semi_axes
    return Equivalence(
        length=float(np.max(np.abs(unit_length(geometry, alpha) - 2.0 * a))),
        cosine=float(np.max(np.abs(np.sum(bisector(geometry, alpha) * axis, -1)))))
