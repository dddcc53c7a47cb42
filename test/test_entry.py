"""Every executable answers --help (exit 0, a usage line) and refuses an unknown option."""

import subprocess

import pytest

from support.package_files import BIN, executables


@pytest.mark.parametrize('executable', executables())
def test_help(executable):
    result = subprocess.run([str(BIN / executable), '--help'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f'usage: {executable}')


@pytest.mark.parametrize('executable', executables())
def test_unknown_option_is_one_clear_error(executable):
    result = subprocess.run([str(BIN / executable), '--no-such-option'], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    assert f'{executable}: error:' in result.stderr


def test_ik_node_help_lists_every_parameter_with_its_default_and_range():
    """jerk_max among them, whose range is open above (.inf turns it off)."""
    from vcable_ros.params import LIMITS, NODE_SPECS
    result = subprocess.run([str(BIN / 'ik_node'), '--help'], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    listed = [line.split(' (default ')[0].strip() for line in result.stdout.splitlines()
              if ' (default ' in line]
    assert listed == list(NODE_SPECS['ik_node'])
    assert (f'  jerk_max (default inf; 0.001 .. inf): {LIMITS["jerk_max"].description}'
            in result.stdout)
