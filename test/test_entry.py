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
