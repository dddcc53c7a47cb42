"""vcable_bringup: the whole graph in one process, for where `ros2 launch` is not installed.

Every message still crosses DDS.  With `cycles` > 0 it runs the motion, asks
check_mobility, prints a summary and exits; with `cycles: 0` it runs until
SIGINT/SIGTERM and prints the summary then.  Every node is in the /vcable namespace
(`-r __ns:=/other` moves them all); `--autostart false` leaves ik_node unconfigured
until `ros2 lifecycle set /vcable/ik_node configure`, then `activate`
(docs/lifecycle.md), and the motion waits for it.
"""

import argparse
import json
import sys
import time

import numpy as np
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..contract import CABLE_JOINTS, CHECK_MOBILITY, NAMESPACE, STATES, WINCH_SETPOINTS
from ..param_rules import own_arguments, param_rules
from .common import STREAM_QOS, USER_ERRORS, init_with_stop_signals, make_executor, spin_until
from .ik import REFUSALS, IkNode
from .markers import MarkersNode
from .mobility import MobilityNode
from .trajectory import TrajectoryNode
from .winch_sim import WinchSimNode

WINCH_NODE_NAMES = ('winch_sim_1', 'winch_sim_2')
# Every node this process runs that has parameters, by name: its schema (params.NODE_SPECS).
NODE_SCHEMAS = {'trajectory_node': 'trajectory_node', 'ik_node': 'ik_node',
                'mobility_node': 'mobility_node', 'markers_node': 'markers_node',
                **{name: 'winch_sim_node' for name in WINCH_NODE_NAMES}}
# Parameters bringup sets itself, over any rule.
FIXED = {'winch': f'{" and ".join(WINCH_NODE_NAMES)} drive winch 1 and 2'}
# After the last phase: how long the last setpoints may take to arrive, and the winches to
# settle on them (s).
DRAIN_TIMEOUT = 5.0
SETTLED = 1e-6   # m
SERVICE_TIMEOUT = 5.0   # s for check_mobility to answer


class Monitor(Node):
    """Listens to what the graph sends, as a winch driver would."""

    def __init__(self, **kwargs):
        super().__init__('vcable_monitor', namespace=NAMESPACE, **kwargs)
        self.setpoints = [[], []]     # per cable: (l, l̇, l̈)
        self.last_state = [None, None]
        for i in (0, 1):
            self.create_subscription(JointTrajectory, WINCH_SETPOINTS[i],
                                     lambda msg, i=i: self._on_setpoint(i, msg), STREAM_QOS)
            self.create_subscription(JointState, STATES[i],
                                     lambda msg, i=i: self._on_state(i, msg), STREAM_QOS)

    def _on_setpoint(self, cable, msg):
        point = msg.points[0]
        self.setpoints[cable].append((point.positions[0], point.velocities[0],
                                      point.accelerations[0]))

    def _on_state(self, cable, msg):
        self.last_state[cable] = msg.position[0]

    def settled(self, tolerance):
        """Both winches report the length of their last setpoint."""
        return all(state is not None and setpoints and abs(state - setpoints[-1][0]) < tolerance
                   for state, setpoints in zip(self.last_state, self.setpoints))


def _bool(text):
    if text.lower() not in ('true', 'false'):
        raise argparse.ArgumentTypeError(f'expected true or false, got {text!r}')
    return text.lower() == 'true'


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_bringup',
        description='Run trajectory_node, ik_node, mobility_node, markers_node and two '
                    'winch_sim_node (named '
                    'winch_sim_1, winch_sim_2) in one process over DDS, then print a summary. '
                    'ROS arguments follow --ros-args, e.g. '
                    '`vcable_bringup --ros-args --params-file config/vcable.yaml '
                    '-p trajectory_node:cycles:=2`: -p NAME:=VALUE sets NAME in every node '
                    'that declares it, -p NODE:NAME:=VALUE in the node NODE alone ('
                    + ', '.join(NODE_SCHEMAS) + ').')
    parser.add_argument('--autostart', type=_bool, default=None, metavar='true|false',
                        help="ik_node's autostart (default: the params file's, else true): "
                             'false leaves it unconfigured until a lifecycle transition '
                             '(docs/lifecycle.md)')
    return parser


def _summary(trajectory, ik, monitor, mobility_report):
    counts = ik.counts
    refused = sum(counts[k] for k in REFUSALS)
    lines = [f'vcable_bringup: {trajectory.published} phases published, {counts["phases"]} '
             f'received, {counts["setpoints"]} setpoints sent, {refused} refused ('
             + ', '.join(f'{k} {counts[k]}' for k in REFUSALS) + f'), {counts["holds"]} holds',
             f'{"cable":8} {"samples":>8} {"length min..max (m)":>22} {"peak |speed| (m/s)":>19} '
             f'{"peak |accel| (m/s^2)":>21} {"winch state (m)":>16}']
    for i, name in enumerate(CABLE_JOINTS):
        data = np.array(monitor.setpoints[i]).reshape(-1, 3)
        state = monitor.last_state[i]
        if len(data):
            lines.append(f'{name:8} {len(data):8d} {data[:, 0].min():10.6f}'
                         f'..{data[:, 0].max():<10.6f}'
                         f' {np.abs(data[:, 1]).max():19.6f} {np.abs(data[:, 2]).max():21.6f}'
                         f' {state if state is None else f"{state:16.6f}"}')
        else:
            lines.append(f'{name:8} {0:8d} (no setpoints received)')
    if mobility_report is None:
        lines.append('mobility: check_mobility did not answer')
    elif 'error' in mobility_report:
        lines.append(f'mobility: cannot analyse at phase {mobility_report["phase"]:.6f} rad: '
                     f'{mobility_report["error"]}')
    else:
        r = mobility_report
        lines.append(f'mobility: {r["dof"]} DoF ({r["motion"]}) at phase {r["phase"]:.6f} rad; '
                     f'G-K classic {r["gk_classic"]}, modified {r["gk_modified"]} '
                     f'(lambda={r["common_constraints"]}, d={r["order"]}, n={r["bodies"]}, '
                     f'g={r["joints"]}, sum f={r["joint_freedoms"]}, '
                     f'v={r["redundant_constraints"]},'
                     f' zeta={r["local_dof"]})')
    return '\n'.join(lines)


def run(args=None):
    argv = args if args is not None else sys.argv
    options = build_parser().parse_args(remove_ros_args(argv)[1:])
    stop = init_with_stop_signals(args)
    executor = make_executor()
    nodes = []
    try:
        # rcl gives a node-named rule to no node in /vcable (param_rules): hand them out here.
        own = own_arguments(param_rules(argv), NODE_SCHEMAS, FIXED)
        autostart = ([] if options.autostart is None else
                     [Parameter('autostart', value=options.autostart)])
        ik = IkNode(namespace=NAMESPACE, cli_args=own['ik_node'], parameter_overrides=autostart)
        mobility = MobilityNode(namespace=NAMESPACE, cli_args=own['mobility_node'])
        monitor = Monitor()
        markers = MarkersNode(namespace=NAMESPACE, cli_args=own['markers_node'])
        winches = [WinchSimNode(node_name=name, namespace=NAMESPACE, cli_args=own[name],
                                parameter_overrides=[Parameter('winch', value=i)])
                   for i, name in enumerate(WINCH_NODE_NAMES, start=1)]
        nodes = [ik, mobility, monitor, markers, *winches]
        for node in nodes:
            executor.add_node(node)
        # Start the motion only when every setpoint has its listeners: no phase is lost.
        if not spin_until(executor, stop, lambda: all(
                p.get_subscription_count() >= 2 for p in ik.winch_publishers), 10.0):
            if stop.is_set():
                return 0
            ik.get_logger().error('winch setpoint subscribers did not appear within 10 s')
            return 1
        trajectory = TrajectoryNode(namespace=NAMESPACE, cli_args=own['trajectory_node'])
        # At least ik_node and mobility_node must hear the first phase.
        in_process = 2
        if trajectory.get_parameter('wait_for_subscribers').value < in_process:
            trajectory.set_parameters([Parameter('wait_for_subscribers', value=in_process)])
        nodes.append(trajectory)
        executor.add_node(trajectory)
        client = monitor.create_client(Trigger, CHECK_MOBILITY)
        report = None
        spin_until(executor, stop, lambda: trajectory.done)
        spin_until(executor, stop, lambda: all(
            len(s) >= ik.counts['setpoints'] for s in monitor.setpoints) and
            ik.counts['phases'] >= trajectory.published, DRAIN_TIMEOUT)
        spin_until(executor, stop, lambda: monitor.settled(SETTLED), DRAIN_TIMEOUT)
        if stop.is_set():
            # Stopped by SIGINT/SIGTERM: the same analysis, without waiting on the service.
            report = mobility.analysis()
        else:
            future = client.call_async(Trigger.Request())
            if spin_until(executor, stop, future.done, SERVICE_TIMEOUT):
                report = json.loads(future.result().message)
        print(_summary(trajectory, ik, monitor, report), flush=True)
        delivered(nodes, DRAIN_TIMEOUT)
        return 0
    except USER_ERRORS as error:
        print(f'vcable_bringup: error: {error}', file=sys.stderr)
        return 2
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


def delivered(nodes, timeout):
    """Wait, `timeout` s at most in all, until every reliable subscriber has acknowledged
    what the nodes published: one in another process (a recorder, a test's probe) gets the
    end of the cycle too, which would go with the process (no writer is left to resend a
    sample it lost) if the nodes went at once.  Returns whether all was acknowledged."""
    deadline = time.monotonic() + timeout
    return all(publisher.wait_for_all_acked(Duration(
        seconds=max(0.0, deadline - time.monotonic()))) for node in nodes
        for publisher in node.publishers)


def main(args=None):
    sys.exit(run(args))
