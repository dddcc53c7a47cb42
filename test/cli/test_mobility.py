"""vcable_mobility as a user meets it: files, built-in mechanisms, JSON, errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from support.package_files import ROOT
from vcable_ros.cli.mobility import main

FOUR_BAR = str(ROOT / 'config' / 'mechanisms' / 'four_bar.yaml')


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_report_of_a_file(capsys):
    code, out, err = run(capsys, FOUR_BAR, '--json')
    report = json.loads(out)
    assert code == 0 and err == ''
    assert report['name'] == 'four_bar' and report['dof'] == 1 and report['motion'] == '1R'


def test_table_by_default(capsys):
    code, out, _ = run(capsys, FOUR_BAR)
    assert code == 0
    assert 'dof (M)              1' in out and 'G-K classic          -2' in out
    assert 'agrees with loop closure' in out


def test_table_says_when_the_platform_is_instantaneously_still(capsys):
    code, out, _ = run(capsys, str(ROOT / 'config' / 'mechanisms' / 'four_bar_toggle.yaml'))
    assert code == 0 and 'dof (M)              1   motion none' in out
    assert 'platform dof         0   (instantaneously still' in out
    assert 'warning              platform instantaneously still' in out
    code, out, _ = run(capsys, FOUR_BAR)
    assert 'instantaneously still' not in out


@pytest.mark.parametrize('name, bodies, joints', [('prrp', 4, 4), ('hybrid', 8, 10),
                                                  ('r_star', 6, 7)])
def test_built_in_mechanisms_at_a_phase(capsys, name, bodies, joints):
    code, out, _ = run(capsys, name, '--phase', '2.5', '--json')
    report = json.loads(out)
    assert code == 0 and report['phase'] == 2.5
    assert (report['dof'], report['bodies'], report['joints']) == (1, bodies, joints)


def test_built_in_geometry_from_a_params_file_and_preset(capsys):
    code, out, _ = run(capsys, 'hybrid', '--params-file', str(ROOT / 'config' / 'vcable.yaml'),
                       '--preset', 'paper_eq20', '--json')
    assert code == 0 and json.loads(out)['dof'] == 1


@pytest.mark.parametrize('content, message', [
    (None, 'cannot read'),
    ('joints: [\n', 'invalid YAML'),
    ('ground: g\nplatform: p\njoints:\n  - {type: X, from: g, to: p}\n', "'type' must be one of"),
    ('ground: g\nplatform: p\njoints:\n'
     '  - {type: R, from: g, to: p, point: [0, 0], axis: [0, 0, 1]}\n',
     "joints[0] (R): 'point' must be a list of 3"),
])
def test_bad_file_is_one_line_on_stderr_and_exit_2(capsys, tmp_path, content, message):
    path = tmp_path / 'bad.yaml'
    if content is not None:
        path.write_text(content)
    with pytest.raises(SystemExit) as done:
        main([str(path)])
    out, err = capsys.readouterr()
    assert done.value.code == 2 and out == ''
    assert err.startswith('vcable_mobility: error: ') and message in err
    assert err.count('\n') == 1 and 'Traceback' not in err


def test_the_console_script_runs_as_a_new_user_would(tmp_path):
    # Through the real entry point, from another directory.
    script = Path(sys.executable).parent / 'vcable_mobility'
    command = ([str(script)] if script.exists()
               else [sys.executable, '-m', 'vcable_ros.cli.mobility'])
    done = subprocess.run(command + [FOUR_BAR, '--json'], cwd=tmp_path, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and json.loads(done.stdout)['dof'] == 1
    done = subprocess.run(command + ['nowhere.yaml'], cwd=tmp_path, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2 and done.stderr.startswith('vcable_mobility: error:')


def test_a_reader_that_stops_early_is_not_an_error():
    """`vcable_mobility FILE --json | head -1`: no traceback when the pipe closes."""
    script = Path(sys.executable).parent / 'vcable_mobility'
    command = ([str(script)] if script.exists()
               else [sys.executable, '-m', 'vcable_ros.cli.mobility'])
    proc = subprocess.Popen(command + [str(ROOT / 'config/mechanisms/6sps.yaml'), '--json'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert proc.stdout.read(1) == b'{'
    proc.stdout.close()
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0
    assert 'Traceback' not in stderr and 'BrokenPipe' not in stderr, stderr
