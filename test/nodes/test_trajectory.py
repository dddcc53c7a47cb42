"""trajectory_node over DDS: a new profile restarts the motion (only at rest), other changes
do not."""

import math
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Bool

from support.package_files import BIN
from support.ros import Probe
from vcable_ros import params
from vcable_ros.contract import DIAGNOSTICS, LATCHED_QOS, NAMESPACE, READY, RESUME
from vcable_ros.nodes.common import qos_profile, stamp_ns
from vcable_ros.nodes.health import status_name
from vcable_ros.nodes.ik import IkNode
from vcable_ros.nodes.trajectory import IK_TASK, TrajectoryNode
from vcable_ros.profiles import WRAP_TURNS, PhaseProfile
from vcable_ros.stream import State


def from_start(msg):
    duration = msg.points[0].time_from_start
    return duration.sec + duration.nanosec * 1e-9


def test_rate_change_keeps_the_motion_a_profile_change_waits_for_rest(session):
    trajectory = session.add(TrajectoryNode(context=session.context, parameter_overrides=[
        Parameter('start_delay', value=0.0), Parameter('cycles', value=1),
        Parameter('period', value=1.0), Parameter('profile', value='constant'),
        Parameter('wait_for_ready', value=False)]))
    probe = session.add(Probe(session.context))
    client = AsyncParameterClient(probe, 'trajectory_node')
    session.spin_until(lambda: len(probe.phases) >= 20 and client.services_are_ready(),
                       what='the motion to run')

    def change(**values):
        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        session.spin_until(future.done, what=f'set {values}')
        return future.result().results[0]

    def more_phases(count):
        """The next 20 phases received after the first `count`, counted before the change:
        what the change makes the node send may arrive before its answer does."""
        session.spin_until(lambda: len(probe.phases) >= count + 20, what='more phases')
        return [from_start(m) for m in probe.phases[count:]]

    count = len(probe.phases)
    before = from_start(probe.phases[-1])
    assert change(rate_hz=200.0).successful
    assert more_phases(count)[0] > before          # the same motion, going on
    # Mid-motion a new profile would restart at start_phase: a jump of the phase.
    refused = change(period=10.0)
    assert trajectory.moving and not refused.successful
    assert 'changes only at rest' in refused.reason and 'into the motion' in refused.reason
    assert trajectory.parameters.values['period'] == 1.0
    session.spin_until(lambda: trajectory.done, what='the motion to end')
    count = len(probe.phases)
    assert change(period=10.0).successful
    # Restarted: the first phase of the new motion is its start, t = 0 exactly.
    assert 0.0 in more_phases(count)
    assert trajectory.parameters.values['period'] == 10.0


def test_an_endless_motion_wraps_its_phase_by_whole_turns(session):
    """Issue 25: cycles 0 runs until stopped, its phase within 64 turns of start_phase
    (profiles.WRAP_TURNS; ik_node refuses |α| beyond stream.PHASE_MAX): at a 0.05 s period
    the first wrap comes 3.2 s in.  Every phase is the profile's at its time_from_start,
    α̇ the cruise rate throughout."""
    values = dict(start_delay=0.0, cycles=0, period=0.05, profile='constant',
                  start_phase=1.0, wait_for_ready=False)
    session.add(TrajectoryNode(context=session.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()]))
    probe = session.add(Probe(session.context))
    profile = PhaseProfile(**{k: values[k] for k in ('cycles', 'period', 'profile',
                                                     'start_phase')})
    turns = 2 * math.pi * WRAP_TURNS

    def received():
        return [m.points[0].positions[0] for m in probe.phases]

    def wrapped():
        alphas = received()
        return any(b < a for a, b in zip(alphas, alphas[1:]))
    session.spin_until(wrapped, timeout=20.0, what='the first wrap')
    alphas = received()
    assert all(profile.start_phase <= a < profile.start_phase + turns for a in alphas)
    assert {m.points[0].velocities[0] for m in probe.phases} == {profile.rate}
    jumps = [b - a for a, b in zip(alphas, alphas[1:]) if b < a]
    assert jumps and all(abs(j + turns) < 2 * math.pi for j in jumps)
    for msg in probe.phases:
        # time_from_start is the elapsed time to the nanosecond: α within rate·1 ns of it.
        duration = msg.points[0].time_from_start
        alpha = profile.at_ns(duration.sec * 10**9 + duration.nanosec)[0]
        assert abs(msg.points[0].positions[0] - alpha) <= abs(profile.rate) * 1e-9 + 1e-12


# The stand-in IK node's status period (s): ik_node publishes once a second; more often
# here, so the test is quick.
IK_STATE_PERIOD = 0.05


class Listener(Node):
    """Plays the IK node's part the trajectory node listens to (its /diagnostics status and
    latched ik_ready) and records what the trajectory node logs (/rosout) and reports."""

    def __init__(self, context):
        super().__init__('test_listener', namespace=NAMESPACE, context=context)
        self.logs = []
        self.statuses = []          # (array stamp ns, trajectory_node's status)
        self.create_subscription(Log, '/rosout', self._on_log, 1000)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 50)
        self.ready_pub = self.create_publisher(Bool, READY, qos_profile(LATCHED_QOS))
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self._ik_state_at = -math.inf

    def _on_log(self, msg):
        if msg.name.endswith('trajectory_node'):
            self.logs.append(msg)

    def _on_diagnostics(self, msg):
        self.statuses += [(stamp_ns(msg.header.stamp), s) for s in msg.status
                          if s.name.startswith('trajectory_node:')]

    def ik_state(self, state):
        """The IK node's status as ik_node publishes it (the values trajectory_node reads),
        at most every IK_STATE_PERIOD s: called from a spin loop's condition, an unthrottled
        stand-in floods /diagnostics, whose keep-last queues then drop trajectory_node's own
        statuses (seen: no WARN within 11.5 s)."""
        now = time.monotonic()
        if now - self._ik_state_at < IK_STATE_PERIOD:
            return
        self._ik_state_at = now
        status = DiagnosticStatus(level=DiagnosticStatus.WARN, name=status_name('ik_node',
                                                                                 IK_TASK),
                                  hardware_id=f'/{NAMESPACE}/ik_node', message=state,
                                  values=[KeyValue(key='setpoints', value='12'),
                                          KeyValue(key='state', value=state)])
        self.diagnostics_pub.publish(DiagnosticArray(status=[status]))

    def waiting_lines(self, since=0):
        return [m for m in self.logs[since:] if 'for ik_ready' in m.msg]


def stamp_s(log):
    return log.stamp.sec + log.stamp.nanosec * 1e-9


def test_waiting_for_ik_ready_says_why(session):
    """No status yet, then approaching, then held (with the resume service to call): each
    said every wait_log_period s, and the node's own status WARN once the wait is longer
    than ready_warn; ik_ready starts the motion and the status is OK again."""
    period, warn = 0.2, 1.5
    listener = session.add(Listener(session.context))
    trajectory = session.add(TrajectoryNode(
        context=session.context, wait_log_period=period, ready_warn=warn,
        parameter_overrides=[Parameter('start_delay', value=0.0),
                             Parameter('wait_for_subscribers', value=0)]))
    session.spin_until(lambda: len(listener.waiting_lines()) >= 3, what='three waiting lines')
    lines = listener.waiting_lines()
    assert all(f'no status of an IK node in /{NAMESPACE} on /diagnostics' in m.msg
               for m in lines), [m.msg for m in lines]
    # At most one line per period (monotonic; the /rosout stamps are on the system clock).
    assert all(b - a >= period - 1e-3 for a, b in zip(*(
        [stamp_s(m) for m in lines][k:] for k in (0, 1))))

    for state, said in (('approaching', 'ik_node is approaching'),
                        ('held', f'ik_node is held: call /{NAMESPACE}/{RESUME} to rejoin')):
        seen = len(listener.logs)

        def said_it():
            listener.ik_state(state)      # as ik_node does every second; here more often
            return any(said in m.msg for m in listener.waiting_lines(seen))

        session.spin_until(said_it, what=f'a waiting line saying {said!r}')
        if state == 'approaching':
            assert not any('resume' in m.msg for m in listener.waiting_lines(seen))

    def status_warns():
        listener.ik_state('held')
        return any(s.level == DiagnosticStatus.WARN for _, s in listener.statuses)

    session.spin_until(status_warns, timeout=warn + 10.0, what='a WARN status')
    for _, status in listener.statuses:
        values = {kv.key: kv.value for kv in status.values}
        waited = float(values['waited_for_ready_s'])
        assert (status.level == DiagnosticStatus.WARN) == (waited > warn), (waited, status)
    warned = next(s for _, s in listener.statuses if s.level == DiagnosticStatus.WARN)
    assert 'for ik_ready: ik_node is held: call' in warned.message
    assert {kv.key: kv.value for kv in warned.values}['ik_state'] == 'held'
    # Beyond ready_warn the waiting line is a warning.
    assert any(m.level == Log.WARN for m in listener.waiting_lines())

    listener.ready_pub.publish(Bool(data=True))
    session.spin_until(lambda: any('motion started' in m.msg for m in listener.logs),
                       what='the motion to start')
    # The first status published after the start (one sent before may still be in flight).
    started = next(stamp_ns(m.stamp) for m in listener.logs if 'motion started' in m.msg)

    def since_start():
        return [s for stamp, s in listener.statuses if stamp >= started]
    session.spin_until(since_start, what='a status while running')
    running = since_start()[0]
    assert running.level == DiagnosticStatus.OK and running.message == 'running'
    assert trajectory.published > 0


def test_the_ik_nodes_own_status_is_read(session):
    """The real ik_node's /diagnostics status is the one trajectory_node reads its state
    from (the Listener above stands in for it): the state it reports arrives."""
    session.add(IkNode(context=session.context))
    trajectory = session.add(TrajectoryNode(
        context=session.context, parameter_overrides=[Parameter('wait_for_subscribers',
                                                                value=0)]))
    session.spin_until(lambda: trajectory.ik_status is not None, what="ik_node's status")
    assert trajectory.ik_status[0] in {state.value for state in State}
    assert trajectory.ik_doing().startswith('ik_node is ')


def test_the_optimal_profile_publishes_the_law_at_its_due_times(session):
    """profile optimal (issue 24, item 4; limits raised so the law lasts about two seconds): each
    phase is the law at its time_from_start plus lookahead expanded back at constant α̈, so
    ik_node's extrapolation over lookahead gives the law there (test_optimal checks the
    expansion); a change that leaves no law (a geometry off the length limits) is refused
    with the phases named, and nothing changes."""
    limits = dict(speed_max=2.0, accel_max=8.0, jerk_max=200.0)
    trajectory = session.add(TrajectoryNode(context=session.context, parameter_overrides=[
        Parameter('start_delay', value=0.0), Parameter('profile', value='optimal'),
        Parameter('wait_for_ready', value=False),
        *(Parameter(k, value=v) for k, v in limits.items())]))
    probe = session.add(Probe(session.context))
    listener = session.add(Listener(session.context))
    client = AsyncParameterClient(probe, 'trajectory_node')
    profile = trajectory._profile
    assert profile.profile == 'optimal' and profile.duration < 3.0
    session.spin_until(lambda: trajectory.done and client.services_are_ready() and
                       len(probe.phases) >= trajectory.published,
                       timeout=20.0, what='the optimal motion to end')
    moving = 0
    for msg in probe.phases:
        point = msg.points[0]
        duration = point.time_from_start
        expected = profile.sample_ns(duration.sec * 10**9 + duration.nanosec)
        received = (point.positions[0], point.velocities[0], point.accelerations[0])
        # time_from_start to the nanosecond: within a nanosecond's change of the law.
        assert received == pytest.approx(expected, abs=1e-8), duration
        moving += point.velocities[0] != 0.0
    assert moving > 50
    assert probe.phases[-1].points[0].positions[0] == profile.law.phases[-1]

    def change(name, value):
        future = client.set_parameters([Parameter(name, value=value)])
        session.spin_until(future.done, what=f'set {name}')
        return future.result().results[0]

    refused = change('preset', 'paper_eq20')
    assert not refused.successful and 'length limits' in refused.reason, refused.reason
    assert '0.000..0.368' in refused.reason
    assert trajectory.parameters.values['preset'] == 'paper_text'
    # At rest a new time_scale is a new profile: its line gives the durations.
    assert change('time_scale', 2.0).successful
    session.spin_until(lambda: any('optimal profile' in m.msg for m in listener.logs),
                       what='the profile line')
    line = next(m.msg for m in listener.logs if 'optimal profile' in m.msg)
    assert (f'{2 * profile.duration:.3f} s' in line and
            f'second order {profile.second_order:.3f} s' in line and 'time_scale 2' in line), line


def test_an_optimal_profile_without_a_taut_law_is_refused_at_start_up():
    """taut: true on the default geometry and limits: one error line with the phase where the
    controllable set empties and the scale that would admit a taut law, exit code 2, after
    the search's progress lines: the reason params.validate gives the same values."""
    with pytest.raises(params.ParameterError) as refusal:
        params.validate('trajectory_node', {**params.defaults('trajectory_node'),
                                            'profile': 'optimal', 'taut': True})
    result = subprocess.run(
        [str(BIN / 'trajectory_node'), '--ros-args', '-r', f'__ns:=/{NAMESPACE}',
         '-p', 'profile:=optimal', '-p', 'taut:=true'],
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    errors = [line for line in result.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1 and str(refusal.value) in errors[0], result.stderr
    assert 'empties at phase 5.51' in errors[0] and 'would admit' in errors[0]
    assert 'Traceback' not in result.stderr
    assert 'taut: trying the winch limits x' in result.stderr
