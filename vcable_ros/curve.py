"""Poses in cable space: is a setpoint (l, l̇, l̈) a motion of the mechanism along its curve?

The mechanism has one degree of freedom, so a pose is l(α) for a phase α and a motion
through it is l̇ = l′α̇, l̈ = l′α̈ + l″α̇² for some α̇, α̈ (interfaces.md "The setpoint stream",
model.md "Bounds along the curve"; l′, l″ are CableModel.batch's l̇, l̈ at α̇ = 1, α̈ = 0).
`curve_fit` finds per point the nearest pose α̂, residual_l = |l(α̂) − l| (the distance in
cable space), then by least squares α̇ = l′·l̇/|l′|² and α̈ = l′·(l̈ − l″α̇²)/|l′|²;
residual_v and residual_a are what is left across l′ of l̇ and of l̈ − l″α̇².

Tolerances, derived from the length tolerance ε (not fitted).  A point within ε of a pose
l(α*) has its nearest pose at α̂ = α* + δα, |δα| ≤ δ = ε/|l′| (the projection onto the curve
moves along l′).  A point that is exactly a motion through α* read at α̂, where to first
order l′(α*) = l′ − l″δα and l″(α*) = l″ − l‴δα:
  speed: l̇ = l′α̇ − l″δα·α̇, so residual_v ≤ |l″|·δ·|α̇|, and the least-squares α̇ is off
         by |Δα̇| ≤ |l″|·δ·|α̇|/|l′|;
  accel: l̈ − l″(α̇ + Δα̇)² = l′α̈ − δα(l″α̈ + l‴α̇²) − 2l″α̇Δα̇, so
         residual_a ≤ δ·(|l″||α̈| + |l‴|α̇² + 2|l″|²α̇²/|l′|).
|l‴| is its largest value over the cycle (central differences of l″ on THIRD_GRID phases;
between samples h apart a smooth maximum exceeds the sampled one by O(h²)).  To these the
float64 evaluation adds ROUNDING of the size of the terms, on the node's side and ours.
Where |l′| = 0 (a cusp of the curve: the rod model at symmetric phases) l̇ does not
determine α̇ and only the length is checked; near one the tolerances grow as 1/|l′|.

The nearest pose is found point by point from that point alone, so a batch gives the same
result however it is split (the validator's report is the same for any window): guesses
from inverting each cable's length on its monotone pieces of a GUESS_GRID table; the
nearest refined by Newton (CableModel.refine_phase), the next one too where that does not
fit (branches that cross), and a point still off the curve then gets
CableModel.phase_from_lengths' global search (its true distance).  Of two fits within the
length tolerance the one with the smaller ratio is kept, else the nearer.
`start` (a phase per point, e.g. the previous point's) replaces the table guesses for
callers that go point by point.  Nothing here imports rclpy.
"""

import collections
import functools
from typing import NamedTuple

import numpy as np

from .kinematics import CableModel

LENGTH_TOLERANCE = 1e-9      # m, interfaces.md
# Float64 evaluation of l̇, l̈ and of l′, l″ here: ~30 roundings of eps each, on both sides.
ROUNDING = 64 * float(np.finfo(float).eps)
GUESS_GRID = 4096            # table phases for the guesses
THIRD_GRID = 16384           # phases for the bound on |l‴|
# Newton from a guess: the table's linear interpolation is within ~h²|l″|/|l′| ≈ 1e-6 rad,
# which quadratic convergence takes below 1e-15 in three steps; a step is clipped so a
# far-off start cannot leave its branch of the curve.
ITERATIONS = 4
MAX_STEP = 0.05              # rad
CANDIDATES = 2               # table guesses refined per point (two branches may cross)


class CurveFit(NamedTuple):
    """Per point: the nearest pose's phase, the least-squares α̇, α̈, the residuals (m, m/s,
    m/s²) and their tolerances (module doc)."""

    alpha: np.ndarray
    alpha_dot: np.ndarray
    alpha_ddot: np.ndarray
    residual_l: np.ndarray
    residual_v: np.ndarray
    residual_a: np.ndarray
    tolerance_l: np.ndarray
    tolerance_v: np.ndarray
    tolerance_a: np.ndarray

    @property
    def ratio(self):
        """The largest residual over its tolerance (NaN residuals: inf); ≤ 1 on the curve."""
        return np.maximum.reduce([_ratio(self.residual_l, self.tolerance_l),
                                  _ratio(self.residual_v, self.tolerance_v),
                                  _ratio(self.residual_a, self.tolerance_a)])

    @property
    def on_curve(self):
        return self.ratio <= 1.0


# curve_residual's answer: CurveFit without the tolerances.
CurveResidual = collections.namedtuple('CurveResidual', CurveFit._fields[:6])


def _ratio(residual, tolerance):
    residual, tolerance = np.broadcast_arrays(residual, tolerance)
    with np.errstate(divide='ignore', invalid='ignore'):
        ratio = np.where(residual > 0, residual / tolerance, 0.0)
    return np.where(np.isnan(ratio) | np.isnan(residual), np.inf, ratio)


class _Table(NamedTuple):
    phases: np.ndarray       # (GUESS_GRID + 1,): one cycle, both ends
    lengths: np.ndarray      # (GUESS_GRID + 1, 2)
    pieces: tuple            # per cable: ((lengths ascending, their phases), ...)
    third: float             # max |l‴| over the cycle (m per rad³)


def _monotone_pieces(values, spacing):
    """The runs of a periodic table (samples `spacing` apart) where it rises or falls, as
    (values ascending, phases) for np.interp; a flat step joins the run before it."""
    n = len(values)
    step = np.sign(np.roll(values, -1) - values)        # sample k to k + 1
    moving = np.flatnonzero(step)
    if not len(moving):
        return ()
    last = np.where(step != 0, np.arange(n), -1)
    last = np.maximum.accumulate(last)
    step = step[np.where(last >= 0, last, moving[-1])]
    starts = np.flatnonzero(step != np.roll(step, 1))
    pieces = []
    for start, end in zip(starts, np.roll(starts, -1)):
        k = np.arange(start, end + (n if end <= start else 0) + 1)
        lengths, phases = values[k % n], k * spacing
        pieces.append((lengths, phases) if step[start] > 0 else (lengths[::-1], phases[::-1]))
    return tuple(pieces)


@functools.lru_cache(maxsize=16)
def _table(geometry):
    model = CableModel(geometry)
    spacing = 2.0 * np.pi / GUESS_GRID
    phases = np.arange(GUESS_GRID) * spacing
    lengths, _, _ = model.batch(phases, 0.0, 0.0)
    h = 2.0 * np.pi / THIRD_GRID
    _, _, second = model.batch(np.arange(THIRD_GRID) * h, 1.0, 0.0)
    third = (np.roll(second, -1, axis=0) - np.roll(second, 1, axis=0)) / (2.0 * h)
    return _Table(np.append(phases, 2.0 * np.pi), np.concatenate((lengths, lengths[:1])),
                  tuple(_monotone_pieces(lengths[:, c], spacing) for c in (0, 1)),
                  float(np.linalg.norm(third, axis=1).max()))


def _guesses(table, lengths):
    """(N, ≤ CANDIDATES) phases: per point the table guesses nearest to it."""
    guesses = np.stack([np.interp(lengths[:, c], xp, fp) for c in (0, 1)
                        for xp, fp in table.pieces[c]], 1)
    at = np.mod(guesses, 2.0 * np.pi)
    distance2 = sum((np.interp(at, table.phases, table.lengths[:, c]) - lengths[:, c, None]) ** 2
                    for c in (0, 1))
    keep = min(CANDIDATES, guesses.shape[1])
    return np.take_along_axis(guesses, np.argsort(distance2, axis=1)[:, :keep], 1)


def _fit_at(model, third, alpha, lengths, speeds, accels, tolerance):
    """The fit of each point at the phase α (the module doc's formulas)."""
    length, d1, d2 = model.derivatives(alpha)
    g = np.sum(d1 * d1, -1)
    norm1, norm2 = np.sqrt(g), np.linalg.norm(d2, axis=-1)
    cusp = g == 0.0
    safe = np.where(cusp, 1.0, g)
    alpha_dot = np.where(cusp, 0.0, np.sum(d1 * speeds, -1) / safe)
    across_v = speeds - d1 * alpha_dot[..., None]
    rest = accels - d2 * (alpha_dot * alpha_dot)[..., None]
    alpha_ddot = np.where(cusp, 0.0, np.sum(d1 * rest, -1) / safe)
    across_a = rest - d1 * alpha_ddot[..., None]
    delta = tolerance / np.where(cusp, 1.0, norm1)
    rate, rate2 = np.abs(alpha_dot), alpha_dot * alpha_dot
    speed_size = np.linalg.norm(speeds, axis=-1) + norm1 * rate
    accel_size = np.linalg.norm(accels, axis=-1) + norm1 * np.abs(alpha_ddot) + norm2 * rate2
    tolerance_v = norm2 * delta * rate + ROUNDING * speed_size
    tolerance_a = delta * (norm2 * np.abs(alpha_ddot) + third * rate2 +
                           2.0 * norm2 * norm2 * rate2 / np.where(cusp, 1.0, norm1)) + \
        ROUNDING * accel_size
    return CurveFit(np.mod(alpha, 2.0 * np.pi), alpha_dot, alpha_ddot,
                    np.linalg.norm(length - lengths, axis=-1),
                    np.linalg.norm(across_v, axis=-1), np.linalg.norm(across_a, axis=-1),
                    np.full(np.shape(alpha), float(tolerance)),
                    np.where(cusp, np.inf, tolerance_v), np.where(cusp, np.inf, tolerance_a))


def _improve(fit, rows, alpha, model, third, points, tolerance):
    """`fit` with its `rows` replaced by their fit at the phases `alpha` where that one is
    better: of two poses within the length tolerance (branches that cross) the one with
    the smaller ratio, else the nearer."""
    other = _fit_at(model, third, alpha, *(x[rows] for x in points), tolerance)
    here = CurveFit(*(f[rows] for f in fit))
    near, near_here = other.residual_l <= tolerance, here.residual_l <= tolerance
    better = np.where(near & near_here, other.ratio < here.ratio,
                      near | (~near_here & (other.residual_l < here.residual_l)))
    take = rows[better]
    merged = [f.copy() for f in fit]
    for m, o in zip(merged, other):
        m[take] = o[better]
    return CurveFit(*merged)


def _points(lengths, speeds, accels):
    points = [np.asarray(x, dtype=float) for x in (lengths, speeds, accels)]
    if any(x.ndim not in (1, 2) or x.shape[-1] != 2 or x.shape != points[0].shape
           for x in points):
        raise ValueError(f'lengths, speeds and accels must each have shape (N, 2) or (2,), '
                         f'got {", ".join(str(x.shape) for x in points)}')
    return points


def curve_fit(model, lengths, speeds, accels, tolerance=LENGTH_TOLERANCE, start=None):
    """The CurveFit of points (N, 2) each, or of one point (2,) (floats): nearest pose, α̇,
    α̈, residuals and tolerances.  `start`: a guess of each point's phase (module doc)."""
    points = _points(lengths, speeds, accels)
    table = _table(model.geometry)
    if points[0].ndim == 1:
        # One point: first from one guess with scalars (CableModel.sample); a point that
        # does not fit that way takes the general path below.
        guess = _guesses(table, points[0][None])[0, 0] if start is None else float(start)
        fit = _fit_at(model, table.third,
                      model.refine_phase(guess, points[0], ITERATIONS, MAX_STEP), *points,
                      tolerance)
        if not fit.on_curve:
            fit = curve_fit(model, *(x[None] for x in points), tolerance,
                            None if start is None else [start])
        return CurveFit(*(float(np.reshape(f, -1)[0]) for f in fit))
    n = len(points[0])
    if start is None:
        guesses = _guesses(table, points[0])
    else:
        guesses = np.broadcast_to(np.asarray(start, dtype=float), (n,))[:, None]
    every = np.arange(n)
    fit = _fit_at(model, table.third,
                  model.refine_phase(guesses[:, 0], points[0], ITERATIONS, MAX_STEP),
                  *points, tolerance)
    # A second branch only where the first does not fit, the global search where no
    # branch comes within the length tolerance.
    for guess in guesses.T[1:]:
        rows = every[~fit.on_curve]
        if len(rows):
            fit = _improve(fit, rows, model.refine_phase(guess[rows], points[0][rows],
                                                         ITERATIONS, MAX_STEP),
                           model, table.third, points, tolerance)
    rows = every[~(fit.residual_l <= tolerance)]
    if len(rows):
        fit = _improve(fit, rows, model.phase_from_lengths(points[0][rows])[0], model,
                       table.third, points, tolerance)
    return fit


def curve_residual(model, lengths, speeds, accels, start=None):
    """(alpha, alpha_dot, alpha_ddot, residual_l, residual_v, residual_a) of curve_fit."""
    return CurveResidual(*curve_fit(model, lengths, speeds, accels, start=start)[:6])


def on_curve(model, lengths, speeds, accels, tolerance=LENGTH_TOLERANCE, start=None):
    """True where a point is a motion along the curve within the tolerances (one point:
    a bool)."""
    inside = curve_fit(model, lengths, speeds, accels, tolerance, start).on_curve
    return bool(inside) if np.ndim(inside) == 0 else inside
