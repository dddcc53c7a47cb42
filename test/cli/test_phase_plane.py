"""vcable_phase_plane (issue 24): its JSON, its figure, and one clear error line (exit 2) for
bad input.  Run through its entry point (vcable_ros.entry), as the console script does, where
the test is about that process (its JSON, its figure, an error line from it); in this process
(main()) where it is about the logic behind it."""

import json
import math
import subprocess
import sys

import pytest

from support.package_files import ROOT
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.params import Limits
from vcable_ros.phase_plane import PhasePlane

PROG = 'vcable_phase_plane'


def run(*args):
    return subprocess.run(
        [sys.executable, '-c', f'import sys; sys.argv[0] = {PROG!r}; '
         f'from vcable_ros.entry import {PROG}; sys.exit({PROG}())', *args],
        capture_output=True, text=True, timeout=120, cwd=ROOT)


def run_here(capsys, *args):
    """main(args) in this process, as `run` gives it: its exit code and what it printed."""
    from vcable_ros.cli import phase_plane

    try:
        code = phase_plane.main(list(args))
    except SystemExit as exit:
        code = exit.code
    printed = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, printed.out, printed.err)


def figures(*args, capsys=None):
    result = run('--json', *args) if capsys is None else run_here(capsys, '--json', *args)
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr
    return json.loads(result.stdout)


def test_the_json_of_the_default_geometry():
    out = figures()
    assert set(out) >= {'preset', 'orientation', 'cycle_time', 'stop_rate_min', 'taut'}
    assert (out['preset'], out['orientation']) == ('paper_text', 'tangent')
    assert set(out['cycle_time']) == {'second_order', 'jerk_limited'}
    assert set(out['taut']) >= {'feasible', 'empty_at', 'scale_needed'}
    limits = Limits()
    plane = PhasePlane(CableModel(Geometry()), limits, limits.jerk_max, period=0.01)
    cycle = plane.optimal_cycle()
    assert out['cycle_time']['second_order'] == pytest.approx(cycle.duration, rel=1e-12)
    # No jerk limit by default (ik_node keeps none yet): the jerk-limited time is the
    # second-order one.
    assert out['cycle_time']['jerk_limited'] == pytest.approx(out['cycle_time']['second_order'],
                                                              rel=1e-12)
    assert out['stop_rate_min'] == pytest.approx(plane.stop_rate_min(), rel=1e-12)
    assert out['taut']['feasible'] is False and 1 < out['taut']['scale_needed'] < 100
    assert 'reason' not in out


def test_options_override_the_params_file(tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    preset: paper_eq20\n    accel_max: 2.0\n')
    out = figures('--params-file', str(params), '--orientation', 'rod', '--jerk-max', '50',
                  '--speed-max', '0.4', capsys=capsys)
    assert (out['preset'], out['orientation']) == ('paper_eq20', 'rod')
    limits = Limits(speed_max=0.4, accel_max=2.0)
    plane = PhasePlane(CableModel(Geometry.from_preset('paper_eq20', orientation='rod')),
                       limits, jerk_max=50.0)
    cycle = plane.optimal_cycle()
    assert out['cycle_time']['second_order'] == pytest.approx(cycle.duration, rel=1e-12)
    assert out['cycle_time']['jerk_limited'] > out['cycle_time']['second_order']
    # Rest at phase 0 is a double drive singularity of rod: no winch scale makes it taut.
    assert out['taut'] == {'feasible': False, 'empty_at': 0.0, 'scale_needed': None,
                           'reason': out['taut']['reason']}


def test_a_cycle_that_leaves_the_length_limits_has_no_time_and_a_reason(capsys):
    out = figures('--preset', 'paper_eq20', capsys=capsys)
    assert out['cycle_time'] == {'second_order': None, 'jerk_limited': None}
    assert 'length limits' in out['reason'] and 'rad' in out['reason']
    assert out['taut'] == {'feasible': False, 'empty_at': None, 'scale_needed': None}
    # The phases allowed still have their stop rate: the whole-cycle cap's 0.34 rad/s is gone.
    assert out['stop_rate_min'] > 3 * out['old_stop_rate']
    assert math.isclose(out['old_stop_rate'], 0.3415, abs_tol=5e-4)


def test_draws_a_png(tmp_path):
    output = tmp_path / 'plane.png'
    result = run('-o', str(output), '--jerk-max', '20', '--gravity=0,-9.81')
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr and 'taut: trying' in result.stderr
    data = output.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and 30_000 < len(data) < 300_000


@pytest.mark.parametrize('args, words', [
    ((), ('--json', '-o')),
    (('--json', '--jerk-max', '0'), ('--jerk-max',)),
    (('--json', '--jerk-max', 'fast'), ('--jerk-max',)),
    (('--json', '--speed-max', '0'), ('speed_max',)),
    (('--json', '--length-min', '2', '--length-max', '1'), ('length_min', 'length_max')),
    (('--json', '--cycles', '0'), ('--cycles',)),
    (('--json', '--gravity=nan,0'), ('gravity',)),
    (('--json', '--params-file', 'missing.yaml'), ('missing.yaml',)),
    (('--json', '--preset', 'nope'), ('--preset',)),
])
def test_bad_input_is_one_error_line(args, words, capsys):
    assert_one_error_line(run_here(capsys, *args), words)


def test_bad_input_to_the_console_script_is_one_error_line():
    assert_one_error_line(run('--json', '--jerk-max', '0'), ('--jerk-max',))


def assert_one_error_line(result, words):
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines() if line.startswith(f'{PROG}: error:')]
    assert len(errors) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert all(w in errors[0] for w in words), errors[0]
    assert result.stdout == ''


def test_unwritable_output_is_one_error_line(tmp_path, capsys):
    result = run_here(capsys, '-o', str(tmp_path / 'no' / 'such' / 'plane.png'))
    assert result.returncode == 2 and 'Traceback' not in result.stderr, result.stderr
    assert 'cannot write' in result.stderr
