"""Issue 24, item 2's proof: the sure stop of the setpoint stream, as a seeded property test.

Over both presets (tangent; and paper_text's rod, whose l′ both vanish at α = 0) and stream
rates from 1 Hz to 1 kHz, sources that stall, tick late, come to rest on a length limit,
reverse, jump within catchup_max and change their α̈ in steps (a high jerk), more than 10⁵
phases in all:

- every point the stream sends keeps every rule (StreamChecker: pointwise, speed, implied
  acceleration);
- every state the stream enters lies under its stop table (CurveBounds.stoppable: the
  invariant a sure stop rests on);
- from a sample of those states (every 0.37 s of stream time, about a thousand) its own
  stop, a stall with ticks until it holds, keeps every rule and ends at rest within the
  length limits.
"""

import copy
import math

import numpy as np
import pytest

from benchmarks import stream as stream_bench
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits
from vcable_ros.stream import Refusal, State, StreamChecker

SEED = 24
RATES_HZ = (1, 10, 50, 100, 250, 1000)
PHASES_MIN = 100_000
STOP_EVERY_NS = 370_000_000    # of stream time between the stops tried
SECONDS = {1: 200.0, 10: 60.0}  # per run (20 s at the other rates)
START_NS = 50_000_000_000


def timing(period):
    """Stream timing that keeps the rules at any period: lookahead past input_timeout plus
    a period, max_phase_age below the lookahead."""
    return dict(lookahead=0.1 + 3.5 * period, input_timeout=2.0 * period, max_phase_age=0.1)


def source(rng, model, limits, seconds, period):
    """(α, α̇, α̈) per period of one random source, or None for no phase (a stall).

    Pieces of 1-4 s: a constant rate, a rest-to-rest quintic (sometimes ending where the
    limits put a cable on length_max), a sine (it reverses), a bang-bang α̈ (its jerk
    unbounded), at rest; between pieces the phase may jump within catchup_max."""
    n = int(round(seconds / period))
    out = []
    alpha = float(rng.uniform(0, 2 * math.pi))
    while len(out) < n:
        kind = rng.choice(['constant', 'quintic', 'sine', 'bang', 'rest'])
        length = float(rng.uniform(1.0, 4.0))
        steps = max(1, int(round(length / period)))
        tau = np.arange(steps) * period
        if kind == 'constant':
            rate = float(rng.uniform(-1.2, 1.2))
            piece = [(alpha + rate * x, rate, 0.0) for x in tau]
        elif kind == 'quintic':
            span = float(rng.uniform(-2.0, 2.0))
            u = tau / length
            s = u ** 3 * (10 - 15 * u + 6 * u * u)
            ds = 30 * u * u * (1 - u) ** 2 / length
            dds = 60 * u * (1 - u) * (1 - 2 * u) / length ** 2
            piece = [(alpha + span * a, span * b, span * c) for a, b, c in zip(s, ds, dds)]
        elif kind == 'sine':
            amplitude, omega = float(rng.uniform(0.2, 1.5)), float(rng.uniform(0.5, 3.0))
            piece = [(alpha + amplitude * math.sin(omega * x),
                      amplitude * omega * math.cos(omega * x),
                      -amplitude * omega ** 2 * math.sin(omega * x)) for x in tau]
        elif kind == 'bang':
            accel, flip = float(rng.uniform(0.5, 3.0)), float(rng.uniform(0.1, 0.6))
            a, r, x = alpha, 0.0, []
            for k in range(steps):
                u = accel if (k * period // flip) % 2 == 0 else -accel
                x.append((a, r, u))
                a, r = a + r * period + 0.5 * u * period ** 2, r + u * period
            piece = x
        else:
            piece = [(alpha, 0.0, 0.0)] * steps
        out += piece
        alpha = piece[-1][0] + piece[-1][1] * period
        if rng.random() < 0.3:
            alpha += float(rng.uniform(-1.2, 1.2))          # a jump within catchup_max
        if rng.random() < 0.3:
            out += [None] * int(rng.uniform(0.05, 1.5) / period + 1)   # a stall
    return out[:n]


def stop_from(stream, now_ns, limits):
    """The stream's own stop from its state: a stall, ticked until held; every point
    checked after the stream's last two, the last at rest within the length limits."""
    trial = copy.copy(stream)               # a tick rebinds what it changes
    trial._last_valid_ns = -10**18          # the watchdog sees a stall at once
    check = StreamChecker(limits)
    check.recent = list(stream.recent)
    points = []
    for k in range(1, 100_000):
        points += trial.tick(now_ns + k * trial.period_ns)
        if trial.state is not State.STOPPING:
            break
    for point in points:
        why = check.push(point)
        assert why is None, why
    last = (points or stream.recent)[-1]
    assert last.at_rest and trial.state is State.HELD
    assert all(limits.length_min <= x <= limits.length_max for x in last.lengths)
    return len(points)


@pytest.mark.parametrize('preset, orientation', [('paper_text', 'tangent'),
                                                  ('paper_eq20', 'tangent'),
                                                  ('paper_text', 'rod')])
def test_every_point_keeps_the_rules_and_every_state_has_a_sure_stop(preset, orientation):
    rng = np.random.default_rng([SEED, len(preset), len(orientation)])
    model = CableModel(Geometry.from_preset(preset, orientation=orientation))
    phases_fed = stops = 0
    for run in range(len(RATES_HZ) * 2):
        rate_hz = RATES_HZ[run % len(RATES_HZ)]
        period = 1.0 / rate_hz
        period_ns = 10**9 // rate_hz
        # Half the runs with a length_max that the cycle reaches (sources end on it).
        lengths = model.batch(np.linspace(0, 2 * math.pi, 512), 0.0, 0.0)[0]
        limits = Limits() if run % 2 == 0 else Limits(
            length_max=float(np.quantile(lengths.max(axis=1), 0.8)))
        phases = source(rng, model, limits, SECONDS.get(rate_hz, 20.0), period)
        start = (math.inf,)
        while not all(limits.length_min < x < limits.length_max for x in start):
            start = model.sample(float(rng.uniform(0, 2 * math.pi)), 0.0, 0.0)[:2]
        # The rod's lengths are those of ±α (its cable curve is symmetric): no measured
        # lengths tell its pose, so its stream starts at the first phase's model.
        rod = orientation == 'rod'
        stream = stream_bench.machine(period_ns, limits=limits, model=model,
                                      measured=None if rod else start, require_measured=not rod,
                                      fault_rejoin='auto', **timing(period))
        bounds = stream.bounds
        checker = StreamChecker(limits)
        late_ns, next_stop_ns = 0, 0
        for k, phase in enumerate(phases):
            now = START_NS + k * period_ns + late_ns
            points = []
            if phase is not None:
                phases_fed += 1
                try:
                    points += stream.phase(now + min(period_ns // 5, 2_000_000), now, *phase)
                except Refusal:
                    pass
            elif rng.random() < 0.02:
                late_ns += int(rng.uniform(0.05, 0.3) * 1e9)       # a late tick
                now = START_NS + k * period_ns + late_ns
            points += stream.tick(now + period_ns // 2)
            for point in points:
                why = checker.push(point)
                assert why is None, (preset, rate_hz, k, why)
            command = stream.command
            if command is not None:
                assert bounds.stoppable(command.alpha, command.rate), (preset, rate_hz, k)
                # (the rod's plan caps |α̈| where both l′ vanish: Plan)
                assert abs(command.accel) <= bounds.phase_accel_cap, (preset, rate_hz, k)
                if (stream.moving and now >= next_stop_ns
                        and stream.state is not State.HELD):
                    stops += 1
                    stop_from(stream, now + period_ns // 2, limits)
                    next_stop_ns = now + STOP_EVERY_NS
    assert phases_fed >= PHASES_MIN / 2 and stops > 400, (phases_fed, stops)
