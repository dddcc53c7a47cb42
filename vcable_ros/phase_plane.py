"""The phase plane of one geometry and one set of winch limits: model.md, "The phase plane".

The cables follow the phase α: l̇_i = l_i′ α̇, l̈_i = l_i′ α̈ + l_i″ α̇², l⃛_i = l_i′ α⃛ +
3 l_i″ α̇ α̈ + l_i‴ α̇³.  Along a path coordinate s (s = σ(α − α_0), σ = ±1 the direction of
travel) with x = ṡ² and u = s̈ = ½ dx/ds, every bound of the second-order problem is linear
in (u, x) at each phase (Bobrow 1985; Pham & Pham, TOPP-RA, 2018):

- speed: (max_i |l_i′|)² x ≤ speed_max²;
- acceleration: −accel_max ≤ σ l_i′ u + l_i″ x ≤ accel_max for both cables (where l_i′ = 0 a
  bound on x alone);
- taut (optional): F = −(M α̈ + ½ M′ α̇² − m g·p′) ∈ [F_lo, F_hi], the tension box of
  dynamics.py, with α̈ = σ u and α̇² = x.

The tables sample the cycle at `grid` phases, spacing Δ = 2π/grid; a law is piecewise constant
in u over each cell [s_k, s_{k+1}] (x linear in s, x_{k+1} = x_k + 2Δ u_k).  Discretisation
error, and how the tables are made conservative by it: every coefficient q of a bound (l′, l″,
M, M′, g·p′, F_lo, F_hi; per cable) is taken as q_k ± δq_k, with δq_k = max |q_{k±1} − q_k| +
the largest second difference of q next to k: this bounds |q(α) − q_k| over the cells either
side of phase k up to terms of order Δ³ q‴ (Taylor's bound with the first derivative
estimated from the samples, and its change across a cell by the second difference).  Each bound
is imposed, robustly in those intervals, at both ends of the cell (x_k and x_{k+1}; the bounds
are linear in x along it), so a law the passes accept keeps every bound everywhere in the
cell, not only at the grid phases.  Lengths: a cell is allowed when Taylor's bound from both
its ends, l(α_k + t) ≥ l_k + l′_k t + ½ min l″ t² (resp. ≤ for the upper limit), keeps every
length within [length_min, length_max]; a limit the cycle only touches (paper_text `rod`
reaches length_min exactly) stays allowed, to rounding (LENGTH_ROUNDING).

From them: the maximum-velocity curve x̄(α) (the largest x with a feasible u), the stop
curve (per direction, the largest x from which a stop to rest along the curve exists: the
controllable set of rest, a backward pass), and the time-optimal rest-to-rest law over
`cycles` cycles (the backward pass from rest at the end, then TOPP-RA's greedy forward pass,
which is time-optimal for the discretised problem).

Jerk (jerk_max, m/s³ per cable) is third order: a law in (u, x) says nothing of α⃛.  Two
conservative answers here, both exact statements about laws that exist:

- the jerk stop curve: a stop that first ramps α̈ from its value (|α̈| ≤ start_accel; 0:
  cruising) to a constant braking −D at phase jerk σ, brakes at −D, and ramps α̈ back to 0
  as α̇ reaches 0 (`JerkStop`), with l′, l″, l‴ bounded by their largest values over the
  stop's own arc (a window widened until the arc fits it): every cable acceleration stays
  within accel_max and every jerk within jerk_max, for states whose cable accelerations
  are within ACCEL_MARGIN·accel_max.  Never above the second-order stop curve;
- the jerk-limited law (`jerk_cycle`, a TimeLaw): the fastest member of a family of
  feasible jerk-limited laws (the optimal α̇(t) averaged over a window in time, exact in
  closed form, then slowed by the least uniform time scale that meets every bound, jerk
  included, on 20000 instants a cycle, each bound widened by its change between them): its
  duration an upper bound of the jerk-limited optimum, the second-order time its lower
  bound.

A stop's last discrete step (a stream of `period`) runs past a continuous stop by at most
½ U period², U the largest phase deceleration at rest: the stop curve keeps that many
cells from an arc's end.  The stop curve is of the winch limits, with the tension box only
when a TensionModel is given.

`stop_rate_min` is the cap a stream can use at every allowed phase, the room to the length
limits apart (that part is the stop curve's, which falls to 0 at an arc's end): the smallest
stop rate of the passes run with the arc ends left open (what curve_bounds' whole-cycle
sqrt(0.95·accel_max/L2) bounded, per phase).

Nothing here imports rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

from .curve_bounds import ACCEL_MARGIN, TWO_PI
from .params import Limits

GRID = 2048
LENGTH_ROUNDING = 1e-12      # m: a length on its limit to rounding is on it
SCALE_MAX = 100.0            # the largest uniform scale of the winch limits a taut search tries
SCALE_TOLERANCE = 1e-3       # relative width of the bisection's answer
SWEEPS = 8                   # sweeps round the cycle for the stop curve's sets to settle
BRAKE_FRACTIONS = (1.0, 0.6, 0.35, 0.2, 0.1)   # of the largest braking a jerk stop tries
WINDOW_STEPS = 6             # widenings of the window a jerk stop's constants are taken over
JERK_STEPS = 24              # bisection steps of the jerk stop curve's rate


def cell_change(q):
    """δq_k: a bound of |q(α) − q_k| over the cells either side of grid phase k (cyclic
    samples along axis 0), up to terms of order Δ³ q‴."""
    d = np.roll(q, -1, 0) - q                     # d_k = q_{k+1} − q_k
    d_prev = np.roll(d, 1, 0)
    second = np.abs(d - d_prev)                   # |q_{k+1} − 2q_k + q_{k−1}|
    return (np.maximum(np.abs(d), np.abs(d_prev))
            + np.maximum(np.maximum(second, np.roll(second, 1, 0)), np.roll(second, -1, 0)))


@dataclass
class Pass:
    """The controllable (or reachable) sets [lo, hi] of x at the stages of one path; lo > hi
    (NaN-free) where a set is empty."""

    lo: np.ndarray
    hi: np.ndarray


@dataclass
class Cycle:
    """The time-optimal law of a rest-to-rest motion, or why none exists."""

    phases: np.ndarray          # α at the stages (cycles·grid + 1)
    rates: np.ndarray           # |α̇| at the stages (None without a law)
    duration: float             # s (None without a law)
    reason: str = None          # why no law exists
    empty_at: float = None      # the phase where the controllable set empties
    off_lengths: bool = False   # the cycle leaves the length limits


class PhasePlane:
    """The tables and passes of one model, one set of limits, jerk_max and stream period.

    `tensions`: a TensionModel of the same geometry, whose tension box joins every pass
    (taut); None leaves it out.
    """

    def __init__(self, model, limits: Limits, jerk_max=math.inf, period=0.01, tensions=None,
                 grid=GRID, phase_accel_max=math.inf):
        if not (jerk_max > 0):
            raise ValueError(f'jerk_max must be positive (inf: no jerk limit), got {jerk_max!r}')
        self.model, self.limits, self.jerk_max, self.period = model, limits, jerk_max, period
        # |α̈| ≤ phase_accel_max (rad/s²), a bound of the stream's plan (curve_bounds.Plan).
        self.phase_accel_max = phase_accel_max
        self.tensions, self.grid = tensions, grid
        self.spacing = TWO_PI / grid
        self.phases = np.arange(grid) * self.spacing
        lengths, d1, d2 = model.batch(self.phases, 1.0, 0.0)
        self.lengths, self.d1, self.d2 = lengths, d1, d2
        self.d3 = (np.roll(d2, -1, 0) - np.roll(d2, 1, 0)) / (2.0 * self.spacing)
        self.delta1, self.delta2 = cell_change(d1), cell_change(d2)
        # max_i |l_i′| over the cells either side of each grid phase (robust, as the rows).
        self.steepest = (np.abs(d1) + self.delta1).max(axis=1)
        self.cell_ok = self._cells_within_lengths()
        if tensions is not None:
            rest = tensions.batch(self.phases, 0.0, 0.0)
            # Q = M α̈ + ½ M′ α̇² + Q0 with Q0 = −m g·p′ (Q at rest).
            self.taut_terms = np.stack((rest.M, 0.5 * rest.dM, rest.Q, rest.F_min, rest.F_max), -1)
            self.taut_delta = cell_change(self.taut_terms)
        self._rows, self._stop, self._pass_cache = {}, {}, {}

    # -- the bounds ------------------------------------------------------------------

    def _cells_within_lengths(self):
        """cell_ok[k]: the lengths stay within the limits over [α_k, α_{k+1}]."""
        lo, hi = self.limits.length_min - LENGTH_ROUNDING, self.limits.length_max + LENGTH_ROUNDING
        h = self.spacing
        curvature = self.delta2
        ok = np.ones(self.grid, dtype=bool)
        for sign, limit in ((1.0, lo), (-1.0, -hi)):
            # sign·l ≥ sign·limit over the cell: Taylor from each end, the better of the two.
            value, slope = sign * self.lengths, sign * self.d1
            k = np.minimum(sign * self.d2, np.roll(sign * self.d2, -1, 0)) - curvature
            from_left = _quadratic_min(value, slope, k, h)
            from_right = _quadratic_min(np.roll(value, -1, 0), -np.roll(slope, -1, 0), k, h)
            ok &= (np.maximum(from_left, from_right) >= limit).all(axis=1)
        return ok

    def rows(self, direction, scale=1.0, taut=None):
        """The bounds a u + b x ≤ c of every cell, shape (grid, K) each, for travel in
        `direction` (±1; cell k runs from phase k one spacing that way), the winch limits
        scaled by `scale`.  Each bound is robust over the cell and imposed at both ends."""
        taut = self.tensions is not None if taut is None else taut
        key = (direction, scale, taut)
        if key in self._rows:
            return self._rows[key]
        lim = self.limits
        accel, speed = lim.accel_max * scale, lim.speed_max * scale
        a, b, c = [], [], []

        def robust(qa, qb, qc, da, db, dc):
            # qa u + qb x ≤ qc for every coefficient within its ±δ: ±da u + db x + dc of room.
            for eta in (1.0, -1.0):
                a.append(qa + eta * da)
                b.append(qb + db)
                c.append(qc - dc)

        for i in (0, 1):
            d1, d2 = direction * self.d1[:, i], self.d2[:, i]
            for sign in (1.0, -1.0):
                robust(sign * d1, sign * d2, np.full(self.grid, accel),
                       self.delta1[:, i], self.delta2[:, i], 0.0)
        a.append(np.zeros(self.grid))
        b.append(self.steepest ** 2)
        c.append(np.full(self.grid, speed ** 2))
        if math.isfinite(self.phase_accel_max):
            for sign in (1.0, -1.0):
                a.append(np.full(self.grid, sign))
                b.append(np.zeros(self.grid))
                c.append(np.full(self.grid, self.phase_accel_max * scale))
        if taut:
            M, half_dM, Q0, F_lo, F_hi = self.taut_terms.T
            dM, dhalf, dQ0, dF_lo, dF_hi = self.taut_delta.T
            # Q ≤ −F_lo and −Q ≤ F_hi, Q = M σu + ½M′ x + Q0.
            robust(direction * M, half_dM, -F_lo - Q0, dM, dhalf, dF_lo + dQ0)
            robust(-direction * M, -half_dM, F_hi + Q0, dM, dhalf, dF_hi + dQ0)
        a, b, c = np.stack(a, 1), np.stack(b, 1), np.stack(c, 1)
        # At the cell's far end x + 2Δu, with the same u.
        rows = (np.concatenate((a, a + 2.0 * self.spacing * b), 1), np.concatenate((b, b), 1),
                np.concatenate((c, c), 1))
        self._rows[key] = rows
        return rows

    # -- the passes ------------------------------------------------------------------

    def velocity_limit(self, direction=1, scale=1.0, taut=None):
        """The maximum-velocity curve x̄ at the grid phases: [lo, hi] of the x for which a
        feasible u exists (hi < lo: none; lo > 0 only with taut).  Vectorised."""
        taut = self.tensions is not None if taut is None else taut
        key = ('projection', direction, scale, taut)
        if key not in self._rows:
            self._rows[key] = _projection(*self.rows(direction, scale, taut))
        return self._rows[key]

    def taut_exists(self, direction, x):
        """(grid, len(x)): whether at phase k and x = α̇² some u keeps every bound of the
        cell's start, the tension box included (taut rows whether or not the passes use
        them)."""
        a, b, c = (v[:, :v.shape[1] // 2] for v in self.rows(direction, taut=True))
        slack = c[:, None, :] - b[:, None, :] * np.asarray(x)[None, :, None]
        with np.errstate(divide='ignore', invalid='ignore'):
            bound = slack / a[:, None, :]
        lower = np.where(a[:, None, :] < 0, bound, -np.inf).max(axis=2)
        upper = np.where(a[:, None, :] > 0, bound, np.inf).min(axis=2)
        alone = np.where(a[:, None, :] == 0, slack, 0.0).min(axis=2) >= 0
        return (lower <= upper) & alone

    def _stages(self, start, direction, count):
        """Table indices of the stages of a path of `count` cells from grid phase `start`."""
        return (start + direction * np.arange(count + 1)) % self.grid

    def backward(self, index, direction, scale, taut, terminal, cyclic=False, open_ends=False,
                 margin=0):
        """Controllable sets along the path through the table indices `index` (consecutive in
        `direction`: stage j's cell runs to stage j + 1): the x at stage j from which a law
        reaches the set at the next stage, and at the last stage `terminal` (lo, hi).  A
        forbidden cell (lengths) leaves only rest there (or, with `open_ends`, the bound of
        the stage alone), and so do the `margin` cells before it.  `cyclic`: the path is the
        whole cycle, swept until the sets settle."""
        stages, rest_ok = self._pass_rows(direction, scale, taut)
        n = len(index)
        lo, hi = [0.0] * n, [0.0] * n
        lo[-1], hi[-1] = terminal
        cells = self._cells(index, direction, margin).tolist()
        index = index.tolist()
        for sweep in range(SWEEPS if cyclic else 1):
            previous_lo, previous_hi = list(lo), list(hi)
            for j in range(n - 2, -1, -1):
                k = index[j]
                if not cells[j]:
                    if open_ends:
                        bottom, top = stages[k][:2]
                    else:
                        bottom, top = (0.0, 0.0) if rest_ok[k] else (1.0, 0.0)
                else:
                    h, m = hi[j + 1], -lo[j + 1]
                    bottom, top, hi_top, lo_top, hi_bottom, lo_bottom, flat_hi, flat_lo = \
                        stages[k]
                    if h < -m or h < flat_hi or -m > flat_lo:
                        bottom, top = 1.0, 0.0
                    else:
                        # Each bound: x ≤ r h + t (r > 0) or x ≥ r h + t (r < 0), h the next
                        # stage's hi (for u's bounds from below) or −lo (from above).
                        # (min and max as comparisons: no call per bound)
                        for r, t in hi_top:
                            value = r * h + t
                            if value < top:
                                top = value
                        for r, t in lo_top:
                            value = r * m + t
                            if value < top:
                                top = value
                        for r, t in hi_bottom:
                            value = r * h + t
                            if value > bottom:
                                bottom = value
                        for r, t in lo_bottom:
                            value = r * m + t
                            if value > bottom:
                                bottom = value
                if sweep and bottom == previous_lo[j] and top == previous_hi[j]:
                    break     # the stages before it follow from it as in the last sweep
                lo[j], hi[j] = bottom, top
            if not cyclic:
                break
            lo[-1], hi[-1] = lo[0], hi[0]
            if previous_hi == hi:
                break
        else:
            if cyclic:
                raise RuntimeError(f'the controllable sets did not settle in {SWEEPS} sweeps')
        return Pass(np.array(lo), np.array(hi))

    def _pass_rows(self, direction, scale, taut):
        """The backward pass's bounds per table index k, as tuples (the projection lo, hi of
        the stage's own bounds, then its bounds on u paired with the next stage's set, then
        the bounds on the next stage's set alone), and whether rest keeps each stage's bounds:
        u ≥ (c − b x)/a (a < 0) with x + 2Δu ≤ hi gives x (1 − 2Δ b/a) ≤ hi − 2Δ c/a;
        u ≤ (c − b x)/a (a > 0) with x + 2Δu ≥ lo gives x (2Δ b/a − 1) ≤ 2Δ c/a − lo.
        Each as (1/p, q/p) of x p ≤ q + h, split by the sign of p, and only those that can
        bind for a next stage's set within its own bounds (the next stage: k + direction)."""
        key = (direction, scale, taut)
        if key not in self._pass_cache:
            # The rows along axis 0 (as _envelope takes them).
            a, b, c = (np.ascontiguousarray(v.T) for v in self.rows(direction, scale, taut))
            static_lo, static_hi = self.velocity_limit(direction, scale, taut)
            two = 2.0 * self.spacing
            with np.errstate(divide='ignore', invalid='ignore'):
                sign = np.where(a < 0, 1.0, -1.0)
                p = np.where(a == 0, np.nan, sign * (1.0 - two * b / a))
                q = -sign * two * c / a
                r, t = 1.0 / p, q / p
            # The next stage's set lies within [0, its x̄] (the largest finite x̄ where that
            # is infinite): a set the pass carries is within its stage's own bounds.
            span = float(np.max(np.where(np.isfinite(static_hi), static_hi, 0.0), initial=0.0))
            reach = np.minimum(np.roll(static_hi, -direction), span)
            lists = []
            for side, ends in ((a < 0, (0.0, reach)), (a > 0, (-reach, 0.0))):
                for bound, sense in ((side & (p > 0), 1.0), (side & (p < 0), -1.0)):
                    lists.append(_envelope(r, t, bound, ends,
                                           static_hi if sense > 0 else static_lo, sense))
            # p = 0 (the far end's speed bound): 0 ≤ q + h, a bound on the next stage's set.
            flat = p == 0
            flat_hi = np.where(flat & (a < 0), -q, -np.inf).max(axis=0)   # next hi ≥ it
            flat_lo = np.where(flat & (a > 0), q, np.inf).min(axis=0)     # next lo ≤ it
            (hi_top, hi_bottom), (lo_top, lo_bottom) = lists[:2], lists[2:]
            stages = list(zip(static_lo.tolist(), static_hi.tolist(), hi_top, lo_top,
                              hi_bottom, lo_bottom, flat_hi.tolist(), flat_lo.tolist()))
            self._pass_cache[key] = (stages, (c >= 0).all(axis=0).tolist())
        return self._pass_cache[key]

    def _cells(self, index, direction, margin=0):
        """Whether each stage's cell (to the next stage) keeps the lengths, and so do the
        `margin` cells after it (the last stage: none)."""
        allowed = self.cell_ok if direction > 0 else np.roll(self.cell_ok, 1)
        ok = allowed.copy()
        for step in range(1, margin + 1):
            ok &= np.roll(allowed, -direction * step)
        cells = ok[index]
        cells[-1] = False
        return cells

    def stop_curve(self, direction=1, scale=1.0, taut=None, open_ends=False):
        """The largest x (per grid phase) from which a stop to rest along the curve in
        `direction` exists within every second-order bound; 0 where only rest is, NaN
        outside the lengths.  `open_ends`: the arcs' ends do not force the stop (the braking
        capacity alone, as stop_rate_min)."""
        taut = self.tensions is not None if taut is None else taut
        key = (direction, scale, taut, open_ends)
        if key not in self._stop:
            index = self._stages(0, direction, self.grid)
            # The last discrete step of a stop, at constant α̈ to rest, runs on beyond the
            # continuous stop: a stop ends that many cells before an arc's end.
            margin = 0 if open_ends else int(math.ceil(self._last_step(scale) / self.spacing))
            # One sweep round the cycle, continued round it until the sets settle; the
            # first starts from the maximum-velocity curve at its end.
            top = self._velocity_at(index[-1], direction, scale, taut)
            result = self.backward(index, direction, scale, taut, top, cyclic=True,
                                   open_ends=open_ends, margin=margin)
            hi = np.full(self.grid, np.nan)
            hi[index[:-1]] = np.where(result.lo <= result.hi, result.hi, np.nan)[:-1]
            reachable = self.cell_ok | np.roll(self.cell_ok, 1)
            self._stop[key] = np.where(reachable, hi, np.nan)
        return self._stop[key]

    def _velocity_at(self, k, direction, scale, taut):
        lo, hi = self.velocity_limit(direction, scale, taut)
        return float(lo[k]), float(hi[k])

    def _rest(self, k, direction, scale, taut):
        """The set of rest at table index k: {0} where u = 0 keeps every bound, else empty."""
        return (0.0, 0.0) if self._pass_rows(direction, scale, taut)[1][k] else (1.0, 0.0)

    def stop_rate_min(self, scale=1.0, taut=None, jerk=False):
        """The largest |α̇| from which a stop exists at every allowed phase in both
        directions, the room to the length limits apart (module docstring); with `jerk`, a
        jerk-limited stop from cruise (jerk_stop_curve)."""
        if not self.cell_ok.any():
            return 0.0
        curves = [self.jerk_stop_curve(d, open_ends=True) if jerk else
                  self.stop_curve(d, scale, taut, open_ends=True) for d in (1, -1)]
        return float(min(np.nanmin(np.sqrt(curve[self.cell_ok])) for curve in curves))

    def optimal_cycle(self, start_phase=0.0, direction=1, cycles=1, scale=1.0, taut=None):
        """The time-optimal rest-to-rest law over `cycles` cycles from `start_phase` (the
        nearest grid phase) in `direction`, or the reason none exists."""
        taut = self.tensions is not None if taut is None else taut
        start = int(round(start_phase / self.spacing))
        index = self._stages(start % self.grid, direction, cycles * self.grid)
        phases = (start + direction * np.arange(len(index))) * self.spacing
        cells = self._cells(index, direction)[:-1]
        if not cells.all():
            return Cycle(phases, None, None, reason=self._length_reason(index, cells, direction),
                         off_lengths=True)
        for end, name in ((index[0], 'start'), (index[-1], 'end')):
            if self._rest(end, direction, scale, taut)[0] > 0.0:
                at = float(end * self.spacing)
                return Cycle(phases, None, None, empty_at=at, reason=(
                    f'the tension box leaves no room at rest at the {name} phase {at:.4f} '
                    f'rad (no scale of the winch limits helps)'))
        sets = self.backward(index, direction, scale, taut,
                             self._rest(index[-1], direction, scale, taut))
        empty = sets.lo > sets.hi
        if empty.any() or sets.lo[0] > 0.0:
            # Backwards from the end, the first stage whose set is empty.
            j = int(np.flatnonzero(empty).max()) if empty.any() else 0
            at = float(np.mod(phases[j], TWO_PI))
            return Cycle(phases, None, None, empty_at=at, reason=(
                f'no law within the bounds{" and the tension box" if taut else ""}: the '
                f'controllable set empties at phase {at:.4f} rad'))
        x = self._forward(index, direction, scale, taut, sets)
        root = np.sqrt(x)
        with np.errstate(divide='ignore'):
            duration = float(np.sum(2.0 * self.spacing / (root[:-1] + root[1:])))
        return Cycle(phases, root, duration)

    def _forward(self, index, direction, scale, taut, sets):
        """TOPP-RA's greedy forward pass: the largest u at each stage that keeps the next
        stage in its controllable set."""
        a, b, c = self.rows(direction, scale, taut)
        x = np.zeros(len(index))
        two = 2.0 * self.spacing
        for j in range(len(index) - 1):
            k = index[j]
            ak, slack = a[k], c[k] - b[k] * x[j]
            upper = ak > 0
            u = (slack[upper] / ak[upper]).min(initial=math.inf)
            u = min(u, (sets.hi[j + 1] - x[j]) / two)
            x[j + 1] = max(x[j] + two * u, 0.0)
        return x

    # -- jerk ---------------------------------------------------------------------------

    def _window_max(self, levels, direction, cells, k):
        """At grid phases k (array), the largest of each table over the phases k,
        k + direction, ..., `cells` (array, one per k) steps on, cyclic: a sparse table's
        query (`levels`: _levels, tables along its first axis)."""
        cells = np.minimum(cells, self.grid - 1).astype(int)
        j = np.floor(np.log2(cells + 1)).astype(int)
        other = (k + direction * (cells + 1 - (1 << j))) % self.grid
        return np.maximum(levels[:, j, k], levels[:, j, other])

    def _levels(self, values, direction):
        """Sparse tables of `values` (tables × grid): level j holds the max over 2**j
        phases on from each; shape (tables, levels, grid)."""
        levels = [values]
        while (1 << len(levels)) <= self.grid:
            shift = 1 << (len(levels) - 1)
            levels.append(np.maximum(levels[-1], np.roll(levels[-1], -direction * shift, 1)))
        return np.stack(levels, 1)

    def _room_ahead(self, direction):
        """Per grid phase, the phase to the end of its allowed arc in `direction` (inf on a
        cycle without forbidden cells)."""
        if self.cell_ok.all():
            return np.full(self.grid, np.inf)
        room = np.zeros(self.grid)
        allowed = self.cell_ok if direction > 0 else np.roll(self.cell_ok, 1)
        # Against the travel, from a forbidden cell: the run of allowed cells so far.
        order = np.arange(self.grid)[::-direction]
        order = np.roll(order, -int(np.flatnonzero(~allowed[order])[0]))
        run = 0.0
        for k in order.tolist():
            run = run + self.spacing if allowed[k] else 0.0
            room[k] = run
        return room

    def jerk_stop_curve(self, direction=1, start_accel=0.0, margin=ACCEL_MARGIN,
                        open_ends=False):
        """The largest x (per grid phase) from which a jerk-limited stop exists (JerkStop)
        for states with |α̈| ≤ `start_accel` (rad/s²; 0: cruising) whose cable
        accelerations are within `margin`·accel_max (the stream plans within curve_bounds'
        ACCEL_MARGIN), with l′, l″, l‴ bounded over the stop's own arc; the second-order
        stop curve where jerk_max is inf.  NaN outside the lengths.  `open_ends`: the room
        to the arcs' ends left out (as stop_rate_min)."""
        if math.isinf(self.jerk_max):
            return self.stop_curve(direction, taut=False, open_ends=open_ends)
        key = ('jerk', direction, start_accel, margin, open_ends)
        if key in self._stop:
            return self._stop[key]
        lim = self.limits
        bounds = self._levels(np.stack([(np.abs(v) + cell_change(v)).max(axis=1)
                                        for v in (self.d1, self.d2, self.d3)]), direction)
        room = np.full(self.grid, np.inf) if open_ends else \
            self._room_ahead(direction) - self._last_step()
        stop = JerkStop(lim.accel_max, lim.speed_max, self.jerk_max, margin)
        low = np.zeros(self.grid)
        high = np.sqrt(np.maximum(self.velocity_limit(direction, taut=False)[1], 0.0))
        U = np.full(self.grid, float(start_accel))
        for _ in range(JERK_STEPS):
            rate = 0.5 * (low + high)
            # The constants over the stop's arc: from the phase's own, widened until the
            # arc they give lies within the window they were taken over.
            cells = np.zeros(self.grid, dtype=int)
            arc, exists = np.empty(self.grid), np.empty(self.grid, dtype=bool)
            # A phase whose window stays gets the same arc again: only the others are
            # computed anew.
            at = np.arange(self.grid)
            for _ in range(WINDOW_STEPS):
                arc[at], exists[at] = stop.arc(
                    rate[at], U[at], *self._window_max(bounds, direction, cells[at], at))
                need = np.where(np.isfinite(arc), np.ceil(arc / self.spacing), self.grid) + 1
                ok = exists & (need <= cells) & (arc <= room)
                wider = np.where(ok, cells, np.minimum(np.maximum(need, 2 * cells + 1),
                                                       self.grid - 1)).astype(int)
                at = np.flatnonzero(wider != cells)
                if not len(at):
                    break
                cells = wider
            low, high = np.where(ok, rate, low), np.where(ok, high, rate)
        # A jerk-limited stop is a stop: both curves are sound, so is the lower of the two
        # (their discretisations of an arc's end differ).
        self._stop[key] = np.minimum(low ** 2, self.stop_curve(direction, taut=False,
                                                               open_ends=open_ends))
        return self._stop[key]

    def _last_step(self, scale=1.0):
        """The phase the last discrete step of a stop can run past a continuous one: at
        constant α̈ to rest from the rate it had one period before, ½ U period², U the
        largest phase deceleration at rest on the allowed cells (accel_max over the steeper
        cable's |l′|, within phase_accel_max); 0 on a cycle without forbidden cells (no end to
        run past); at most the whole cycle (where every l′ vanishes, U has no other bound)."""
        if self.cell_ok.all() or not self.cell_ok.any():
            return 0.0
        steepest = np.maximum(np.abs(self.d1).max(axis=1), 1e-12)
        decel = min(np.max((self.limits.accel_max * scale / steepest)[self.cell_ok]),
                    self.phase_accel_max * scale)
        return min(0.5 * decel * self.period ** 2, TWO_PI)

    def jerk_cycle(self, cycle, windows=12, samples_per_cycle=20000):
        """The fastest jerk-limited law found (its duration an upper bound of the jerk-limited
        optimum) from the second-order optimal `cycle`, as a TimeLaw: the law's α̇(t) averaged
        over a window τ in time (`TimeLaw.averaged`: α̈ continuous, α⃛ bounded), then slowed
        by the least uniform time scale k that meets speed, acceleration and jerk (speeds
        scale 1/k, accelerations 1/k², jerks 1/k³), checked on `samples_per_cycle` instants a
        cycle, each bound taken robustly between them (`cell_change` of the sampled values,
        as the tables do along the phase); the best of `windows` windows.  The second-order
        law where jerk_max is inf; None without a second-order law (or, with the tension
        box, where no window's slowed law keeps both cables taut)."""
        if cycle.duration is None:
            return None
        law = TimeLaw.of_cycle(cycle)
        if math.isinf(self.jerk_max):
            return law
        cycles = max(1, int(round(abs(cycle.phases[-1] - cycle.phases[0]) / TWO_PI)))
        count = samples_per_cycle * cycles
        best = None
        for fraction in np.geomspace(4.0 / samples_per_cycle, 0.25, windows):
            smooth = law.averaged(fraction * law.duration / cycles)
            t = np.linspace(0.0, smooth.duration, count)
            phase, rate, accel = smooth.batch(t)
            _, speed, cable_accel = self.model.batch(phase, rate, accel)
            k = max(1.0, _robust_max(speed) / self.limits.speed_max,
                    math.sqrt(_robust_max(cable_accel) / self.limits.accel_max),
                    np.cbrt(_jerk_bound(t, cable_accel, smooth.times) / self.jerk_max))
            # Gravity does not scale with time: the slowed law's tensions are checked anew.
            if self.tensions is not None and not self.tensions.batch(
                    phase, rate / k, accel / k ** 2).feasible.all():
                continue
            if best is None or k * smooth.duration < best.duration:
                best = smooth.scaled(k)
        return best

    def _length_reason(self, index, cells, direction):
        bad = np.flatnonzero(~cells)
        # Runs of consecutive forbidden cells, as phase ranges of the cycle.
        breaks = np.flatnonzero(np.diff(bad) > 1)
        runs = np.split(bad, breaks + 1)
        spans = []
        for run in runs[:4]:
            ends = sorted(np.mod([index[run[0]] * self.spacing,
                                  index[run[-1]] * self.spacing + direction * self.spacing],
                                 TWO_PI))
            spans.append(f'{ends[0]:.3f}..{ends[1]:.3f}')
        more = f' (and {len(runs) - 4} more)' if len(runs) > 4 else ''
        return (f'the cycle leaves the length limits [{self.limits.length_min}, '
                f'{self.limits.length_max}] m at phases {", ".join(spans)} rad{more}')


class JerkStop:
    """A jerk-limited stop from rate r ≥ 0 and phase acceleration |α̈| ≤ U: ramp α̈ down at
    phase jerk σ to −D, brake at −D, ramp α̈ back to 0 as α̇ reaches 0.  With l′, l″, l‴
    bounded by L1, L2, L3 on the stop's arc, and r_p = r + U²/(2σ) the peak rate (the ramp
    from α̈ = U can still gain U²/2σ):

    - acceleration: braking, L1 D + L2 r_p² ≤ accel_max; on the ramp in, l̈ is the
      start state's value and the braking one's mixed (both within accel_max·margin), off
      by at most the drift of l′, l″ and x along the ramp's arc s_1 ≤ r_p τ_1, τ_1 = (U + D)/σ:
      L2 s_1 max(U, D) + L3 s_1 r_p² + L2 (r_p² − r²) ≤ (1 − margin) accel_max;
    - jerk: L1 σ + 3 L2 r_p max(U, D) + L3 r_p³ ≤ jerk_max (on the ramps; braking needs
      less);
    - speed: L1 r_p ≤ speed_max;
    - room: the arc r_p (τ_1 + r_p/D + D/σ) within the room ahead.

    D is a fraction (BRAKE_FRACTIONS) of the largest the first bound allows at r_p, σ the
    largest the jerk bound allows, r_p found by a few fixed-point steps from r (each step's
    D and σ hold for every smaller r_p)."""

    def __init__(self, accel_max, speed_max, jerk_max, margin):
        self.accel, self.speed, self.jerk, self.margin = accel_max, speed_max, jerk_max, margin

    def arc(self, r, U, L1, L2, L3, steps=6):
        """(the stop's phase arc, whether the stop keeps every bound), elementwise: the
        shortest over braking decelerations D of BRAKE_FRACTIONS of the largest (a milder
        brake needs a shorter ramp, so less drift)."""
        # Every fraction at once, one per row.
        fraction = np.array(BRAKE_FRACTIONS)[:, None]
        peak = np.repeat(r[None], len(BRAKE_FRACTIONS), 0)
        for _ in range(steps):
            with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
                # An infinite peak (no stop at an earlier step) gives NaN: not valid.
                D = fraction * (self.accel - L2 * peak ** 2) / L1
                sigma = (self.jerk - 3.0 * L2 * peak * np.maximum(U, D) - L3 * peak ** 3) / L1
                valid = (D > 0) & (sigma > 0)
                new_peak = np.where(valid, r + U ** 2 / (2.0 * sigma), np.inf)
            ok = valid & (new_peak <= peak)
            # A confirmed peak stays (the same D and σ at every later step), and so does an
            # infinite one (never valid): once every peak is one or the other, done.
            if (ok | np.isinf(peak)).all():
                break
            # A little above the new estimate: the iteration nears its fixed point from
            # below (σ falls as r_p grows), so the next step can confirm it.
            peak = np.where(ok, peak, new_peak * 1.01)
        with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
            ramp = (U + D) / sigma
            arc_in = peak * ramp
            drift = (L2 * arc_in * np.maximum(U, D) + L3 * arc_in * peak ** 2
                     + L2 * (peak ** 2 - r ** 2))
            ok &= (drift <= (1.0 - self.margin) * self.accel) & (L1 * peak <= self.speed)
            best = np.where(ok, peak * (ramp + peak / D + D / sigma), np.inf).min(axis=0)
        return best, np.isfinite(best)


def _robust_max(values):
    """The largest |value| of samples along axis 0, each widened by cell_change: a bound
    of the sampled function between the samples, up to third-order terms."""
    return float((np.abs(values) + cell_change(values)).max())


def _jerk_bound(t, accel, knots):
    """A bound of |d accel/dt| over [t_0, t_-1], for an acceleration sampled at the instants
    t that is continuous and smooth between the `knots` (its derivative jumps there): the
    largest mean over an interval (accel's change over it), plus the largest change of that
    mean between neighbouring intervals without a knot (how far the derivative moves within
    one interval, to first order)."""
    mean = np.diff(accel, axis=0) / np.diff(t)[:, None]
    knotted = np.diff(np.searchsorted(knots, t, side='right')) > 0
    smooth = ~(knotted[1:] | knotted[:-1])
    drift = np.abs(np.diff(mean, axis=0))[smooth]
    return float(np.abs(mean).max() + (drift.max() if drift.size else 0.0))


@dataclass(frozen=True, eq=False)
class TimeLaw:
    """A phase law α(t), rest to rest over [0, duration]: constant phase jerk per segment
    [times_j, times_j+1], so α, α̇, α̈ are exact at every t (closed form from the segment's
    start).  `phases`, `rates`, `accels` (signed) at the segment starts and the end,
    `jerks` per segment.  Before 0 and after the end: at rest at the first and last phase.
    """

    times: np.ndarray
    phases: np.ndarray
    rates: np.ndarray
    accels: np.ndarray
    jerks: np.ndarray

    @property
    def duration(self):
        return float(self.times[-1])

    @classmethod
    def of_cycle(cls, cycle):
        """The second-order law of a Cycle: constant α̈ per cell (α̈ of a cell of phase Δ
        from rate v_0 to v_1: (v_1² − v_0²)/2Δ, in the direction of travel)."""
        times, rates = cycle_times(cycle)
        direction = float(np.sign(cycle.phases[-1] - cycle.phases[0]))
        step = np.abs(np.diff(cycle.phases))
        accels = direction * (rates[1:] ** 2 - rates[:-1] ** 2) / (2.0 * step)
        return cls(times, np.asarray(cycle.phases, dtype=float), direction * rates,
                   np.append(accels, 0.0), np.zeros(len(step)))

    def _parts(self, t):
        """(segment index, time into it, whether t is within the law), elementwise."""
        t = np.asarray(t, dtype=float)
        j = np.clip(np.searchsorted(self.times, t, side='right') - 1, 0, len(self.jerks) - 1)
        return j, t - self.times[j], (t >= 0.0) & (t <= self.times[-1])

    def batch(self, t):
        """(α, α̇, α̈) arrays at the times t (s)."""
        j, dt, inside = self._parts(t)
        a, jerk = self.accels[j], self.jerks[j]
        alpha = self.phases[j] + dt * (self.rates[j] + dt * (0.5 * a + dt * jerk / 6.0))
        rate = self.rates[j] + dt * (a + 0.5 * dt * jerk)
        accel = a + dt * jerk
        before = np.asarray(t) < 0.0
        alpha = np.where(inside, alpha, np.where(before, self.phases[0], self.phases[-1]))
        return alpha, np.where(inside, rate, 0.0), np.where(inside, accel, 0.0)

    def at(self, t):
        """(α, α̇, α̈) at t (s), floats."""
        return tuple(float(v) for v in self.batch(float(t)))

    def scaled(self, k):
        """The same path k times slower: α_k(t) = α(t/k)."""
        return TimeLaw(self.times * k, self.phases, self.rates / k, self.accels / k ** 2,
                       self.jerks / k ** 3)

    def averaged(self, window):
        """The law whose α̇ is this one's averaged over the past `window` s, α̇_τ(t) =
        (1/τ)∫ α̇ over [t − τ, t]: so α̈_τ(t) = (α̇(t) − α̇(t − τ))/τ, continuous and
        piecewise linear, and α⃛_τ piecewise constant between this law's knots and the
        knots shifted by τ.  It covers the same phases (the integral of α̇ is kept), from
        rest to rest, in duration + τ."""
        knots = np.unique(np.concatenate((self.times, self.times + window)))
        _, now, _ = self.batch(knots)
        _, before, _ = self.batch(knots - window)
        accels = (now - before) / window
        accels[-1] = 0.0
        h = np.diff(knots)
        jerks = np.diff(accels) / h
        # α̇ and α from rest by the segments' own closed form (α̈ linear in each).
        rate_steps = h * (accels[:-1] + 0.5 * h * jerks)
        rates = np.concatenate(([0.0], np.cumsum(rate_steps)))
        phase_steps = h * (rates[:-1] + h * (0.5 * accels[:-1] + h * jerks / 6.0))
        phases = self.phases[0] + np.concatenate(([0.0], np.cumsum(phase_steps)))
        return TimeLaw(knots, phases, rates, accels, jerks)


def cycle_times(cycle):
    """The times (s) at the stages of a law and its rates: constant α̈ per cell, so a cell
    of phase Δ takes 2Δ/(α̇_k + α̇_{k+1})."""
    step = np.abs(np.diff(cycle.phases))
    with np.errstate(divide='ignore'):
        return np.concatenate(([0.0], np.cumsum(2.0 * step / (cycle.rates[:-1]
                                                               + cycle.rates[1:])))), cycle.rates


def _envelope(r, t, valid, ends, static, sense):
    """Per stage, the bounds x ≤ r h + t (sense 1; x ≥ ... for sense −1) among the `valid`
    rows that can bind for h within `ends` (rows along axis 0, stages along axis 1): a row
    another row tightens at both ends (so in between), or that the stage's own bound
    `static` tightens there, is dropped.  Lists of (r, t) pairs, one list per stage."""
    if not valid.any():
        return [()] * valid.shape[1]
    with np.errstate(invalid='ignore'):
        value = [np.where(valid, sense * (r * h + t), np.inf) for h in ends]
    static = sense * np.asarray(static)
    keep = valid & ~((value[0] >= static) & (value[1] >= static))
    if not keep.any():
        return [()] * valid.shape[1]
    # Only a row that is kept can tighten another: the pairwise work runs on those alone.
    r, t, *value, keep = _first(keep, r, t, *value)
    order = np.arange(len(r))[:, None, None]
    tighter = ((value[0][:, None] <= value[0][None, :])
               & (value[1][:, None] <= value[1][None, :])
               & ((value[0][:, None] < value[0][None, :])
                  | (value[1][:, None] < value[1][None, :])
                  | (order < order.transpose(1, 0, 2))))
    keep &= ~(tighter & keep[:, None, :]).any(axis=0)
    # Stage by stage, each stage's rows in order: sliced by the counts.
    keep = keep.T
    pairs = list(zip(r.T[keep].tolist(), t.T[keep].tolist()))
    ends = np.cumsum(keep.sum(axis=1)).tolist()
    return [pairs[start:end] for start, end in zip([0] + ends[:-1], ends)]


def _first(mask, *rows):
    """The rows (K × stages) with each stage's `mask` ones first, cut to the largest count
    of a stage, and the mask so ordered: the pairwise work then runs on the rows that
    count."""
    order = np.argsort(~mask, axis=0, kind='stable')[:max(int(mask.sum(axis=0).max()), 1)]
    stages = np.arange(mask.shape[1])
    return (*(v[order, stages] for v in rows), mask[order, stages])


def _quadratic_min(value, slope, k, h):
    """min over t in [0, h] of value + slope t + ½ k t² (elementwise)."""
    end = value + slope * h + 0.5 * k * h * h
    with np.errstate(divide='ignore', invalid='ignore'):
        t = np.where(k > 0, np.clip(-slope / np.where(k > 0, k, 1.0), 0.0, h), 0.0)
    inner = value + slope * t + 0.5 * k * t * t
    return np.minimum(np.minimum(value, end), inner)


def _projection(a, b, c):
    """[lo, hi] of the x ≥ 0 with a u satisfying every row a u + b x ≤ c, per stage (rows
    along the last axis): the pairs of a lower (a < 0) and an upper (a > 0) bound of u, and
    the rows without u.  hi < lo where none."""
    # The rows along axis 0 from here: numpy's inner loops run along the stages, not over
    # a handful of rows each (3-4x the time).
    a, b, c = (np.ascontiguousarray(v.T) for v in (a, b, c))
    # (c_j − b_j x)/a_j ≤ (c_k − b_k x)/a_k, times a_j a_k < 0: P x ≤ R.
    aj, bj, cj, lower = _first(a < 0, a, b, c)
    ak, bk, ck, upper = _first(a > 0, a, b, c)
    # A row that is not one of the pair gives NaN: neither P > 0, P < 0 nor P = 0.
    aj, bj, cj = (v[:, None] for v in (np.where(lower, aj, math.nan), bj, cj))
    ak, bk, ck = (v[None, :] for v in (np.where(upper, ak, math.nan), bk, ck))
    stages = a.shape[1]
    with np.errstate(invalid='ignore'):       # an infinite limit (c = inf) bounds nothing
        P = (bj * ak - bk * aj).reshape(-1, stages)
        R = (cj * ak - ck * aj).reshape(-1, stages)
    # The rows without u: b x ≤ c.
    alone = a == 0
    P_alone, R_alone = np.where(alone, b, 0.0), np.where(alone, c, math.inf)
    with np.errstate(divide='ignore', invalid='ignore'):
        bound, bound_alone = R / P, R_alone / P_alone
    hi = np.minimum(np.where(P > 0, bound, math.inf).min(axis=0),
                    np.where(P_alone > 0, bound_alone, math.inf).min(axis=0))
    lo = np.maximum(np.maximum(np.where(P < 0, bound, 0.0).max(axis=0),
                               np.where(P_alone < 0, bound_alone, 0.0).max(axis=0)), 0.0)
    with np.errstate(invalid='ignore'):
        none = ((P == 0) & (R < 0)).any(axis=0) | ((P_alone == 0) & (R_alone < 0)).any(axis=0)
    return lo, np.where(none, -1.0, hi)


def with_tensions(plane, tensions):
    """The plane of the same model, limits, jerk_max, period and grid with the tension box
    of `tensions` joining every pass."""
    return PhasePlane(plane.model, plane.limits, plane.jerk_max, plane.period, tensions,
                      plane.grid)


def taut_refusal(taut_plane, cycle, cycle_args, progress=None):
    """Why no taut law exists (`cycle`: taut_plane's optimal_cycle over `cycle_args`, without
    a law): its reason, and the scale of the winch limits that would admit one (taut_scale;
    `progress` as there)."""
    scale = taut_scale(taut_plane, cycle_args, progress)
    limits = 'the winch limits (speed_max, accel_max, jerk_max)'
    return cycle.reason + (f'; no scale of {limits} up to x{SCALE_MAX:g} admits one'
                           if scale is None else
                           f'; {limits} x{scale:.4g} would admit a second-order one')


def taut_scale(plane, cycle_args, progress=None):
    """The smallest uniform scale in [1/SCALE_MAX, SCALE_MAX] of speed_max, accel_max and
    jerk_max for which a taut law exists (bisection in log scale: feasibility only grows
    with the scale), or None when none up to SCALE_MAX does.  `progress(message)` before
    each try."""
    def feasible(scale):
        if progress:
            progress(f'taut: trying the winch limits x{scale:.4g}')
        return plane.optimal_cycle(scale=scale, taut=True, **cycle_args).duration is not None

    if feasible(1.0):
        low, high = 1.0 / SCALE_MAX, 1.0
        if feasible(low):
            return low
    elif feasible(SCALE_MAX):
        low, high = 1.0, SCALE_MAX
    else:
        return None
    while high / low > 1.0 + SCALE_TOLERANCE:
        middle = math.sqrt(low * high)
        low, high = (low, middle) if feasible(middle) else (middle, high)
    return high
