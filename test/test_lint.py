"""The tree passes `ruff check` with ruff.toml (pyflakes and pycodestyle at line length 99)."""

import subprocess
import sys

from support.package_files import ROOT


def test_ruff_check_is_clean():
    result = subprocess.run([sys.executable, '-m', 'ruff', 'check', str(ROOT)], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
