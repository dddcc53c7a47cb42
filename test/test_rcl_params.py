"""Offline params files read as rcl and rclpy read them (vcable_ros/rcl_params.py): nested
namespaces, wildcards, fully qualified names, file order; a file that reaches no node of
the graph is refused in one line.

The reference is rclpy itself: each file is handed to a real rclpy Node of the same name
in /vcable (`--ros-args --params-file`, rcl's own parser, rclpy's matching), and the
values it is given are compared with load_params_file's."""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from support.package_files import ROOT
from vcable_ros import params
from vcable_ros.bag.config import load_config
from vcable_ros.bag.errors import UsageError
from vcable_ros.bag.reader import read_bag
from vcable_ros.cli import ik, plot, tension_map, validate
from vcable_ros.params import NAMESPACE, ParameterError, load_params_file
from vcable_ros.rcl_params import applies

# The file: a nested namespace, which the flat reader ignored (length_max read
# back as 1.5).
NESTED = '''
vcable:
  ik_node:
    ros__parameters:
      length_max: 1.2
  trajectory_node:
    ros__parameters:
      period: 12.0
'''
WILDCARDS = '''
/**:
  ros__parameters:
    length_max: 1.3
    period: 11.0
/vcable/*:
  ros__parameters:
    speed_max: 0.4
/*/ik_node:
  ros__parameters:
    accel_max: 0.8
"*":                    # /*: nodes one level deep only, not /vcable/ik_node
  ros__parameters:
    length_min: 0.2
/**/ik_node:
  ros__parameters:
    lookahead: 0.25
/:
  vcable:
    trajectory_node:
      ros__parameters:
        ramp_time: 3.0
'''
# File order decides, not how specific a name is: /** comes later and wins.
LATER_WINS = '''
/vcable/ik_node:
  ros__parameters:
    length_max: 1.2
    m: 0.3
/**:
  ros__parameters:
    length_max: 1.3
    period: 9.0
'''
# A name met again adds to its first section (rcl's find_node), which /** still follows:
# speed_max is /**'s 0.3, not the repeated section's 0.4.
REPEATED = '''
/vcable/ik_node:
  ros__parameters:
    length_max: 1.2
/**:
  ros__parameters:
    speed_max: 0.3
    period: 9.0
/vcable/ik_node:
  ros__parameters:
    speed_max: 0.4
'''
FILES = {'nested': NESTED, 'wildcards': WILDCARDS, 'later_wins': LATER_WINS,
         'repeated': REPEATED}
# A bare name is the node /ik_node: it reaches nothing of the graph.
BARE = '''
ik_node:
  ros__parameters:
    length_max: 1.2
'''


def rclpy_values(path, name):
    """The parameters a real rclpy node /vcable/<name> takes from the file."""
    context = Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = Node(name, namespace=NAMESPACE, context=context,
                    automatically_declare_parameters_from_overrides=True)
        try:
            # Parameters rclpy declares itself are not overrides unless the file names them.
            own = {'use_sim_time', 'start_type_description_service'}
            return {key: parameter.value for key, parameter in
                    node.get_parameters_by_prefix('').items() if key not in own}
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def write(tmp_path, name, text):
    path = tmp_path / f'{name}.yaml'
    path.write_text(text, encoding='utf-8')
    return path


@pytest.mark.parametrize('file', FILES)
@pytest.mark.parametrize('node', ['ik_node', 'trajectory_node'])
def test_values_are_those_rclpy_gives_the_node(tmp_path, file, node):
    path = write(tmp_path, file, FILES[file])
    # The node takes what it declares (a /** value of the other node's is offered to it too).
    given = {k: v for k, v in rclpy_values(path, node).items() if k in params.NODE_SPECS[node]}
    assert given, 'every file here gives both nodes something'
    assert load_params_file(path, node) == {**params.defaults(node), **given}


def test_the_values_each_rule_gives(tmp_path):
    """The same files, the values spelled out."""
    def ik(file):
        return load_params_file(write(tmp_path, file, FILES[file]), 'ik_node')

    def trajectory(file):
        return load_params_file(write(tmp_path, file, FILES[file]), 'trajectory_node')
    assert ik('nested')['length_max'] == 1.2 and trajectory('nested')['period'] == 12.0
    wild = ik('wildcards')
    assert (wild['length_max'], wild['speed_max'], wild['accel_max'], wild['lookahead']) == \
        (1.3, 0.4, 0.8, 0.25)
    assert wild['length_min'] == params.defaults('ik_node')['length_min']
    assert trajectory('wildcards')['ramp_time'] == 3.0
    assert ik('later_wins')['length_max'] == 1.3 and ik('later_wins')['m'] == 0.3
    assert ik('repeated')['length_max'] == 1.2 and ik('repeated')['speed_max'] == 0.3


@pytest.mark.parametrize('name, fqn, expected', [
    ('/**', '/vcable/ik_node', True),
    ('**', '/vcable/ik_node', True),
    ('/**/ik_node', '/vcable/ik_node', True),
    ('/**/ik_node', '/ik_node', True),
    ('/*/ik_node', '/vcable/ik_node', True),
    ('/*/ik_node', '/a/vcable/ik_node', False),
    ('/vcable/*', '/vcable/ik_node', True),
    ('*', '/vcable/ik_node', False),
    ('ik_node', '/vcable/ik_node', False),
    ('vcable/ik_node', '/vcable/ik_node', True),
    ('/vcable/ik_node', '/vcable/ik_nodes', False),
    ('/vcable/ik_node', '/vcable/trajectory_node', False),
])
def test_section_names_match_as_rclpy_matches_them(name, fqn, expected):
    assert applies(name, fqn) is expected


def test_a_file_that_reaches_no_node_of_the_graph_is_refused(tmp_path):
    path = write(tmp_path, 'bare', BARE)
    assert rclpy_values(path, 'ik_node') == {}          # rclpy gives /vcable/ik_node nothing
    with pytest.raises(ParameterError) as info:
        load_params_file(path, 'ik_node')
    message = str(info.value)
    assert str(path) in message and "'ik_node'" not in message and '(ik_node)' in message
    assert '/vcable/ik_node' in message and '/**' in message and '\n' not in message


@pytest.mark.parametrize('text, words', [
    ('/vcable/ik_node:\n  ros__parameters:\n    pid:\n      p: 1.0\n', ('pid.p',)),
    ('/vcable/ik node:\n  ros__parameters:\n    m: 0.3\n', ('ik node',)),
    ('/vcable//ik_node:\n  ros__parameters:\n    m: 0.3\n', ('/vcable//ik_node',)),
    ('ros__parameters:\n  m: 0.3\n', ('no node name',)),
    ('/vcable:\n  ik_node: 3\n', ('vcable/ik_node', 'ros__parameters')),
])
def test_files_rcl_refuses_or_parameters_the_node_lacks(tmp_path, text, words):
    with pytest.raises(ParameterError) as info:
        load_params_file(write(tmp_path, 'bad', text), 'ik_node')
    assert all(w in str(info.value) for w in words), str(info.value)


def test_the_offline_tools_take_the_nested_limits(tmp_path, capsys):
    """vcable_validate and vcable_plot's configuration from the issue's nested file; with
    length_max below bags/default's longest setpoint (0.89 m) the validator fails it, as it
    would fail a run with that limit."""
    bag = read_bag(ROOT / 'bags' / 'default')
    nested = write(tmp_path, 'nested', NESTED)
    assert load_config(bag, nested).limits.length_max == 1.2
    tight = write(tmp_path, 'tight', NESTED.replace('1.2', '0.8'))
    assert validate.main([str(ROOT / 'bags' / 'default'), '--params-file', str(tight)]) == 1
    assert 'length_max' in capsys.readouterr().out


def test_the_offline_tools_refuse_a_file_that_reaches_nothing(tmp_path, capsys):
    """One line, exit 2, no traceback, from each tool that takes --params-file."""
    bare = str(write(tmp_path, 'bare', BARE))
    default = str(ROOT / 'bags' / 'default')
    with pytest.raises(UsageError, match='none of its sections'):
        load_config(read_bag(default), bare)
    for main, args in ((validate.main, [default]), (plot.main, [default, '-o',
                                                                str(tmp_path / 'x.png')])):
        assert main([*args, '--params-file', bare]) == 2
        err = capsys.readouterr().err
        assert err.count('\n') == 1 and 'none of its sections' in err, err
    for main, args in ((ik.main, []), (tension_map.main, ['-o', str(tmp_path / 'x.png')])):
        with pytest.raises(SystemExit) as exit_info:
            main([*args, '--params-file', bare])
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        errors = [line for line in err.splitlines() if ': error: ' in line]
        assert len(errors) == 1 and 'none of its sections' in errors[0], err
        assert 'Traceback' not in err
    assert not (tmp_path / 'x.png').exists()
