"""ik_node over real DDS (localhost): setpoints at their due time, each refusal, the stop,
the hold and resume, parameter changes.  Every stream received is checked against the
stream rules (support.ros.assert_stream_kept)."""

import json
import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String
from std_srvs.srv import Trigger

from support.ros import (
    Probe,
    RosSession,
    activated,
    assert_stream_kept,
    setpoint_values,
    stamp_msg,
)
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    CONFIG,
    PHASE_JOINT,
    READY,
    RESUME,
    SETPOINTS,
    STATES,
    WINCH_SETPOINTS,
)
from vcable_ros.curve import curve_fit
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import LATCHED_QOS, STATE_QOS, stamp_ns, trajectory_msg
from vcable_ros.nodes.ik import REFUSALS, IkNode
from vcable_ros.params import NODE_SPECS
from vcable_ros.stream import PHASE_MAX, phase_at

RATE = 2 * math.pi / 20
# Timing windows wide enough for a slow or busy machine: the node and this probe share one
# process, and a phase waits for the executor; the defaults (0.1 s, 0.2 s) are for a node
# of its own.  The stamp_age tests stamp their phases 2 MAX_AGE away.
MAX_AGE = 1.9
LOOKAHEAD = 2.0


@pytest.fixture
def graph(request):
    """ik_node and a probe; the watchdog only fires in the tests that mark a short timeout."""
    marker = request.node.get_closest_marker('input_timeout')
    # Without a mark the longest the timing rules allow (input_timeout + a stream period
    # below the lookahead): only the tests that mark a short timeout see the watchdog.
    timeout = marker.args[0] if marker else LOOKAHEAD - 0.02
    session = RosSession()
    ik = activated(session, IkNode(context=session.context, parameter_overrides=[
        Parameter('input_timeout', value=timeout), Parameter('lookahead', value=LOOKAHEAD),
        Parameter('max_phase_age', value=MAX_AGE),
        # No winch states here: the first point is the model (require_measured off).
        Parameter('require_measured', value=False)]))
    probe = session.add(Probe(session.context))
    probe.ready = []
    probe.create_subscription(Bool, READY, lambda m: probe.ready.append(m.data),
                              LATCHED_QOS)
    session.spin_until(probe.matched, what='probe and ik_node to match')
    yield session, ik, probe
    session.close()


def wait_setpoints(session, probe, count):
    session.spin_until(lambda: all(len(probe.setpoints[t]) >= count for t in SETPOINTS),
                       what=f'{count} setpoints on every topic')


class Motion:
    """Phases at a constant rate on the probe's clock: α = start + RATE·(stamp − first)."""

    def __init__(self, probe, start=0.5, rate=RATE):
        self.probe, self.start, self.rate, self.first = probe, start, rate, None

    def publish(self):
        stamp = self.probe.next_stamp()
        self.first = stamp if self.first is None else self.first
        alpha = self.start + self.rate * (stamp - self.first) * 1e-9
        self.probe.publish_phase(alpha, self.rate, 0.0, stamp=stamp)
        return stamp, alpha, self.rate, 0.0


def paced(probe, publish, period_ns=10_000_000):
    """Publish when a stream period has passed on the clock since the last phase (a phase
    source runs at its rate; one faster than the IK node builds a backlog it drops)."""
    if probe.get_clock().now().nanoseconds < probe._stamp + period_ns:
        return 0
    publish()
    return 1


def expected(model, alpha, alpha_dot, alpha_ddot):
    """The timing contract: the model at the phase extrapolated by the lookahead."""
    return model.sample(*phase_at(alpha, alpha_dot, alpha_ddot, LOOKAHEAD))


def test_setpoints_are_the_model_at_their_due_time_with_stamps_preserved(graph):
    session, ik, probe = graph
    model = CableModel(Geometry())
    motion = Motion(probe)
    phases = [motion.publish() for _ in range(50)]
    wait_setpoints(session, probe, len(phases))
    for topic in SETPOINTS:
        assert len(probe.setpoints[topic]) == len(phases), topic
    for index, (stamp, *phase) in enumerate(phases):
        values = expected(model, *phase)
        both = probe.setpoints[CABLE_SETPOINTS][index]
        assert stamp_ns(both.header.stamp) == stamp
        assert stamp_ns(both.points[0].time_from_start) == LOOKAHEAD * 1e9
        assert list(both.joint_names) == ['cable_1', 'cable_2']
        assert setpoint_values(both) == pytest.approx(values, abs=1e-12)
        for cable in (0, 1):
            msg = probe.setpoints[WINCH_SETPOINTS[cable]][index]
            assert stamp_ns(msg.header.stamp) == stamp
            assert list(msg.joint_names) == [f'cable_{cable + 1}']
            assert setpoint_values(msg) == pytest.approx(values[cable::2], abs=1e-12)
    assert_stream_kept(probe)
    session.spin_until(lambda: probe.ready and probe.ready[-1], what='ik_ready true')


def msg_factory(probe):
    def msg(joint_names=(PHASE_JOINT,), positions=(0.4,), velocities=(0.0,),
            accelerations=(0.0,), points=1, stamp=None):
        ns = probe.next_stamp() if stamp is None else stamp
        m = trajectory_msg(stamp_msg(ns), list(joint_names), list(positions), list(velocities),
                           list(accelerations))
        m.points = m.points * points
        return m
    return msg


# One malformed or mistimed phase per refusal kind that concerns the message alone: dropped,
# nothing else changes.  (kind, keyword arguments of the message)
BAD_MESSAGES = [
    ('non_finite', dict(positions=(math.nan,))),
    ('non_finite', dict(velocities=(math.inf,))),
    ('non_finite', dict(accelerations=(-math.inf,))),
    ('phase_range', dict(positions=(1e308,))),
    ('phase_range', dict(positions=(-PHASE_MAX * (1 + 2**-52),))),
    ('phase_range', dict(velocities=(-1e308,))),
    ('shape', dict(joint_names=('phase',))),
    ('shape', dict(joint_names=(PHASE_JOINT, 'extra'))),
    ('shape', dict(velocities=())),
    ('shape', dict(accelerations=())),
    ('shape', dict(points=2)),
    ('shape', dict(points=0)),
    ('stale_stamp', dict(stamp='older')),
    ('stamp_age', dict(stamp='old')),
    ('stamp_age', dict(stamp='future')),
]


@pytest.mark.parametrize('kind, fields', BAD_MESSAGES)
def test_each_bad_message_is_refused_counted_and_the_next_phase_served(graph, kind, fields):
    session, ik, probe = graph
    good_before = probe.publish_phase(0.4)
    wait_setpoints(session, probe, 1)
    now = probe.get_clock().now().nanoseconds
    away = int(2 * MAX_AGE * 1e9)
    stamps = {'older': good_before - 5_000_000, 'old': now - away, 'future': now + away}
    if 'stamp' in fields:
        fields = dict(stamp=stamps[fields['stamp']])
    probe.publish_phase(None, msg=msg_factory(probe)(**fields))
    good_after = probe.publish_phase(0.4)
    # DDS keeps one publisher's order: a setpoint for the bad phase would come before this one.
    wait_setpoints(session, probe, 2)
    for topic in SETPOINTS:
        assert [stamp_ns(m.header.stamp) for m in probe.setpoints[topic]] == [good_before,
                                                                              good_after]
    assert ik.counts[kind] == 1
    assert sum(ik.counts[k] for k in REFUSALS) == 1 and ik.counts['holds'] == 0
    session.spin_until(lambda: (probe.latest_diagnostic('ik_node') or {}).get(kind) == '1',
                       timeout=5.0, what=f'/diagnostics to count the {kind} refusal')
    assert probe.latest_diagnostic('ik_node')['refused'] == '1'


def call_resume(session, probe):
    client = probe.create_client(Trigger, RESUME)
    session.spin_until(client.service_is_ready, what='resume service')
    future = client.call_async(Trigger.Request())
    session.spin_until(future.done, what='resume answer')
    return future.result()


@pytest.mark.parametrize('kind, fields', [('limit', dict(velocities=(50.0,))),
                                          ('limit', dict(accelerations=(100.0,))),
                                          ('jump', dict(positions=(0.4 + math.pi,)))])
def test_an_unservable_phase_stops_the_node_until_resume(graph, kind, fields):
    """fault_rejoin manual (the default): held after the refusal, valid phases are not
    served until `resume`, then the next one is."""
    session, ik, probe = graph
    probe.publish_phase(0.4)
    wait_setpoints(session, probe, 1)
    probe.publish_phase(None, msg=msg_factory(probe)(**fields))
    # From rest the stop is one point at rest where the cables are.
    wait_setpoints(session, probe, 2)
    session.spin_until(lambda: ik.stream.state.value == 'held', what='held')
    assert setpoint_values(probe.setpoints[CABLE_SETPOINTS][1]) == pytest.approx(
        [*setpoint_values(probe.setpoints[CABLE_SETPOINTS][0])[0:2], 0, 0, 0, 0])
    assert ik.counts[kind] == 1 and ik.counts['holds'] == 1
    assert kind in ik.last_refusal or ik.last_refusal
    probe.publish_phase(0.4)
    session.spin_until(lambda: ik.counts['held'] == 1, what='a phase not served while held')
    assert call_resume(session, probe).success
    served = probe.publish_phase(0.4)
    wait_setpoints(session, probe, 3)
    assert stamp_ns(probe.setpoints[CABLE_SETPOINTS][2].header.stamp) == served
    assert not call_resume(session, probe).success     # not held any more
    assert_stream_kept(probe)


@pytest.mark.input_timeout(0.1)
def test_watchdog_stops_by_a_deceleration_within_accel_max(graph):
    session, ik, probe = graph
    motion = Motion(probe, rate=3 * RATE)
    sent = set()
    while len(sent) < 30:
        paced(probe, lambda: sent.add(motion.publish()[0]))
        session.executor.spin_once(timeout_sec=0.002)
    session.spin_until(lambda: ik.stream.state.value == 'held', what='the stop to end')
    held_ns = ik.get_clock().now().nanoseconds
    wait_setpoints(session, probe, ik.counts['setpoints'])
    points = probe.setpoints[CABLE_SETPOINTS]
    # The stop follows the last phase served (a stall of this process longer than the
    # timeout may begin it before the 30th: what is checked is the stop itself).
    moving = 1 + max(i for i, m in enumerate(points) if stamp_ns(m.header.stamp) in sent)
    stop = points[moving:]
    speeds = [max(abs(v) for v in setpoint_values(m)[2:4]) for m in stop]
    assert len(stop) >= 3 and speeds[-1] == 0.0
    assert all(b <= a for a, b in zip(speeds, speeds[1:]))     # slowing down, never faster
    # A stop along the curve from the state of the last point sent, which lies under the
    # stop table (curve_bounds.CurveBounds.stoppable: 3·RATE is above it at some phases,
    # where the stream lags), one point per stream period (10 ms), the first one
    # period after the last point sent.  The rate is the command's at the last point
    # sent, read back from that point along the curve.
    values = setpoint_values(points[moving - 1])
    fit = curve_fit(ik.stream.model, values[0:2], values[2:4], values[4:6])
    assert 0.0 < abs(fit.alpha_dot) <= 3 * RATE * (1 + 1e-12)
    assert ik.stream.bounds.stoppable(fit.alpha, fit.alpha_dot)
    due = [stamp_ns(m.header.stamp) + stamp_ns(m.points[0].time_from_start) for m in points]
    assert due[moving] - due[moving - 1] == 10_000_000
    assert_stream_kept(probe)
    assert ik.counts['holds'] == 1 and ik.stale
    # The first report once held (one from the stop, also stale, may still be in flight).
    session.spin_until(lambda: probe.diagnostic_since('ik_node', held_ns), timeout=5.0,
                       what='a report once held')
    report = probe.diagnostic_since('ik_node', held_ns)
    assert report['input'] == 'stale' and report['state'] == 'held'


@pytest.mark.input_timeout(0.1)
def test_no_hold_when_the_platform_is_at_rest(graph):
    session, ik, probe = graph
    probe.publish_phase(0.5, 0.0, 0.0)
    wait_setpoints(session, probe, 1)
    # Wait past several timeouts on two setpoints reports (a period apart), not a sleep.

    def reports():
        return [s for a in probe.diagnostics for s in a.status if s.name == 'ik_node: setpoints']
    first = len(reports())
    session.spin_until(lambda: len(reports()) > first + 1, timeout=5.0,
                       what='two diagnostics reports')
    assert ik.counts['holds'] == 0 and ik.stream.state.value == 'waiting'
    assert all(len(probe.setpoints[t]) == 1 for t in SETPOINTS)


@pytest.mark.input_timeout(0.3)
def test_parameter_changes_refused_with_reason_or_at_a_pose_only(graph):
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(lambda: client.services_are_ready(), what='parameter services')
    for bad, reason in ((Parameter('length_min', value=2.0), 'must be below length_max'),
                        (Parameter('orientation', value='sideways'), 'orientation must be one of'),
                        (Parameter('max_phase_age', value=LOOKAHEAD + 0.5),
                         'must be below lookahead'),
                        (Parameter('fault_rejoin', value='sometimes'),
                         'fault_rejoin must be one of'),
                        (Parameter('m', value=-0.1), None),
                        (Parameter('anchors', value=[0.0, 0.0, 1.0]), None)):
        future = client.set_parameters([bad])
        session.spin_until(future.done, what=f'set {bad.name}')
        result = future.result().results[0]
        assert not result.successful, bad.name
        if reason:
            assert reason in result.reason
    assert ik.parameters.values['length_min'] == 0.05
    probe.publish_phase(0.7)
    wait_setpoints(session, probe, 1)
    assert setpoint_values(probe.setpoints[CABLE_SETPOINTS][0]) == pytest.approx(
        CableModel(Geometry()).sample(0.7, 0.0, 0.0), abs=1e-12)
    # A new trammel rod and the rod orientation: the cables at rest are no pose of that
    # mechanism (its curve passes elsewhere), so the change is refused with the distance.
    future = client.set_parameters_atomically([Parameter('m', value=0.3),
                                               Parameter('orientation', value='rod')])
    session.spin_until(future.done, what='refused change')
    result = future.result().result
    assert not result.successful and 'in the new geometry the cables at' in result.reason
    assert 'from every pose' in result.reason
    _, (residual,) = CableModel(Geometry(m=0.3, orientation='rod')).phase_from_lengths(
        setpoint_values(probe.setpoints[CABLE_SETPOINTS][0])[0:2])
    assert f'{residual * 1e3:.3f} mm' in result.reason
    assert ik.parameters.values['m'] == 0.25
    assert ik.counts['holds'] == 0
    assert_stream_kept(probe)


def test_a_cable_of_zero_length_is_refused_and_the_node_serves_on(graph):
    """A custom anchor where attachment 1 passes at phase 0 (tangent model: P = (a, 0),
    γ = 90°, so B1 = P + R(γ) b1 = (0.5, −0.5)): no cable direction there."""
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(client.services_are_ready, what='parameter services')
    future = client.set_parameters([Parameter('preset', value='custom'),
                                    Parameter('anchors', value=[0.5, -0.5, 0.05, 0.0])])
    session.spin_until(future.done, what='custom anchors')
    assert all(r.successful for r in future.result().results), future.result().results
    probe.publish_phase(0.0)     # at rest: the due phase is 0 too
    served = probe.publish_phase(2.0)
    wait_setpoints(session, probe, 1)
    assert ik.counts['limit'] == 1 and 'zero length' in ik.last_refusal
    assert [stamp_ns(m.header.stamp) for m in probe.setpoints[CABLE_SETPOINTS]] == [served]


def test_new_limits_must_let_the_cables_stop_where_they_are(graph):
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(client.services_are_ready, what='parameter services')
    # Due LOOKAHEAD later at phase 0.7: cable 2 at 0.768 m, moving.
    motion = Motion(probe, start=0.7 - RATE * LOOKAHEAD)
    motion.publish()
    wait_setpoints(session, probe, 1)
    speed = max(abs(v) for v in setpoint_values(probe.setpoints[CABLE_SETPOINTS][0])[2:4])
    for change, reason in ((Parameter('length_max', value=0.7), 'above length_max'),
                           (Parameter('speed_max', value=0.9 * speed), 'beyond speed_max')):
        future = client.set_parameters([change])
        session.spin_until(future.done, what=f'{change.name} change')
        result = future.result().results[0]
        assert not result.successful and reason in result.reason
        assert 'a stop from there would break the new limits' in result.reason
    assert ik.parameters.values['length_max'] == 1.5
    future = client.set_parameters([Parameter('speed_max', value=1.1 * speed)])
    session.spin_until(future.done, what='speed_max change above the speed')
    assert future.result().results[0].successful


def test_an_exception_in_a_callback_is_a_fault_the_node_reports_and_survives(graph):
    """Issue 25: a bug in a callback (here injected: the stream's serve, resume, the
    parameter check and a winch state raising) is never the node's end.  Tracking, the
    phase's exception stops the stream along the curve to a hold (a fault, fault_rejoin
    manual); /diagnostics says ERROR with the exception; the resume call, the parameter
    change and the state are answered or dropped; once the bug is gone, resume rejoins."""
    session, ik, probe = graph
    motion = Motion(probe)
    while ik.stream.state.value != 'tracking' or not ik.stream.moving:
        paced(probe, motion.publish)
        session.executor.spin_once(timeout_sec=0.002)

    def bug(*args):
        raise RuntimeError('injected bug')
    serve, ik.stream._serve = ik.stream._serve, bug
    motion.publish()
    session.spin_until(lambda: ik.stream.state.value == 'held', what='the stop to a hold')
    session.spin_until(lambda: ik.counts['phases'] == len(probe.phases),
                       what='every phase taken')
    assert ik.stream.cause.value == 'fault' and ik.counts['holds'] == 1
    # Each phase in flight met the bug too: every one counted, none served.
    errors = ik.internal_errors
    assert errors >= 1 and "_on_phase: RuntimeError('injected bug')" == ik.last_internal_error
    wait_setpoints(session, probe, ik.counts['setpoints'])
    assert_stream_kept(probe)
    stop = probe.setpoints[CABLE_SETPOINTS]
    assert len(stop) >= 3 and setpoint_values(stop[-1])[2:] == [0.0] * 4

    def error_status():
        status = probe.latest_diagnostic_status('ik_node')
        return status is not None and status.level == DiagnosticStatus.ERROR and status
    session.spin_until(error_status, timeout=5.0, what='ERROR on /diagnostics')
    status = error_status()
    assert "RuntimeError('injected bug')" in status.message and '_on_phase' in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values['internal_errors'] == str(errors) and 'injected' in values['last_internal_error']
    # Every other kind of callback: answered, refused or dropped, counted.
    resume, ik.stream.resume = ik.stream.resume, bug
    answer = call_resume(session, probe)
    assert not answer.success and 'injected bug' in answer.message
    ik.parameters._check_running, check = bug, ik.parameters._check_running
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(client.services_are_ready, what='parameter services')
    future = client.set_parameters([Parameter('catchup_max', value=1.0)])
    session.spin_until(future.done, what='the parameter change answered')
    result = future.result().results[0]
    assert not result.successful and 'injected bug' in result.reason
    ik._on_state, on_state = bug, ik._on_state
    probe.create_publisher(JointState, STATES[0], STATE_QOS).publish(
        JointState(name=['cable_1'], position=[0.5]))
    session.spin_until(lambda: ik.internal_errors == errors + 3, what='the state guarded')
    assert ik.parameters.values['catchup_max'] == math.pi / 2
    # The bug gone: resume rejoins, the next phase is served.
    ik.stream._serve, ik.stream.resume = serve, resume
    ik.parameters._check_running, ik._on_state = check, on_state
    assert call_resume(session, probe).success
    served = ik.counts['setpoints']
    while ik.counts['setpoints'] < served + 5:
        paced(probe, motion.publish)
        session.executor.spin_once(timeout_sec=0.002)
    wait_setpoints(session, probe, ik.counts['setpoints'])
    assert_stream_kept(probe)


def test_garbage_parameter_values_are_refused_with_a_reason_while_moving(graph):
    """Issue 25: NaN, ±inf, ±1e308 and subnormals for every number parameter, each
    proposed to ik_node's own check while it tracks (rclpy's descriptors aside, which
    refuse some before): a result, refused with its reason or admitted, never an
    exception; nothing changes, the node serves on."""
    session, ik, probe = graph
    motion = Motion(probe)
    while ik.stream.state.value != 'tracking' or not ik.stream.moving:
        paced(probe, motion.publish)
        session.executor.spin_once(timeout_sec=0.002)
    values = dict(ik.parameters.values)
    garbage = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324)
    for name, value in values.items():
        if isinstance(value, float):
            proposals = garbage
        elif isinstance(value, list) and value and isinstance(value[0], float):
            proposals = [[g] * len(value) for g in garbage]
        else:
            continue
        for proposal in proposals:
            result = ik.parameters._check([Parameter(name, value=proposal)])
            assert result.successful or result.reason, (name, proposal)
            finite = all(map(math.isfinite, proposal if isinstance(proposal, list)
                             else [proposal]))
            # A limit that may be off (jerk_max: .inf) admits +inf, and only that.
            off = NODE_SPECS['ik_node'][name].infinite and proposal == math.inf
            assert finite or off or not result.successful, (name, proposal)
    assert ik.parameters.values == values and ik.internal_errors == 0
    served = ik.counts['setpoints']
    while ik.counts['setpoints'] < served + 5:
        paced(probe, motion.publish)
        session.executor.spin_once(timeout_sec=0.002)
    assert ik.stream.state.value == 'tracking'
    wait_setpoints(session, probe, ik.counts['setpoints'])
    assert_stream_kept(probe)


def test_jerk_max_inf_from_a_params_file_and_by_a_change(tmp_path):
    """jerk_max may be .inf (the limit off): from a params file at start-up (rcl's YAML
    .inf) and by a parameter change, carried by vcable_config; a finite one (the stream keeps
    no jerk limit yet), NaN, a non-positive number and a string are refused with the reason,
    and change nothing."""
    path = tmp_path / 'params.yaml'
    path.write_text('/vcable/ik_node:\n  ros__parameters:\n    jerk_max: .inf\n')
    session = RosSession()
    try:
        ik = activated(session, IkNode(context=session.context, cli_args=[
            '--ros-args', '--params-file', str(path)], parameter_overrides=[
            Parameter('require_measured', value=False)]))
        probe = session.add(Probe(session.context))
        configs = []
        probe.create_subscription(String, CONFIG, lambda m: configs.append(json.loads(m.data)),
                                  LATCHED_QOS)
        session.spin_until(lambda: configs, what='vcable_config')
        assert ik.parameters.values['jerk_max'] == math.inf == ik.stream.limits.jerk_max
        assert configs[-1]['parameters']['jerk_max'] is None    # JSON has no inf: null
        client = AsyncParameterClient(probe, 'ik_node')
        session.spin_until(client.services_are_ready, what='parameter services')

        def change(value):
            future = client.set_parameters([Parameter('jerk_max', value=value)])
            session.spin_until(future.done, what=f'set jerk_max {value!r}')
            return future.result().results[0]

        assert change(math.inf).successful
        # The stream keeps no jerk limit yet: a finite one is refused, not ignored.
        for value, reason in ((2.5, 'keeps no jerk limit yet'), (math.nan, 'out of range'),
                              (-1.0, 'out of range'), (0.0, 'out of range'), ('x', 'type')):
            result = change(value)
            assert not result.successful and reason in result.reason, (value, result.reason)
        assert ik.parameters.values['jerk_max'] == math.inf
    finally:
        session.close()
