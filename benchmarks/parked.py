"""Parked starts (issue 18): the graph started with the winches parked at a pose 2 rad
from the trajectory's start, over and over, each run recorded and validated.

`python -m benchmarks.parked [RUNS]` starts, RUNS times, the graph of bags/record_all
(vcable_record, ik_node, markers_node, two winch_sim_node, then trajectory_node, each
its own process) with bags/default.yaml, the winch_sim initial lengths at the pose of
phase 2 and a short cycle (PERIOD s, ramp RAMP s); each run's bag goes through
vcable_validate's checks (on_curve among them: every setpoint a pose).  A run completes
when trajectory_node logs "motion complete" and the bag validates OK.
"""

import argparse
import tempfile
import time
from pathlib import Path

import yaml

from bags import record_all

PARKED_PHASE = 2.0       # rad from the start phase (0)
PERIOD, RAMP = 10.0, 2.0  # s: one short cycle per run (within the default limits)


def parked_params(path):
    """bags/default.yaml with the winches parked at the pose of PARKED_PHASE and one short
    cycle."""
    from vcable_ros import params
    from vcable_ros.kinematics import CableModel

    source = record_all.HERE / record_all.BAGS['default'][0]
    document = yaml.safe_load(source.read_text(encoding='utf-8'))
    geometry = params.geometry_from(params.load_params_file(source, 'ik_node'))
    lengths = CableModel(geometry).sample(PARKED_PHASE, 0.0, 0.0)[0:2]
    for i, length in enumerate(lengths, start=1):
        document.setdefault(f'/vcable/winch_sim_{i}', {'ros__parameters': {}})[
            'ros__parameters']['initial_length'] = float(length)
    document['/vcable/trajectory_node']['ros__parameters'].update(
        cycles=1, period=PERIOD, ramp_time=RAMP)
    path.write_text(yaml.safe_dump(document), encoding='utf-8')
    return path, tuple(float(x) for x in lengths)


def one_run(directory, params_path, parked):
    """Record and validate one parked start: its figures."""
    from vcable_ros.bag.config import load_config
    from vcable_ros.bag.reader import read_bag
    from vcable_ros.bag.validator import validate
    from vcable_ros.contract import CABLE_SETPOINTS

    bag_path, log_path = directory / 'bag', directory / 'graph.log'
    started = time.perf_counter()
    try:
        record_all.record_graph(params_path, bag_path, log_path)
    except RuntimeError as error:
        return {'complete': False, 'error': str(error), 'seconds': time.perf_counter() - started}
    bag = read_bag(bag_path)
    report, summary = validate(bag, load_config(bag))
    setpoints = bag.trajectories[CABLE_SETPOINTS]
    first = tuple(float(x) for x in setpoints.positions[0])
    on_curve = report.rows.get(('on_curve', CABLE_SETPOINTS), [0, 0, None])
    return {'complete': report.violations == 0, 'violations': report.violations,
            'first_at_parked': max(abs(a - b) for a, b in zip(first, parked)),
            'setpoints': len(setpoints.stamp_ns), 'on_curve_checked': on_curve[0],
            'on_curve_off': on_curve[1], 'stops': summary['stops'],
            'approaches': summary['approaches'], 'refused': summary['refused'],
            'seconds': time.perf_counter() - started}


def bench_parked(runs, log=print):
    """`runs` parked starts: the list of each run's figures."""
    results = []
    with tempfile.TemporaryDirectory(prefix='vcable_parked_') as tmp:
        params_path, parked = parked_params(Path(tmp) / 'parked.yaml')
        for k in range(runs):
            directory = Path(tmp) / f'run{k}'
            directory.mkdir()
            results.append(one_run(directory, params_path, parked))
            r = results[-1]
            log(f'parked start {k + 1}/{runs}: ' + (
                f'{r["setpoints"]} setpoints, {r["violations"]} violations, '
                f'{r["on_curve_off"]} off the curve' if 'setpoints' in r else r['error']))
    return results


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m benchmarks.parked', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('runs', nargs='?', type=int, default=20, help='starts (20)')
    args = parser.parse_args(argv)
    record_all._use_private_domain()
    results = bench_parked(args.runs)
    complete = sum(r['complete'] for r in results)
    print(f'parked starts: {complete} of {len(results)} complete and valid')
    return 0 if complete == len(results) else 1


if __name__ == '__main__':
    raise SystemExit(main())
