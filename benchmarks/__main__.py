"""python -m benchmarks [--quick] [--only SECTION,...] [--out docs/benchmarks.md] [--domain N]"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from . import ROOT
from .report import SECTIONS

DEFAULT_DOMAIN = 73


def plan(quick):
    if quick:
        # Each path once, not figures: two runs (both orders of the latency loop), one
        # graph rate (the bench line's 1 kHz), short bags, and an offline "hour" past one
        # --max-bag-duration split fitted from two short runs.
        return dict(runs=2, sizes=[10**3, 10**4], loop_n=2000, min_time=0.01, ticks=5000,
                    latency={250: 0.3, 1000: 0.3}, ladder=[1000, 2000], ladder_seconds=0.5,
                    mobility_calls=5, engine_calls=2, graph={1000: 1.5},
                    bags={'1 min': 2.0, '10 min': 4.0}, bag_runs=1, read_runs=1,
                    recorder_rates=[1000], recorder_seconds=1.0, kill_seconds=1.5,
                    recorder_runs=1, stream_fuzz=2000, long_durations=[10, 20],
                    long_hour=120, parked_runs=0, table_runs=1)
    return dict(runs=5, sizes=[10**3, 10**4, 10**5, 10**6, 10**7], loop_n=20000, min_time=0.3,
                ticks=200000, latency={250: 3.0, 1000: 3.0},
                ladder=[1000, 1500, 2000, 2500, 3000, 3500, 4000, 5000, 6000, 7000, 8000, 10000,
                        12000],
                ladder_seconds=6.0, mobility_calls=25, engine_calls=20,
                graph={100: 10.0, 1000: 10.0},
                bags={'1 min': 60.0, '10 min': 600.0}, bag_runs=5, read_runs=3,
                recorder_rates=[1000, 2000, 3000, 4000, 6000, 8000], recorder_seconds=10.0,
                kill_seconds=3.0, recorder_runs=3, stream_fuzz=10**5,
                long_durations=[120, 240, 480], long_hour=3600, parked_runs=20, table_runs=15)


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m benchmarks', description=__doc__)
    parser.add_argument('--quick', action='store_true', help='tiny sizes (a smoke run, < 20 s)')
    parser.add_argument('--only', type=sections, default=None, metavar='SECTION,...',
                        help='run only these sections (of: ' + ', '.join(SECTIONS) + ') and '
                             'merge them into the report a full run wrote (their summary '
                             'rows, tables and bench-line fields)')
    parser.add_argument('--out', default=None,
                        help='report path (default docs/benchmarks.md; --quick: none)')
    parser.add_argument('--domain', type=int,
                        default=int(os.environ.get('BENCH_ROS_DOMAIN_ID', DEFAULT_DOMAIN)),
                        help=f'private ROS_DOMAIN_ID for every DDS process (default '
                             f'{DEFAULT_DOMAIN}, or $BENCH_ROS_DOMAIN_ID)')
    args = parser.parse_args(argv)
    # Before rclpy is imported anywhere: loopback only, a private domain.
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_DOMAIN_ID'] = str(args.domain)

    from . import (
        bagbench,
        core,
        long_recording,
        mobility,
        parked,
        pipeline,
        recorder,
        report,
        stream,
        tables,
    )

    p = plan(args.quick)
    only = args.only or SECTIONS
    out = Path(args.out) if args.out else ROOT / 'docs' / 'benchmarks.md'
    page = None
    if args.only and (not args.quick or args.out):
        try:
            page = out.read_text(encoding='utf-8')
            report.check_mergeable(page)      # before the runs, not after
        except (OSError, ValueError) as error:
            parser.error(f'--only merges into {out}, a report a full run wrote: {error}')
    started = time.perf_counter()
    results = {'plan': p, 'quick': args.quick, 'machine': report.machine(),
               'load_before': os.getloadavg()}

    def log(text):
        print(f'[bench {time.perf_counter() - started:6.1f} s] {text}', file=sys.stderr,
              flush=True)

    env = pipeline.bench_env(args.domain)
    runners = {
        'batch': ('1. batch IK', lambda: core.bench_batch(p['sizes'], p['runs'], p['loop_n'],
                                                          p['min_time'])),
        'tick': ('2. per-sample tick', lambda: core.bench_tick(p['runs'], p['ticks'])),
        'engine': ('4. mobility engine', lambda: mobility.bench_engine(p['runs'],
                                                                      p['engine_calls'])),
        'pipeline': (f'3/4/6. DDS pipeline (domain {args.domain})',
                     lambda: pipeline.bench_pipeline(env, p['runs'], p['latency'], p['ladder'],
                                                     p['ladder_seconds'], p['mobility_calls'],
                                                     p['graph'], log)),
        'bag': ('5. bag validation', lambda: bag_section(bagbench, p, env, log)),
        'recorder': ('8. recorder', lambda: recorder.bench_recorder(
            env, p['recorder_rates'], p['recorder_seconds'], p['kill_seconds'],
            p['recorder_runs'], log)),
        'stream': ('9. setpoint stream fuzz', lambda: stream.bench(p['stream_fuzz'])),
        'long_recording': ('10. an hour-long recording, offline',
                           lambda: long_recording.bench_long(p['long_durations'],
                                                             p['long_hour'], log)),
        'parked': ('11. parked starts over the graph', lambda: parked.bench_parked(
            p['parked_runs'], log)),
        'tables': ('12. the phase-plane tables', lambda: tables.bench_tables(p['table_runs'])),
    }
    for name, (title, run) in runners.items():
        if name in only:
            log(title)
            results[name] = run()
    results['load_after'] = os.getloadavg()
    results['elapsed_s'] = time.perf_counter() - started
    results['notes'] = report.NOTES
    if page is not None:
        command = f'python -m benchmarks --only {",".join(args.only)}'
        text = report.merge(page, results, command)
        line = next(x for x in text.splitlines() if x.startswith('bench: '))
    else:
        line = report.bench_line(results)
        text = None if args.only else report.markdown(results, line)
    if text is not None and (not args.quick or args.out):
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding='utf-8')
        log(f'wrote {out}')
    print(line, flush=True)
    return 0


def sections(text):
    """--only's value: section names, each one of SECTIONS."""
    names = [name.strip() for name in text.split(',') if name.strip()]
    unknown = [name for name in names if name not in SECTIONS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f'unknown section(s) {", ".join(unknown) or "(none)"}; '
                                         f'sections: {", ".join(SECTIONS)}')
    return names


def bag_section(bagbench, p, env, log):
    from .stats import Runs

    out = {'bags': {}, 'validator': bagbench.validator_available()}
    with tempfile.TemporaryDirectory(prefix='vcable_bench_') as tmp:
        for label, seconds in p['bags'].items():
            path = Path(tmp) / label.replace(' ', '')
            start = time.perf_counter()
            count = bagbench.write_bag(path, seconds)
            entry = {'seconds_of_run': seconds, 'messages': count,
                     'write_s': time.perf_counter() - start,
                     'bytes': sum(f.stat().st_size for f in path.rglob('*') if f.is_file())}
            log(f'bag {label}: {count} messages written in {entry["write_s"]:.1f} s')
            first = label == next(iter(p['bags']))
            if first:
                reads = [bagbench.run_measure(path, 'read', env) for _ in range(p['read_runs'])]
                entry['read'] = reads
                entry['read_rate'] = Runs(r['messages'] / r['seconds'] for r in reads
                                          if 'error' not in r)
            if out['validator'][0]:
                runs = [bagbench.run_measure(path, 'validate', env)
                        for _ in range(p['bag_runs'] if first else 1)]
                entry['validate'] = runs
                good = [r for r in runs if 'error' not in r]
                entry['validate_rate'] = Runs(count / r['seconds'] for r in good)
                entry['validate_maxrss'] = Runs(r['maxrss_kib'] for r in good)
                if good:
                    log(f'bag {label}: validated at {entry["validate_rate"].median:.0f} msg/s')
                else:
                    log(f'bag {label}: validator failed: {runs[0].get("error")}')
            out['bags'][label] = entry
    return out


if __name__ == '__main__':
    sys.exit(main())
