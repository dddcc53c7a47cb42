"""The vcable_ros graph under `ros2 launch vcable_ros vcable.launch.py`.

The same nodes as `vcable_bringup`, each in its own process, all in the
/vcable namespace and reading config/vcable.yaml (override with
`params_file:=/path/to/file.yaml`).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from vcable_ros.contract import NAMESPACE

PACKAGE = 'vcable_ros'
DEFAULT_PARAMS = os.path.join(get_package_share_directory(PACKAGE), 'config', 'vcable.yaml')


def generate_launch_description():
    params_file = LaunchConfiguration('params_file')

    def node(executable, name=None):
        return Node(package=PACKAGE, executable=executable, name=name or executable,
                    namespace=NAMESPACE, parameters=[params_file], output='screen')

    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=DEFAULT_PARAMS,
                              description='ROS 2 params file for every node'),
        node('ik_node'),
        node('mobility_node'),
        node('winch_sim_node', 'winch_sim_1'),
        node('winch_sim_node', 'winch_sim_2'),
        node('markers_node'),
        node('trajectory_node'),
    ])
