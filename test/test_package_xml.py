"""package.xml declares what the installed package needs, and setup.py installs only it.

Every import in vcable_ros/ and launch/ (read with ast, imports inside functions too) maps
to a rosdep key that package.xml must list as an exec_depend; every exec_depend is imported
somewhere or named in NOT_IMPORTED with the reason.  Every pytest plugin whose options
pytest.ini sets is a test_depend.  Keys are those of rosdistro (rosdep/python.yaml for the
Python libraries; a ROS package's key is its name).
"""

import ast
import configparser
import shlex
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
# pytest and its plugins: distribution -> rosdep key (rosdep/python.yaml).
PYTEST_KEYS = {
    'pytest': 'python3-pytest',
    'pytest-timeout': 'python3-pytest-timeout',
}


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


def depends(kind='exec_depend'):
    root = ET.parse(ROOT / 'package.xml').getroot()
    return [element.text.strip() for element in root.iter(kind)]


def exec_depends():
    return depends('exec_depend')


class Registrations:
    """Stands in for pytest's option parser: records the ini names and options that a
    plugin's pytest_addoption adds."""

    def __init__(self):
        self.names = set()

    def addini(self, name, *args, **kwargs):
        self.names.add(name)

    def addoption(self, *options, **attrs):
        self.names.update(options)

    _addoption = addoption

    def getgroup(self, *args, **kwargs):
        return self


def pytest_distributions(pytestconfig):
    """{ini name or option: the distribution whose plugin registers it}; pytest's own."""
    manager = pytestconfig.pluginmanager
    distribution = {id(plugin): dist.project_name
                    for plugin, dist in manager.list_plugin_distinfo()}
    owners = {}
    for hook in manager.hook.pytest_addoption.get_hookimpls():
        registrations = Registrations()
        hook.function(**{name: {'parser': registrations, 'pluginmanager': manager}[name]
                         for name in hook.argnames})
        owner = ('pytest' if hook.plugin.__name__.startswith('_pytest.')
                 else distribution.get(id(hook.plugin), hook.plugin.__name__))
        owners.update(dict.fromkeys(registrations.names, owner))
    return owners


def ini_settings():
    """The ini names pytest.ini sets and the options its addopts passes."""
    ini = configparser.ConfigParser()
    ini.read(ROOT / 'pytest.ini')
    options = [option.split('=')[0] for option in shlex.split(ini['pytest'].get('addopts', ''))
               if option.startswith('-')]
    return [*ini['pytest'], *options]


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


def test_every_pytest_plugin_the_suite_relies_on_is_a_test_depend(pytestconfig):
    owners = pytest_distributions(pytestconfig)
    # The scan attributes what it must: pytest's own settings and the timeout plugin's.
    assert owners['testpaths'] == owners['--import-mode'] == 'pytest'
    assert owners['timeout'] == 'pytest-timeout'
    declared = set(depends('test_depend'))
    for setting in ini_settings():
        if setting not in owners:
            # pytest's Config registers a few itself (addopts, minversion, ...), in no hook.
            pytestconfig.getini(setting)   # raises for a name nothing registers
            owners[setting] = 'pytest'
        key = PYTEST_KEYS.get(owners[setting])
        assert key, f'pytest.ini sets {setting!r} of {owners[setting]}: give it its rosdep ' \
            'key in PYTEST_KEYS'
        assert key in declared, f'pytest.ini sets {setting!r}: package.xml lacks ' \
            f'<test_depend>{key}</test_depend>'


def test_the_license_package_xml_names_is_the_one_installed():
    root = ET.parse(ROOT / 'package.xml').getroot()
    assert [element.text for element in root.iter('license')] == ['Apache-2.0']
    text = (ROOT / 'LICENSE').read_text(encoding='utf-8')
    assert text.split()[:4] == ['Apache', 'License', 'Version', '2.0,']
    assert 'TERMS AND CONDITIONS FOR USE, REPRODUCTION, AND DISTRIBUTION' in text
    assert 'END OF TERMS AND CONDITIONS' in text
    # setup.py installs it beside package.xml (test_layout.py checks the install).
    tree = ast.parse((ROOT / 'setup.py').read_text(encoding='utf-8'))
    assert any(isinstance(n, ast.Constant) and n.value == 'LICENSE' for n in ast.walk(tree))
