"""ik_node as a managed node over real DDS, driven from outside with lifecycle_msgs'
ChangeState as `ros2 lifecycle` drives it (support/lifecycle.py), on the package's
executor: nothing is sent before activate, deactivate is a stop along the curve to rest
and then silence, activate starts from where the winches are or refuses lengths that are
no pose, and configure and a change while active judge the parameters.  Every stream
received is checked against the stream rules and the curve (support.ros.assert_stream_kept).
"""

import itertools
import math
import os
import signal
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Bool

from support.bags import rewrite
from support.lifecycle import LifecycleClient, outcome
from support.package_files import BIN
from support.ros import Probe, RosSession, assert_stream_kept, is_lifecycle, setpoint_values
from vcable_ros.bag.config import load_config
from vcable_ros.bag.reader import read_bag
from vcable_ros.bag.validator import validate
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    PHASE,
    READY,
    SETPOINTS,
    STATES,
    TRANSITIONS,
    resolve,
)
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import LATCHED_QOS, make_executor, setpoint_of, stamp_ns
from vcable_ros.nodes.ik import STATE_STALE_AFTER, IkNode
from vcable_ros.nodes.winch_sim import WinchSimNode
from vcable_ros.stream import State

MODEL = CableModel(Geometry())
RATE = 2 * math.pi / 20      # rad/s: the default cruise
# Timing windows for one process shared by the node, the winches and the probe (as in
# test_ik.py): a phase waits for the executor, and for a transition it runs.
# input_timeout + the stream period below lookahead (params.timing_violation).
WIDE = {'lookahead': 2.0, 'max_phase_age': 1.9, 'input_timeout': 1.9, 'autostart': False}
# Each test's node a name of its own (test_lifecycle.py: a client of a node gone away was
# seen to wait for a service of a new one of the same name).
SERIAL = itertools.count()


@pytest.fixture
def ros():
    session = RosSession(executor=make_executor)
    probe = session.add(Probe(session.context))
    probe.ready = []
    probe.create_subscription(Bool, READY, lambda m: probe.ready.append(m.data), LATCHED_QOS)
    yield session, probe, LifecycleClient(session)
    session.close()


def ik_node(session, probe, **values):
    """ik_node, unconfigured (autostart false), matched with the probe; its full name."""
    name = f'ik_node_{next(SERIAL)}'
    ik = session.add(IkNode(node_name=name, context=session.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in {**WIDE, **values}.items()]))
    session.spin_until(probe.matched, what='probe and ik_node to match')
    return ik, ik.get_fully_qualified_name()


def winches(session, lengths, crossed=False):
    """Two simulated winches parked at `lengths`, publishing their state (`crossed`: each
    on the other's state topic, its own joint name and length in it)."""
    return [session.add(WinchSimNode(
        node_name=f'winch_sim_{i}', context=session.context,
        cli_args=['--ros-args', '-r', f'{STATES[i - 1]}:={STATES[2 - i]}'] if crossed else None,
        parameter_overrides=[Parameter('winch', value=i),
                             Parameter('initial_length', value=length)]))
        for i, length in enumerate(lengths, start=1)]


def silenced(session, nodes):
    """The nodes no longer spun (destroyed with the session): drivers that stop publishing."""
    for node in nodes:
        session.executor.remove_node(node)


class Motion:
    """Phases at RATE on the probe's clock, one per 10 ms of it (the trajectory's rate)."""

    def __init__(self, probe, start=0.5):
        self.probe, self.start, self.first, self.published = probe, start, None, 0

    def step(self):
        probe = self.probe
        if probe.get_clock().now().nanoseconds < probe._stamp + 10_000_000:
            return
        stamp = probe.next_stamp()
        self.first = stamp if self.first is None else self.first
        probe.publish_phase(self.start + RATE * (stamp - self.first) * 1e-9, RATE, 0.0,
                            stamp=stamp)
        self.published += 1

    def run(self, session, condition, timeout=10.0, what='condition'):
        session.spin_until(lambda: self.step() or condition(), timeout, what)


def tracking(session, probe, client, ik, name):
    """Configure and activate ik_node, then run the motion until it tracks at the cruise
    (50 setpoints in): the Motion, still running."""
    for transition in ('configure', 'activate'):
        assert client.set_state(name, transition)
    motion = Motion(probe)
    motion.run(session, lambda: len(probe.setpoints[CABLE_SETPOINTS]) >= 50 and ik.stream.ready,
               what='tracking at the cruise')
    return motion


def sent(probe):
    return sum(len(probe.setpoints[t]) for t in SETPOINTS)


def refusal(session, probe, since_ns, before, following=0):
    """ik_node's lifecycle status of a refused (or failed) transition requested from
    `since_ns` on, with the `following` statuses after it (support.lifecycle.outcome)."""
    def received():
        return [(stamp_ns(a.header.stamp), s.level, {v.key: v.value for v in s.values}['state'],
                 s) for a in probe.diagnostics for s in a.status
                if is_lifecycle(s) and s.name.startswith('ik_node')]
    statuses = outcome(session, received, since_ns, before, following)
    return statuses if following else statuses[0]


def test_nothing_is_sent_before_activate(ros):
    session, probe, client = ros
    ik, name = ik_node(session, probe, require_measured=False)
    motion = Motion(probe)
    motion.run(session, lambda: ik.counts['phases'] >= 20, what='phases while unconfigured')
    assert client.get_state(name) == 'unconfigured'
    assert client.set_state(name, 'configure') and client.get_state(name) == 'inactive'
    seen = ik.counts['phases']
    motion.run(session, lambda: ik.counts['phases'] >= seen + 20, what='phases while inactive')
    # Every phase counted, none served; ik_ready never true.
    assert ik.counts['inactive'] == ik.counts['phases'] and ik.counts['setpoints'] == 0
    assert sent(probe) == 0 and True not in probe.ready
    assert client.set_state(name, 'activate')
    motion.run(session, lambda: len(probe.setpoints[CABLE_SETPOINTS]) >= 20,
               what='setpoints once active')
    session.spin_until(lambda: probe.ready and probe.ready[-1], what='ik_ready true')
    assert ik.counts['inactive'] == ik.counts['phases'] - ik.counts['setpoints']
    assert_stream_kept(probe)


def test_deactivate_mid_cycle_stops_along_the_curve_then_sends_nothing(ros):
    session, probe, client = ros
    ik, name = ik_node(session, probe, require_measured=False)
    motion = tracking(session, probe, client, ik, name)
    # Every phase published taken (one point each): the stop follows the last of them.
    session.spin_until(lambda: ik.counts['phases'] == motion.published, what='the phases')
    served = ik.counts['setpoints']
    assert client.set_state(name, 'deactivate')
    returned_ns = ik.get_clock().now().nanoseconds
    assert client.get_state(name) == 'inactive'
    # The stop went out from the transition: every point sent has arrived, the last at rest.
    count = ik.counts['setpoints']
    session.spin_until(lambda: all(len(probe.setpoints[t]) == count for t in SETPOINTS),
                       what='every setpoint of the stop')
    points = [setpoint_of(m) for m in probe.setpoints[CABLE_SETPOINTS]]
    stop = points[served - 1:]       # from the last point served while tracking
    assert len(stop) > 2 and not stop[0].at_rest and stop[-1].at_rest
    # A deceleration: the cable speeds fall point by point, to 0.
    speeds = [max(map(abs, p.speeds)) for p in stop]
    assert speeds == sorted(speeds, reverse=True) and speeds[-1] == 0.0
    assert_stream_kept(probe)        # the stream rules, and every point a pose on the curve
    # The transition ended with the cables at rest: after the last point was due.
    assert returned_ns >= stop[-1].due_ns
    assert ik.stream.state.value == 'held' and ik.stream.cause.value == 'request'
    session.spin_until(lambda: probe.ready and probe.ready[-1] is False, what='ik_ready false')
    # Inactive: the phases go on, none is served.
    seen = ik.counts['inactive']
    motion.run(session, lambda: ik.counts['inactive'] >= seen + 30, what='phases, inactive')
    assert ik.counts['setpoints'] == count and sent(probe) == 3 * count
    # A fresh activate is the go: no resume, the motion approached from where the stop ended.
    assert client.set_state(name, 'activate')
    motion.run(session, lambda: ik.stream.ready and len(
        probe.setpoints[CABLE_SETPOINTS]) >= count + 20, what='tracking again')
    restart = setpoint_of(probe.setpoints[CABLE_SETPOINTS][count])
    # The pose of those lengths, to rounding (phase_from_lengths).
    assert restart.lengths == pytest.approx(stop[-1].lengths, abs=1e-12) and restart.at_rest
    assert_stream_kept(probe)


def test_activate_from_parked_winches_approaches_from_their_pose(ros):
    session, probe, client = ros
    away = MODEL.sample(2.0, 0.0, 0.0)[0:2]     # parked at a pose 2 rad from the motion
    winches(session, away)
    ik, name = ik_node(session, probe)          # require_measured, the default
    assert client.set_state(name, 'configure')
    session.spin_until(lambda: tuple(ik._measured) == away, what='the winch states')
    assert client.set_state(name, 'activate')
    motion = Motion(probe)
    motion.run(session, lambda: ik.stream.ready and ik.counts['setpoints'] > 20,
               timeout=20.0, what='the approach to join the motion')
    first = probe.setpoints[CABLE_SETPOINTS][0]
    assert setpoint_values(first)[0:2] == pytest.approx(away, abs=1e-12)
    assert setpoint_of(first).at_rest
    assert ik.stream.first_pose[0] == pytest.approx(2.0, abs=1e-9)
    assert ik.counts['holds'] == 0 and ik.counts['discontinuous'] == 0
    assert_stream_kept(probe, first_at=away)


PARKED = MODEL.sample(1.05, 0.0, 0.0)[0:2]      # cable_1 0.398 m


def refused_activate(session, probe, client, lengths, stale=False, **values):
    """ik_node configured with winches parked at `lengths` (their drivers gone until the
    lengths are stale, if `stale`), its activate refused: the node, and the refusal's
    lifecycle status."""
    drivers = winches(session, lengths)
    ik, name = ik_node(session, probe, **values)
    assert client.set_state(name, 'configure')
    session.spin_until(lambda: tuple(ik._measured) == lengths, what='the winch states')
    if stale:
        silenced(session, drivers)
        session.spin_until(lambda: max(ik._measured_at) < time.monotonic() - STATE_STALE_AFTER,
                           timeout=5.0, what='the lengths to go stale')
    since = ik.get_clock().now().nanoseconds
    assert not client.set_state(name, 'activate')
    assert client.get_state(name) == 'inactive' and not ik.active
    status = refusal(session, probe, since, 'inactive')
    # The winches need an operator before anything can start.
    assert status.level == DiagnosticStatus.ERROR
    return ik, status


def test_activate_with_lengths_that_are_no_pose_fails_and_sends_nothing(ros):
    session, probe, client = ros
    pose = MODEL.sample(2.0, 0.0, 0.0)[0:2]
    slack = (pose[0] + 0.01, pose[1] - 0.01)     # about 14 mm from the curve
    _, (residual,) = MODEL.phase_from_lengths(slack)
    ik, status = refused_activate(session, probe, client, slack)
    assert status.message == (
        f'activate refused: measured lengths {slack[0]:.6f}, {slack[1]:.6f} m are '
        f'{residual * 1e3:.3f} mm from every pose (pose_tolerance 1 mm): a slack cable or '
        'a wrong calibration')
    motion = Motion(probe)
    motion.run(session, lambda: ik.counts['inactive'] >= 30, what='phases after the refusal')
    assert ik.counts['setpoints'] == 0 and sent(probe) == 0 and True not in probe.ready


def test_activate_with_winches_outside_the_length_limits_fails_and_sends_nothing(ros):
    """The stream's first point would be the pose of the measured lengths, at rest: below
    length_min it could only be refused (as 'discontinuous', phase after phase)."""
    session, probe, client = ros
    ik, status = refused_activate(session, probe, client, PARKED, length_min=0.45)
    alpha, _ = MODEL.phase_from_lengths(PARKED)
    pose = MODEL.sample(alpha[0], 0.0, 0.0)[0]
    assert status.message == (
        f'activate refused: the pose of the measured lengths {PARKED[0]:.6f}, '
        f'{PARKED[1]:.6f} m (phase {alpha[0]:.6f} rad) is outside the length limits: '
        f'cable_1: length {pose:.6f} m below length_min 0.45 m; move the winches within '
        '[0.45, 1.5] m')
    Motion(probe).run(session, lambda: ik.counts['inactive'] >= 30, what='phases, refused')
    assert ik.counts['setpoints'] == 0 and sent(probe) == 0


def test_winches_outside_the_length_limits_known_only_after_activate_hold_at_error(ros):
    """Issue 25: activated before any winch length came (require_measured), the stream
    checks the lengths when they come as activate would: parked below length_min they are
    refused once (no_pose, with activate's reason), nothing is sent, and the node is held,
    its status ERROR, rather than refusing phase after phase as 'discontinuous'."""
    session, probe, client = ros
    ik, name = ik_node(session, probe, length_min=0.45)
    assert client.set_state(name, 'configure') and client.set_state(name, 'activate')
    motion = Motion(probe)
    motion.run(session, lambda: ik.counts['phases'] >= 10, what='phases before the lengths')
    assert ik.stream.waits_for_measured and sent(probe) == 0
    winches(session, PARKED)

    def held():
        status = probe.latest_diagnostic_status(name.rpartition('/')[2])
        return status is not None and status.level == DiagnosticStatus.ERROR
    motion.run(session, held, what='an ERROR status, held')
    status = probe.latest_diagnostic_status(name.rpartition('/')[2])
    assert status.message.startswith('held (fault): ') and status.message.endswith(
        'move the winches within [0.45, 1.5] m; call resume'), status.message
    assert 'the pose of the measured lengths' in status.message
    count = ik.counts['phases']
    motion.run(session, lambda: ik.counts['phases'] >= count + 30, what='phases, held')
    assert ik.counts['no_pose'] == 1 and ik.counts['discontinuous'] == 0
    assert ik.stream.state is State.HELD and sent(probe) == 0


def test_activate_with_stale_lengths_fails(ros):
    session, probe, client = ros
    ik, status = refused_activate(session, probe, client, PARKED, stale=True)
    assert status.message.startswith('activate refused: measured lengths stale (cable_1 '
                                     'length ')
    assert status.message.endswith(f'older than {STATE_STALE_AFTER:g} s is stale): a winch '
                                   'driver stopped publishing')
    assert sent(probe) == 0


def test_crossed_winch_states_are_ignored_and_reported(ros):
    """winch_1/state carrying cable_2 (and winch_2/state cable_1): taken by topic, the
    lengths would start the stream at the mirror pose, a jump of either winch."""
    session, probe, client = ros
    winches(session, PARKED, crossed=True)
    ik, name = ik_node(session, probe)
    assert client.set_state(name, 'configure') and client.set_state(name, 'activate')

    def reported():
        status = probe.latest_diagnostic_status(name.rpartition('/')[2])
        return status is not None and 'winch_2/state' in status.message
    Motion(probe).run(session, reported, what='/diagnostics to report the crossed states')
    status = probe.latest_diagnostic_status(name.rpartition('/')[2])
    assert status.level == DiagnosticStatus.WARN
    assert "winch_1/state: " in status.message and "of joints ['cable_2'], not cable_1" \
        in status.message and "of joints ['cable_1'], not cable_2" in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert int(values['winch_1/state_misnamed']) > 0 < int(values['winch_2/state_misnamed'])
    # No length taken: the stream waits for them (require_measured) and sends nothing.
    assert ik._measured == [None, None] and sent(probe) == 0


def test_a_stop_cut_short_in_deactivate_is_finished_before_the_release(ros):
    """A deactivate that fails mid-stop (here paced's TimeoutError) goes to ErrorProcessing,
    which streams the rest of the stop to rest before releasing the stream."""
    session, probe, client = ros
    ik, name = ik_node(session, probe, require_measured=False)
    paced, calls = ik.paced, []

    def cut_short(period, limit):
        calls.append(limit)
        times = paced(period, limit)
        if len(calls) == 1:
            for _ in range(3):
                yield next(times)
            raise TimeoutError('cut short on purpose')
        yield from times
    ik.paced = cut_short
    motion = tracking(session, probe, client, ik, name)
    session.spin_until(lambda: ik.counts['phases'] == motion.published, what='the phases')
    served = ik.counts['setpoints']
    since = ik.get_clock().now().nanoseconds
    assert not client.set_state(name, 'deactivate')
    assert client.get_state(name) == 'unconfigured' and ik.stream is None
    count = ik.counts['setpoints']
    session.spin_until(lambda: all(len(probe.setpoints[t]) == count for t in SETPOINTS),
                       what='every setpoint of the stop')
    stop = [setpoint_of(m) for m in probe.setpoints[CABLE_SETPOINTS]][served - 1:]
    assert len(stop) > 4 and not stop[0].at_rest and stop[-1].at_rest
    assert_stream_kept(probe)
    assert len(calls) == 2       # the stop taken over by a second paced stream
    _, processed = refusal(session, probe, since, 'active', following=1)
    assert processed.message == 'deactivate failed: cut short on purpose; at rest, released'


@pytest.mark.parametrize('values, reason', [
    ({'length_max': 0.3}, 'no pose has both cable lengths within [0.05, 0.3] m'),
    ({'speed_max': 0.0}, 'no cable could move'),
    ({'lookahead': 0.1}, 'must be below lookahead'),
    ({'preset': 'custom', 'anchors': [0.0, 0.0, 0.0]}, 'anchors'),
])
def test_configure_refuses_a_geometry_or_limits_that_cannot_work(ros, values, reason):
    session, probe, client = ros
    ik, name = ik_node(session, probe, require_measured=False)
    # Unconfigured, rclpy's own descriptors alone judge a value: configure judges them all.
    result = ik.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert all(r.successful for r in result), result
    since = ik.get_clock().now().nanoseconds
    assert not client.set_state(name, 'configure')
    assert client.get_state(name) == 'unconfigured' and ik.stream is None
    message = refusal(session, probe, since, 'unconfigured').message
    assert message.startswith('configure refused: ') and reason in message, message


def test_a_parameter_change_while_active_is_validated_as_before(ros):
    session, probe, client = ros
    ik, name = ik_node(session, probe, require_measured=False)
    for transition in ('configure', 'activate'):
        assert client.set_state(name, transition)
    motion = Motion(probe)
    motion.run(session, lambda: ik.counts['setpoints'] >= 20, what='the motion')
    parameters = AsyncParameterClient(probe, name.rpartition('/')[2])
    session.spin_until(parameters.services_are_ready, what='parameter services')
    for change, reason in (([Parameter('length_min', value=2.0)], 'must be below length_max'),
                           ([Parameter('m', value=0.3)], 'change only at rest'),
                           ([Parameter('length_max', value=0.3)], 'no pose has both cable')):
        future = parameters.set_parameters(change)
        motion.run(session, future.done, what=f'set {change[0].name}')
        result = future.result().results[0]
        assert not result.successful and reason in result.reason, result.reason
    future = parameters.set_parameters([Parameter('speed_max', value=0.6)])
    motion.run(session, future.done, what='a change it takes')
    assert future.result().results[0].successful and ik.parameters.values['speed_max'] == 0.6
    served = ik.counts['setpoints']
    motion.run(session, lambda: ik.counts['setpoints'] >= served + 20, what='served on')
    assert ik.counts['holds'] == 0 and ik.parameters.values['m'] == 0.25
    assert_stream_kept(probe)


def test_a_recorded_deactivate_validates_as_a_stop_on_request(ros, tmp_path):
    """vcable_record records ik_node's transition_event with the stream; vcable_validate
    takes the stop that follows deactivate as a stop on request (along the curve, then
    held: no phase served), and the same bag without the event fails as a stop nothing
    caused."""
    session, probe, client = ros
    bag = tmp_path / 'deactivate'
    recorder = subprocess.Popen([str(BIN / 'vcable_record'), '-o', str(bag), '--quiet'],
                                stderr=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        # A name of its own (SERIAL), its transition_event remapped to the contract's.
        ik = session.add(IkNode(
            node_name=f'ik_node_{next(SERIAL)}', context=session.context,
            cli_args=['--ros-args', '-r', f'~/transition_event:={resolve(TRANSITIONS)}'],
            parameter_overrides=[Parameter(k, value=v) for k, v in {
                **WIDE, 'require_measured': False}.items()]))
        events = resolve(TRANSITIONS)
        session.spin_until(lambda: probe.matched() and probe.count_subscribers(events) >= 1
                           and probe.count_publishers(events) >= 1
                           and probe.count_subscribers(resolve(CABLE_SETPOINTS)) >= 2
                           and probe.count_subscribers(resolve(PHASE)) >= 2,
                           timeout=20.0, what='the recorder and ik_node to match')
        name = ik.get_fully_qualified_name()
        motion = tracking(session, probe, client, ik, name)
        assert client.set_state(name, 'deactivate')
        seen = ik.counts['inactive']
        motion.run(session, lambda: ik.counts['inactive'] >= seen + 20, what='phases, inactive')
        count = ik.counts['setpoints']
        session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) == count,
                           what='every setpoint of the stop')
    finally:
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    recorded = read_bag(bag)
    assert len(recorded.requests) == 1
    report, summary = validate(recorded, load_config(recorded))
    assert report.violations == 0, [v for _, vs, _ in report.ordered_violations() for v in vs]
    assert summary['stops'] == 1 and summary['approaches'] == 0
    silent = read_bag(rewrite(bag, tmp_path / 'no_events', keep={
        c for c in recorded.counts if not c.endswith(TRANSITIONS)}))
    report, _ = validate(silent, load_config(silent))
    assert any('no deactivate or shutdown' in str(v)
               for _, violations, _ in report.ordered_violations() for v in violations)
