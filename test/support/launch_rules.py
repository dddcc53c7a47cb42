"""A stand-in for `ros2 launch` (neither `launch` nor `launch_ros` is installable here): the
actions launch/vcable.launch.py uses, re-implemented from their Jazzy sources, enough to
run the file and see each node's command line.

- DeclareLaunchArgument.execute: a value given on the command line stays, else the
  default; a value outside `choices` is an error (ros2/launch, branch jazzy 09403fc,
  launch/actions/declare_launch_argument.py lines 203-223).
- GroupAction(scoped=True): the launch configurations set inside are popped after it
  (launch/actions/group_action.py lines 110-126).
- PushRosNamespace.execute: ros_namespace = make_namespace_absolute(prefix_namespace(
  previous, pushed)) (ros2/launch_ros, branch jazzy 62c56e5,
  launch_ros/actions/push_ros_namespace.py; utilities/namespace_utils.py).
- Node: the command is the executable, `--ros-args` + ros_arguments, then `--ros-args -r
  __node:=<name> -r __ns:=<the node namespace prefixed with ros_namespace>`, then per
  parameters entry `--params-file <file>`, a dict written to a file as
  {<full node name>: {ros__parameters: ...}} with each substituted value read as YAML
  (launch_ros/actions/node.py lines 201-212, 369-377, 383-470, 490-497;
  utilities/evaluate_parameters.py lines 43-95).
"""

import sys
import types
from contextlib import contextmanager
from pathlib import Path

import yaml


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.configurations[self.name]


def substitute(context, value):
    return value.perform(context) if isinstance(value, LaunchConfiguration) else str(value)


class DeclareLaunchArgument:
    def __init__(self, name, *, default_value=None, description=None, choices=None):
        self.name, self.default_value = name, default_value
        self.description, self.choices = description, choices

    def execute(self, context):
        if self.name not in context.configurations:
            if self.default_value is None:
                raise RuntimeError(f'Required launch argument "{self.name}" was not provided.')
            context.configurations[self.name] = substitute(context, self.default_value)
        value = context.configurations[self.name]
        if self.choices is not None and value not in self.choices:
            raise RuntimeError(f'Argument "{self.name}" provided value "{value}" is not '
                               f'valid. Valid options are: {self.choices}')


class GroupAction:
    def __init__(self, actions, scoped=True):
        self.actions, self.scoped = actions, scoped

    def execute(self, context):
        saved = dict(context.configurations)
        for action in self.actions:
            action.execute(context)
        if self.scoped:
            context.configurations = saved


def prefix_namespace(base, ns):
    if ns is None:
        return base
    if not base or ns.startswith('/'):
        return ns
    return ('' if base == '/' else base) + '/' + ns


def absolute(ns):
    return ns if ns is None or ns.startswith('/') else '/' + ns


class PushRosNamespace:
    def __init__(self, namespace):
        self.namespace = namespace

    def execute(self, context):
        pushed = substitute(context, self.namespace)
        previous = context.configurations.get('ros_namespace')
        context.configurations['ros_namespace'] = absolute(prefix_namespace(previous, pushed))


class Node:
    def __init__(self, *, package, executable, name=None, namespace=None, parameters=None,
                 ros_arguments=None, arguments=None, output=None):
        self.package, self.executable, self.name = package, executable, name
        self.namespace, self.parameters = namespace, parameters or []
        self.ros_arguments, self.arguments = ros_arguments, arguments or []

    def execute(self, context):
        namespace = self.namespace and substitute(context, self.namespace)
        namespace = absolute(prefix_namespace(context.configurations.get('ros_namespace'),
                                              namespace))
        full_name = prefix_namespace(namespace, self.name)
        cmd = [self.executable, *self.arguments]
        if self.ros_arguments is not None:
            cmd += ['--ros-args', *(substitute(context, a) for a in self.ros_arguments)]
        cmd += ['--ros-args']
        if self.name is not None:
            cmd += ['-r', f'__node:={self.name}']
        if namespace is not None:
            cmd += ['-r', f'__ns:={namespace}']
        for entry in self.parameters:
            if isinstance(entry, dict):
                values = {key: yaml.safe_load(substitute(context, value))
                          for key, value in entry.items()}
                path = context.directory / f'launch_params_{len(context.started)}.yaml'
                path.write_text(yaml.dump({full_name: {'ros__parameters': values}}))
                entry = path
            cmd += ['--params-file', str(substitute(context, entry))]
        context.started.append(Started(self.executable, full_name, cmd))


class Started:
    """A node the launch would start: its executable, full name and command line."""

    def __init__(self, executable, full_name, cmd):
        self.executable, self.full_name, self.cmd = executable, full_name, cmd

    def ros_arguments(self):
        """Every argument after the first --ros-args, the markers left out."""
        return [a for a in self.cmd[self.cmd.index('--ros-args'):] if a != '--ros-args']

    def params_files(self):
        args = self.cmd
        return [Path(args[i + 1]) for i, a in enumerate(args) if a == '--params-file']


class LaunchDescription:
    def __init__(self, entities):
        self.entities = list(entities)


class Context:
    def __init__(self, arguments, directory):
        self.configurations = dict(arguments)
        self.directory = Path(directory)
        self.started = []


def run(description, arguments, directory):
    """Execute a LaunchDescription with launch arguments (`name:=value` as a dict): the
    nodes it would start, in order, and the declared arguments by name."""
    context = Context(arguments, directory)
    for entity in description.entities:
        entity.execute(context)
    declared = {e.name: e for e in description.entities if isinstance(e, DeclareLaunchArgument)}
    return context.started, declared


@contextmanager
def installed(share_directory):
    """The stand-in modules in sys.modules while a launch file is imported;
    get_package_share_directory answers `share_directory`."""
    modules = {
        'launch': dict(LaunchDescription=LaunchDescription),
        'launch.actions': dict(DeclareLaunchArgument=DeclareLaunchArgument,
                               GroupAction=GroupAction),
        'launch.substitutions': dict(LaunchConfiguration=LaunchConfiguration),
        'launch_ros': {},
        'launch_ros.actions': dict(Node=Node, PushRosNamespace=PushRosNamespace),
        'ament_index_python.packages': dict(
            get_package_share_directory=lambda package: str(share_directory)),
    }
    saved = {name: sys.modules.get(name) for name in modules}
    try:
        for name, attributes in modules.items():
            module = types.ModuleType(name)
            module.__dict__.update(attributes)
            sys.modules[name] = module
        yield
    finally:
        for name, module in saved.items():
            if module is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = module
