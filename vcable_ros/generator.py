"""The commanded phase: one step of an online trajectory generator along the curve.

The stream sends only l(α_c), l′ α̇_c, l′ α̈_c + l″ α̇_c² of a commanded phase trajectory,
so every point is a pose (interfaces.md, "The setpoint stream").  Each step holds α̈
constant over the time to the next point (α_c is then C¹ and piecewise quadratic), and
picks it as the limits allow (curve_bounds.CurveBounds):

- toward a moving target, by Han's discrete time-optimal synthesis `fhan` on the error
  (Han 2009, "From PID to active disturbance rejection control", IEEE TIE 56(3), eq. 17):
  bang-bang far from the target, a two-step deadbeat within reach, so it settles on the
  target and its rate without chatter; the target's own α̈ is fed forward;
- toward rest, by the strongest deceleration within the limits.

Both keep |α̇| within the speed bound and never enter a state from which no stop exists
(CurveBounds.stoppable): toward the target, the step rides the stop curve, taking the
largest α̈ toward the target whose end state is still stoppable (bisection between the
wanted α̈ and the brake), so an approach at the boundary neither chatters nor overshoots.
"""

import math
from dataclasses import dataclass

from .curve_bounds import CurveBounds

BOUNDARY_STEPS = 10         # bisection steps of an α̈ that rides the stop curve


@dataclass(frozen=True)
class Command:
    """The commanded phase at a point's due time: α, the α̇ the stream implies there (the
    chord from the previous point advanced half a step at the step's α̈, so the next step's
    divided differences are a weighted mean of two steps' accelerations), and that α̈."""

    due_ns: int
    alpha: float
    rate: float
    accel: float

    def after(self, due_ns, alpha, accel):
        """The command at a later point whose phase is `alpha`, reached at constant `accel`."""
        dt = (due_ns - self.due_ns) * 1e-9
        return Command(due_ns, alpha, (alpha - self.alpha) / dt + 0.5 * accel * dt, accel)


def fhan(error, error_rate, r, h):
    """Han's time-optimal control of a discrete double integrator (step h, |u| ≤ r) that
    brings (error, error_rate) to zero: the acceleration to apply.

    Within reach, the two-step deadbeat of the exact (zero-order-hold) integrator the
    commanded phase follows, e' = e + h ė + ½h²u: u = −(e + 1.5 h ė)/h² then u = −ė'/h
    land on the target with its rate.  Han's own linear zone, −(e + 2 h ė)/h², is the
    deadbeat of the Euler integrator; under the exact one it halves e each step but leaves
    ė oscillating undamped, so the command would never join the target's rate."""
    deadbeat = -(error + 1.5 * h * error_rate) / (h * h)
    if abs(deadbeat) <= r:
        return deadbeat
    d = r * h
    y = error + h * error_rate
    if abs(y) > d * h:
        a = error_rate + 0.5 * (math.sqrt(d * d + 8.0 * r * abs(y)) - d) * math.copysign(1.0, y)
    else:
        a = error_rate + y / h
    return -r * math.copysign(1.0, a) if abs(a) > d else -r * a / d


def end_state(command, accel, dt):
    """(α, α̇) a step of constant `accel` takes `command` to."""
    return (command.alpha + (command.rate + 0.5 * accel * dt) * dt, command.rate + accel * dt)


def within_at_end(bounds, derivatives_at, command, accel, dt):
    """`accel`, narrowed so that the point it leads to is within the acceleration bounds
    there too, as it is at the start: l′ and l″ change along a step, and fastest where a
    cable is short (both ends within the plan is what curve_bounds.planning_limits'
    margin assumes).  Unchanged where no α̈ keeps both."""
    lo, hi = bounds.accel_interval(derivatives_at(command.alpha), command.rate)
    alpha, rate = end_state(command, accel, dt)
    end_lo, end_hi = bounds.accel_interval(derivatives_at(alpha), rate)
    lo, hi = max(lo, end_lo), min(hi, end_hi)
    return min(max(accel, lo), hi) if lo <= hi else accel


def braking(bounds, derivatives_at, command, dt):
    """The α̈ of one step toward rest: the strongest deceleration within the limits, or
    just enough to stop at the step's end."""
    rate = command.rate
    if rate == 0.0:
        return 0.0
    lo, hi = bounds.accel_interval(derivatives_at(command.alpha), rate)
    strongest = lo if rate > 0.0 else hi
    if not (lo <= hi and strongest * rate < 0.0):
        # Outside the planning limits (a trajectory point joined within the full ones): the
        # strongest deceleration they allow.
        lo, hi = bounds.accel_interval(derivatives_at(command.alpha), rate, 1.0)
        strongest = lo if rate > 0.0 else hi
    accel = max(strongest, -rate / dt) if rate > 0.0 else min(strongest, -rate / dt)
    if accel == -rate / dt:
        return accel        # at rest at the step's end: no acceleration is reported there
    narrowed = within_at_end(bounds, derivatives_at, command, accel, dt)
    return narrowed if narrowed * rate < 0.0 else accel


def toward(bounds: CurveBounds, derivatives_at, command, target, dt):
    """The α̈ of one step from `command` toward `target` = (α, α̇, α̈) due dt later, within
    the limits, keeping a stop possible.  `derivatives_at(α)` is bounds.derivatives,
    cached by the caller (the step's end is the next point's phase)."""
    alpha_t, rate_t, accel_t = target
    lo, hi = bounds.accel_interval(derivatives_at(command.alpha), command.rate)
    if lo > hi:
        return braking(bounds, derivatives_at, command, dt)
    # The target dt earlier, where the command is now: the error to remove.
    error = command.alpha - (alpha_t - (rate_t - 0.5 * accel_t * dt) * dt)
    error_rate = command.rate - (rate_t - accel_t * dt)
    reach = max(min(hi - accel_t, accel_t - lo), 0.05 * (hi - lo))
    accel = min(max(accel_t + fhan(error, error_rate, reach, dt), lo), hi)
    step = abs(command.rate) * dt + 0.5 * max(abs(lo), abs(hi)) * dt * dt
    rate_max = bounds.rate_bound(derivatives_at(command.alpha), step)
    if abs(command.rate + accel * dt) > rate_max:
        rate = math.copysign(rate_max, command.rate + accel * dt)
        accel = min(max((rate - command.rate) / dt, lo), hi)
    accel = within_at_end(bounds, derivatives_at, command, accel, dt)
    if stoppable_after(bounds, command, accel, dt):
        return accel
    brake = braking(bounds, derivatives_at, command, dt)
    if not stoppable_after(bounds, command, brake, dt):
        return brake
    # The largest α̈ between the brake and the wanted one whose end state can stop.
    low, high = 0.0, 1.0
    for _ in range(BOUNDARY_STEPS):
        middle = 0.5 * (low + high)
        if stoppable_after(bounds, command, brake + middle * (accel - brake), dt):
            low = middle
        else:
            high = middle
    return brake + low * (accel - brake)


def stoppable_after(bounds, command, accel, dt):
    """A stop exists from the end of a step of constant `accel` from `command`."""
    return bounds.stoppable(*end_state(command, accel, dt))
