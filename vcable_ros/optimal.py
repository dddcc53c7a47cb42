"""The `optimal` profile: the fastest rest-to-rest cycle along the curve that the winch limits
allow (docs/phase_plane.md, "The optimal profile").

The law is the phase plane's (phase_plane.py) of the limits the IK stream plans within
(`curve_bounds.planning_plane`), so the stream accepts every point of it: with jerk_max inf the
second-order optimum (constant α̈ per cell), else the jerk-limited law of
PhasePlane.jerk_cycle; over `cycles` cycles without a stop between them, then slowed
uniformly by `time_scale` (α(t/k)).  With `taut` the tension box of the dynamics joins the
plane, and where no taut law exists the profile is refused with the phase where the
controllable set empties and the scale of the winch limits that would admit one.

The timing contract has ik_node extrapolate a sample over `lookahead` Δ at its own α̈
(stream.phase_at), which next to a switch of α̈ is not the law.  So the sample published at
t is the law at its due time t + Δ expanded back at constant α̈ (`due_time_sample`): its
extrapolation over Δ is exactly the law at t + Δ, and the IK node serves the law itself.
The law's time origin is the due time of the first moving sample, so the motion leaves
rest continuously.  Nothing here imports rclpy.
"""

import math
from dataclasses import dataclass, field

from .curve_bounds import planning_plane
from .dynamics import Dynamics, TensionModel
from .kinematics import CableModel, Geometry
from .params import Limits
from .phase_plane import taut_refusal, with_tensions
from .profiles import ProfileError

# The cycles a law is planned over at once: the passes and the jerk law's checks grow with
# them (about 0.1 s a cycle on this machine); a longer motion runs as several.
CYCLES_MAX = 20
# Laws computed, by what determines them (a parameter change validates the values twice,
# and the node compares the profile it runs with the one proposed).
CACHE_SIZE = 8
_CACHE = {}


def due_time_sample(phase, lookahead):
    """The sample whose constant-α̈ extrapolation over `lookahead` Δ is `phase` (α, α̇, α̈),
    the law at the sample's due time: α̈, α̇ − α̈Δ, α − α̇Δ + ½α̈Δ²."""
    alpha, alpha_dot, alpha_ddot = phase
    return (alpha - alpha_dot * lookahead + 0.5 * alpha_ddot * lookahead * lookahead,
            alpha_dot - alpha_ddot * lookahead, alpha_ddot)


@dataclass(frozen=True)
class OptimalProfile:
    """The optimal profile of one geometry, set of limits and stream period (1/rate_hz of
    ik_node); the law is computed at construction (ProfileError: why none is played).
    `progress(message)` hears of a long computation (the taut scale's bisection)."""

    geometry: Geometry
    limits: Limits
    stream_period: float
    lookahead: float
    cycles: int = 1
    start_phase: float = 0.0
    direction: int = 1
    time_scale: float = 1.0
    taut: bool = False
    dynamics: Dynamics = None       # the tension box's, with taut (else unused: None)
    progress: object = field(default=None, compare=False, repr=False)
    profile = 'optimal'

    def __post_init__(self):
        if self.cycles < 1:
            raise ProfileError(f'the optimal profile runs rest to rest: cycles must be at '
                               f'least 1, got {self.cycles} (0, until stopped, has no end to '
                               f'plan for)')
        if self.cycles > CYCLES_MAX:
            raise ProfileError(f'the optimal profile plans at most {CYCLES_MAX} cycles at '
                               f'once, got cycles {self.cycles}')
        if not (math.isfinite(self.time_scale) and self.time_scale >= 1.0):
            raise ProfileError(f'time_scale must be at least 1 (it slows the optimal law), '
                               f'got {self.time_scale!r}')
        if self.taut and self.dynamics is None:
            raise ProfileError('taut needs the dynamics (mass, inertia, gravity, tensions)')
        key = (self.geometry, self.limits, self.stream_period, self.cycles, self.start_phase,
               self.direction, self.dynamics if self.taut else None)
        if key not in _CACHE:
            if len(_CACHE) >= CACHE_SIZE:
                del _CACHE[next(iter(_CACHE))]
            _CACHE[key] = _fastest(*key, progress=self.progress)
        second_order, law, reason = _CACHE[key]
        if reason is not None:
            raise ProfileError(reason)
        object.__setattr__(self, 'second_order', second_order)
        object.__setattr__(self, 'fastest', law.duration)
        object.__setattr__(self, 'law', law.scaled(self.time_scale))

    @property
    def duration(self):
        """Seconds from start to rest (the law played, time_scale included)."""
        return self.law.duration

    @property
    def period(self):
        """Mean seconds per cycle of the law played."""
        return self.duration / self.cycles

    @property
    def start_rest(self):
        """The phase at rest before the motion: the law's start, the grid phase of the
        plane nearest start_phase (within π/2048 rad)."""
        return float(self.law.phases[0]), 0.0, 0.0

    def at(self, t):
        """The law (α, α̇, α̈) t s after the motion started (at its due time)."""
        return self.law.at(t)

    def at_ns(self, elapsed_ns):
        return self.at(int(elapsed_ns) * 1e-9)

    def batch(self, t):
        return self.law.batch(t)

    def sample_ns(self, elapsed_ns):
        """What trajectory_node publishes `elapsed_ns` into the motion: the law then, as a
        sample due `lookahead` later (module docstring)."""
        return due_time_sample(self.at_ns(elapsed_ns), self.lookahead)


def _fastest(geometry, limits, period, cycles, start_phase, direction, dynamics, progress):
    """(second-order duration, the law played at time_scale 1, None) or (None, None, why)."""
    model = CableModel(geometry)
    plane = planning_plane(model, limits, period)
    if dynamics is not None:
        plane = with_tensions(plane, TensionModel(geometry, dynamics))
    cycle_args = dict(start_phase=start_phase, direction=direction, cycles=cycles)
    cycle = plane.optimal_cycle(**cycle_args)
    if cycle.duration is None:
        if cycle.off_lengths or dynamics is None:
            return None, None, f'no optimal law: {cycle.reason}'
        return None, None, f'no taut law: {taut_refusal(plane, cycle, cycle_args, progress)}'
    law = plane.jerk_cycle(cycle)
    if law is None:
        return None, None, (f'no taut law: the second-order law ({cycle.duration:.3f} s) is '
                            f'taut, but no jerk-limited law found keeps both cables taut')
    return cycle.duration, law, None
