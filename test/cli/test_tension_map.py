"""vcable_tension_map (issue 13): it draws the feasibility maps, finds the drive
singularities, and refuses bad input with one line and exit 2."""

import subprocess

import numpy as np
import pytest

from support.package_files import BIN, ROOT
from vcable_ros.cli.tension_map import singularities

EXE = str(BIN / 'vcable_tension_map')


def run(*args):
    return subprocess.run([EXE, *args], capture_output=True, text=True, timeout=120, cwd=ROOT)


def test_draws_a_png(tmp_path):
    output = tmp_path / 'map.png'
    result = run('-o', str(output), '--gravity=0,-9.81', '--periods', '2', '50')
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    data = output.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 50_000


def test_singularities_of_a_known_function():
    """sin 3α vanishes at kπ/3: on samples (0, π, 2π with 721 samples) and between them."""
    phases = np.linspace(0.0, 2 * np.pi, 721)
    # A linear interpolant's zero is within Δ²/8 · max|f''| / min|f'| of f's over the step:
    # |f''| ≤ 9, |f'| ≥ 3 cos 3Δ next to a zero of sin 3α.
    step = phases[1]
    error = step ** 2 / 8 * 9 / (3 * np.cos(3 * step))
    zeros = singularities(phases, np.sin(3 * phases))
    np.testing.assert_allclose(zeros, np.arange(7) * np.pi / 3, rtol=0, atol=error)
    zeros = singularities(phases, np.sin(3 * phases + 0.1))
    np.testing.assert_allclose(zeros, (np.arange(1, 7) * np.pi - 0.1) / 3, rtol=0, atol=error)


@pytest.mark.parametrize('args, words', [
    (('--periods', '5', '1'), ('--periods',)),
    (('--periods', '0', '1'), ('--periods',)),
    (('--mass', '-1'), ('mass',)),
    (('--gravity=nan,0',), ('gravity',)),
    (('--tension-min', '3', '--tension-max', '2'), ('tension_min', 'tension_max')),
    (('--params-file', 'missing.yaml'), ('missing.yaml',)),
])
def test_bad_input_is_one_error_line(tmp_path, args, words):
    result = run('-o', str(tmp_path / 'map.png'), *args)
    assert result.returncode == 2
    errors = [line for line in result.stderr.splitlines()
              if line.startswith('vcable_tension_map: error:')]
    assert len(errors) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert all(w in errors[0] for w in words), errors[0]
    assert not (tmp_path / 'map.png').exists()


def test_unwritable_output_is_one_error_line(tmp_path):
    result = run('-o', str(tmp_path / 'no' / 'such' / 'dir' / 'map.png'))
    assert result.returncode == 2 and 'Traceback' not in result.stderr, result.stderr
    assert 'cannot write' in result.stderr
