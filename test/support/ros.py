"""DDS test helpers: a private Context per test, a probe node, condition waits, node processes.

Every wait is on a condition with a timeout, never a fixed sleep.
"""

import os
import signal
import subprocess
import time
from pathlib import Path

import rclpy
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from benchmarks.stream import curve_residuals
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    DIAGNOSTICS,
    NAMESPACE,
    PHASE,
    PHASE_JOINT,
    SETPOINTS,
    STATES,
    WINCH_SETPOINTS,
    resolve,
)
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import (
    STREAM_QOS,
    duration_msg,
    setpoint_of,
    stamp_ns,
    trajectory_msg,
)
from vcable_ros.params import Limits
from vcable_ros.stream import StreamChecker

from .package_files import BIN, ROOT

# The namespace every node of a test runs in, as launch's PushRosNamespace and vcable_bringup
# put them (the nodes hard-code none).
NAMESPACE_ARGS = ('-r', f'__ns:=/{NAMESPACE}')


class RosSession:
    """One rclpy Context with an executor: nodes added here share nothing with other tests.
    Every node of the context is in /vcable (a global `__ns` remap, which also overrides a
    node's own `namespace=`); `executor` is the package's (make_executor) or another."""

    def __init__(self, executor=SingleThreadedExecutor):
        self.context = Context()
        rclpy.init(context=self.context, args=['--ros-args', *NAMESPACE_ARGS])
        self.executor = executor(context=self.context)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def spin_until(self, condition, timeout=10.0, what='condition'):
        """Spin until `condition()`; after `timeout` s an AssertionError that names `what`
        (or `what()`, read then: what is still missing)."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                what = what() if callable(what) else what
                raise AssertionError(f'timed out after {timeout} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.02)

    def close(self):
        self.executor.shutdown()
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class Probe(Node):
    """Publishes phases and records everything the graph sends back."""

    def __init__(self, context, namespace=NAMESPACE):
        super().__init__('test_probe', namespace=namespace, context=context)
        self.phase_pub = self.create_publisher(JointTrajectory, PHASE, STREAM_QOS)
        self.phases = []
        self.setpoints = {topic: [] for topic in SETPOINTS}
        self.states = {1: [], 2: []}
        self.diagnostics = []
        self.create_subscription(JointTrajectory, PHASE, self.phases.append, STREAM_QOS)
        for topic in SETPOINTS:
            self.create_subscription(JointTrajectory, topic, self.setpoints[topic].append,
                                     STREAM_QOS)
        for i, name in enumerate(STATES, start=1):
            self.create_subscription(JointState, name, self.states[i].append, STREAM_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diagnostics.append, 50)
        self._stamp = 1_000_000_000

    def next_stamp(self):
        """Strictly increasing stamps on the node clock (the IK node refuses a phase older
        than max_phase_age), at least 1 µs apart."""
        self._stamp = max(self.get_clock().now().nanoseconds, self._stamp + 1_000)
        return self._stamp

    def publish_phase(self, alpha, alpha_dot=0.0, alpha_ddot=0.0, stamp=None, msg=None):
        """Publish a phase (or a ready-made message); returns its stamp in ns."""
        if msg is None:
            ns = self.next_stamp() if stamp is None else stamp
            msg = trajectory_msg(stamp_msg(ns), [PHASE_JOINT], [alpha], [alpha_dot],
                                 [alpha_ddot], duration_msg(0.0))
        self.phase_pub.publish(msg)
        return stamp_ns(msg.header.stamp)

    def matched(self, count=1):
        """True when the IK node's setpoint publishers and phase subscriber see us."""
        return (self.phase_pub.get_subscription_count() >= count and all(
            self.count_publishers(f'{self.get_namespace()}/{t}') >= 1 for t in SETPOINTS))

    def hears(self, *names):
        """Each of the probe's subscriptions to `names` has matched a publisher, on the
        reader's side: a volatile reader that matches after a writer has matched it misses
        what the writer sent in between (seen: a loaded test process heard only the last
        0.3 s of a 2.5 s motion started on the writers' count of subscribers)."""
        topics = {resolve(name, self.get_namespace()) for name in names}
        subscriptions = [s for s in self.subscriptions if s.topic_name in topics]
        return len(subscriptions) >= len(topics) and all(
            s.get_publisher_count() >= 1 for s in subscriptions)

    def latest_diagnostic_status(self, node_name):
        """The node's latest DiagnosticStatus on its work (a managed node's lifecycle
        status aside: see lifecycle_status), or None."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.startswith(f'{node_name}:') and not is_lifecycle(status):
                    return status
        return None

    def latest_diagnostic(self, node_name):
        """The values of latest_diagnostic_status, as a dict."""
        status = self.latest_diagnostic_status(node_name)
        return None if status is None else {kv.key: kv.value for kv in status.values}

    def diagnostic_since(self, node_name, since_ns):
        """The values of the node's first status on its work published at or after
        `since_ns` (its clock), as a dict, or None: the latest received may have been sent
        before, and still be in flight when what it reports is over."""
        for array in self.diagnostics:
            if stamp_ns(array.header.stamp) >= since_ns:
                for status in array.status:
                    if status.name.startswith(f'{node_name}:') and not is_lifecycle(status):
                        return {kv.key: kv.value for kv in status.values}
        return None


def is_lifecycle(status):
    """A managed node's `<node>: lifecycle` status (nodes.common.ManagedVcableNode)."""
    return status.name.endswith(': lifecycle')


def stream_checkers(probe, limits=Limits(), first_at=None):
    """Every setpoint the probe received, topic by topic, through the stream rules
    (vcable_ros.stream.StreamChecker): {topic: checker}."""
    checkers = {}
    for topic in SETPOINTS:
        cables = (1, 2) if topic == CABLE_SETPOINTS else (WINCH_SETPOINTS.index(topic) + 1,)
        start = None if first_at is None else tuple(first_at[c - 1] for c in cables)
        checker = checkers[topic] = StreamChecker(limits, cables=cables, first_at=start)
        for msg in probe.setpoints[topic]:
            checker.push(setpoint_of(msg))
    return checkers


def assert_stream_kept(probe, limits=Limits(), first_at=None, model=None):
    """Every setpoint the probe received keeps the stream rules, and each of
    cable_setpoints is a pose in a motion along the curve (interfaces.md: within 1e-9 m;
    l̇ and l̈ to rounding)."""
    for topic, checker in stream_checkers(probe, limits, first_at).items():
        assert checker.checked == len(probe.setpoints[topic])
        assert checker.violations == [], (topic, checker.violations[:3])
    points = [setpoint_of(msg) for msg in probe.setpoints[CABLE_SETPOINTS]]
    if points:
        residual, speed_left, accel_left = curve_residuals(points, model or CableModel(Geometry()))
        assert residual.max() <= 1e-9, f'{residual.max():.3g} m off the curve'
        assert speed_left.max() <= 1e-12 and accel_left.max() <= 1e-12


def activated(session, node, timeout=10.0):
    """A managed node that autostarts (IkNode) added to `session`, spun until it is active:
    a phase it receives before is counted, not served."""
    session.add(node)
    session.spin_until(lambda: node.lifecycle_state == 'active', timeout,
                       what=f'{node.get_name()} to activate')
    return node


def stamp_msg(ns):
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def setpoint_values(msg):
    """[positions..., velocities..., accelerations...] of a one-point trajectory."""
    point = msg.points[0]
    return [*point.positions, *point.velocities, *point.accelerations]


def write_params(path, sections):
    """A params file: `path` if it exists, else config/vcable.yaml, with per-node overrides."""
    source = path if path.exists() else ROOT / 'config' / 'vcable.yaml'
    document = yaml.safe_load(source.read_text())
    for node, values in sections.items():
        section = document.setdefault(f'/**/{node}', {'ros__parameters': {}})
        section['ros__parameters'].update(values)
    path.write_text(yaml.safe_dump(document))
    return path


class NodeProcess:
    """A console script of the package run as its own process, as deployed: in /vcable,
    as the launch file puts it."""

    def __init__(self, executable, *ros_args, log_dir):
        self.name = executable
        self.stderr_path = Path(log_dir) / f'{executable}-{time.monotonic_ns()}.log'
        self._stderr = open(self.stderr_path, 'w')
        self.process = subprocess.Popen(
            [str(BIN / executable), '--ros-args', *NAMESPACE_ARGS, *ros_args],
            stdout=subprocess.PIPE,
            stderr=self._stderr, text=True, env=dict(os.environ))

    def log(self):
        return self.stderr_path.read_text()

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """Send `sig`, wait for the exit; returns (exit code, stdout, stderr)."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
        try:
            out, _ = self.process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            out, _ = self.process.communicate()
        self._stderr.close()
        return self.process.returncode, out, self.log()
