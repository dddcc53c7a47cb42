"""What every node shares: QoS, parameters from the schema, messages, diagnostics, the
managed-node base, main()."""

import argparse
import functools
import math
import sys
import time
import traceback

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
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .. import contract, params, stop
from ..contract import DIAGNOSTICS, PHASE_JOINT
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


def declare(node, name, spec):
    """Declare parameter `name` of `spec` on `node`; returns its value."""
    return node.declare_parameter(name, spec.default, _descriptor(name, spec)).value


class SchemaParameters:
    """Declares a node's parameters from params.NODE_SPECS and guards every change.

    A proposed change is merged with the current values and validated as a
    whole, then by `check(values)` if given (what only the running node knows);
    an invalid one is refused with the reason and changes nothing.
    `apply(values)` is called with the checked values on `load()` and after each
    accepted change.  A plain node loads at once; a managed one passes load=False and
    loads in configure (ParameterError: the reason to refuse it), `unload()` in release:
    unloaded, any change rclpy's own descriptors admit is taken, for the next load to judge
    as a whole.
    """

    def __init__(self, node, schema, apply, check=None, load=True):
        self._node, self._schema, self._apply = node, schema, apply
        self._check_running = check
        self._specs = params.NODE_SPECS[schema]
        for name, spec in self._specs.items():
            # A base class may have declared its own already (ManagedVcableNode: autostart).
            if not node.has_parameter(name):
                declare(node, name, spec)
        self.values = None
        node.add_on_set_parameters_callback(node.guarded(self._check, answer=_refused_change))
        node.add_post_set_parameters_callback(node.guarded(self._changed))
        if load:
            self.load()

    def load(self):
        """Validate the current values as a whole and apply them (ParameterError)."""
        self.values = params.validate(self._schema, {
            n: self._node.get_parameter(n).value for n in self._specs})
        self._apply(self.values)

    def unload(self):
        self.values = None

    def _proposed(self, parameters):
        values = dict(self.values)
        values.update({p.name: p.value for p in parameters if p.name in values})
        return values

    def _check(self, parameters):
        if self.values is None:
            return SetParametersResult(successful=True)
        try:
            values = params.validate(self._schema, self._proposed(parameters))
            if self._check_running is not None:
                self._check_running(values)
        except params.ParameterError as error:
            self._node.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _changed(self, parameters):
        if self.values is None:
            return
        self.values = params.validate(self._schema, self._proposed(parameters))
        self._apply(self.values)


def _refused_change(error, parameters):
    """A parameter change whose check raised: refused, nothing changed."""
    return SetParametersResult(successful=False, reason=f'internal error: {error!r}')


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
    """A node of this package, reporting on /diagnostics.  Its namespace is the caller's:
    the ROS arguments (`-r __ns:=/vcable`, which launch's PushRosNamespace passes), or
    `namespace=` (vcable_bringup); none is hard-coded here."""

    NODE_NAME = None

    DIAGNOSTICS_PERIOD = 1.0   # s

    def __init__(self, node_name=None, **kwargs):
        super().__init__(node_name or self.NODE_NAME, **kwargs)
        # The device this node's statuses are about (health.py): the node itself by default.
        self.hardware_id = self.get_fully_qualified_name()
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                       qos_profile(contract.MINIMUM_QOS))
        self._rate_marks = {}
        self._recent = {}
        self._warned_at = {}
        self._started_ns = self.get_clock().now().nanoseconds
        self.internal_errors = 0       # unexpected exceptions the guard caught
        self.last_internal_error = ''
        self._traced = set()           # callbacks whose traceback has been logged
        self.create_timer(self.DIAGNOSTICS_PERIOD, self.guarded(self.diagnose))

    def guarded(self, callback, name=None, answer=None):
        """`callback` as it is registered with rclpy (a subscription, timer, service or
        parameter callback): an exception escaping it, which would end the executor's spin
        and the node, is a fault of the node instead.  Every input is judged and refused
        with its reason before this, so what reaches it is a bug: logged with its
        traceback the first time in each callback (then one line a second), counted
        (`internal_errors`, `last_internal_error`), and handed to `on_internal_error`.
        The guarded callback then returns `answer(error, *args)` (a service's response, a
        parameter check's result), or None."""
        name = name or callback.__name__

        @functools.wraps(callback)
        def guard(*args):
            try:
                return callback(*args)
            except Exception as error:
                self._caught(name, error)
                return None if answer is None else answer(error, *args)
        return guard

    def _caught(self, name, error):
        self.internal_errors += 1
        self.last_internal_error = f'{name}: {error!r}'
        log = self.get_logger()
        if name not in self._traced:
            self._traced.add(name)
            log.error(f'unexpected exception in {name}, a fault (the node carries on):\n'
                      + ''.join(traceback.format_exception(error)))
        elif self.due(('internal', name), 1.0):
            log.error(f'unexpected exception in {name} ({self.internal_errors} in all): '
                      f'{error!r}')
        try:
            self.on_internal_error()
        except Exception as second:
            log.error(f'on_internal_error failed too: {second!r}\n'
                      + ''.join(traceback.format_exception(second)))

    def on_internal_error(self):
        """What a node does after a guarded callback raised (IkNode: stops along the curve)."""

    def diagnose(self):
        """Every DIAGNOSTICS_PERIOD: this node's statuses on /diagnostics."""
        self.report()

    def report(self):
        """Publish this node's status on /diagnostics."""
        raise NotImplementedError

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


# Where a transition ends when its hook succeeds (design.ros2.org, "Managed nodes").
GOALS = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
         'cleanup': 'unconfigured', 'shutdown': 'finalized'}
SUCCESS, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                           TransitionCallbackReturn.ERROR)


class Refused(Exception):
    """A transition a hook cannot make now, and why: rclpy's FAILURE, the node stays where
    it was.  `level` is the lifecycle status's: WARN, or ERROR where an operator must act
    on the hardware first (ik_node's activate: winches where no stream can start)."""

    def __init__(self, reason, level=DiagnosticStatus.WARN):
        super().__init__(reason)
        self.level = level


class StartFailed(Exception):
    """autostart could not configure the node: the process has nothing to do (exit 2)."""


class ManagedVcableNode(VcableNode, LifecycleNode):
    """A VcableNode under the ROS 2 managed-node state machine (rclpy.lifecycle, rclpy
    7.1.5).  As every rclpy LifecycleNode it answers `<node>/change_state`, `get_state`,
    `get_available_states`, `get_available_transitions` and `get_transition_graph` and
    publishes `<node>/transition_event`.  A subclass implements the hooks it needs; each
    returns nothing, or raises Refused(reason) or any other exception:

    configure()   unconfigured -> inactive: read and check the parameters, build the rest.
    activate()    inactive -> active: check that the node may start.  Lifecycle publishers
                  (create_lifecycle_publisher) are enabled only after it returns, so a
                  refused activation cannot have sent anything through them.
    deactivate()  active -> inactive: bring what the node drives to rest, returning once
                  it is at rest.  Lifecycle publishers are disabled only after it returns,
                  so what it publishes goes out; a stop that takes time streams from here
                  with `paced` (the executor waits on the transition, as on every rclpy
                  transition).
    rest()        ErrorProcessing after a transition from active (deactivate, shutdown)
                  failed: finish bringing what the node drives to rest from wherever the
                  failed hook left it, before the publishers are disabled.  By default
                  deactivate() again, so it must take over from a partial one.
    release()     cleanup, shutdown, ErrorProcessing: drop what configure built.  It is
                  also called after a refused configure, so it must cope with a partial one.

    `active` is true from a successful activate until the way out of active has
    succeeded (deactivate(), then the publishers disabled: deactivate, and shutdown before
    its release), or ErrorProcessing begins: what a callback checks before it serves.  A
    refused deactivate leaves the node active and serving; a shutdown ends not active
    whatever its outcome.
    Refused is FAILURE: the node stays in its state (a refused shutdown still ends
    finalized, as rcl_lifecycle has it).  Any other exception is ERROR: the
    node goes through ErrorProcessing (rest() if it was active, lifecycle publishers
    disabled, release()) to unconfigured, or to finalized if one of those raises.  Each
    outcome is logged (a traceback only for ERROR) and published as the `<node>: lifecycle`
    status, kept until the next transition.  shutdown from active runs deactivate()
    first; destroy_node() shuts a node down that is not finalized yet, so a stop goes out
    before the node does.  The parameter `autostart` (params.LIFECYCLE) drives configure
    -> activate at the first spin, as Nav2's does (nav2_util::LifecycleNode::autostart, a
    0 s timer); a refused configure there raises StartFailed, a refused activate leaves
    the node inactive.
    """

    def __init__(self, node_name=None, **kwargs):
        super().__init__(node_name, **kwargs)
        self._guard_change_state()
        self.lifecycle_status = (DiagnosticStatus.OK, 'unconfigured', {})
        # Active and serving: a plain attribute for the hot path (reading the state machine
        # through rclpy costs ~2 us, measured).
        self.active = False
        self._autostart_timer = None
        if declare(self, 'autostart', params.LIFECYCLE['autostart']):
            self._autostart_timer = self.create_timer(0.0, self._autostart)

    def _guard_change_state(self):
        """rclpy 7.1.5 lets the RCLError of a transition that is not available from the
        current state (ChangeState by id) escape the service callback, which ends the
        executor's spin and the node (fixed after Jazzy's release, ros2/rclpy#1319): answer
        success = false instead, as for an unknown label."""
        service = self._service_change_state
        answer = service.callback

        def guarded(request, response):
            try:
                return answer(request, response)
            except _rclpy.RCLError:
                transition = request.transition.label or request.transition.id
                self.get_logger().warning(f'change_state: no transition {transition} from '
                                          f'{self.lifecycle_state}')
                response.success = False
                return response
        service.callback = guarded

    @property
    def lifecycle_state(self):
        """The label of the current state ('unconfigured', 'inactive', 'active', ...)."""
        return self._state_machine.current_state[1]

    # The hooks: what a subclass does in each transition (see the class docstring).
    def configure(self):
        pass

    def activate(self):
        pass

    def deactivate(self):
        pass

    def rest(self):
        self.deactivate()

    def release(self):
        pass

    # rclpy's transition callbacks, each `state` being the state the transition starts from.
    def on_configure(self, state):
        return self._transition('configure', state, self.configure, undo=self.release)

    def on_activate(self, state):
        return self._transition('activate', state, self.activate,
                                lambda: self._entities(LifecycleNode.on_activate, state),
                                self._serve)

    def on_deactivate(self, state):
        return self._transition('deactivate', state, *self._stopping(state))

    def on_cleanup(self, state):
        return self._transition('cleanup', state, self.release)

    def on_shutdown(self, state):
        steps = self._stopping(state) if state.label == 'active' else ()
        outcome = self._transition('shutdown', state, *steps, self.release)
        self.active = False     # finalized whatever the outcome (rcl_lifecycle)
        return outcome

    def _stopping(self, state):
        """The steps out of active: the hook, the publishers disabled, then not serving."""
        return (self.deactivate, lambda: self._entities(LifecycleNode.on_deactivate, state),
                self._unserve)

    def on_error(self, state):
        """ErrorProcessing (`state`: where the failed transition began): from active, rest();
        nothing more goes out, release(); SUCCESS ends unconfigured."""
        level, message, values = self.lifecycle_status
        self.active = False
        done = 'released'
        try:
            if state.label == 'active':      # a stop the failed hook began is finished
                self.rest()
                done = 'at rest, released'
            self._entities(LifecycleNode.on_deactivate, state)
            self.release()
        except Exception as error:
            self.get_logger().error(f'error processing failed, finalized: {error!r}\n'
                                    f'{traceback.format_exc()}')
            self._report_transition(level, f'{message}; error processing failed: {error}',
                                    values, 'finalized')
            return FAILURE
        self.get_logger().info(f'error processed: {done}, unconfigured')
        self._report_transition(level, f'{message}; {done}', values, 'unconfigured')
        return SUCCESS

    def _serve(self):
        self.active = True

    def _unserve(self):
        self.active = False

    def _entities(self, callback, state):
        """rclpy's own transition callback: every managed entity (lifecycle publisher)."""
        if callback(self, state) is not SUCCESS:
            raise RuntimeError(f'a managed entity failed {callback.__name__}')

    def _transition(self, name, state, *steps, undo=None):
        """Run a transition's steps; rclpy's return code, logged and reported."""
        values = {'transition': name, 'from': state.label}
        try:
            try:
                for step in steps:
                    step()
            except Refused:
                if undo is not None:
                    undo()
                raise
        except Refused as refusal:
            message = f'{name} refused: {refusal}'
            # rcl_lifecycle finalizes a node whose shutdown fails all the same.
            after = 'finalized' if name == 'shutdown' else state.label
            log = self.get_logger()
            (log.error if refusal.level == DiagnosticStatus.ERROR else log.warning)(
                f'{message}; {after}')
            self._report_transition(refusal.level, message, values, after)
            return FAILURE
        except Exception as error:
            message = f'{name} failed: {error}'
            self.get_logger().error(f'{message}\n{traceback.format_exc()}')
            self._report_transition(DiagnosticStatus.ERROR, message, values, 'errorprocessing')
            return ERROR
        self.get_logger().info(f'{name}: {state.label} -> {GOALS[name]}')
        self._report_transition(DiagnosticStatus.OK, GOALS[name], values, GOALS[name])
        return SUCCESS

    def _report_transition(self, level, message, values, state):
        """Keep the outcome for every report and publish it now, in the state it leads to
        (the state machine moves there only once the callback has returned)."""
        self.lifecycle_status = (level, message, values)
        self.publish_diagnostics('lifecycle', level, message, {'state': state, **values})

    def diagnose(self):
        """The lifecycle status in every state; report() once configured."""
        level, message, values = self.lifecycle_status
        state = self.lifecycle_state
        self.publish_diagnostics('lifecycle', level, message, {'state': state, **values})
        if state in ('inactive', 'active'):
            self.report()

    def paced(self, period, limit):
        """Node-clock times t0, t0 + period, ... (ns), each yielded once the steady clock
        reaches it, for a hook that streams (deactivate's stop).  The executor waits on the
        transition, so no timer can pace it and, under use_sim_time, no /clock message moves
        ROS time meanwhile: the times follow from t0.  TimeoutError past `limit` s."""
        t0_ns = self.get_clock().now().nanoseconds
        period_ns = int(round(period * 1e9))
        start_ns = time.monotonic_ns()
        for offset in range(0, int(limit * 1e9) + 1, period_ns):
            wait = start_ns + offset - time.monotonic_ns()
            if wait > 0:
                time.sleep(wait * 1e-9)
            yield t0_ns + offset
        raise TimeoutError(f'still streaming after {limit} s')

    def _autostart(self):
        # The 0 s timer can fire again before its destruction reaches the executor.
        if self._autostart_timer is None:
            return
        self.destroy_timer(self._autostart_timer)
        self._autostart_timer = None
        self.get_logger().info('autostart: configure, then activate')
        if self.trigger_configure() is not SUCCESS:
            raise StartFailed(self.lifecycle_status[1])
        self.trigger_activate()

    def destroy_node(self):
        if self.context.ok() and self.lifecycle_state != 'finalized':
            self.trigger_shutdown()
        super().destroy_node()


def _format(value):
    if isinstance(value, float):
        return f'{value:.6g}' if math.isfinite(value) else str(value)
    return str(value)


# A node cannot start with these; the message says why (no traceback for a user mistake).
USER_ERRORS = (params.ParameterError, InvalidParameterTypeException,
               InvalidParameterValueException, StartFailed)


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
    (test/nodes/test_common.py).  It serves a LifecycleNode's services, which are plain
    services (test/nodes/test_lifecycle.py)."""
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
    line naming the reason) when its parameters are invalid.  A managed node's shutdown
    on destroy_node is its last word (ik_node: the stop along the curve)."""
    stop = init_with_stop_signals(args)
    executor = make_executor()
    node = None
    try:
        node = make_node()
        executor.add_node(node)
        spin_until(executor, stop)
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
