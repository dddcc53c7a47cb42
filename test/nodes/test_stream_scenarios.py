"""The setpoint stream through faults, over real DDS (issue 9, "Proof").

Each scenario runs the nodes in one process (each its own node, talking over DDS on
localhost) with an outside probe subscribed to every setpoint topic; every message it
received is checked against the stream rules (support.ros.assert_stream_kept).  Timing
windows are widened for a loaded machine (WIDE): the rules do not depend on them.
"""

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from support.ros import (
    Probe,
    RosSession,
    activated,
    assert_stream_kept,
    setpoint_values,
    stamp_msg,
)
from vcable_ros.contract import CABLE_SETPOINTS, JOINT_STATES, RESUME
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import stamp_ns
from vcable_ros.nodes.ik import IkNode
from vcable_ros.nodes.trajectory import TrajectoryNode
from vcable_ros.nodes.winch_sim import WinchSimNode
from vcable_ros.params import Limits
from vcable_ros.profiles import PhaseProfile

# input_timeout + a stream period below the lookahead (the timing rules).
WIDE = {'lookahead': 0.6, 'max_phase_age': 0.25, 'input_timeout': 0.55}
PROFILE = PhaseProfile(period=20.0, cycles=0, profile='smooth', ramp_time=2.0)
MODEL = CableModel(Geometry())
START = MODEL.sample(0.0, 0.0, 0.0)[0:2]     # the cable lengths at the trajectory's start


def parameters(values):
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.fixture
def ros():
    session = RosSession()
    probe = session.add(Probe(session.context))
    yield session, probe
    session.close()


def ik_node(session, **extra):
    """The IK node; without winch states (the probe alone) the first point is the model."""
    return activated(session, IkNode(context=session.context, parameter_overrides=parameters(
        {**WIDE, 'require_measured': False, **extra})))


def winches(session, lengths):
    return [session.add(WinchSimNode(node_name=f'winch_sim_{i}', context=session.context,
                                     parameter_overrides=parameters(
                                         {'winch': i, 'initial_length': length})))
            for i, length in enumerate(lengths, start=1)]


def trajectory_node(session, **extra):
    return session.add(TrajectoryNode(context=session.context, parameter_overrides=parameters(
        {'cycles': 0, 'start_delay': 0.0, **extra})))


def moving_phases(probe):
    return [m for m in probe.phases if stamp_ns(m.points[0].time_from_start) > 0]


def served_stamps(probe):
    return {stamp_ns(m.header.stamp) for m in probe.setpoints[CABLE_SETPOINTS]}


class PhaseSource:
    """The probe as a trajectory node: the profile's phase at the clock, every 10 ms."""

    def __init__(self, probe, offset=0.0):
        self.probe, self.offset = probe, offset
        self.t0 = probe.get_clock().now().nanoseconds
        self.last = 0

    def step(self):
        now = self.probe.get_clock().now().nanoseconds
        if now - self.last >= 10_000_000:
            self.last = now
            self.probe.publish_phase(*PROFILE.at(self.offset + (now - self.t0) * 1e-9),
                                     stamp=now)

    def run(self, session, condition, timeout=15.0, what='condition'):
        session.spin_until(lambda: self.step() or condition(), timeout, what)


def test_winches_away_from_the_start_are_approached_then_the_motion_served(ros):
    session, probe = ros
    away = MODEL.sample(2.0, 0.0, 0.0)[0:2]     # parked at a pose 2 rad from the start
    winches(session, away)
    ik = ik_node(session, require_measured=True)
    session.spin_until(lambda: ik.stream._measured == away, what='the winch states')
    trajectory = trajectory_node(session, wait_for_subscribers=2)
    session.spin_until(lambda: len(moving_phases(probe)) > 100, timeout=30.0,
                       what='the motion to run for a second')
    first = probe.setpoints[CABLE_SETPOINTS][0]
    assert setpoint_values(first)[0:2] == pytest.approx(away, abs=1e-12)
    # The first moving phase is served: the IK node was ready before the motion began.
    assert stamp_ns(moving_phases(probe)[0].header.stamp) in served_stamps(probe)
    assert trajectory.ik_ready and ik.counts['discontinuous'] == 0 and ik.counts['holds'] == 0
    assert_stream_kept(probe, first_at=away)
    winch_report = probe.latest_diagnostic('winch_sim_1')
    assert winch_report is None or winch_report['stream_violations'] == '0'


def test_stalled_input_stops_and_rejoins_the_advanced_trajectory(ros):
    session, probe = ros
    ik = ik_node(session)      # stall_rejoin auto, the default
    session.spin_until(probe.matched, what='probe and ik_node')
    source = PhaseSource(probe, offset=3.0)
    source.run(session, lambda: ik.counts['setpoints'] > 100, what='tracking')
    session.spin_until(lambda: ik.stream.state.value == 'held', what='the stop after the stall')
    assert ik.counts['holds'] == 1 and ik.stale
    # The trajectory went on meanwhile: it comes back 2 s further on.
    source.offset += 2.0
    source.run(session, lambda: ik.stream.state.value == 'tracking', what='the rejoin')
    source.run(session, lambda: ik.counts['setpoints'] > ik.counts['phases'] - 50,
               what='some tracking after the rejoin')
    assert_stream_kept(probe)


def test_trajectory_node_killed_and_restarted_mid_motion(ros):
    session, probe = ros
    ik = ik_node(session, stall_rejoin='manual')
    trajectory = trajectory_node(session)
    session.spin_until(lambda: len(moving_phases(probe)) > 150, timeout=30.0, what='motion')
    session.executor.remove_node(trajectory)
    trajectory.destroy_node()     # as a SIGKILL: no last word
    session.nodes.remove(trajectory)
    session.spin_until(lambda: ik.stream.state.value == 'held', what='the stop')
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) == ik.counts['setpoints'],
                       what='the stop to arrive')
    held_at = len(probe.setpoints[CABLE_SETPOINTS])
    restarted = trajectory_node(session)
    seen = len(probe.phases)
    session.spin_until(lambda: len(probe.phases) > seen + 50, what='the restarted start phase')
    # stall_rejoin manual: held, the new trajectory waits at its start (ik_ready false).
    assert len(probe.setpoints[CABLE_SETPOINTS]) == held_at and not restarted.ik_ready
    client = probe.create_client(Trigger, RESUME)
    session.spin_until(client.service_is_ready, what='resume service')
    future = client.call_async(Trigger.Request())
    session.spin_until(future.done, what='resume')
    assert future.result().success
    session.spin_until(lambda: restarted.ik_ready and len(moving_phases(probe)) > 250,
                       timeout=30.0, what='the restarted motion')
    assert ik.counts['holds'] == 1
    assert_stream_kept(probe)


def test_one_phase_on_the_far_side_is_refused_and_the_node_stops(ros):
    session, probe = ros
    ik = ik_node(session)      # fault_rejoin manual, the default
    session.spin_until(probe.matched, what='probe and ik_node')
    source = PhaseSource(probe, offset=4.0)
    source.run(session, lambda: ik.counts['setpoints'] > 50, what='tracking')
    alpha, alpha_dot, alpha_ddot = PROFILE.at(4.0 + (source.last - source.t0) * 1e-9)
    probe.publish_phase(alpha + math.pi, alpha_dot, alpha_ddot)
    source.run(session, lambda: ik.stream.state.value == 'held', what='the stop')
    assert ik.counts['jump'] == 1 and 'catch-up bound' in ik.last_refusal
    source.run(session, lambda: ik.counts['held'] > 20, what='phases not served while held')
    assert_stream_kept(probe)


def test_limits_lowered_mid_motion_stop_within_the_new_limits(ros):
    session, probe = ros
    # The source pauses while the change is judged (the new limits' stop tables are built,
    # some 0.2 s, more on a loaded machine): a timeout the pause cannot reach.
    ik = ik_node(session, lookahead=1.5, input_timeout=1.4)
    session.spin_until(probe.matched, what='probe and ik_node')
    source = PhaseSource(probe, offset=2.0)     # cruise starts: cable speeds rise
    source.run(session, lambda: ik.counts['setpoints'] > 30, what='tracking')
    speed = max(abs(v) for v in setpoint_values(probe.setpoints[CABLE_SETPOINTS][-1])[2:4])
    lowered = 1.2 * speed
    result = ik.set_parameters([Parameter('speed_max', value=lowered),
                                Parameter('accel_max', value=0.5)])
    assert all(r.successful for r in result)
    changed_at = ik.counts['setpoints']
    source.run(session, lambda: ik.stream.state.value == 'held', timeout=30.0,
               what='a refusal under the new limits, and the stop')
    assert ik.counts['limit'] >= 1 and 'speed_max' in ik.last_refusal, (ik.counts,
                                                                         ik.last_refusal)
    assert_stream_kept(probe)
    # Everything after the change keeps the new limits (the refusal stops the motion).
    new = Limits(speed_max=lowered, accel_max=0.5)
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) >= ik.counts['setpoints'],
                       what='every setpoint')
    for msg in probe.setpoints[CABLE_SETPOINTS][changed_at:]:
        lengths, speeds, accels = (setpoint_values(msg)[k:k + 2] for k in (0, 2, 4))
        assert all(new.within(*values) for values in zip(lengths, speeds, accels))


def test_ik_node_started_after_the_trajectory_runs(ros):
    session, probe = ros
    away = MODEL.sample(1.0, 0.0, 0.0)[0:2]
    winches(session, away)
    trajectory_node(session, wait_for_ready=False)    # a recorder (the probe) is enough
    session.spin_until(lambda: len(moving_phases(probe)) > 100, timeout=30.0, what='motion')
    ik = ik_node(session, require_measured=True)
    session.spin_until(lambda: ik.stream.state.value == 'tracking', timeout=30.0,
                       what='the late ik_node to join the live motion')
    # The probe discovers the new publishers while their first points go out: the approach
    # began at the measured lengths (white box), and what arrived keeps the rules.
    assert ik.stream.first_pose[0] == pytest.approx(1.0, abs=1e-9)
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) > 10, what='setpoints')
    assert_stream_kept(probe)


def test_a_subscriber_matched_first_does_not_start_the_motion(ros):
    session, probe = ros
    trajectory = trajectory_node(session)     # wait_for_subscribers 1: the probe matches
    session.spin_until(lambda: len(probe.phases) > 30, what='the start phase at rest')
    assert not moving_phases(probe) and not trajectory.ik_ready
    ik = ik_node(session)
    session.spin_until(lambda: len(moving_phases(probe)) > 50, timeout=30.0, what='the motion')
    assert stamp_ns(moving_phases(probe)[0].header.stamp) in served_stamps(probe)
    assert ik.counts['discontinuous'] == 0
    assert_stream_kept(probe)
    assert setpoint_values(probe.setpoints[CABLE_SETPOINTS][0])[0:2] == pytest.approx(START)


class Lengths:
    """A driver's measured lengths: joint_states as ros2_control's joint_state_broadcaster
    publishes them (every joint of the robot, best effort: SensorDataQoS), every 10 ms."""

    def __init__(self, probe, lengths, names=('shoulder', 'cable_2', 'wrist', 'cable_1')):
        by_name = {'cable_1': lengths[0], 'cable_2': lengths[1]}
        self.msg = JointState(name=list(names),
                              position=[by_name.get(n, 0.25 * k) for k, n in enumerate(names)])
        self.pub = probe.create_publisher(JointState, JOINT_STATES, qos_profile_sensor_data)
        self.probe, self.last = probe, 0

    def step(self):
        now = self.probe.get_clock().now().nanoseconds
        if now - self.last >= 10_000_000:
            self.last = now
            self.msg.header.stamp = stamp_msg(now)
            self.pub.publish(self.msg)


def test_lengths_from_joint_states_with_other_joints_best_effort_start_the_approach(ros):
    session, probe = ros
    parked = MODEL.sample(1.0, 0.0, 0.0)[0:2]
    driver = Lengths(probe, parked)
    ik = ik_node(session, require_measured=True)
    source = PhaseSource(probe)
    session.spin_until(lambda: driver.step() or ik.stream._measured is not None,
                       what='the lengths from joint_states')
    assert ik.stream._measured == pytest.approx(parked, abs=0.0)
    source.run(session, lambda: driver.step() or ik.stream.ready, timeout=30.0,
               what='the approach to the trajectory')
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) >= ik.counts['setpoints'],
                       what='every setpoint')
    first = probe.setpoints[CABLE_SETPOINTS][0]
    assert setpoint_values(first)[0:2] == pytest.approx(parked, abs=1e-12)
    assert ik.incompatible_qos == {}
    assert_stream_kept(probe, first_at=parked)


def test_no_measured_lengths_nothing_is_sent(ros):
    session, probe = ros
    ik = ik_node(session, require_measured=True)
    session.spin_until(probe.matched, what='probe and ik_node')
    source = PhaseSource(probe)
    source.run(session, lambda: ik.counts['held'] >= 100, what='100 phases counted')
    session.spin_until(lambda: (probe.latest_diagnostic('ik_node') or {}).get('held')
                       not in (None, '0'), what='a report with phases held')
    assert probe.setpoints[CABLE_SETPOINTS] == [] and ik.counts['setpoints'] == 0
    assert ik.stream.waits_for_measured and not ik.stream.ready


# rcl's rosout publisher keeps its last 1000 messages for late readers (transient local,
# rcl_qos_profile_rosout_default): a line logged before this reader matched still comes.
ROSOUT_QOS = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                        reliability=ReliabilityPolicy.RELIABLE)


class LogListener(Node):
    """/rosout, as `ros2 topic echo /rosout` shows a node's log."""

    def __init__(self, context):
        super().__init__('log_listener', context=context)
        self.logs = []
        self.create_subscription(Log, '/rosout', self.logs.append, ROSOUT_QOS)


def test_lengths_off_every_pose_send_nothing_and_the_log_and_diagnostics_say_why(ros):
    session, probe = ros
    listener = session.add(LogListener(session.context))
    off = (START[0] + 0.005, START[1])      # 5 mm: cable 1 slack, or a wrong calibration
    _, (residual,) = MODEL.phase_from_lengths(off)
    assert residual > 1e-3                  # pose_tolerance: no pose within it
    winches(session, off)
    ik = ik_node(session, require_measured=True)
    session.spin_until(lambda: ik.stream._measured == off, what='the winch states')
    source = PhaseSource(probe)
    named = f'{residual * 1e3:.3f} mm from every pose'

    def reported():
        status = probe.latest_diagnostic('ik_node') or {}
        return named in status.get('last_refusal', '')

    source.run(session, reported, timeout=20.0, what='/diagnostics to name the residual')
    session.spin_until(lambda: any(named in m.msg for m in listener.logs),
                       what='the log to name the residual')
    assert ik.counts['no_pose'] == 1 and ik.counts['setpoints'] == 0
    assert probe.setpoints[CABLE_SETPOINTS] == []
    errors = [s for a in probe.diagnostics for s in a.status
              if s.name.startswith('ik_node:') and s.level == DiagnosticStatus.ERROR]
    assert errors and named in errors[-1].message


def test_a_driver_that_stops_publishing_is_reported_stale(ros):
    session, probe = ros
    drivers = winches(session, START)
    ik = ik_node(session, require_measured=True)
    session.spin_until(lambda: ik.stream._measured == START, what='the winch states')
    session.spin_until(lambda: 'cable_1_measured_age_s' in (probe.latest_diagnostic('ik_node')
                                                            or {}),
                       what='the measured ages on /diagnostics')
    assert 'stale' not in probe.latest_diagnostic_status('ik_node').message
    gone = drivers[0]
    session.executor.remove_node(gone)
    gone.destroy_node()          # winch_1's driver stops publishing
    session.nodes.remove(gone)

    def stale():
        status = probe.latest_diagnostic_status('ik_node')
        return status is not None and 'cable_1 length stale' in status.message

    session.spin_until(stale, timeout=10.0, what='/diagnostics to report cable_1 stale')
    status = probe.latest_diagnostic_status('ik_node')
    assert status.level == DiagnosticStatus.WARN and 'cable_2' not in status.message
    values = {kv.key: float(kv.value) for kv in status.values if kv.key.endswith('_age_s')}
    assert values['cable_1_measured_age_s'] > 1.0 > values['cable_2_measured_age_s']
