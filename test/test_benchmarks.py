"""`python -m benchmarks --quick` runs end to end and ends with the bench line in its format.

A smoke run only: benchmarks are not tests, and nothing here looks at a timing."""

import os
import re
import subprocess
import sys

from support.package_files import ROOT

LINE = re.compile(r'bench: batch_msps=\S+ loop_ratio=\S+ tick_us=\S+ relay_ratio_p50=\S+ '
                  r'relay_ratio_p50_250=\S+ cpu_ratio=\S+ p99_us=\S+ loss_1khz=-?\d+ '
                  r'max_rate_hz=\S+ relay_max_rate_hz=\S+ graph_cpu_1khz=\S+ mobility_ms=\S+ '
                  r'validate_kmsgs=\S+')


def test_quick_bench_prints_the_bench_line(tmp_path):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    # ~50 s on a busy 2-core machine; the timeout only catches a hang, not a slow machine.
    done = subprocess.run(
        [sys.executable, '-m', 'benchmarks', '--quick', '--out', str(tmp_path / 'bench.md'),
         '--domain', env['ROS_DOMAIN_ID']],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    last = done.stdout.strip().splitlines()[-1]
    assert LINE.fullmatch(last), last
    assert (tmp_path / 'bench.md').read_text(encoding='utf-8').startswith('# Benchmarks')


def test_parked_starts_park_the_winches_at_the_pose_two_radians_from_the_start(tmp_path):
    """benchmarks.parked's graph (make bench, section 11; not run by --quick): the winch
    simulators start at the lengths of phase 2 (the trajectory's start is phase 0), and the
    params file reads back through rcl's rules as the nodes would take it."""
    from benchmarks.parked import PARKED_PHASE, parked_params
    from vcable_ros import params
    from vcable_ros.kinematics import CableModel

    path, lengths = parked_params(tmp_path / 'parked.yaml')
    ik = params.load_params_file(path, 'ik_node')
    model = CableModel(params.geometry_from({**params.defaults('ik_node'), **ik}))
    assert lengths == tuple(model.sample(PARKED_PHASE, 0.0, 0.0)[0:2])
    for i, length in enumerate(lengths, start=1):
        assert params.load_params_file(path, 'winch_sim_node', f'winch_sim_{i}')[
            'initial_length'] == length
    trajectory = params.load_params_file(path, 'trajectory_node')
    assert trajectory['cycles'] == 1 and trajectory.get('start_phase', 0.0) == 0.0


def test_a_partial_run_replaces_its_sections_and_keeps_the_others():
    """--only's merge into docs/benchmarks.md (a page a full run wrote, tagged): the tables
    section's rows and block come from the new results, every other row and block and the
    bench line stay as they were, and the head names the partial run."""
    from benchmarks import report
    from benchmarks.stats import Runs

    page = (ROOT / 'docs' / 'benchmarks.md').read_text(encoding='utf-8')
    rows = {('paper_text', 'tangent'): {'stream_ms': Runs([30.5, 30.0, 31.0]),
                                        'tables_ms': Runs([12.5, 12.0, 13.0]),
                                        'jerk_ms': Runs([61.0])},
            ('paper_eq20', 'rod'): {'stream_ms': Runs([70.0]), 'tables_ms': Runs([20.0]),
                                    'jerk_ms': Runs([80.0])}}
    results = {'tables': {'rows': rows, 'grid': 2048, 'period': 0.01, 'jerk_max': 5.0,
                          'runs': 3},
               'plan': {}, 'machine': {'commit': 'abc1234'}, 'load_before': (1.0, 1.0, 1.0),
               'load_after': (2.0, 2.0, 2.0), 'elapsed_s': 3.0, 'notes': report.NOTES}
    merged = report.merge(page, results, 'python -m benchmarks --only tables')
    old, new = page.splitlines(), merged.splitlines()
    tagged = [line for line in new if '<!-- tables -->' in line]
    assert len(tagged) == 3 and '| 70.0 ms | ≤ 50 ms | **missed** |' in tagged[0]
    assert '| paper_text | tangent | 30.5 (30–31) ×3 | 12.5 (12–13) ×3 | 61 (61–61) ×1 |' in new
    # The head names this run first; an earlier run whose sections have all been re-run
    # since (this one's and the newer ones') is no longer named.
    runs = [line.split('`')[1].split()[-1] for line in new if line.startswith(report.ONLY_LINE)]
    assert runs[0] == 'tables' and 'commit abc1234' in next(
        line for line in new if line.startswith(report.ONLY_LINE))
    covered = set()
    for sections in runs:
        assert not set(sections.split(',')) <= covered, runs
        covered |= set(sections.split(','))
    # Everything of the other sections as it was, in the same order.

    def others(lines):
        start = lines.index('## Summary: targets')
        end = lines.index('## Findings and changes')
        block = []
        for line in lines[start:end]:
            if line == '<!-- bench: tables -->':
                block = [line]
            elif block and line.startswith('<!-- bench: '):
                block = []
            if not block and '<!-- tables -->' not in line:
                yield line
    assert list(others(new)) == list(others(old))
    assert [line for line in new if line.startswith('bench: ')] == \
        [line for line in old if line.startswith('bench: ')]
    # Merged again with the same results: nothing changes (the earlier line is replaced).
    assert report.merge(merged, results, 'python -m benchmarks --only tables') == merged
