"""Phase profiles α(t): where on the ellipse the platform is at time t.

Both profiles cruise at α̇ = direction · 2π / period.  `constant` starts and
stops at that rate; `smooth` ramps the rate in and out over `ramp_time` with
the quintic smoothstep, so α̇ and α̈ are continuous and zero at both ends, and
the ramps together lose exactly `ramp_time` of cruise: the motion lasts
cycles·period + ramp_time and covers exactly 2π·cycles.  `cycles = 0` runs
until stopped (no ramp out).  Outside [0, duration] the platform rests at the
start or end phase; `constant` still has its rate at both ends of that closed
interval.  Nothing here imports rclpy.
"""

import math
from dataclasses import dataclass

import numpy as np

PROFILES = ('constant', 'smooth')
TWO_PI = 2.0 * math.pi


class ProfileError(ValueError):
    """A profile that cannot be run; the message says which value and why."""


@dataclass(frozen=True)
class PhaseProfile:
    period: float = 20.0
    cycles: int = 1
    profile: str = 'smooth'
    ramp_time: float = 2.0
    start_phase: float = 0.0
    direction: int = 1

    def __post_init__(self):
        if not (math.isfinite(self.period) and self.period > 0):
            raise ProfileError(f'period must be a positive number of seconds, got {self.period!r}')
        if int(self.cycles) != self.cycles or self.cycles < 0:
            raise ProfileError(f'cycles must be a whole number >= 0 (0 = until stopped), '
                               f'got {self.cycles!r}')
        if self.profile not in PROFILES:
            raise ProfileError(f'profile must be one of {", ".join(PROFILES)}, '
                               f'got {self.profile!r}')
        if self.direction not in (1, -1):
            raise ProfileError(f'direction must be 1 or -1, got {self.direction!r}')
        if not math.isfinite(self.start_phase):
            raise ProfileError(f'start_phase must be finite, got {self.start_phase!r}')
        if self.profile == 'smooth':
            if not (math.isfinite(self.ramp_time) and self.ramp_time > 0):
                raise ProfileError(f'ramp_time must be positive for the smooth profile, '
                                   f'got {self.ramp_time!r}')
            if self.cycles and self.ramp_time > self.cycles * self.period:
                raise ProfileError(
                    f'ramp_time ({self.ramp_time} s) must not exceed cycles*period '
                    f'({self.cycles * self.period} s): the ramps would overlap')

    @property
    def rate(self):
        """Cruise rate α̇ (rad/s), signed by direction."""
        return self.direction * TWO_PI / self.period

    @property
    def ramp(self):
        return self.ramp_time if self.profile == 'smooth' else 0.0

    @property
    def duration(self):
        """Seconds from start to rest; inf when cycles = 0."""
        return self.cycles * self.period + self.ramp if self.cycles else math.inf

    @property
    def end_phase(self):
        return self.start_phase + self.direction * TWO_PI * self.cycles

    def at(self, t):
        """(α, α̇, α̈) at time t (s) since the motion started; floats in, floats out."""
        return _evaluate(self, float(t), _SCALAR_OPS)

    def batch(self, t):
        """(α, α̇, α̈) arrays for an array of times."""
        t = np.asarray(t, dtype=float)
        return tuple(np.broadcast_to(v, t.shape) for v in _evaluate(self, t, _ARRAY_OPS))


def _smoothstep(u):
    """s(u), s'(u) and the integral of s from 0 to u, for the quintic smoothstep on [0, 1]."""
    u2 = u * u
    s = u2 * u * (10.0 + u * (-15.0 + 6.0 * u))
    ds = 30.0 * u2 * (1.0 - u) * (1.0 - u)
    integral = u2 * u2 * (2.5 + u * (-3.0 + u))
    return s, ds, integral


# (select, minimum, maximum) for one formula over floats or arrays.
_SCALAR_OPS = (lambda c, x, y: x if c else y, min, max)
_ARRAY_OPS = (np.where, np.minimum, np.maximum)


def _evaluate(profile, t, ops):
    """Ramp in, cruise, ramp out, rest: one piecewise formula for floats and arrays."""
    select, minimum, maximum = ops
    rate, ramp, start, end_time = profile.rate, profile.ramp, profile.start_phase, profile.duration
    if ramp == 0.0:
        # Moving on the closed interval [0, end]: the last sample of a cycle still has the rate.
        moving = (0.0 <= t) & (t <= end_time)
        t = minimum(maximum(t, 0.0), end_time)
        return start + rate * t, select(moving, rate, 0.0), 0.0 * t
    t = minimum(maximum(t, 0.0), end_time)   # at rest before the start and after the end
    s_in, ds_in, int_in = _smoothstep(minimum(t / ramp, 1.0))
    # The ramp in covers rate·ramp·∫s; every cruise second after it covers rate.
    phase = start + rate * (ramp * int_in + maximum(t - ramp, 0.0))
    alpha_dot = rate * s_in
    alpha_ddot = rate * ds_in / ramp
    if profile.cycles:
        remaining = end_time - t
        s_out, ds_out, int_out = _smoothstep(minimum(remaining / ramp, 1.0))
        ramping_out = remaining < ramp
        # The mirror image of the ramp in, measured back from the end phase.
        phase = select(ramping_out, profile.end_phase - rate * ramp * int_out, phase)
        alpha_dot = select(ramping_out, rate * s_out, alpha_dot)
        alpha_ddot = select(ramping_out, -rate * ds_out / ramp, alpha_ddot)
    return phase, alpha_dot, alpha_ddot
