"""The parameter rules of a ROS command line, `-p [node:]name:=value` after `--ros-args`.

Read as rcl reads them (rcl/src/rcl/arguments.c, `_rcl_parse_param_rule`): an optional
node name (one token) and a colon, the parameter name, `:=`, the value (YAML, parsed by
rcl).  A rule without a node name applies to every node of the process.  A node name
matches only the node `/<name>` (rclpy node.cpp, `_populate_node_parameters_from_rcl_params`,
a full match against the node's fully qualified name), never one in a namespace
(ros2/rcl#1306): `-p trajectory_node:cycles:=1` does not reach `/vcable/trajectory_node`.
A process that runs several nodes hands each node its own rules (`own_arguments`).
"""

from dataclasses import dataclass

from .params import NODE_SPECS, ROS_BUILTIN_PARAMETERS, ParameterError

ROS_ARGS = '--ros-args'
END_OF_ROS_ARGS = '--'
PARAM_FLAGS = ('-p', '--param')


@dataclass(frozen=True)
class ParamRule:
    node: str     # '' for every node of the process
    name: str
    value: str    # as written: rcl parses it

    def __str__(self):
        return f'{self.node}:{self.name}:={self.value}' if self.node else \
            f'{self.name}:={self.value}'


def param_rules(argv):
    """Every -p/--param rule of the --ros-args sections of `argv`, in order."""
    rules = []
    in_ros_args = False
    tokens = iter(argv)
    for token in tokens:
        if token == ROS_ARGS:
            in_ros_args = True
        elif token == END_OF_ROS_ARGS:
            in_ros_args = False
        elif in_ros_args and token in PARAM_FLAGS:
            rule = next(tokens, '')
            head, separator, value = rule.partition(':=')
            node, _, name = head.rpartition(':')
            if not separator or not name:
                raise ParameterError(f'{token} {rule!r}: a parameter rule is '
                                     '[node:]name:=value')
            rules.append(ParamRule(node, name, value))
    return rules


def own_arguments(rules, nodes, fixed=None):
    """{node name: the node's own ROS arguments} for a process running `nodes` ({node name:
    its schema in params.NODE_SPECS}): the rules that name the node, without the name, so
    that rcl applies them to it wherever its namespace.

    A rule that names a node not in `nodes`, sets a parameter that none of the nodes it
    concerns declares, or sets one of `fixed` ({name: why the process sets it}) would be
    ignored without a word: it is a ParameterError instead.
    """
    fixed = fixed or {}
    own = {name: [] for name in nodes}
    for rule in rules:
        if rule.node and rule.node not in nodes:
            raise ParameterError(f'-p {rule}: no node here is named {rule.node!r} '
                                 f'(the nodes: {", ".join(nodes)})')
        if rule.name in fixed:
            raise ParameterError(f'-p {rule}: {rule.name} is fixed here: {fixed[rule.name]}')
        concerned = [rule.node] if rule.node else list(nodes)
        if rule.name not in ROS_BUILTIN_PARAMETERS and not any(
                rule.name in NODE_SPECS[nodes[name]] for name in concerned):
            raise ParameterError(
                f'-p {rule}: {rule.node} declares no parameter {rule.name!r}' if rule.node
                else f'-p {rule}: no node here declares a parameter {rule.name!r} (one '
                     'node\'s parameter is -p NODE:NAME:=VALUE)')
        if rule.node:
            own[rule.node] += ['-p', f'{rule.name}:={rule.value}']
    return {name: [ROS_ARGS, *arguments] if arguments else [] for name, arguments in own.items()}
