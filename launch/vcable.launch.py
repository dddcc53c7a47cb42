"""The vcable_ros graph under `ros2 launch vcable_ros vcable.launch.py`.

The same nodes as `vcable_bringup`, each in its own process, all reading
config/vcable.yaml.  Arguments (docs/lifecycle.md):

  namespace:=vcable     pushed onto every node (PushRosNamespace); no node hard-codes one
  params_file:=PATH     ROS 2 params file for every node
  use_sim_time:=false   every node's use_sim_time
  autostart:=true       ik_node configures and activates itself; false leaves it
                        unconfigured for a lifecycle manager or `ros2 lifecycle set`
  log_level:=info       every node's --log-level
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, GroupAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node, PushRosNamespace

from launch import LaunchDescription
from vcable_ros.contract import NAMESPACE

PACKAGE = 'vcable_ros'
DEFAULT_PARAMS = os.path.join(get_package_share_directory(PACKAGE), 'config', 'vcable.yaml')
BOOLEAN = ['true', 'false']
# name: (default, description, choices or None)
ARGUMENTS = {
    'namespace': (NAMESPACE, 'ROS namespace of every node', None),
    'params_file': (DEFAULT_PARAMS, 'ROS 2 params file for every node', None),
    'use_sim_time': ('false', 'use the /clock topic for ROS time', BOOLEAN),
    'autostart': ('true', 'ik_node configures and activates itself; false leaves it '
                          'unconfigured', BOOLEAN),
    'log_level': ('info', 'log level of every node',
                  ['debug', 'info', 'warn', 'error', 'fatal']),
}


def generate_launch_description():
    config = {name: LaunchConfiguration(name) for name in ARGUMENTS}

    def node(executable, name=None, **parameters):
        # launch_ros writes the dict under the node's full name, which beats the file's
        # wildcard sections whatever the order, and reads each value as YAML.
        overrides = {'use_sim_time': config['use_sim_time'], **parameters}
        return Node(package=PACKAGE, executable=executable, name=name or executable,
                    parameters=[config['params_file'], overrides],
                    ros_arguments=['--log-level', config['log_level']], output='screen')

    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=description,
                                choices=choices)
          for name, (default, description, choices) in ARGUMENTS.items()),
        GroupAction([
            PushRosNamespace(config['namespace']),
            node('ik_node', autostart=config['autostart']),
            node('mobility_node'),
            # Pinned, as vcable_bringup pins them: a params file without their sections
            # would leave both on winch 1 (the parameter's default).
            node('winch_sim_node', 'winch_sim_1', winch=1),
            node('winch_sim_node', 'winch_sim_2', winch=2),
            node('markers_node'),
            node('trajectory_node'),
        ]),
    ])
