"""Console-script entry points.

Each imports its command only when it runs, so that Ctrl-C or SIGTERM during
the slow imports (rclpy, numpy) ends the process quietly instead of with a
traceback.  Once a node has started, rclpy's own signal handling takes over.
"""

import importlib
import signal


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _entry(module, interrupted_code):
    def main():
        signal.signal(signal.SIGTERM, _interrupt)
        try:
            return importlib.import_module(module).main()
        except KeyboardInterrupt:
            return interrupted_code
    main.__doc__ = f'Run {module}.main().'
    return main


# ROS processes: SIGINT/SIGTERM is how they are stopped, so it is a clean exit (0).
trajectory_node = _entry('vcable_ros.nodes.trajectory', 0)
ik_node = _entry('vcable_ros.nodes.ik', 0)
mobility_node = _entry('vcable_ros.nodes.mobility', 0)
winch_sim_node = _entry('vcable_ros.nodes.winch_sim', 0)
vcable_bringup = _entry('vcable_ros.nodes.bringup', 0)
vcable_record = _entry('vcable_ros.bag.record', 0)
# Offline tools: an interrupted run did not finish its job (128 + SIGINT).
vcable_ik = _entry('vcable_ros.cli.ik', 130)
vcable_mobility = _entry('vcable_ros.cli.mobility', 130)
vcable_validate = _entry('vcable_ros.bag.validate', 130)
vcable_plot = _entry('vcable_ros.bag.plot', 130)
