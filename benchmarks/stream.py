"""The setpoint stream, ROS-free: a seeded fuzz of mixed phases and the brittle sources.

`python -m benchmarks.stream [N] [--seed S]` feeds N mixed phases to SetpointStream (the
IK node's whole stream logic), then runs each source of `SCENARIOS` (a step start, a C²
ramp, phases sampled ±0.5 ms from their stamps, dropped phases, a jump within the
catch-up bound, a stall, parked winches 2 rad away) and prints what came out: points
sent, refusals by kind, holds, stream-rule violations, the largest distance of a point
from the curve, and each source's catch-up time.  test/test_stream.py runs the same
code at 10^4 in `make test`.
"""

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np

from vcable_ros.curve import curve_residual
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits, defaults, stream_settings
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import Refusal, SetpointStream, State, StreamChecker, phase_at, serve_model

PERIOD_NS = 10_000_000
START_NS = 50_000_000_000
MODEL = CableModel(Geometry())
LIMITS = Limits()
MEASURED = MODEL.sample(1.0, 0.0, 0.0)[:2]     # where the winches are when the fuzz begins
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)


def machine(period_ns=PERIOD_NS, limits=LIMITS, model=MODEL, measured=MEASURED, **overrides):
    """A SetpointStream as ik_node builds it (its defaults, ten periods' input_timeout)."""
    values = {**defaults('ik_node'), 'rate_hz': 1e9 / period_ns,
              'input_timeout': 10 * period_ns * 1e-9, **overrides}
    stream = SetpointStream(lambda *phase: serve_model(model, limits, *phase), model, limits,
                            **stream_settings(values))
    if measured is not None:
        stream.measured(measured)
    return stream


def mixed_phases(rng, n):
    """n (received_ns, stamp_ns, α, α̇, α̈) of a running trajectory, 10 ms apart, mixed with
    random finite phases (10 %), stale stamps 0.1-5 s old (5 %), stalls of 0.1-1 s (2 %)
    and jumps of the trajectory by up to ±3 s (3 %)."""
    t, clock = START_NS, 0.0
    for _ in range(n):
        t += PERIOD_NS
        clock += 0.01
        choice = rng.random()
        stamp, phase = t, PROFILE.at(clock)
        if choice < 0.1:
            phase = (rng.uniform(-10, 10), rng.uniform(-2, 2), rng.uniform(-5, 5))
        elif choice < 0.15:
            stamp = t - int(rng.uniform(0.1, 5.0) * 1e9)
        elif choice < 0.17:
            t += int(rng.uniform(0.1, 1.0) * 1e9)
            stamp = t
        elif choice < 0.2:
            clock += rng.uniform(-3, 3)
            phase = PROFILE.at(clock)
        yield (t + int(rng.uniform(0, 5e6)), stamp, *phase)


def fuzz(n, seed=9):
    """Run the fuzz (faults rejoin by themselves): (points, refusals by kind, stream) with a
    tick after every phase."""
    stream = machine(fault_rejoin='auto')
    points, refusals = [], {}
    for received, stamp, *phase in mixed_phases(np.random.default_rng(seed), n):
        try:
            points += stream.phase(received, stamp, *phase)
        except Refusal as refusal:
            refusals[refusal.kind] = refusals.get(refusal.kind, 0) + 1
        points += stream.tick(received + 1_000_000)
    return points, refusals, stream


def clean_tail(stream, seconds=8.0):
    """After the fuzz, a clean run of the trajectory: the points, and the state at its end."""
    start = stream.recent[-1].due_ns + 10**9 if stream.recent else START_NS
    points = []
    for k in range(int(seconds * 100)):
        now = start + k * PERIOD_NS
        points += stream.phase(now + 1_000_000, now, *PROFILE.at(100.0 + k * 0.01))
        points += stream.tick(now + 2_000_000)
    return points, stream.state


def curve_residuals(points, model=MODEL):
    """How far the points are from a motion along the curve (vcable_ros.curve): lengths
    from the nearest pose (m), and the l̇ and l̈ left over by the best α̇ and α̈ there."""
    fit = curve_residual(model, *(np.array([getattr(p, f) for p in points])
                                  for f in ('lengths', 'speeds', 'accels')))
    return fit.residual_l, fit.residual_v, fit.residual_a


# -- the brittle sources (issue 18): each a phase function of time and a way to sample it --

STEP_RATE = 0.31            # rad/s, a joystick's or a planner's first sample
C2_RAMP = 1.0               # s: α̇ ramped in by a cubic smoothstep


def at_rest_then(rate_of, start=1.0):
    """A phase at rest until `start`, then moving at α̇(t − start) = rate_of(τ) (α, α̇, α̈)."""
    def phase(t):
        return (0.0, 0.0, 0.0) if t < start else rate_of(t - start)
    return phase


def step_start(tau):
    return STEP_RATE * tau, STEP_RATE, 0.0


def c2_start(tau, ramp=C2_RAMP, rate=STEP_RATE):
    """α̇ = rate·(3u² − 2u³), u = τ/ramp: α̈ continuous, the jerk steps at both ends."""
    u = min(tau / ramp, 1.0)
    if u < 1.0:
        return rate * ramp * (u ** 3 - 0.5 * u ** 4), rate * (3 * u * u - 2 * u ** 3), \
            rate * 6 * u * (1 - u) / ramp
    return rate * ramp * 0.5 + rate * (tau - ramp), rate, 0.0


@dataclass(frozen=True)
class Scenario:
    """A phase source: phase(t), sampled every period for `seconds`; stamps jittered by up to
    ±`jitter` s from the sample time; phases dropped with probability `drop`; no phase
    (and no tick to tell) during `pause` = (from, length) s; winches parked at `parked`."""

    phase: object
    period_ns: int
    seconds: float
    jitter: float = 0.0
    drop: float = 0.0
    pause: tuple = None
    parked: float = 0.0          # the phase of the pose the winches are at
    jump: tuple = None           # (at s, rad): the source's phase jumps by rad from then on
    tolerance: float = 1e-9      # m from the model that counts as on it


SMOOTH = PhaseProfile(period=20.0, cycles=1, profile='smooth', ramp_time=2.0)
MS = 1_000_000
SCENARIOS = {
    'step start': Scenario(at_rest_then(step_start), MS, 6.0),
    'C2 ramp': Scenario(at_rest_then(c2_start), MS, 6.0),
    # Each phase computed at a time up to ±0.5 ms from its stamp: the model's own wobble is
    # |l′|·α̇·0.5 ms, so on the model within that.
    'jittered 0.5 ms': Scenario(at_rest_then(step_start), MS, 6.0, jitter=5e-4,
                                tolerance=0.62 * STEP_RATE * 5e-4),
    'dropped 10 %': Scenario(SMOOTH.at, MS, 6.0, drop=0.1),
    'jump 0.5 rad': Scenario(SMOOTH.at, 10 * MS, 10.0, jump=(5.0, 0.5)),
    'stall 0.3 s mid-cycle': Scenario(SMOOTH.at, 10 * MS, 20.5, pause=(8.0, 0.3)),
    'stall 0.3 s at the start': Scenario(SMOOTH.at, 10 * MS, 6.0, pause=(0.0, 0.3)),
    'parked 2 rad away': Scenario(SMOOTH.at, 10 * MS, 21.0, parked=2.0),
}


def scenario_phases(scenario, rng):
    """(received_ns, stamp_ns, phase or None) every period; None where a pause is."""
    for k in range(int(scenario.seconds * 1e9 / scenario.period_ns) + 1):
        t = k * scenario.period_ns * 1e-9
        stamp = START_NS + k * scenario.period_ns
        paused = scenario.pause and scenario.pause[0] <= t < sum(scenario.pause)
        if paused or (scenario.drop and rng.random() < scenario.drop):
            yield stamp, stamp, None
            continue
        sampled = t + (rng.uniform(-scenario.jitter, scenario.jitter) if scenario.jitter else 0)
        alpha, rate, accel = scenario.phase(sampled)
        if scenario.jump and t >= scenario.jump[0]:
            alpha += scenario.jump[1]
        yield stamp + 100_000, stamp, (alpha, rate, accel)


def run_scenario(scenario, seed=18):
    """Run one source through the stream with a tick each period: its figures."""
    rng = np.random.default_rng(seed)
    stream = machine(scenario.period_ns, measured=MODEL.sample(scenario.parked, 0.0, 0.0)[:2])
    checker = StreamChecker(LIMITS, first_at=stream._measured, first_tolerance=1e-3)
    points, on_model, refusals, phases, started = [], [], {}, 0, time.perf_counter()
    for received, stamp, phase in scenario_phases(scenario, rng):
        sent = []
        if phase is not None:
            phases += 1
            try:
                sent = stream.phase(received, stamp, *phase)
            except Refusal as refusal:
                refusals[refusal.kind] = refusals.get(refusal.kind, 0) + 1
            model = MODEL.sample(*phase_at(*phase, stream.lookahead_ns * 1e-9))[:2]
            on_model += [max(abs(a - b) for a, b in zip(p.lengths, model))
                         <= scenario.tolerance for p in sent]
        sent += stream.tick(received + scenario.period_ns // 2)
        for point in sent:
            checker.push(point)
        points += sent
    elapsed = time.perf_counter() - started
    # Caught up: from the last point off the model on, every phase's point is on it.
    off = [k for k, on in enumerate(on_model) if not on]
    caught = off[-1] + 1 if off else 0
    residual, speed_left, accel_left = curve_residuals(points)
    return {'phases': phases, 'points': len(points), 'served_on_model': sum(on_model),
            'refusals': refusals, 'holds': stream.holds, 'state': stream.state.value,
            'violations': checker.violations, 'worst_accel': checker.worst_accel,
            'catch_up_s': caught * scenario.period_ns * 1e-9 if off else 0.0,
            'on_model_after_catch_up': 1.0 - len(off) / max(len(on_model), 1)
            if not off else sum(on_model[caught:]) / max(len(on_model) - caught, 1),
            'off_model_points': len(off), 'curve_residual': float(residual.max()),
            'speed_residual': float(speed_left.max()), 'accel_residual': float(accel_left.max()),
            'us_per_phase': elapsed / max(phases, 1) * 1e6}


def bench(n, seed=9):
    """The fuzz's figures for the report: every point checked, then the clean tail; then
    each source of SCENARIOS."""
    started = time.perf_counter()
    points, refusals, stream = fuzz(n, seed)
    elapsed = time.perf_counter() - started
    tail, state = clean_tail(stream)
    checker = StreamChecker(stream.limits, first_at=MEASURED, first_tolerance=1e-3)
    for point in points + tail:
        checker.push(point)
    residual, speed_left, accel_left = curve_residuals(points + tail)
    return {'phases': n, 'seed': seed, 'seconds': elapsed, 'points': len(points),
            'refusals': dict(sorted(refusals.items())), 'holds': stream.holds,
            'violations': len(checker.violations), 'worst_speed': checker.worst_speed,
            'worst_accel': checker.worst_accel, 'tail_points': len(tail),
            'tail_state': state.value, 'curve_residual': float(residual.max()),
            'speed_residual': float(speed_left.max()),
            'accel_residual': float(accel_left.max()),
            'scenarios': {name: run_scenario(s) for name, s in SCENARIOS.items()}}


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m benchmarks.stream', description=__doc__)
    parser.add_argument('n', nargs='?', type=int, default=100_000, help='phases (10^5)')
    parser.add_argument('--seed', type=int, default=9)
    args = parser.parse_args(argv)
    r = bench(args.n, args.seed)
    print(f'stream fuzz: {r["phases"]} phases (seed {r["seed"]}) in {r["seconds"]:.2f} s: '
          f'{r["points"]} points sent, refusals {r["refusals"]}, {r["holds"]} holds; stream '
          f'violations {r["violations"]}, worst step {r["worst_speed"]:.4f} x speed_max·dt, '
          f'worst implied accel {r["worst_accel"]:.12f} x accel_max; largest distance from '
          f'the curve {r["curve_residual"]:.3g} m; clean tail: {r["tail_points"]} points, '
          f'ends {r["tail_state"]}')
    for name, s in r['scenarios'].items():
        print(f'  {name}: {s["served_on_model"]}/{s["phases"]} phases on the model, caught up '
              f'after {s["catch_up_s"]:.3f} s ({s["on_model_after_catch_up"]:.2%} on it after), '
              f'{s["holds"]} holds, refusals {s["refusals"]}, {len(s["violations"])} '
              f'violations, off the curve {s["curve_residual"]:.2g} m, ends {s["state"]}')
    ok = not r['violations'] and r['tail_state'] == State.TRACKING.value and math.isfinite(
        r['curve_residual'])
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
