"""package.xml declares what the installed package needs, and setup.py installs only it.

Every import in vcable_ros/ and launch/ (read with ast, imports inside functions too) maps
to a rosdep key that package.xml must list as an exec_depend; every exec_depend is imported
somewhere or named in NOT_IMPORTED with the reason.  Keys are those of rosdistro
(rosdep/python.yaml for the Python libraries; a ROS package's key is its name).
"""

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = (ROOT / 'vcable_ros', ROOT / 'launch')

# Python libraries: import name -> rosdep key.
PYTHON_KEYS = {
    'numpy': 'python3-numpy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'rosbags': 'python3-rosbags-pip',   # pip-only in rosdistro: see the README
    # rosdistro has no key for `mcap` alone; `mcap-ros2-support` (pip-only, rosdep/python.yaml)
    # installs it as its dependency.
    'mcap': 'mcap-ros2-support',
}
# ROS 2 Jazzy packages: the import name is the package name and its rosdep key.
ROS_PACKAGES = {
    'rclpy', 'builtin_interfaces', 'rcl_interfaces', 'std_msgs', 'geometry_msgs',
    'trajectory_msgs', 'sensor_msgs', 'std_srvs', 'diagnostic_msgs', 'visualization_msgs',
    'ament_index_python', 'launch', 'launch_ros',
}
NOT_IMPORTED = {'ros2launch': 'the `ros2 launch` command of the README'}


def imported_modules():
    """{top-level module: first file importing it} over vcable_ros/ and launch/."""
    found = {}
    for source in SOURCES:
        for path in sorted(source.rglob('*.py')):
            for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    found.setdefault(name.split('.')[0], path.relative_to(ROOT))
    return found


def rosdep_keys():
    """{rosdep key: a file that needs it}; fails on an import with no known key."""
    keys = {}
    for module, where in imported_modules().items():
        if module in sys.stdlib_module_names or module == 'vcable_ros':
            continue
        if module in PYTHON_KEYS:
            keys.setdefault(PYTHON_KEYS[module], where)
        elif module in ROS_PACKAGES:
            keys.setdefault(module, where)
        else:
            pytest.fail(f'{where} imports {module!r}: give it its rosdep key in '
                        f'test_package_xml.py and an exec_depend in package.xml')
    return keys


def exec_depends():
    root = ET.parse(ROOT / 'package.xml').getroot()
    return [element.text.strip() for element in root.iter('exec_depend')]


def test_the_import_scan_sees_imports_inside_functions():
    # bag/ imports rosbags, mcap and matplotlib only where used: they must still be found.
    modules = imported_modules()
    assert {'rosbags', 'mcap', 'matplotlib', 'launch_ros', 'rclpy'} <= set(modules)


def test_every_import_is_an_exec_depend():
    declared = set(exec_depends())
    missing = {key: str(where) for key, where in rosdep_keys().items() if key not in declared}
    assert not missing, f'package.xml lacks exec_depends: {missing}'


def test_every_exec_depend_is_needed_once():
    declared = exec_depends()
    assert len(declared) == len(set(declared))
    unused = set(declared) - set(rosdep_keys()) - set(NOT_IMPORTED)
    assert not unused, f'package.xml declares what nothing imports: {unused}'


def test_setup_installs_only_the_vcable_ros_packages():
    """find_packages as setup.py calls it: bags/ and benchmarks/ have an __init__.py but
    are the repository's, not an install's."""
    from setuptools import find_packages

    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', None) == 'find_packages')
    packages = find_packages(str(ROOT), **{k.arg: ast.literal_eval(k.value)
                                           for k in call.keywords})
    assert 'vcable_ros' in packages and 'vcable_ros.nodes' in packages
    assert all(p == 'vcable_ros' or p.startswith('vcable_ros.') for p in packages), packages
    on_disk = {str(p.parent.relative_to(ROOT)).replace('/', '.')
               for p in (ROOT / 'vcable_ros').rglob('__init__.py')}
    assert set(packages) == on_disk
