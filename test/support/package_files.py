"""Where the package's files are, and what setup.py declares, read without running setup()."""

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]     # the repository
BIN = Path(sys.executable).parent              # the venv's console scripts


def executables():
    """The EXECUTABLES of setup.py: every console script of the package."""
    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, 'id', None) == 'EXECUTABLES'
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError('setup.py has no EXECUTABLES')
