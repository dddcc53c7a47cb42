"""The setpoint stream under a seeded fuzz of mixed phases (issue 9), ROS-free.

`python -m benchmarks.stream [N] [--seed S]` feeds N mixed phases to SetpointStream (the
IK node's whole stream logic) and prints what came out: points sent, refusals by kind,
holds, the worst step against speed_max·Δt and implied acceleration against accel_max,
and the throughput.  test/test_stream.py runs the same fuzz at 10^4 in `make test`.
"""

import argparse
import time

import numpy as np

from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import Refusal, SetpointStream, State, StreamChecker, serve_model

PERIOD_NS = 10_000_000
START_NS = 50_000_000_000
MEASURED = (0.6, 0.6)          # where the winches are when the fuzz begins
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)


def machine(limits=Limits(), model=CableModel(Geometry())):
    """A SetpointStream as ik_node builds it (default timing, automatic rejoin)."""
    stream = SetpointStream(lambda *phase: serve_model(model, limits, *phase), limits,
                            lookahead=0.2, max_age=0.1, timeout=0.1, period=PERIOD_NS * 1e-9,
                            rejoin='auto')
    stream.measured(MEASURED)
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
    """Run the fuzz: (points, refusals by kind, stream) with a tick after every phase."""
    stream = machine()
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


def bench(n, seed=9):
    """The fuzz's figures for the report: every point checked, then the clean tail."""
    started = time.perf_counter()
    points, refusals, stream = fuzz(n, seed)
    elapsed = time.perf_counter() - started
    tail, state = clean_tail(stream)
    checker = StreamChecker(stream.limits, first_at=MEASURED)
    for point in points + tail:
        checker.push(point)
    return {'phases': n, 'seed': seed, 'seconds': elapsed, 'points': len(points),
            'refusals': dict(sorted(refusals.items())), 'holds': stream.holds,
            'violations': len(checker.violations), 'worst_speed': checker.worst_speed,
            'worst_accel': checker.worst_accel, 'tail_points': len(tail),
            'tail_state': state.value}


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m benchmarks.stream', description=__doc__)
    parser.add_argument('n', nargs='?', type=int, default=100_000, help='phases (10^5)')
    parser.add_argument('--seed', type=int, default=9)
    args = parser.parse_args(argv)
    r = bench(args.n, args.seed)
    print(f'stream fuzz: {r["phases"]} phases (seed {r["seed"]}) in {r["seconds"]:.2f} s: '
          f'{r["points"]} points sent, refusals {r["refusals"]}, {r["holds"]} holds; stream '
          f'violations {r["violations"]}, worst step {r["worst_speed"]:.4f} x speed_max·dt, '
          f'worst implied accel {r["worst_accel"]:.12f} x accel_max; clean tail: '
          f'{r["tail_points"]} points, ends {r["tail_state"]}')
    return 0 if not r['violations'] and r['tail_state'] == State.TRACKING.value else 1


if __name__ == '__main__':
    raise SystemExit(main())
