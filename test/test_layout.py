"""The `ros2 run` layout: colcon builds the package in a fresh workspace, the ament
index finds it, and every console script is an executable in <prefix>/lib/vcable_ros."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from support.package_files import ROOT, executables

SOURCES = ('package.xml', 'LICENSE', 'setup.py', 'setup.cfg', 'resource', 'vcable_ros', 'config',
           'launch')


@pytest.fixture(scope='module')
def install_prefix(tmp_path_factory):
    ws = tmp_path_factory.mktemp('ws')
    package = ws / 'src' / 'vcable_ros'
    package.mkdir(parents=True)
    for name in SOURCES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, package / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
        elif source.exists():
            shutil.copy2(source, package / name)
    (package / 'launch').mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items()
           if k not in ('AMENT_PREFIX_PATH', 'COLCON_PREFIX_PATH', 'PYTHONPATH')}
    result = subprocess.run(
        [sys.executable, '-m', 'colcon', '--log-base', str(ws / 'log'), 'build',
         '--base-paths', str(ws / 'src'), '--install-base', str(ws / 'install'),
         '--build-base', str(ws / 'build'), '--event-handlers', 'console_direct-'],
        cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return ws / 'install'


def test_ament_index_finds_the_package_and_every_console_script(install_prefix, monkeypatch):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    monkeypatch.setenv('AMENT_PREFIX_PATH', str(install_prefix / 'vcable_ros'))
    prefix = Path(get_package_prefix('vcable_ros'))
    assert prefix == install_prefix / 'vcable_ros'
    share = Path(get_package_share_directory('vcable_ros'))
    assert (share / 'package.xml').is_file()
    assert (share / 'LICENSE').read_bytes() == (ROOT / 'LICENSE').read_bytes()
    assert (share / 'config' / 'vcable.yaml').is_file()
    scripts = executables()
    assert 'vcable_ik' in scripts and 'vcable_tension_map' in scripts and len(scripts) == 13
    for name in scripts:
        exe = prefix / 'lib' / 'vcable_ros' / name
        assert exe.is_file(), f'{exe} missing'
        assert os.access(exe, os.X_OK), f'{exe} not executable'


def test_an_installed_script_runs_from_the_install(install_prefix):
    """What `ros2 run vcable_ros vcable_ik` does once the workspace is sourced."""
    prefix = install_prefix / 'vcable_ros'
    site = next(prefix.glob('lib/python3*/site-packages'))
    env = {**os.environ, 'PYTHONPATH': str(site), 'AMENT_PREFIX_PATH': str(prefix)}
    result = subprocess.run([str(prefix / 'lib' / 'vcable_ros' / 'vcable_ik'), '--samples', '3'],
                            env=env, capture_output=True, text=True, timeout=60,
                            cwd=install_prefix)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[0] == 't,phase,l1,l2,l1_dot,l2_dot,l1_ddot,l2_ddot'
    # It ran the copy in the install, not the source tree.
    check = subprocess.run([sys.executable, '-c', 'import vcable_ros; print(vcable_ros.__file__)'],
                           env=env, capture_output=True, text=True, cwd=install_prefix)
    assert check.stdout.strip().startswith(str(site))
