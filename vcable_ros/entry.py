"""Console-script entry points.

Each imports its command only when it runs.  ROS processes route SIGINT and
SIGTERM to the package's stop request (vcable_ros.stop) before importing
anything, so a stop during the slow imports (rclpy, numpy) or the start-up is
honoured, quietly, with exit code 0.  Offline tools turn them into
KeyboardInterrupt and end with 130, without a traceback.
"""

import importlib
import signal

from . import stop


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _ros_process(module):
    def main():
        stop.install()
        command = importlib.import_module(module)
        return 0 if stop.requested.is_set() else command.main()
    main.__doc__ = f'Run {module}.main() until SIGINT/SIGTERM.'
    return main


def _offline_tool(module):
    def main():
        signal.signal(signal.SIGTERM, _interrupt)
        try:
            return importlib.import_module(module).main()
        except KeyboardInterrupt:
            return 130   # 128 + SIGINT: the job was not finished
    main.__doc__ = f'Run {module}.main().'
    return main


trajectory_node = _ros_process('vcable_ros.nodes.trajectory')
ik_node = _ros_process('vcable_ros.nodes.ik')
mobility_node = _ros_process('vcable_ros.nodes.mobility')
winch_sim_node = _ros_process('vcable_ros.nodes.winch_sim')
markers_node = _ros_process('vcable_ros.nodes.markers')
vcable_bringup = _ros_process('vcable_ros.nodes.bringup')
vcable_record = _ros_process('vcable_ros.cli.record')
vcable_ik = _offline_tool('vcable_ros.cli.ik')
vcable_mobility = _offline_tool('vcable_ros.cli.mobility')
vcable_validate = _offline_tool('vcable_ros.cli.validate')
vcable_plot = _offline_tool('vcable_ros.cli.plot')
vcable_tension_map = _offline_tool('vcable_ros.cli.tension_map')
vcable_phase_plane = _offline_tool('vcable_ros.cli.phase_plane')
