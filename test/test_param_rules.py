"""param_rules reads -p rules as rcl does and hands a node-named rule to that node alone.

That rcl itself gives such a rule to no node in a namespace (ros2/rcl#1306) is checked
here with rclpy, the installed one; that the rules vcable_bringup hands out reach its
nodes over DDS, in test/nodes/test_graph.py.
"""

import pytest

from vcable_ros.param_rules import ParamRule, own_arguments, param_rules
from vcable_ros.params import ParameterError

NODES = {'trajectory_node': 'trajectory_node', 'ik_node': 'ik_node',
         'winch_sim_1': 'winch_sim_node', 'winch_sim_2': 'winch_sim_node'}


def test_rules_are_read_only_inside_ros_args_sections():
    argv = ['prog', '-p', 'not:a:=rule', '--ros-args', '-p', 'cycles:=2', '--params-file', 'f',
            '--param', 'ik_node:gravity:=[0.0, -9.81]', '--', '-p', 'x:=1',
            '--ros-args', '-p', 'winch_sim_2:rate_hz:=50.0']
    assert param_rules(argv) == [ParamRule('', 'cycles', '2'),
                                 ParamRule('ik_node', 'gravity', '[0.0, -9.81]'),
                                 ParamRule('winch_sim_2', 'rate_hz', '50.0')]
    # A value may hold ':=' and ':' (rcl splits at the first ':=').
    assert param_rules(['--ros-args', '-p', 'frame_id:=a:=b']) == [
        ParamRule('', 'frame_id', 'a:=b')]


@pytest.mark.parametrize('rule', ['cycles', 'cycles=2', ':=2', 'ik_node::=2'])
def test_a_malformed_rule_is_an_error(rule):
    with pytest.raises(ParameterError, match='a parameter rule is'):
        param_rules(['--ros-args', '-p', rule])


def test_a_node_named_rule_goes_to_that_node_alone_without_its_name():
    rules = param_rules(['--ros-args', '-p', 'rate_hz:=50.0', '-p', 'trajectory_node:cycles:=2',
                         '-p', 'winch_sim_2:rate_hz:=20.0', '-p', 'trajectory_node:period:=5.0'])
    assert own_arguments(rules, NODES) == {
        'trajectory_node': ['--ros-args', '-p', 'cycles:=2', '-p', 'period:=5.0'],
        'ik_node': [], 'winch_sim_1': [],
        'winch_sim_2': ['--ros-args', '-p', 'rate_hz:=20.0']}


@pytest.mark.parametrize('rule, message', [
    ('trajectory_node.cycles:=1',
     "no node here declares a parameter 'trajectory_node.cycles' (one node's parameter is "
     '-p NODE:NAME:=VALUE)'),
    ('ik_node:cycles:=1', "ik_node declares no parameter 'cycles'"),
    ('mobility_node:expected_dof:=1', "no node here is named 'mobility_node' (the nodes: "
                                      'trajectory_node, ik_node, winch_sim_1, winch_sim_2)'),
    ('winch_sim_1:winch:=2', 'winch is fixed here: by the test'),
    ('winch:=2', 'winch is fixed here: by the test'),
])
def test_a_rule_no_node_would_take_is_an_error(rule, message):
    with pytest.raises(ParameterError) as error:
        own_arguments(param_rules(['--ros-args', '-p', rule]), NODES, {'winch': 'by the test'})
    assert str(error.value) == f'-p {rule}: {message}'


def test_ros_builtin_parameters_are_declared_by_every_node():
    rules = param_rules(['--ros-args', '-p', 'ik_node:use_sim_time:=true'])
    assert own_arguments(rules, NODES)['ik_node'] == ['--ros-args', '-p', 'use_sim_time:=true']


def test_rcl_gives_a_node_named_rule_only_to_a_node_in_the_root_namespace():
    """Why own_arguments exists, and that its output does the job: the same rule as a
    node's own argument reaches it in /vcable."""
    import rclpy
    from rclpy.node import Node

    argv = ['prog', '--ros-args', '-p', 'trajectory_node:cycles:=3']
    context = rclpy.Context()
    rclpy.init(args=argv, context=context)
    try:
        def cycles(namespace, cli_args=None):
            node = Node('trajectory_node', namespace=namespace, context=context,
                        cli_args=cli_args, start_parameter_services=False)
            try:
                return node.declare_parameter('cycles', 1).value
            finally:
                node.destroy_node()
        assert cycles('/') == 3
        assert cycles('/vcable') == 1
        own = own_arguments(param_rules(argv), NODES)['trajectory_node']
        assert cycles('/vcable', own) == 3
    finally:
        rclpy.shutdown(context=context)
