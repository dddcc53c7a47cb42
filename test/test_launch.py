"""launch/vcable.launch.py: real console scripts and files, and its arguments.

`launch` is not installable here, so the file is read as Python source (every
`node('<executable>', ...)` call and every path it joins are checked) and run against
a stand-in for launch and launch_ros (support/launch_rules.py).
"""

import ast
import importlib.util
import re
from pathlib import Path

import pytest
import yaml
from rclpy.node import Node

from support import launch_rules
from support.package_files import ROOT, executables
from vcable_ros.contract import NAMESPACE

LAUNCH = ROOT / 'launch' / 'vcable.launch.py'


def launched_nodes():
    tree = ast.parse(LAUNCH.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Name) and n.func.id == 'node']
    return [tuple(ast.literal_eval(a) for a in call.args) for call in calls]


def test_every_launched_executable_is_a_console_script():
    nodes = launched_nodes()
    assert {n[0] for n in nodes} == {'ik_node', 'mobility_node', 'winch_sim_node',
                                     'markers_node', 'trajectory_node'}
    assert {n[0] for n in nodes} <= set(executables())


def test_every_node_name_has_its_section_in_the_params_file():
    params = yaml.safe_load((ROOT / 'config' / 'vcable.yaml').read_text())
    names = {f'/**/{n[1] if len(n) > 1 else n[0]}' for n in launched_nodes()}
    assert names <= set(params), names - set(params)


def test_every_file_the_launch_file_references_exists_and_is_installed():
    source = LAUNCH.read_text()
    joined = re.findall(r"os\.path\.join\(get_package_share_directory\(PACKAGE\), ([^)]*)\)",
                        source)
    assert joined, 'the launch file references no package file'
    setup = (ROOT / 'setup.py').read_text()
    for args in joined:
        relative = Path(*ast.literal_eval(f'({args},)'))
        assert (ROOT / relative).is_file(), relative
        # data_files installs config/*.yaml into share/vcable_ros/config.
        assert f"'{relative.parent.as_posix()}/*{relative.suffix}'" in setup, relative


def test_the_graph_nodes_of_the_params_reader_are_the_launched_ones():
    """params.GRAPH_NODES (the nodes an offline params file must reach one of): name ->
    schema, the executable each runs."""
    from vcable_ros.params import GRAPH_NODES
    assert GRAPH_NODES == {(n[1] if len(n) > 1 else n[0]): n[0] for n in launched_nodes()}


# ---- The launch arguments, through a stand-in for launch and launch_ros -----------------
# (support/launch_rules.py re-implements the actions the file uses from their Jazzy source.)

ARGUMENTS = {'namespace', 'params_file', 'use_sim_time', 'autostart', 'log_level'}


def launch(tmp_path, **arguments):
    """The nodes the launch file starts with `arguments` (name:=value), and its declared
    arguments."""
    with launch_rules.installed(share_directory=ROOT):
        spec = importlib.util.spec_from_file_location('vcable_launch', LAUNCH)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return launch_rules.run(module.generate_launch_description(), arguments, tmp_path)


def parameters_of(started):
    """A node's parameters as rcl reads its params files: the later file wins, and a
    section under the node's full name wins over a wildcard one."""
    values, exact = {}, {}
    name = started.full_name.rpartition('/')[2]
    for path in started.params_files():
        for key, section in yaml.safe_load(path.read_text()).items():
            target = exact if key == started.full_name else values
            if key in ('/**', started.full_name, f'/**/{name}'):
                target.update(section['ros__parameters'])
    return {**values, **exact}


def test_the_standard_arguments_are_declared_with_their_defaults(tmp_path):
    started, declared = launch(tmp_path)
    assert set(declared) == ARGUMENTS
    assert {name: declared[name].default_value for name in ARGUMENTS} == {
        'namespace': NAMESPACE, 'params_file': str(ROOT / 'config' / 'vcable.yaml'),
        'use_sim_time': 'false', 'autostart': 'true', 'log_level': 'info'}
    assert all(declared[name].description for name in ARGUMENTS)
    assert len(started) == len(launched_nodes())


def test_the_namespace_is_pushed_onto_every_node_and_none_is_hard_coded(tmp_path):
    tree = ast.parse(LAUNCH.read_text())
    node_actions = [n for n in ast.walk(tree) if isinstance(n, ast.Call)
                    and getattr(n.func, 'id', None) == 'Node']
    assert node_actions and all('namespace' not in {k.arg for k in call.keywords}
                                for call in node_actions)
    for arguments, expected in (({}, f'/{NAMESPACE}'), ({'namespace': 'robot_2'}, '/robot_2'),
                                ({'namespace': '/lab/robot_3'}, '/lab/robot_3')):
        started, _ = launch(tmp_path, **arguments)
        for node in started:
            assert node.full_name.rpartition('/')[0] == expected, node.cmd
            assert f'__ns:={expected}' in node.ros_arguments()


@pytest.mark.parametrize('use_sim_time, autostart', [('true', 'false'), ('false', 'true')])
def test_use_sim_time_and_autostart_reach_the_nodes_parameters(tmp_path, use_sim_time,
                                                               autostart):
    started, _ = launch(tmp_path, use_sim_time=use_sim_time, autostart=autostart)
    file_values = yaml.safe_load((ROOT / 'config' / 'vcable.yaml').read_text())
    for node in started:
        values = parameters_of(node)
        assert values['use_sim_time'] is (use_sim_time == 'true'), node.full_name
        # The launch argument decides, whatever the file says.
        if node.executable == 'ik_node':
            assert file_values['/**/ik_node']['ros__parameters']['autostart'] is True
            assert values['autostart'] is (autostart == 'true')
        else:
            assert 'autostart' not in values, node.full_name


def test_rcl_reads_the_command_line_the_launch_file_gives(session, tmp_path):
    """The node's own rcl arguments (cli_args), as its process would get them: the
    namespace, the name and the overriding params file land."""
    started, _ = launch(tmp_path, namespace='robot_2', autostart='false', use_sim_time='true')
    (ik,) = [n for n in started if n.executable == 'ik_node']
    args = ik.cmd[1:]
    node = session.add(Node('stand_in', context=session.context, cli_args=args,
                            use_global_arguments=False,
                            automatically_declare_parameters_from_overrides=True))
    assert node.get_fully_qualified_name() == '/robot_2/ik_node'
    assert node.get_parameter('autostart').value is False
    assert node.get_parameter('use_sim_time').value is True
    assert node.get_parameter('lookahead').value == 0.2      # from config/vcable.yaml


@pytest.mark.parametrize('sections', [{}, {'/**/winch_sim_1': {'winch': 2},
                                          '/**/winch_sim_2': {'winch': 1}}])
def test_each_simulator_drives_its_winch_whatever_the_params_file(tmp_path, sections):
    """As vcable_bringup pins them (bringup.WINCH_NODE_NAMES, FIXED): a file without their
    sections (the parameter's default is 1) or with crossed ones changes nothing."""
    from vcable_ros.nodes.bringup import WINCH_NODE_NAMES
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.dump({'/**': {'ros__parameters': {'rate_hz': 100.0}}, **{
        key: {'ros__parameters': values} for key, values in sections.items()}}))
    started, _ = launch(tmp_path, params_file=str(params))
    winches = {n.full_name.rpartition('/')[2]: parameters_of(n)['winch'] for n in started
               if n.executable == 'winch_sim_node'}
    assert winches == {name: i for i, name in enumerate(WINCH_NODE_NAMES, start=1)}


@pytest.mark.parametrize('level', ['debug', 'warn'])
def test_log_level_reaches_every_nodes_ros_arguments(tmp_path, level):
    started, _ = launch(tmp_path, log_level=level)
    for node in started:
        args = node.ros_arguments()
        assert args[args.index('--log-level') + 1] == level, node.cmd


@pytest.mark.parametrize('argument', ['use_sim_time', 'autostart', 'log_level'])
def test_an_argument_outside_its_choices_is_refused(tmp_path, argument):
    with pytest.raises(RuntimeError, match=f'Argument "{argument}" provided value'):
        launch(tmp_path, **{argument: 'maybe'})
