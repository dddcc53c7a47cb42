"""Brute-force phase-plane computations that share nothing with vcable_ros.phase_plane but the
model (CableModel, TensionModel): the exact bounds at each phase of a fine grid, no
discretisation margins, explicit Euler steps of x = α̇² in the phase (x' = 2 α̈).

The bounds at one phase, in the path coordinate s = σ(α − α_0) (u = s̈ = σ α̈, x = ṡ²):
|σ l_i′ u + l_i″ x| ≤ accel_max, |l_i′| √x ≤ speed_max, and with `taut` the tension box
F(α̈, α̇²) ∈ [F_min, F_max], F linear in (α̈, α̇²), read off the model at three points.
"""

import numpy as np


class Bounds:
    """The exact bounds along a path of phases `alpha` (N,) travelled in `direction`."""

    def __init__(self, model, limits, alpha, direction, tensions=None, scale=1.0):
        self.alpha, self.direction = alpha, direction
        self.accel, self.speed = limits.accel_max * scale, limits.speed_max * scale
        self.lengths, d1, self.d2 = model.batch(alpha, 1.0, 0.0)
        self.d1 = direction * d1
        self.within = ((self.lengths >= limits.length_min - 1e-12)
                       & (self.lengths <= limits.length_max + 1e-12)).all(axis=1)
        self.taut = None
        if tensions is not None:
            rest = tensions.batch(alpha, 0.0, 0.0)
            accel = tensions.batch(alpha, 0.0, 1.0)
            spin = tensions.batch(alpha, 1.0, 0.0)
            # F = F0 + Fa α̈ + Fx α̇², α̈ = σ u.
            self.taut = (rest.F, direction * (accel.F - rest.F), spin.F - rest.F,
                         rest.F_min, rest.F_max)

    def interval(self, k, x):
        """[lo, hi] of u at stage(s) k and x (broadcast), lo > hi where none; the speed bound
        as an empty interval."""
        lo, hi = np.full(np.shape(x), -np.inf), np.full(np.shape(x), np.inf)
        for i in (0, 1):
            d1, d2 = self.d1[k, i], self.d2[k, i]
            with np.errstate(divide='ignore', invalid='ignore'):
                a, b = (-self.accel - d2 * x) / d1, (self.accel - d2 * x) / d1
            zero = d1 == 0
            lo = np.where(zero, np.where(np.abs(d2 * x) <= self.accel, lo, np.inf),
                          np.maximum(lo, np.minimum(a, b)))
            hi = np.where(zero, hi, np.minimum(hi, np.maximum(a, b)))
        steepest = np.abs(self.d1[k]).max(axis=-1)
        lo = np.where(steepest * np.sqrt(np.maximum(x, 0.0)) <= self.speed, lo, np.inf)
        if self.taut is not None:
            F0, Fa, Fx, F_min, F_max = (v[k] for v in self.taut)
            rest = F0 + Fx * x
            with np.errstate(divide='ignore', invalid='ignore'):
                a, b = (F_min - rest) / Fa, (F_max - rest) / Fa
            zero = Fa == 0
            inside = (F_min <= rest) & (rest <= F_max)
            lo = np.where(zero, np.where(inside, lo, np.inf), np.maximum(lo, np.minimum(a, b)))
            hi = np.where(zero, hi, np.minimum(hi, np.maximum(a, b)))
        return lo, hi

    def velocity_limit(self, top=100.0, steps=60):
        """The largest x with a feasible u at every stage (bisection: the feasible x of a
        phase are an interval that holds 0 without taut)."""
        k = np.arange(len(self.alpha))
        low, high = np.zeros(len(k)), np.full(len(k), top)
        for _ in range(steps):
            middle = 0.5 * (low + high)
            lo, hi = self.interval(k, middle)
            ok = lo <= hi
            low, high = np.where(ok, middle, low), np.where(ok, high, middle)
        return low


def stops(model, limits, alpha0, x0, direction, fine, max_cells=None):
    """Whether the strongest admissible deceleration from each (α0, x0) reaches rest before
    the lengths leave their limits or the state leaves the feasible set: phase steps of
    2π/fine, x_{k+1} = x_k + 2h u_lo(α_k, x_k)."""
    h = 2.0 * np.pi / fine
    alpha, x = np.array(alpha0, dtype=float), np.array(x0, dtype=float)
    done, failed = x <= 0.0, np.zeros(len(x), dtype=bool)
    for _ in range(max_cells or fine):
        active = ~done & ~failed
        if not active.any():
            break
        bounds = Bounds(model, limits, alpha, direction)
        lo, hi = bounds.interval(np.arange(len(alpha)), x)
        failed |= active & ((lo > hi) | ~bounds.within)
        x_next = x + 2.0 * h * np.where(np.isfinite(lo), lo, 0.0)
        done |= active & ~failed & (x_next <= 0.0)
        x = np.where(active, x_next, x)
        alpha = alpha + direction * h
    return done & ~failed


def optimal_duration(model, limits, start, direction, fine, cycles=1):
    """Bobrow's passes on a fine grid: the backward pass of the strongest deceleration to
    rest at the end, clipped to the maximum-velocity curve, then the forward pass of the
    strongest acceleration clipped to it; the duration of the resulting x(s)."""
    h = 2.0 * np.pi / fine
    alpha = start + direction * h * np.arange(cycles * fine + 1)
    bounds = Bounds(model, limits, alpha, direction)
    limit = bounds.velocity_limit()
    n = len(alpha)
    back = np.empty(n)
    back[-1] = 0.0
    for k in range(n - 2, -1, -1):
        lo, _ = bounds.interval(k + 1, back[k + 1])
        back[k] = min(limit[k], back[k + 1] - 2.0 * h * lo)
    x = np.empty(n)
    x[0] = 0.0
    for k in range(n - 1):
        _, hi = bounds.interval(k, x[k])
        x[k + 1] = min(back[k + 1], x[k] + 2.0 * h * hi)
    root = np.sqrt(np.maximum(x, 0.0))
    return float(np.sum(2.0 * h / (root[:-1] + root[1:])))


def controllable(model, limits, tensions, start, direction, fine, scale=1.0, rates=200,
                 top=25.0, refine=12):
    """Whether a rest-to-rest law over one cycle exists, the tension box included: the
    controllable sets of the end's rest, backwards, each the interval of x from which some
    feasible u reaches the next set, found on candidate values of x (a grid dense near 0, and
    the next set's own span) and its ends refined by bisection."""
    h = 2.0 * np.pi / fine
    alpha = start + direction * h * np.arange(fine + 1)
    bounds = Bounds(model, limits, alpha, direction, tensions, scale)
    grid = np.concatenate(([0.0], np.geomspace(1e-9, top, rates)))
    lo, hi = bounds.interval(len(alpha) - 1, 0.0)
    if not lo <= 0.0 <= hi:
        return False
    set_lo, set_hi = 0.0, 0.0

    def feasible(k, x):
        u_lo, u_hi = bounds.interval(k, x)
        return (u_lo <= u_hi) & (x + 2.0 * h * u_lo <= set_hi) & (x + 2.0 * h * u_hi >= set_lo)

    for k in range(len(alpha) - 2, -1, -1):
        x = np.unique(np.concatenate((grid, np.linspace(set_lo, set_hi, 9))))
        ok = feasible(k, x)
        if not ok.any():
            return False
        first, last = np.flatnonzero(ok)[[0, -1]]
        # Bisect [infeasible, feasible] at the bottom and [feasible, infeasible] at the top.
        inside = np.array([x[first], x[last]])
        outside = np.array([x[first - 1] if first else x[first], x[min(last + 1, len(x) - 1)]])
        for _ in range(refine):
            middle = 0.5 * (inside + outside)
            good = feasible(k, middle)
            inside, outside = np.where(good, middle, inside), np.where(good, outside, middle)
        set_lo, set_hi = inside
    return set_lo == 0.0
