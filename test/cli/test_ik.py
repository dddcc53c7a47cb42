"""vcable_ik, the installed console script, against an independent implementation
of model.md (test/support/reference_model.py shares no code with vcable_ros)."""

import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support import reference_model as ref
from support.package_files import ROOT

HEADER = 't,phase,l1,l2,l1_dot,l2_dot,l1_ddot,l2_ddot'


def script():
    for folder in (Path(sys.executable).parent, ROOT / '.venv' / 'bin'):
        if (folder / 'vcable_ik').exists():
            return str(folder / 'vcable_ik')
    pytest.fail('the vcable_ik console script is not installed next to the interpreter')


def run(*args):
    return subprocess.run([script(), *args], capture_output=True, text=True, timeout=60,
                          cwd=ROOT)


def expected_table(preset, orientation, profile, samples, period=20.0, ramp=2.0):
    """model.md, straight: one cycle (plus the ramp for smooth), N evenly spaced rows."""
    if profile == 'constant':
        t = np.linspace(0.0, period, samples)
        rate = 2 * math.pi / period
        alpha, alpha_dot, alpha_ddot = rate * t, np.full_like(t, rate), np.zeros_like(t)
    else:
        t = np.linspace(0.0, period + ramp, samples)
        alpha, alpha_dot, alpha_ddot = ref.smooth_profile(t, period, ramp)
    lengths, speeds, accels = ref.cables(alpha, alpha_dot, alpha_ddot,
                                         orientation=orientation, **ref.PRESET_POINTS[preset])
    return np.column_stack((t, alpha, lengths, speeds, accels))


def parse(stdout):
    lines = stdout.splitlines()
    assert lines[0] == HEADER
    return np.loadtxt(io.StringIO('\n'.join(lines[1:])), delimiter=',', ndmin=2)


@pytest.mark.parametrize('profile', ['constant', 'smooth'])
@pytest.mark.parametrize('orientation', ['tangent', 'rod'])
@pytest.mark.parametrize('preset', ['paper_text', 'paper_eq20'])
def test_agrees_with_an_independent_implementation(preset, orientation, profile):
    result = run('--samples', '2001', '--preset', preset, '--orientation', orientation,
                 '--profile', profile)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    table = parse(result.stdout)
    assert table.shape == (2001, 8)
    expected = expected_table(preset, orientation, profile, 2001)
    error = np.max(np.abs(table - expected), axis=0)
    assert np.all(error < 1e-9), dict(zip(HEADER.split(','), error))


def test_defaults_and_params_file_give_the_same_table():
    """No options = the defaults = config/vcable.yaml: the smooth profile, paper_text, tangent."""
    plain = run('--samples', '101')
    from_file = run('--samples', '101', '--params-file', 'config/vcable.yaml')
    assert plain.returncode == from_file.returncode == 0
    assert plain.stdout == from_file.stdout
    np.testing.assert_allclose(parse(plain.stdout),
                               expected_table('paper_text', 'tangent', 'smooth', 101),
                               rtol=0, atol=1e-9)


def test_period_option():
    result = run('--samples', '11', '--period', '5', '--profile', 'constant')
    assert result.returncode == 0, result.stderr
    np.testing.assert_allclose(parse(result.stdout),
                               expected_table('paper_text', 'tangent', 'constant', 11, 5.0),
                               rtol=0, atol=1e-9)


def test_endpoints_and_row_count():
    table = parse(run('--samples', '2', '--profile', 'constant').stdout)
    assert table.shape == (2, 8)
    assert table[0, 0] == 0.0 and table[-1, 0] == 20.0
    assert table[-1, 1] == pytest.approx(2 * math.pi, abs=1e-15)
    np.testing.assert_allclose(table[0, 2:4], table[-1, 2:4], atol=1e-15)   # closed cycle


@pytest.mark.parametrize('args, words', [
    (('--samples', '1'), ('--samples',)),
    (('--samples', 'many'), ('--samples',)),
    (('--period', '-1'), ('period',)),
    (('--period', '0'), ('period',)),
    (('--preset', 'bogus'), ('--preset', 'bogus')),
    (('--orientation', 'sideways'), ('--orientation',)),
    (('--profile', 'jerky'), ('--profile',)),
    (('--params-file', 'missing.yaml'), ('missing.yaml',)),
    (('--bogus',), ('--bogus',)),
])
def test_bad_options_exit_2_with_one_error_line(args, words):
    result = run(*args)
    assert result.returncode == 2
    assert result.stdout == ''
    assert 'Traceback' not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith('vcable_ik: error:')]
    assert len(errors) == 1, result.stderr
    assert all(w in errors[0] for w in words), errors[0]


def test_bad_params_file_exits_2(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/vcable/ik_node:\n  ros__parameters:\n    m: -1.0\n', encoding='utf-8')
    result = run('--params-file', str(bad))
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith('vcable_ik: error:')]
    assert len(errors) == 1 and ' m ' in errors[0] + ' ', result.stderr


def test_a_reader_that_stops_early_is_not_an_error():
    """`vcable_ik | head -2`: no traceback when the pipe closes."""
    proc = subprocess.Popen([script(), '--samples', '200001'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT)
    assert proc.stdout.readline().decode().strip() == HEADER
    proc.stdout.close()
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0
    assert 'Traceback' not in stderr and 'BrokenPipe' not in stderr, stderr


# -- --tensions (issue 13, interfaces.md "Tensions from the command line") -------------

TENSION_HEADER = HEADER + ',t1,t2,feasible'


def parse_tensions(stdout):
    lines = stdout.splitlines()
    assert lines[0] == TENSION_HEADER
    return np.genfromtxt(io.StringIO('\n'.join(lines[1:])), delimiter=',', ndmin=2)


def reference_force(alpha, alpha_dot, alpha_ddot, mass, inertia, gravity, orientation):
    """J (N, 2) and F = −(M α̈ + ½ M' α̇² − mass g·p') from model.md, with the reference
    model's pose and cable speeds (no vcable_ros code)."""
    _, dp, ddp, _, dgamma, ddgamma = ref.pose(alpha, orientation=orientation)
    M = mass * np.sum(dp * dp, -1) + inertia * dgamma**2
    dM = 2 * mass * np.sum(dp * ddp, -1) + 2 * inertia * dgamma * ddgamma
    F = -(M * alpha_ddot + 0.5 * dM * alpha_dot**2 - mass * dp @ np.asarray(gravity))
    _, J, _ = ref.cables(alpha, 1.0, 0.0, orientation=orientation, **ref.PAPER_TEXT)
    return J, F


@pytest.mark.parametrize('orientation', ['tangent', 'rod'])
@pytest.mark.parametrize('options, mass, inertia, gravity, lo, hi', [
    ((), 1.0, 0.02, (0.0, 0.0), 1.0, 100.0),
    (('--mass', '2.5', '--inertia', '0.1', '--gravity=0.5,-9.81', '--tension-min', '0.5',
      '--tension-max', '30'), 2.5, 0.1, (0.5, -9.81), 0.5, 30.0),
])
def test_tensions_satisfy_the_reference_constraint(orientation, options, mass, inertia,
                                                   gravity, lo, hi):
    result = run('--tensions', '--samples', '2001', '--orientation', orientation, *options)
    assert result.returncode == 0, result.stderr
    table = parse_tensions(result.stdout)
    assert table.shape == (2001, 11)
    np.testing.assert_allclose(table[:, :8],
                               expected_table('paper_text', orientation, 'smooth', 2001),
                               rtol=0, atol=1e-9)
    t = table[:, 0]
    alpha, alpha_dot, alpha_ddot = ref.smooth_profile(t, 20.0, 2.0)
    J, F = reference_force(alpha, alpha_dot, alpha_ddot, mass, inertia, gravity, orientation)
    tau, feasible = table[:, 8:10], table[:, 10]
    F_min = np.sum(np.minimum(lo * J, hi * J), -1)
    F_max = np.sum(np.maximum(lo * J, hi * J), -1)
    inside = (F_min <= F) & (F <= F_max)
    assert set(np.unique(feasible)) <= {0.0, 1.0}
    clear = np.minimum(np.abs(F - F_min), np.abs(F_max - F)) > 1e-9 * hi
    np.testing.assert_array_equal(feasible[clear] == 1, inside[clear])
    ok = feasible == 1
    assert 0 < ok.mean() < 1
    assert np.all(np.isnan(tau[~ok]))
    scale = hi * np.abs(J).sum(-1)
    assert np.all(np.abs(np.sum(tau * J, -1) - F)[ok] <= 1e-9 * scale[ok])
    assert np.all(tau[ok] >= lo * (1 - 1e-9)) and np.all(tau[ok] <= hi * (1 + 1e-9))


@pytest.mark.parametrize('gravity', ['0,0', '0,-9.81'])
def test_tensions_near_the_check_values(gravity):
    """model.md's check table (constant rate 2π/20): infeasible at α = 0.7, feasible at
    α = 2.0, with and without gravity; the rows there agree with the core."""
    from vcable_ros.dynamics import Dynamics, TensionModel
    from vcable_ros.kinematics import Geometry
    result = run('--tensions', '--profile', 'constant', '--samples', '20001',
                 f'--gravity={gravity}')
    assert result.returncode == 0, result.stderr
    table = parse_tensions(result.stdout)
    alpha = table[:, 1]
    g = tuple(float(v) for v in gravity.split(','))
    core = TensionModel(Geometry(), Dynamics(gravity=g)).batch(alpha, 2 * math.pi / 20, 0.0)
    np.testing.assert_allclose(table[:, 8], core.tension1, rtol=1e-12, equal_nan=True)
    np.testing.assert_allclose(table[:, 9], core.tension2, rtol=1e-12, equal_nan=True)
    np.testing.assert_array_equal(table[:, 10] == 1, core.feasible)
    assert np.all(table[np.abs(alpha - 0.7) < 0.01, 10] == 0)
    assert np.all(table[np.abs(alpha - 2.0) < 0.01, 10] == 1)


def test_without_tensions_the_columns_are_unchanged():
    plain = parse(run('--samples', '101').stdout)
    with_tensions = parse_tensions(run('--samples', '101', '--tensions').stdout)
    np.testing.assert_array_equal(plain, with_tensions[:, :8])


@pytest.mark.parametrize('args, words', [
    (('--tensions', '--mass', '-1'), ('mass', '-1')),
    (('--tensions', '--tension-min', '5', '--tension-max', '2'), ('tension_min', 'tension_max')),
    (('--tensions', '--gravity=nan,0'), ('gravity', 'finite')),
    (('--tensions', '--gravity=1'), ('--gravity', 'GX,GY')),
    (('--tensions', '--inertia', 'heavy'), ('--inertia',)),
    (('--mass', '2'), ('--mass', '--tensions')),
])
def test_bad_tension_options_exit_2_with_one_error_line(args, words):
    test_bad_options_exit_2_with_one_error_line(args, words)
