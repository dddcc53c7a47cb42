"""Phase profiles α(t): where on the ellipse the platform is at time t.

Both profiles cruise at α̇ = direction · 2π / period.  `constant` starts and
stops at that rate; `smooth` ramps the rate in and out over `ramp_time` with
the quintic smoothstep, so α̇ and α̈ are continuous and zero at both ends, and
the ramps together lose exactly `ramp_time` of cruise: the motion lasts
cycles·period + ramp_time and covers exactly 2π·cycles.  `cycles = 0` runs
until stopped (no ramp out).  Outside [0, duration] the platform rests at the
start or end phase; `constant` still has its rate at both ends of that closed
interval.  Nothing here imports rclpy.

An endless motion wraps: its α is start + rate·τ (τ the cruise-equivalent time, the
advance over the rate) with τ taken modulo WRAP_TURNS periods, so α stays within
WRAP_TURNS turns of start_phase however long it runs (ik_node refuses |α| beyond
PHASE_MAX, where the float spacing no longer serves the stream), and jumps back
by rate·WRAP_TURNS·period (2π·WRAP_TURNS to rounding: the same pose, lengths equal to
rounding) once every WRAP_TURNS periods.  α̇ and α̈ are those of the unwrapped motion.
A finite motion does not wrap: it must end within PHASE_MAX (about 650 cycles).
`at_ns` takes the time since the start as integer nanoseconds and reduces it by whole
wraps exactly, so the rounding of α does not grow with the time run.
"""

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

# PhaseProfile's; `optimal` (optimal.py) needs the geometry and the limits.
PHASE_PROFILES = ('constant', 'smooth')
PROFILES = (*PHASE_PROFILES, 'optimal')
TWO_PI = 2.0 * math.pi
# An endless motion's α wraps every WRAP_TURNS turns: within 2π·64 = 402 rad of
# start_phase (|start_phase| ≤ 100 rad: |α| < 2^9 rad, 8 times below PHASE_MAX's
# rounding); a power of two, so WRAP_TURNS·period is exact.  Wraps are rare (one every
# 21 min at the default 20 s period), so a plot of α shows whole cycles.
WRAP_TURNS = 64
# The largest |α| ik_node serves (rad, 652 turns), at the sample and at its due time:
# beyond it a phase is refused (stream.checked_phase: phase_range).  Every α the stream
# forms (the command's steps α_c + (α̇ + ½α̈Δt)Δt, its unwrapping by whole turns, the
# trajectory's own α) is rounded to half the float spacing there, at most 2^-42 rad =
# 2.3e-13 rad below 2^12; through |l′| (at most 0.62 m/rad on the default curve) that is
# 1.4e-13 m of length, a seventh of the stream.POSITION_ROUNDING the acceleration rule
# allows each length (4e-6 m/s² at 1 kHz), and a step from rest at 1 kHz (½α̈Δt², ~1e-6
# rad) still has 22 bits.  Each doubling of the bound doubles the rounding: measured, at
# |α| near 2^16 the worst implied acceleration at 1 kHz already leaves the margin of
# accel_max the stream plans within (0.95 then; 0.9999 at 1 kHz now: curve_bounds).
# A source that runs for hours keeps its phase within the bound by
# whole turns (the stream takes a turn as the same pose, not a jump): an endless motion
# here wraps every WRAP_TURNS turns, and a finite one must end within it (PhaseProfile).
PHASE_MAX = 2.0 ** 12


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
        if self.profile not in PHASE_PROFILES:
            raise ProfileError(f'profile must be one of {", ".join(PHASE_PROFILES)}, '
                               f'got {self.profile!r}')
        if self.direction not in (1, -1):
            raise ProfileError(f'direction must be 1 or -1, got {self.direction!r}')
        if not math.isfinite(self.start_phase):
            raise ProfileError(f'start_phase must be finite, got {self.start_phase!r}')
        if self.cycles and abs(self.end_phase) > PHASE_MAX - TWO_PI:
            # A turn to spare: the lookahead's extrapolation near the end runs a little on.
            raise ProfileError(
                f'cycles {self.cycles} from start_phase {self.start_phase} end at phase '
                f'{self.end_phase:.1f} rad, beyond the ±{PHASE_MAX - TWO_PI:.1f} rad a finite '
                f'motion may reach (ik_node serves |phase| up to {PHASE_MAX:g} rad): run a '
                f'motion this long endless (cycles 0), whose phase wraps')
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

    @property
    def wrap(self):
        """Seconds of cruise-equivalent time τ after which an endless α wraps (inf when
        the motion ends: a finite motion covers its 2π·cycles unwrapped)."""
        return WRAP_TURNS * self.period if not self.cycles else math.inf

    def at_ns(self, elapsed_ns):
        """at() `elapsed_ns` (an int) nanoseconds since the motion started: for an endless
        motion the time past the ramp in is first reduced exactly (in rationals) by whole
        wraps, so α is as precise after years as in the first wrap."""
        t = Fraction(int(elapsed_ns), 1_000_000_000)
        cruise = t - Fraction(self.ramp)
        if cruise > self.wrap:       # (never for a finite motion: wrap is inf)
            t = Fraction(self.ramp) + cruise % Fraction(self.wrap)
        return self.at(float(t))

    def sample_ns(self, elapsed_ns):
        """What trajectory_node publishes `elapsed_ns` into the motion: at_ns (ik_node
        extrapolates it over lookahead at its own α̈)."""
        return self.at_ns(elapsed_ns)

    @property
    def start_rest(self):
        """(α, α̇, α̈) at rest before the motion."""
        return self.start_phase, 0.0, 0.0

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


# (select, minimum, maximum, remainder) for one formula over floats or arrays (both
# remainders exact, with the sign of the dividend).
_SCALAR_OPS = (lambda c, x, y: x if c else y, min, max, math.fmod)
_ARRAY_OPS = (np.where, np.minimum, np.maximum, np.fmod)


def _evaluate(profile, t, ops):
    """Ramp in, cruise, ramp out, rest: one piecewise formula for floats and arrays."""
    select, minimum, maximum, remainder = ops
    rate, ramp, start, end_time = profile.rate, profile.ramp, profile.start_phase, profile.duration
    if ramp == 0.0:
        # Moving on the closed interval [0, end]: the last sample of a cycle still has the rate.
        moving = (0.0 <= t) & (t <= end_time)
        t = minimum(maximum(t, 0.0), end_time)
        return start + rate * _wrapped(profile, t, remainder), select(moving, rate, 0.0), 0.0 * t
    t = minimum(maximum(t, 0.0), end_time)   # at rest before the start and after the end
    s_in, ds_in, int_in = _smoothstep(minimum(t / ramp, 1.0))
    # The ramp in covers rate·ramp·∫s; every cruise second after it covers rate.
    phase = start + rate * _wrapped(profile, ramp * int_in + maximum(t - ramp, 0.0), remainder)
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


def _wrapped(profile, tau, remainder):
    """The cruise-equivalent time τ less whole wraps (an endless motion's; τ ≥ 0)."""
    return tau if profile.cycles else remainder(tau, profile.wrap)
