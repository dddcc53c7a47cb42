"""Platform dynamics along the path and the cable tensions that drive it (docs/model.md §6).

One DoF, the ellipse phase α.  The platform (mass at P, inertia about P) needs
the generalised force Q_req = M α̈ + ½ M' α̇² − mass g·p' (Lagrange along the
path); a cable of tension τ_i pulls with −τ_i J_i, J_i = ∂l_i/∂α.  So the
tensions must satisfy τ_1 J_1 + τ_2 J_2 = F = −Q_req inside the box
[τ_min, τ_max]².  `TensionModel` evaluates M, M', Q_req, J, the feasible
interval of F, the reported tensions and the margin with one `_evaluate` that
serves `sample()` (floats, `math`) and `batch()` (arrays, numpy), as
`CableModel` does; J comes from `CableModel` itself (l̇ at α̇ = 1, α̈ = 0).
Nothing here imports rclpy.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .kinematics import CableModel


class DynamicsError(ValueError):
    """Invalid dynamics parameters; the message names the value and says why."""


def _finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise DynamicsError(f'{name} must be a finite number, got {value!r}')
    return float(value)


@dataclass(frozen=True)
class Dynamics:
    """Platform mass (kg) and inertia about P (kg m²), gravity (m/s², base frame), and the
    tension box [tension_min, tension_max] (N) a winch can hold a cable taut in."""

    mass: float = 1.0
    inertia: float = 0.02
    gravity: tuple = (0.0, 0.0)
    tension_min: float = 1.0
    tension_max: float = 100.0

    def __post_init__(self):
        for name in ('mass', 'inertia', 'tension_min', 'tension_max'):
            value = _finite(name, getattr(self, name))
            if value < 0:
                raise DynamicsError(f'{name} must not be negative, got {value!r}')
            object.__setattr__(self, name, value)
        try:
            gx, gy = self.gravity
        except (TypeError, ValueError):
            raise DynamicsError(f'gravity must be a pair (gx, gy), got {self.gravity!r}') from None
        object.__setattr__(self, 'gravity', (_finite('gravity x', gx), _finite('gravity y', gy)))
        if self.tension_min > self.tension_max:
            raise DynamicsError(f'tension_min ({self.tension_min}) must not exceed tension_max '
                                f'({self.tension_max})')


class Tensions(NamedTuple):
    """One sample (floats) or a cycle (arrays) of the tension analysis."""

    M: object          # generalised inertia M(α) (kg m²/rad²)
    dM: object         # M'(α) = dM/dα
    Q: object          # required generalised force Q_req (N m/rad)
    J1: object         # ∂l_1/∂α (m/rad)
    J2: object         # ∂l_2/∂α
    F: object          # −Q_req: what τ_1 J_1 + τ_2 J_2 must equal
    F_min: object      # the feasible interval of F over the tension box
    F_max: object
    tension1: object   # reported tensions (N), NaN where infeasible
    tension2: object
    feasible: object   # F inside [F_min, F_max]
    margin: object     # distance of F to the nearer end of the interval, negative outside

    def row(self, i):
        """Sample i of a batch, as a Tensions of scalars."""
        return Tensions(*(field[i] for field in self))

    def violation(self):
        """Why one sample has no taut pair of tensions (None when it has one)."""
        if self.feasible:
            return None
        return (f'no taut cable tensions: F = {self.F + 0.0:.6g} N m/rad outside '
                f'[{self.F_min:.6g}, {self.F_max:.6g}] (J = {self.J1:.4g}, {self.J2:.4g} m/rad)')


class _Ops(NamedTuple):
    cos: object
    sin: object
    sqrt: object
    minimum: object
    maximum: object
    where: object


_MATH = _Ops(math.cos, math.sin, math.sqrt, min, max, lambda c, x, y: x if c else y)
_NUMPY = _Ops(np.cos, np.sin, np.sqrt, np.minimum, np.maximum, np.where)


class TensionModel:
    """The tension analysis of one geometry and one set of dynamics parameters."""

    def __init__(self, geometry, dynamics=Dynamics()):
        self.cables = CableModel(geometry)
        self.dynamics = dynamics

    def _evaluate(self, ops, alpha, alpha_dot, alpha_ddot, J1, J2):
        d = self.dynamics
        _, _, dpx, dpy, ddpx, ddpy, _, _, dg, ddg = self.cables._pose(
            ops.cos, ops.sin, ops.sqrt, alpha)
        M = d.mass * (dpx * dpx + dpy * dpy) + d.inertia * dg * dg
        dM = 2.0 * d.mass * (dpx * ddpx + dpy * ddpy) + 2.0 * d.inertia * dg * ddg
        gx, gy = d.gravity
        Q = M * alpha_ddot + 0.5 * dM * alpha_dot * alpha_dot - d.mass * (gx * dpx + gy * dpy)
        F = -Q
        lo, hi = d.tension_min, d.tension_max
        F_min = ops.minimum(lo * J1, hi * J1) + ops.minimum(lo * J2, hi * J2)
        F_max = ops.maximum(lo * J1, hi * J1) + ops.maximum(lo * J2, hi * J2)
        margin = ops.minimum(F - F_min, F_max - F)
        feasible = margin >= 0.0          # NaN compares false: infeasible
        # Nearest feasible pair to the mid tensions τ_c (1, 1): with τ = τ_c + δ, minimise
        # |δ|² on J·δ = r, |δ_k| ≤ h.  KKT: δ_k = clip(λ J_k, ±h).  Unclipped, δ = r J/|J|².
        # The cable with the larger |J| (A) saturates first; then the other (B) carries the
        # rest, δ_B = (r − J_A δ_A)/J_B.  (While A is unclipped δ_B = r J_B/|J|² is the
        # stable form: it stays exact at a drive singularity J_B → 0.)
        mid, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
        r = F - mid * (J1 + J2)
        first = abs(J1) >= abs(J2)
        JA, JB = ops.where(first, J1, J2), ops.where(first, J2, J1)
        norm2 = J1 * J1 + J2 * J2
        lam = r / ops.where(norm2 > 0.0, norm2, 1.0)
        clipped = abs(lam * JA) > h
        dA = ops.maximum(ops.minimum(lam * JA, h), -h)
        dB = ops.where(clipped, (r - JA * dA) / ops.where(JB != 0.0, JB, 1.0), lam * JB)
        tension1 = ops.where(feasible, mid + ops.where(first, dA, dB), math.nan)
        tension2 = ops.where(feasible, mid + ops.where(first, dB, dA), math.nan)
        return Tensions(M, dM, Q, J1, J2, F, F_min, F_max, tension1, tension2, feasible, margin)

    def sample(self, alpha, alpha_dot, alpha_ddot, derivatives=None):
        """One tick, floats.  `derivatives`: CableModel.sample(alpha, 1, 0) when the caller
        has it (the IK node serves the cables from it), so the model is evaluated once."""
        _, _, J1, J2, _, _ = derivatives or self.cables.sample(alpha, 1.0, 0.0)
        return self._evaluate(_MATH, alpha, alpha_dot, alpha_ddot, J1, J2)

    def batch(self, alpha, alpha_dot, alpha_ddot):
        """Arrays of phases (broadcast together): every field an array of their shape."""
        alpha, alpha_dot, alpha_ddot = np.broadcast_arrays(
            *(np.asarray(v, dtype=float) for v in (alpha, alpha_dot, alpha_ddot)))
        _, J, _ = self.cables.batch(alpha, 1.0, 0.0)
        return self._evaluate(_NUMPY, alpha, alpha_dot, alpha_ddot, J[..., 0], J[..., 1])


def same_sense_fraction(geometry, samples=100000):
    """Fraction of the cycle (evenly spaced phases) where J_1 J_2 > 0: both cables pull α the
    same way, so a slow motion in a horizontal plane has no taut pair of tensions."""
    alpha = np.arange(samples) * (2.0 * np.pi / samples)
    _, J, _ = CableModel(geometry).batch(alpha, 1.0, 0.0)
    return float(np.mean(J[:, 0] * J[:, 1] > 0.0))
