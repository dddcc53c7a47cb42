"""Rounding bounds for the tests, in Higham's standard model (Accuracy and Stability of
Numerical Algorithms, §2.2): every operation is fl(x op y) = (x op y)(1 + δ), |δ| ≤ u,
the unit roundoff; sqrt is correctly rounded (IEEE 754) and numpy's float64 sin and cos
are within 1 ulp, 2u (numpy's umath accuracy tests hold them to it on every SIMD path).
A test's tolerance is then `roundings(k, M)`: k such roundings of quantities of size ≤ M,
counted from the formulas on both sides of the comparison.
"""

import numpy as np

EPS = np.finfo(float).eps
UNIT_ROUNDOFF = EPS / 2


def roundings(count, magnitude):
    """The most `count` roundings of quantities at most `magnitude` in size can add up to."""
    return count * UNIT_ROUNDOFF * magnitude


def cable_length(geometry):
    """Bound on the rounding in a model cable length l = |R(γ) b + p − a|: γ's cos, sin and
    root, p's, R(γ) b's, the sums and the norm are ≤ 16 roundings of terms at most
    |b| + |c| + a + |a_i| (a = m + n the major semi-axis)."""
    magnitude = (np.max(np.abs(geometry.attachments)) + np.max(np.abs(geometry.center))
                 + geometry.m + 2 * geometry.n + np.max(np.abs(geometry.anchors)))
    return roundings(16, magnitude), magnitude
