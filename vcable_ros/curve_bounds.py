"""The winch limits as bounds on the phase: model.md, "Bounds along the curve" and "The
phase plane".

The cables follow one coordinate, the phase α: l_i(α), l̇_i = l_i′ α̇, l̈_i = l_i′ α̈ +
l_i″ α̇².  Speed is a bound on |α̇|, acceleration an interval of α̈ that depends on
(α, α̇) and can be empty (above the maximum-velocity curve of time-optimal path
parameterisation; Bobrow 1985, Pham & Pham 2018).

The stream plans within limits that leave room for what changes inside one of its steps
(`planning_limits`, from its period), and a stop must exist from every state it enters:
per phase, from the stop curve of the PhasePlane of those limits (`planning_plane`, a
TOPP-RA backward pass within speed, acceleration and the length limits, with room at the
arcs' ends for a stop's last discrete step), as a table per direction of the largest |α̇|
at each cell (`CurveBounds.stoppable`).  The optimal cycle of that same plane lies under
its stop curve, so the stream follows it as it is.
"""

import dataclasses
import math

import numpy as np

from .params import Limits

TWO_PI = 2.0 * math.pi
GRID = 4096                 # phases of the cycle in the tables
# The fixed plan margin of the whole-cycle bounds (phase_plane's jerk stop assumes it of a
# start state); the stream's own follows from its period (planning_limits).
ACCEL_MARGIN = 0.95
# Where a period is so long that the drift within a step leaves less than this fraction of
# accel_max to plan within, the rate is capped instead.
MARGIN_MIN = 0.1
# The margin an |α̈| cap keeps where the drift is of α̈ itself (Plan), and the floor of that
# cap, as a fraction of the α̈ the steepest phase of the cycle has at accel_max.
MARGIN_GOAL = 0.95
ACCEL_FLOOR = 0.5
BISECTIONS = 24            # halvings: a margin to 6e-8, an |α̈| cap (in ratio) to ~2e-6 of itself
BRAKE_RESERVE = 10.0        # 1/s: see brake_reserve
# rad/s: what the float steps α̇ + α̈Δt leave of a rate brought to rest (~1e-17): at rest.
RATE_ROUNDING = 1e-12


class _StepDrift:
    """How far a cable's l̇ and l̈ can stray inside one step of constant α̈ from the line
    between their values at the step's ends, over the states the stream may enter (α̇²
    under the maximum-velocity curve of the full limits, capped at X; α̈ within the acceleration
    interval of m·accel_max; at the phases of the cells the length limits allow).  Along
    the step g = l̈ = l′α̈ + l″α̇² has

        g′ = 3 l″ α̇ α̈ + l‴ α̇³,   g″ = 3 l″ α̈² + 6 l‴ α̇² α̈ + l⁗ α̇⁴,

    and a C² function strays from its chord over [0, h] by at most h²/8·max|g″| (resp.
    h²/8·max|g′| for l̇).  The table maxima: each |l^(k)| widened by its change over the
    cell (phase_plane.cell_change), |α̈| ≤ min_i (m·accel_max + |l_i″|α̇²)/|l_i′| (the steeper
    cable bounds it)."""

    def __init__(self, plane, accel, rates_squared):
        from .phase_plane import cell_change  # phase_plane imports this module's constants
        d4 = (np.roll(plane.d3, -1, 0) - np.roll(plane.d3, 1, 0)) / (2.0 * plane.spacing)
        self.slope = np.maximum(np.abs(plane.d1) - plane.delta1, 1e-12)
        self.d2 = np.abs(plane.d2) + plane.delta2
        self.d3 = np.abs(plane.d3) + cell_change(plane.d3)
        self.d4 = np.abs(d4) + cell_change(d4)
        self.accel, self.rates_squared = accel, rates_squared
        self.allowed = plane.cell_ok | np.roll(plane.cell_ok, 1)   # a phase of an allowed cell

    def rates(self, margin, cap=math.inf, accel_cap=math.inf):
        """(max |g′|, max |g″|) over the table (m/s^3, m/s^4), α̇² capped at `cap` and |α̈|
        at `accel_cap`."""
        x = np.minimum(self.rates_squared, cap)[:, None]
        alpha_ddot = np.minimum(np.min((margin * self.accel + self.d2 * x) / self.slope, axis=1,
                                       keepdims=True), accel_cap)
        rate = np.sqrt(x)
        first = 3.0 * self.d2 * rate * alpha_ddot + self.d3 * rate ** 3
        second = (3.0 * self.d2 * alpha_ddot ** 2 + 6.0 * self.d3 * x * alpha_ddot
                  + self.d4 * x * x)
        return (float(first[self.allowed].max(initial=0.0)),
                float(second[self.allowed].max(initial=0.0)))


@dataclasses.dataclass(frozen=True)
class Plan:
    """What the stream plans within: the planning limits, and a cap of |α̈| (rad/s², inf:
    none) where the drift inside a step is of α̈ itself (a phase where every l′ vanishes:
    the `rod` orientation at rest at α = 0, where any α̈ keeps l̈ = l″α̇² but bends l̈ along
    the step by 3 l″ α̈²)."""

    limits: Limits
    phase_accel_max: float = math.inf


def _largest(fits, low, high, geometric=False):
    """The largest value in [low, high] that `fits` (which holds at low, fails at high),
    to BISECTIONS halvings (of the ratio, if `geometric`)."""
    for _ in range(BISECTIONS):
        middle = math.sqrt(low * high) if geometric else 0.5 * (low + high)
        low, high = (middle, high) if fits(middle) else (low, middle)
    return low


def planning_limits(model, limits: Limits, period):
    """The Plan of the stream at stream period `period` (s): accel_max·m, a speed_max less
    the drift of l̇, where needed a cap of |α̈|, and where needed a lower speed_max that caps
    the rate.

    Every step of the stream holds α̈ constant and has both its ends within the planning
    limits (the α̈ is chosen within the acceleration interval at its start and at its end,
    the rate within the speed bound at its end), so inside it l̈ strays from the chord of
    its end values by at most period²/8·max|g″| and l̇ by period²/8·max|g′| (_StepDrift).
    The implied acceleration of three points is a mean of l̈ over two steps, and a step's
    chord a mean of l̇, so the rules hold when

        m·accel_max + period²/8·max|g″|(m, X, A) ≤ accel_max,
        speed_plan = speed_max − period²/8·max|g′|(m, X, A).

    m is the largest such m (bisection) with no cap, down to MARGIN_MIN.  Where none is
    (a phase where every l′ vanishes lets α̈, and so its drift, grow without bound; or a long
    period): m = MARGIN_GOAL with A the largest |α̈| cap that keeps it; where even a cap at
    ACCEL_FLOOR·accel_max/max|l′| (below which it would bind at every phase) leaves m below
    MARGIN_GOAL, that cap and the largest m down to MARGIN_MIN; below that, m = MARGIN_MIN
    with X the largest α̇² that keeps it (as a speed_max low enough that α̇² ≤ X wherever
    the robust slope table allows it)."""
    from .phase_plane import PhasePlane  # phase_plane imports this module's constants
    full = PhasePlane(model, limits, math.inf, period)
    # Every state the stream enters is under the maximum-velocity curve of the full limits
    # (its stop curve lies below it).
    rates_squared = np.nan_to_num(np.fmax(full.velocity_limit(1)[1], full.velocity_limit(-1)[1]),
                                  nan=0.0, posinf=0.0)
    drift = _StepDrift(full, limits.accel_max, rates_squared)
    reach = period * period / 8.0
    steepest = full.steepest

    def fits(margin, cap=math.inf, accel_cap=math.inf):
        return (margin * limits.accel_max + reach * drift.rates(margin, cap, accel_cap)[1]
                <= limits.accel_max)

    cap, accel_cap = math.inf, math.inf
    if fits(1.0):
        margin = 1.0
    elif fits(MARGIN_MIN):
        margin = _largest(fits, MARGIN_MIN, 1.0)
    else:
        # The drift is of α̈ itself (a phase where the l′ vanish), or the period is long.
        floor = ACCEL_FLOOR * limits.accel_max / float(steepest.max())
        if fits(MARGIN_GOAL, accel_cap=floor):
            margin = MARGIN_GOAL
            top = float(np.max((limits.accel_max + drift.d2 * drift.rates_squared[:, None])
                               / drift.slope))
            accel_cap = _largest(lambda a: fits(MARGIN_GOAL, accel_cap=a), floor, top,
                                 geometric=True)
        elif fits(MARGIN_MIN, accel_cap=floor):
            accel_cap = floor
            margin = _largest(lambda m: fits(m, accel_cap=floor), MARGIN_MIN, MARGIN_GOAL)
        else:
            margin, accel_cap = MARGIN_MIN, floor
            cap = _largest(lambda x: fits(MARGIN_MIN, x, floor), 0.0,
                           float(rates_squared.max()))
    speed = limits.speed_max - reach * drift.rates(margin, cap, accel_cap)[0]
    if math.isfinite(cap):
        speed = min(speed, math.sqrt(cap) * float(steepest.min()))
    return Plan(dataclasses.replace(limits, accel_max=margin * limits.accel_max,
                                    speed_max=max(speed, 0.0)), accel_cap)


def brake_reserve(period):
    """The fraction of the planning accel_max the stop curve assumes: a stop's steps hold the
    α̈ of their start for a period, while the braking the curve's law uses changes along
    it, so the stream brakes within the planning limits, 1/(1 + BRAKE_RESERVE·period)
    times stronger than the curve needs (an allowance sized by the property test,
    test_stream_property, not derived)."""
    return 1.0 / (1.0 + BRAKE_RESERVE * period)


def planning_plane(model, limits: Limits, period):
    """The PhasePlane of the limits the stream's stop curve and caps assume at stream period
    `period`: planning_limits, its accel_max times brake_reserve (jerk_max as given).
    Every state under its stop curve is one the stream accepts, so a law of this
    plane (its optimal cycle) is followed as it is."""
    return _plane_of(model, planning_limits(model, limits, period), limits.jerk_max, period)


def _plane_of(model, plan, jerk_max, period):
    from .phase_plane import PhasePlane  # phase_plane imports this module's constants
    return PhasePlane(model, dataclasses.replace(
        plan.limits, accel_max=plan.limits.accel_max * brake_reserve(period)), jerk_max, period,
        phase_accel_max=plan.phase_accel_max)


class CurveBounds:
    """The phase bounds of one model and one set of limits (both fixed) at one stream period:
    the planning margin, the acceleration interval and the speed bound at a phase, and the
    sure stop per phase from the stop curve of the planning plane."""

    def __init__(self, model, limits: Limits, step=0.0):
        # step: the stream period (s): the planning margin follows from it, and a stop's
        # last step, at constant α̈ to rest, travels up to ½U·step² beyond a continuous
        # stop (the stop curve keeps that room at the arcs' ends).
        self.model, self.limits, self.step = model, limits, step
        key = (model.geometry, limits, step)
        if key not in _TABLES:
            if len(_TABLES) >= TABLES_KEPT:
                del _TABLES[next(iter(_TABLES))]
            _TABLES[key] = _stop_tables(model, limits, step)
        plan, self.plane, self._stop, self.l2, self._slope = _TABLES[key]
        self.plan, self.phase_accel_cap = plan.limits, plan.phase_accel_max
        self.margin = self.plan.accel_max / limits.accel_max if limits.accel_max > 0 else 1.0
        self.spacing = self.plane.spacing
        # Twice the largest |α̈| any feasible motion has at rest (where the steepest cable
        # is least steep): a phase that needs more between two points is another branch of
        # the curve (the same lengths, another pose) or a jump, never a motion; and no
        # more than the plan's cap, beyond which a motion is approached, not joined.
        steepest = np.abs(self.plane.d1).max(axis=1)
        self.phase_accel_max = min(2.0 * limits.accel_max / max(float(steepest.min()),
                                                               float(steepest.max()) * 1e-3),
                                   self.phase_accel_cap)

    def derivatives(self, alpha):
        """(l1, l2, l1′, l2′, l1″, l2″) at phase α."""
        return self.model.sample(alpha, 1.0, 0.0)

    def stop_rate(self, alpha, direction):
        """The largest |α̇| at α, travelling in `direction` (±1), from which a stop within
        the planning limits exists (0 outside the length limits: only rest): α̇² under the
        line, across α's cell, from the stop curve at the cell's start to the largest x a
        law from there reaches at its end (`_stop_tables`)."""
        position = alpha / self.spacing
        cell = math.floor(position) if direction > 0 else math.ceil(position)
        start, end = self._stop[direction]
        k = cell % len(start)
        through = abs(position - cell)
        return math.sqrt(max(start[k] + through * (end[k] - start[k]), 0.0))

    def slope_max(self, alpha):
        """A bound of max_i |l_i′| over the cell of α (the table's, widened by its change)."""
        return self._slope[math.floor(alpha / self.spacing) % len(self._slope)]

    def stoppable(self, alpha, rate):
        """A stop from (α, α̇) exists within the planning limits and the length limits: α̇²
        under the stop table of the cell of α in the direction of travel (`_stop_tables`)."""
        if rate == 0.0:
            return True
        return abs(rate) <= self.stop_rate(alpha, 1 if rate > 0.0 else -1) + RATE_ROUNDING

    def accel_interval(self, derivatives, rate, margin=None):
        """[lo, hi] of α̈ at (α, α̇) for which every |l̈_i| ≤ accel_max·margin (lo > hi: none),
        by default the planning margin, within the plan's |α̈| cap."""
        _, _, *d = derivatives
        bound = self.limits.accel_max * (self.margin if margin is None else margin)
        lo, hi = -self.phase_accel_cap, self.phase_accel_cap
        for d1, d2 in ((d[0], d[2]), (d[1], d[3])):
            centrifugal = d2 * rate * rate
            if d1 == 0.0:
                if abs(centrifugal) > bound:
                    return math.inf, -math.inf
                continue
            a, b = (-bound - centrifugal) / d1, (bound - centrifugal) / d1
            lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
        return lo, hi

    def rate_bound(self, derivatives, step):
        """The largest |α̇| whose cable speeds stay within speed_max anywhere within a phase
        `step` of the derivatives' phase (|l′| grows by at most L2 per radian)."""
        _, _, d1, d2, _, _ = derivatives
        steepest = max(abs(d1), abs(d2)) + self.l2 * abs(step)
        return self.plan.speed_max / steepest if steepest > 0.0 else math.inf


TABLES_KEPT = 16            # (geometry, limits, period) whose tables are kept
_TABLES = {}


def _stop_tables(model, limits, step):
    """(planning limits, planning plane, {direction: stop rate per cell}, L2, max |l′| per
    cell) of one model, limits and period.

    The stop curve S (phase_plane, a TOPP-RA backward pass) holds at the grid phases.  A
    state inside a cell, a fraction θ of the way from stage k to the next stage in the
    direction of travel, can stop where α̇² ≤ (1 − θ)·S_k + θ·E_k, E_k the largest x at
    the next stage that a law from S_k reaches (within the cell's bounds and under the next
    stage's S): the law from S_k to E_k passes through that line, the cell's bounds are
    robust over the whole cell and linear in x (so they hold from any phase of it on), and
    the laws between it and rest (x = 0, u = 0) cover every x below it.  (Interpolating S_k
    to S_k+1 would need a law between those two, which the pass does not promise.)"""
    plan = planning_limits(model, limits, step)
    plane = _plane_of(model, plan, limits.jerk_max, step)
    two = 2.0 * plane.spacing
    tables = {}
    for direction in (1, -1):
        curve = np.nan_to_num(plane.stop_curve(direction, taut=False), nan=0.0)
        a, b, c = plane.rows(direction, taut=False)
        # The cell's bounds at x = S_k, both ends (rows: a u + b x_k ≤ c): the largest u.
        slack = c - b * curve[:, None]
        with np.errstate(divide='ignore', invalid='ignore'):
            largest = np.where(a > 0, slack / a, np.inf).min(axis=1)
        reach = np.minimum(np.roll(curve, -direction), curve + two * largest)
        tables[direction] = (curve.tolist(),
                             np.where(curve > 0.0, np.maximum(reach, 0.0), 0.0).tolist())
    d2 = np.abs(plane.d2) + plane.delta2
    slope = plane.steepest
    return (plan, plane, tables, float(d2.max()),
            np.maximum(slope, np.roll(slope, -1)).tolist())
