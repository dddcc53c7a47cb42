"""The winch limits as bounds on the phase: model.md, "Bounds along the curve".

The cables follow one coordinate, the phase α: l_i(α), l̇_i = l_i′ α̇, l̈_i = l_i′ α̈ +
l_i″ α̇².  Speed is a bound on |α̇|, acceleration an interval of α̈ that depends on
(α, α̇) and can be empty (above the maximum-velocity curve of time-optimal path
parameterisation; Bobrow 1985, Pham & Pham 2018).

A stop must exist from every state the stream enters.  With L1 = max |l_i′| and
L2 = max |l_i″| over the cycle, the phase deceleration D(α̇) = (accel_max·margin − L2 α̇²)/L1
keeps every |l̈_i| ≤ L1 D + L2 α̇² = accel_max·margin, and as |α̇| only falls while braking,
D only grows: every state with L2 α̇² < accel_max·margin can stop, within the phase
arc α̇²/(2 D(α̇)).  That is conservative (the constants hold for the whole cycle), never
wrong; the arc must also keep the lengths within their limits, which `CurveBounds.room`
answers from a table of the cycle.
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
# The least fraction of accel_max the stream plans within; where a period is so long that
# even this leaves too little room for the drift within a step, the rate is capped instead.
MARGIN_MIN = 0.5
BISECTIONS = 40


def _drift(plane, accel, rates_squared):
    """drift(m, X): the largest rate of change of a cable acceleration (m/s^3) within a step
    of constant α̈ from a state with α̇² ≤ min(the stop curve, X) and α̈ within the interval
    of m·accel, over the grid: 3|l″||α̇||α̈| + |l‴||α̇|³ with |α̈| ≤ min_i (m·accel +
    |l_i″|α̇²)/|l_i′| (the steeper cable bounds it), each coefficient widened by its change
    over the cell (phase_plane.cell_change)."""
    from .phase_plane import cell_change  # phase_plane imports this module's constants
    slope = np.maximum(np.abs(plane.d1) - plane.delta1, 1e-12)
    curvature = np.abs(plane.d2) + plane.delta2
    third = np.abs(plane.d3) + cell_change(plane.d3)

    def drift(margin, cap=math.inf):
        x = np.minimum(rates_squared, cap)[:, None]
        accel_bound = np.min((margin * accel + curvature * x) / slope, axis=1, keepdims=True)
        rate = np.sqrt(x)
        return float(np.max(3.0 * curvature * rate * accel_bound + third * rate ** 3))
    return drift


def planning_limits(model, limits: Limits, period):
    """The limits the stream plans within at stream period `period` (s): accel_max·m and,
    where needed, a lower speed_max that caps the rate.

    A point's l̈ is l′α̈ + l″α̇², and within the step after it, at constant α̈, it changes at
    the rate d l̈/dt = 3 l″ α̇ α̈ + l‴ α̇³: by up to period·drift, drift the table maximum of
    that over the states the stream may enter (under the stop curve of the full limits,
    α̈ within the acceleration interval; `_drift`).  Every l̈ along the step then stays
    within accel_max when the points are planned within m·accel_max with

        m·accel_max + period·drift(m, X) ≤ accel_max,

    so the implied acceleration of any three points (a weighted mean of l̈ over two steps)
    keeps accel_max too.  m is the largest such m ≥ MARGIN_MIN with no rate cap (X = inf);
    where none is (a long period), m = MARGIN_MIN and X the largest α̇² that keeps it, as a
    speed_max low enough that α̇² ≤ X wherever the robust slope table allows it."""
    from .phase_plane import PhasePlane
    full = PhasePlane(model, limits, math.inf, period)
    rates_squared = np.nan_to_num(np.fmax(full.stop_curve(1), full.stop_curve(-1)), nan=0.0)
    drift = _drift(full, limits.accel_max, rates_squared)

    def fits(margin, cap=math.inf):
        return margin * limits.accel_max + period * drift(margin, cap) <= limits.accel_max

    if fits(1.0):
        return limits
    if fits(MARGIN_MIN):
        low, high = MARGIN_MIN, 1.0
        for _ in range(BISECTIONS):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if fits(middle) else (low, middle)
        return dataclasses.replace(limits, accel_max=low * limits.accel_max)
    low, high = 0.0, float(rates_squared.max())
    for _ in range(BISECTIONS):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if fits(MARGIN_MIN, middle) else (low, middle)
    steepest = (np.abs(full.d1) + full.delta1).max(axis=1)
    speed = min(limits.speed_max, math.sqrt(low) * float(steepest.min()))
    return dataclasses.replace(limits, accel_max=MARGIN_MIN * limits.accel_max, speed_max=speed)


def planning_plane(model, limits: Limits, period):
    """The PhasePlane of the limits the stream plans within at stream period `period`
    (planning_limits; jerk_max as given): every state under its stop curve is one the
    stream accepts, so a law of this plane (its optimal cycle) is followed as it is."""
    from .phase_plane import PhasePlane
    return PhasePlane(model, planning_limits(model, limits, period), limits.jerk_max, period)


class CurveBounds:
    """The phase bounds of one model and one set of limits (both fixed)."""

    def __init__(self, model, limits: Limits, step=0.0, grid=GRID):
        # step: the stream period (s); a stop's last step, at constant α̈ to rest, travels
        # up to ½|α̇|·step beyond the arc of a continuous brake.
        self.model, self.limits, self.step = model, limits, step
        self.spacing = TWO_PI / grid
        phases = np.arange(grid) * self.spacing
        lengths, d1, d2 = model.batch(phases, 1.0, 0.0)
        d1, d2 = np.abs(d1).max(axis=1), np.abs(d2).max(axis=1)
        # Between grid phases a derivative can exceed its samples by at most the next
        # derivative's size times half a spacing (the next one of l″, l‴, from the samples'
        # differences).
        d3 = np.abs(np.diff(d2, append=d2[:1])) / self.spacing
        self.l1 = float(d1.max() + d2.max() * self.spacing / 2)
        self.l2 = float(d2.max() + d3.max() * self.spacing / 2)
        self.decel_room = limits.accel_max * ACCEL_MARGIN
        # Twice the largest |α̈| any feasible motion has at rest (where the steepest cable
        # is least steep): a phase that needs more between two points is another branch of
        # the curve (the same lengths, another pose) or a jump, never a motion.
        self.phase_accel_max = 2.0 * limits.accel_max / max(d1.min(), self.l1 * 1e-3)
        # Room to the length limits at each grid phase, less what the curve can gain
        # within half a spacing: the room anywhere in a cell is at least the cell's value.
        room = np.minimum(lengths - limits.length_min, limits.length_max - lengths).min(axis=1)
        self._room = room - self.l1 * self.spacing / 2

    def derivatives(self, alpha):
        """(l1, l2, l1′, l2′, l1″, l2″) at phase α."""
        return self.model.sample(alpha, 1.0, 0.0)

    def brake(self, rate):
        """The phase deceleration every stop from |α̇| = `rate` has (0 above the stop curve)."""
        return max(self.decel_room - self.l2 * rate * rate, 0.0) / self.l1

    def stop_arc(self, rate):
        """The phase a stop from `rate` travels at the most (inf where none is sure)."""
        if rate == 0.0:
            return 0.0
        decel = self.brake(rate)
        return (rate * rate / (2.0 * decel) + 0.5 * abs(rate) * self.step if decel > 0.0
                else math.inf)

    def room(self, alpha, arc, lengths, derivatives_at, margin=0.0):
        """Whether every length stays within its limits over the phases alpha .. alpha + arc
        (either sign).  O(1) where the lengths at alpha have room for the whole arc at the
        steepest l′, or by Taylor's bound l(α + s) within l + l′s ∓ ½L2 s² (which lets a
        pose on a limit stay there, or move away from it); else from the table of the
        cycle.  `margin`: room to keep besides (m)."""
        low, high = self.limits.length_min + margin, self.limits.length_max - margin
        here = min(min(length - low, high - length) for length in lengths)
        if here >= self.l1 * abs(arc):
            return True
        l1, l2, d1, d2, _, _ = derivatives_at(alpha)
        curvature = 0.5 * self.l2 * arc * arc
        if all(length + min(0.0, d * arc) - curvature >= low
               and length + max(0.0, d * arc) + curvature <= high
               for length, d in ((l1, d1), (l2, d2))):
            return True
        cell = int(round(alpha / self.spacing)) % len(self._room)
        if not math.isfinite(arc) or abs(arc) >= TWO_PI:
            return bool(self._room.min() >= 0.0)
        span = int(math.ceil(abs(arc) / self.spacing)) + 1
        cells = (cell + np.arange(-1, span + 1) * (1 if arc >= 0 else -1)) % len(self._room)
        return bool(self._room[cells].min() >= 0.0)

    def stoppable(self, alpha, rate, lengths, derivatives_at, margin=0.0):
        """A stop from (α, α̇), the cables at `lengths`, exists within the limits (less
        `margin`): the brake, and lengths on its arc.  `derivatives_at(α)`:
        self.derivatives, or a cache of it."""
        arc = self.stop_arc(rate)
        return math.isfinite(arc) and self.room(alpha, math.copysign(arc, rate), lengths,
                                                derivatives_at, margin)

    def accel_interval(self, derivatives, rate, margin=ACCEL_MARGIN):
        """[lo, hi] of α̈ at (α, α̇) for which every |l̈_i| ≤ accel_max·margin (lo > hi: none)."""
        _, _, *d = derivatives
        bound = self.limits.accel_max * margin
        lo, hi = -math.inf, math.inf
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
        return self.limits.speed_max / steepest if steepest > 0.0 else math.inf
