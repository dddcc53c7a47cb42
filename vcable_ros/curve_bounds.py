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

import math

import numpy as np

from .params import Limits

TWO_PI = 2.0 * math.pi
GRID = 4096                 # phases of the cycle in the tables
# Plan within this fraction of accel_max: the acceleration of a cable changes along one
# step of constant α̈ by about 3 l″ α̇ α̈ Δt + l‴ α̇³ Δt, a few % of the limit at 100 Hz.
ACCEL_MARGIN = 0.95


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
