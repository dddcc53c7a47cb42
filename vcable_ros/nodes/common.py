"""What every node shares: QoS, parameters from the schema, messages, diagnostics, main()."""

import argparse
import math
import sys
import time

import rclpy
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import contract, params, stop
from ..contract import DIAGNOSTICS, NAMESPACE, PHASE_JOINT
from ..stream import Point
from .health import RECENT_WINDOW, RecentCount, status_name


def qos_profile(qos):
    """The rclpy QoSProfile of a contract.Qos."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                      reliability=ReliabilityPolicy[qos.reliability.upper()],
                      durability=DurabilityPolicy[qos.durability.upper()])


STREAM_QOS = qos_profile(contract.STREAM_QOS)
LATCHED_QOS = qos_profile(contract.LATCHED_QOS)
STATE_QOS = qos_profile(contract.STATE_QOS)
# Longest wait in a spin loop before a stop request is seen (s).
STOP_LATENCY = 0.05


def _descriptor(name, spec):
    descriptor = ParameterDescriptor(name=name, description=spec.description,
                                     read_only=spec.read_only)
    if spec.choices is not None:
        descriptor.additional_constraints = 'one of: ' + ', '.join(map(str, spec.choices))
    if spec.range is not None:
        low, high = spec.range
        if isinstance(spec.default, float):
            descriptor.floating_point_range = [FloatingPointRange(from_value=float(low),
                                                                  to_value=float(high))]
        elif isinstance(spec.default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high))]
    return descriptor


class SchemaParameters:
    """Declares a node's parameters from params.NODE_SPECS and guards every change.

    A proposed change is merged with the current values and validated as a
    whole, then by `check(values)` if given (what only the running node knows);
    an invalid one is refused with the reason and changes nothing.
    `apply(values)` is called with the checked values at start and after each
    accepted change.
    """

    def __init__(self, node, schema, apply, check=None):
        self._node, self._schema, self._apply = node, schema, apply
        self._check_running = check
        specs = params.NODE_SPECS[schema]
        for name, spec in specs.items():
            node.declare_parameter(name, spec.default, _descriptor(name, spec))
        self.values = params.validate(schema, {n: node.get_parameter(n).value for n in specs})
        node.add_on_set_parameters_callback(self._check)
        node.add_post_set_parameters_callback(self._changed)
        apply(self.values)

    def _proposed(self, parameters):
        values = dict(self.values)
        values.update({p.name: p.value for p in parameters if p.name in values})
        return values

    def _check(self, parameters):
        try:
            values = params.validate(self._schema, self._proposed(parameters))
            if self._check_running is not None:
                self._check_running(values)
        except params.ParameterError as error:
            self._node.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _changed(self, parameters):
        self.values = params.validate(self._schema, self._proposed(parameters))
        self._apply(self.values)


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def duration_parts(seconds):
    """(sec, nanosec) of a duration in seconds, to the nearest nanosecond."""
    return divmod(int(round(seconds * 1e9)), 1_000_000_000)


def time_msg(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def duration_msg(seconds):
    sec, nanosec = duration_parts(seconds)
    return Duration(sec=sec, nanosec=nanosec)


def trajectory_msg(stamp, joint_names, positions, velocities, accelerations, from_start=None):
    """A one-point JointTrajectory, the shape of every phase and setpoint message."""
    msg = JointTrajectory()
    msg.header.stamp = stamp
    msg.joint_names = joint_names
    point = JointTrajectoryPoint(positions=positions, velocities=velocities,
                                 accelerations=accelerations)
    if from_start is not None:
        point.time_from_start = from_start
    msg.points = [point]
    return msg


def setpoint_of(msg):
    """The stream Point of a one-point setpoint message, due at stamp + time_from_start."""
    point = msg.points[0]
    return Point(stamp_ns(msg.header.stamp) + stamp_ns(point.time_from_start),
                 tuple(point.positions), tuple(point.velocities), tuple(point.accelerations))


def phase_of(msg):
    """(α, α̇, α̈) of a phase message, or raise ValueError saying what is wrong with it."""
    if list(msg.joint_names) != [PHASE_JOINT]:
        raise ValueError(f'joint_names must be [{PHASE_JOINT}], got {list(msg.joint_names)}')
    if len(msg.points) != 1:
        raise ValueError(f'expected one trajectory point, got {len(msg.points)}')
    point = msg.points[0]
    for field in ('positions', 'velocities', 'accelerations'):
        if len(getattr(point, field)) != 1:
            raise ValueError(f'{field} must hold one value, got {len(getattr(point, field))}')
    return point.positions[0], point.velocities[0], point.accelerations[0]


class VcableNode(Node):
    """A node of this package: in the /vcable namespace by default, reporting on /diagnostics."""

    NODE_NAME = None

    DIAGNOSTICS_PERIOD = 1.0   # s

    def __init__(self, node_name=None, *, namespace=NAMESPACE, **kwargs):
        super().__init__(node_name or self.NODE_NAME, namespace=namespace, **kwargs)
        # The device this node's statuses are about (health.py): the node itself by default.
        self.hardware_id = self.get_fully_qualified_name()
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                       qos_profile(contract.MINIMUM_QOS))
        self._rate_marks = {}
        self._recent = {}
        self._warned_at = {}
        self._started_ns = self.get_clock().now().nanoseconds
        self.create_timer(self.DIAGNOSTICS_PERIOD, self.report)

    def report(self):
        """Publish this node's status on /diagnostics (every DIAGNOSTICS_PERIOD)."""
        raise NotImplementedError

    def wind_down(self):
        """On SIGINT or SIGTERM: (condition, seconds) to spin on until the condition holds
        (a motion to finish first), or None to exit at once."""
        return None

    def due(self, kind, period):
        """True at most once per `period` s (monotonic) for `kind`: a throttled log is due.
        rclpy's own throttle_duration_sec inspects the caller's frame on every call, logged
        or not (measured 177 us a call, some twenty phases' worth of model): too dear for a
        path taken per refused phase or received setpoint."""
        now = time.monotonic()
        if now - self._warned_at.get(kind, -math.inf) < period:
            return False
        self._warned_at[kind] = now
        return True

    def warn_throttled(self, kind, text, period=1.0):
        """Log a warning of `kind` at most once per `period` s."""
        if self.due(kind, period):
            self.get_logger().warning(text)

    def rate(self, name, count):
        """Messages per second of a running `count` since the previous call for `name`."""
        now = self.get_clock().now().nanoseconds
        previous = self._rate_marks.get(name)
        self._rate_marks[name] = (count, now)
        if previous is None or now == previous[1]:
            return 0.0
        return (count - previous[0]) * 1e9 / (now - previous[1])

    def recent(self, name, total):
        """How much a running `total` grew in the last RECENT_WINDOW seconds (health.py)."""
        if name not in self._recent:
            self._recent[name] = RecentCount(RECENT_WINDOW, self._started_ns)
        return self._recent[name].update(self.get_clock().now().nanoseconds, total)

    def publish_diagnostics(self, name, level, message, values):
        status = DiagnosticStatus(level=level, name=status_name(self.get_name(), name),
                                  message=message, hardware_id=self.hardware_id)
        status.values = [KeyValue(key=k, value=_format(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(array)


def _format(value):
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    return str(value)


# A node cannot start with these; the message says why (no traceback for a user mistake).
USER_ERRORS = (params.ParameterError, InvalidParameterTypeException,
               InvalidParameterValueException)


def init_with_stop_signals(args=None):
    """rclpy.init, with SIGINT/SIGTERM setting the returned stop request (vcable_ros.stop)
    instead of rclpy's handler: one handler, in place from the first line of the process."""
    requested = stop.install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return requested


def make_executor(context=None):
    """The executor every process of this package spins: rclpy's EventsExecutor (in Jazzy
    since rclpy 7.1.4, ros/rosdistro#44956).  It runs a callback from the middleware's
    on-new-message and timer events and takes every message an event announces; the
    SingleThreadedExecutor rebuilds and waits on an rmw wait set for each callback, which
    costs about 90 µs a wake on its own and 200-290 µs with ik_node's entities (measured),
    several times the work of a phase.  It cannot run a guard condition nor a subscription
    callback that takes the message info (rclpy 7.1.5): no node here has either
    (test/nodes/test_common.py)."""
    return EventsExecutor(context=context)


def spin_until(executor, stop, condition=lambda: False, timeout=math.inf):
    """Spin until `condition()`, the timeout, or a stop request; returns `condition()`.

    Each spin_once runs one callback or returns after STOP_LATENCY, so the loop sees a
    stop: the EventsExecutor's spin_once() without a timeout does not return on a timer
    callback (rclpy 7.1.5, measured)."""
    deadline = time.monotonic() + timeout
    while not stop.is_set() and not condition():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            break
        executor.spin_once(timeout_sec=min(STOP_LATENCY, remaining))
    return condition()


def node_help(prog, description, schema):
    """`--help` of a node: what it does and every parameter with its default and range."""
    lines = []
    for name, spec in params.NODE_SPECS[schema].items():
        allowed = (' | '.join(map(str, spec.choices)) if spec.choices else
                   f'{spec.range[0]} .. {spec.range[1]}' if spec.range else '')
        lines.append(f'  {name} (default {spec.default}{"; " + allowed if allowed else ""}): '
                     f'{spec.description}')
    return argparse.ArgumentParser(
        prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='ROS arguments follow --ros-args, e.g. --ros-args --params-file '
               'config/vcable.yaml -p name:=value -r __ns:=/vcable\n\nparameters:\n' +
               '\n'.join(lines))


def spin_node(make_node, name, args=None):
    """Create a node and spin it until SIGINT/SIGTERM: exit code 0, no traceback; 2 (one
    line naming the reason) when its parameters are invalid."""
    stop = init_with_stop_signals(args)
    executor = make_executor()
    node = None
    try:
        node = make_node()
        executor.add_node(node)
        spin_until(executor, stop)
        wind_down = node.wind_down()
        if wind_down is not None:
            # A second SIGINT/SIGTERM ends the wind-down at once.
            stop.clear()
            done, seconds = wind_down
            spin_until(executor, stop, done, timeout=seconds)
    except USER_ERRORS as error:
        print(f'{name}: error: {error}', file=sys.stderr)
        return 2
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main_for(node_class, args=None):
    """main() of a node of this package: --help from its parameter schema, then spin_node."""
    argv = sys.argv if args is None else args
    name = node_class.NODE_NAME
    node_help(name, sys.modules[node_class.__module__].__doc__, name).parse_args(
        remove_ros_args(argv)[1:])
    return spin_node(node_class, name, args)
