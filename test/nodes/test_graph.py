"""The node graph over real DDS (localhost), as deployed and through vcable_bringup.

A shortened cycle (2 s period at 200 Hz) with limits raised to let it through:
every phase (the start phase at rest until ik_node is ready, then the motion)
yields exactly one setpoint per topic (a phase that reached a loaded ik_node
later than max_phase_age none, as its /diagnostics count), equal to the core
model at that phase extrapolated by the lookahead, with the phase's stamp; the
stream keeps its rules; the simulated winches follow.
"""

import json
import math
import re
import signal
import subprocess
import time

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from support.ros import (
    BIN,
    NodeProcess,
    Probe,
    activated,
    assert_stream_kept,
    setpoint_values,
    write_params,
)
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    CHECK_MOBILITY,
    NAMESPACE,
    PHASE,
    SETPOINTS,
    WINCH_SETPOINTS,
)
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import STREAM_QOS, stamp_ns
from vcable_ros.nodes.ik import REFUSALS, IkNode
from vcable_ros.nodes.trajectory import TrajectoryNode
from vcable_ros.params import Limits
from vcable_ros.profiles import PhaseProfile
from vcable_ros.stream import State, phase_at

FAST = {'period': 2.0, 'rate_hz': 200.0, 'ramp_time': 0.5}
# A 2 s cycle moves the cables ten times faster than the paper's 20 s.
FAST_LIMITS = {'speed_max': 5.0, 'accel_max': 50.0}
# Timing windows wide enough for a loaded test machine (the defaults refuse a phase 0.1 s late
# and hold after 0.1 s without one): here every phase must be served.  A longer lookahead
# would not do: extrapolated 0.5 s, this cycle's 0.5 s ramps break accel_max.
WIDE_TIMING = {'lookahead': 0.3, 'max_phase_age': 0.28, 'input_timeout': 0.28}
FAST_WINCHES = {'speed_max': 5.0, 'accel_max': 500.0, 'rate_hz': 200.0}


@pytest.fixture
def fast_params(tmp_path):
    return write_params(tmp_path / 'fast.yaml', {
        'trajectory_node': {**FAST, 'wait_for_subscribers': 2},
        # The stream's period that of the phases: the plan margin follows from it.
        'ik_node': {**FAST_LIMITS, **WIDE_TIMING, 'rate_hz': FAST['rate_hz']},
        'winch_sim_1': FAST_WINCHES, 'winch_sim_2': FAST_WINCHES})


def motion_finished(probe, profile):
    """The trajectory has sent its final sample: the rest after the last cycle."""
    return bool(probe.phases) and probe.phases[-1].points[0].time_from_start.sec + \
        probe.phases[-1].points[0].time_from_start.nanosec * 1e-9 > profile.duration


def open_gate(session, probe):
    """The last ellipse_phase subscriber the motion waits for (wait_for_subscribers), added
    once the probe hears the phases and setpoints: the motion starts only then, and the
    probe has it from its first phase (the writers' count alone may include the probe's
    reader before that reader has matched them)."""
    session.spin_until(lambda: probe.hears(PHASE, *SETPOINTS), timeout=20.0,
                       what='the probe to hear the phases and setpoints')
    gate = session.add(Node('gate', namespace=NAMESPACE, context=session.context))
    gate.create_subscription(JointTrajectory, PHASE, lambda msg: None, STREAM_QOS)


def reported_account(probe):
    """ik_node's account as it reports it on /diagnostics (a node that runs on)."""
    return lambda: probe.latest_diagnostic('ik_node')


# vcable_bringup's summary line: ik_node's counts when the cycle is over.
SUMMARY = re.compile(r'(?P<published>\d+) phases published, (?P<phases>\d+) received, '
                     r'(?P<setpoints>\d+) setpoints sent, (?P<refused>\d+) refused '
                     r'\((?P<each>[^)]*)\), (?P<holds>\d+) holds')


def printed_account(bringup):
    """ik_node's account as vcable_bringup prints it once the cycle is over, its stdout
    read when it has exited (None until then): it may exit before ik_node has reported the
    end of the motion on /diagnostics (once a second)."""
    out = []

    def account():
        if not out and bringup.process.poll() is not None:
            out.append(bringup.process.stdout.read())
        found = SUMMARY.search(out[0]) if out else None
        if found is None:
            return None
        counts = dict(item.split() for item in found['each'].split(', '))
        return {**counts, **found.groupdict(), 'out': out[0]}
    return account


def check_cycle(session, probe, profile, account):
    session.spin_until(lambda: motion_finished(probe, profile), timeout=30.0,
                       what='the end of the motion')
    # ik_node's own account (`account()`, its counts as strings, None until it gives one):
    # every phase taken, every setpoint arrived.  On a loaded machine it may refuse a phase
    # that reached it later than max_phase_age (stamp_age): it drops that one and serves
    # on; nothing else may be refused.

    def ik_done():
        report = account() or {}
        return (report.get('phases') == str(len(probe.phases)) and all(
            len(probe.setpoints[t]) == int(report['setpoints']) for t in SETPOINTS))
    session.spin_until(ik_done, timeout=30.0, what='a setpoint for every phase ik_node served')
    report = account()
    late = int(report['stamp_age'])
    assert int(report['refused']) == late and report['holds'] == '0', report
    phases = probe.phases
    alpha, alpha_dot, alpha_ddot = (np.array([getattr(m.points[0], f)[0] for m in phases])
                                    for f in ('positions', 'velocities', 'accelerations'))
    # The phases follow the profile at their own time_from_start.
    t = np.array([m.points[0].time_from_start.sec + m.points[0].time_from_start.nanosec * 1e-9
                  for m in phases])
    np.testing.assert_allclose(np.column_stack(profile.batch(t)),
                               np.column_stack((alpha, alpha_dot, alpha_ddot)), atol=1e-9)
    # The whole motion, from rest to rest.
    moving = np.flatnonzero(t > 0.0)
    assert t[0] == 0.0 and np.all(np.diff(t[moving[0] - 1:]) > 0)
    assert np.all(alpha_dot[:moving[0]] == 0.0)
    assert alpha_dot.max() == pytest.approx(2 * math.pi / FAST['period'])
    model = CableModel(Geometry())
    stamps = [stamp_ns(m.header.stamp) for m in phases]
    # l1 l2 v1 v2 a1 a2 at the due time, stamp + lookahead
    expected = np.column_stack(model.batch(*phase_at(alpha, alpha_dot, alpha_ddot,
                                                     WIDE_TIMING['lookahead'])))
    served = [stamps.index(stamp_ns(m.header.stamp)) for m in probe.setpoints[CABLE_SETPOINTS]]
    assert len(served) == len(phases) - late and served == sorted(set(served))
    for topic in SETPOINTS:
        received = probe.setpoints[topic]
        assert [stamp_ns(m.header.stamp) for m in received] == [stamps[k] for k in served], topic
    expected = expected[served]
    both = np.array([setpoint_values(m) for m in probe.setpoints[CABLE_SETPOINTS]])
    np.testing.assert_allclose(both, expected, rtol=0, atol=1e-12)
    for cable in (0, 1):
        single = np.array([setpoint_values(m) for m in probe.setpoints[SETPOINTS[cable]]])
        np.testing.assert_allclose(single, expected[:, cable::2], rtol=0, atol=1e-12)
    assert_stream_kept(probe, Limits(speed_max=FAST_LIMITS['speed_max'],
                                     accel_max=FAST_LIMITS['accel_max']))
    return expected


def check_winches_follow(session, probe, expected):
    final = expected[-1, 0:2]
    session.spin_until(lambda: all(probe.states[i] and abs(
        probe.states[i][-1].position[0] - final[i - 1]) < 1e-6 for i in (1, 2)),
        timeout=10.0, what='the winches to settle on the last setpoint')
    for i in (1, 2):
        positions = np.array([s.position[0] for s in probe.states[i]])
        # Tracking within a few mm over the whole (fast) cycle.
        assert np.all(positions >= expected[:, i - 1].min() - 5e-3)
        assert np.all(positions <= expected[:, i - 1].max() + 5e-3)
        assert all(list(s.name) == [f'cable_{i}'] for s in probe.states[i])


def test_full_cycle_with_nodes_in_separate_processes(session, fast_params, tmp_path):
    probe = session.add(Probe(session.context))
    # The motion waits for ik_node, this probe and the gate.
    params = write_params(fast_params, {'trajectory_node': {'wait_for_subscribers': 3}})
    args = ('--params-file', str(params))
    processes = [NodeProcess('ik_node', *args, log_dir=tmp_path),
                 NodeProcess('winch_sim_node', *args, '-r', '__node:=winch_sim_1',
                             log_dir=tmp_path),
                 NodeProcess('winch_sim_node', *args, '-r', '__node:=winch_sim_2',
                             log_dir=tmp_path)]
    try:
        session.spin_until(lambda: probe.matched() and all(
            probe.count_subscribers(f'/vcable/winch_{i}/setpoint') >= 2 for i in (1, 2)),
            timeout=20.0, what='ik_node and both winches')
        processes.append(NodeProcess('trajectory_node', *args, log_dir=tmp_path))
        open_gate(session, probe)
        profile = PhaseProfile(period=FAST['period'], ramp_time=FAST['ramp_time'])
        expected = check_cycle(session, probe, profile, reported_account(probe))
        # Every phase the trajectory published arrived (bringup prints the same count).
        session.spin_until(lambda: (probe.latest_diagnostic('trajectory_node') or {}).get(
            'published') == str(len(probe.phases)), timeout=5.0,
            what='trajectory_node to report as many phases as arrived')
        check_winches_follow(session, probe, expected)
    finally:
        results = [p.stop(signal.SIGINT) for p in processes]
    for process, (code, _, log) in zip(processes, results):
        assert code == 0, f'{process.name}: {log}'
        assert 'Traceback' not in log


def test_full_cycle_in_one_process_through_bringup(session, fast_params, tmp_path):
    probe = session.add(Probe(session.context))
    # The motion waits for ik_node, mobility_node, this probe and the gate.
    params = write_params(fast_params, {'trajectory_node': {'wait_for_subscribers': 4}})
    bringup = NodeProcess('vcable_bringup', '--params-file', str(params), log_dir=tmp_path)
    open_gate(session, probe)
    profile = PhaseProfile(period=FAST['period'], ramp_time=FAST['ramp_time'])
    account = printed_account(bringup)
    expected = check_cycle(session, probe, profile, account)
    check_winches_follow(session, probe, expected)
    code, _, log = bringup.stop()
    assert code == 0, log
    assert 'Traceback' not in log
    n, late = len(probe.phases), int(account()['stamp_age'])
    out = account()['out']
    assert f'{n} phases published, {n} received, {n - late} setpoints sent, {late} refused' \
        in out
    peaks = dict(re.findall(r'^(cable_\d)\s+\d+\s+[\d.]+\.\.[\d.]+\s+([\d.]+)', out, re.M))
    for cable in (0, 1):
        assert float(peaks[f'cable_{cable + 1}']) == pytest.approx(
            np.abs(expected[:, 2 + cable]).max(), abs=1e-6)
    assert re.search(r'mobility: 1 DoF \(1R\)', out), out


def test_bringup_gives_a_node_named_rule_to_that_node(fast_params, tmp_path):
    """`-p trajectory_node:NAME:=VALUE` reaches /vcable/trajectory_node, which rcl alone
    never does for a node in a namespace (vcable_ros/param_rules.py): two cycles from
    0.5 rad end at 0.5 + 4 pi (one cycle from 0 at 2 pi), where check_mobility then
    analyses the latest phase."""
    bringup = NodeProcess('vcable_bringup', '--params-file', str(fast_params),
                          '-p', 'trajectory_node:cycles:=2',
                          '-p', 'trajectory_node:start_phase:=0.5', log_dir=tmp_path)
    bringup.process.wait(timeout=60)
    code, out, log = bringup.stop()
    assert code == 0, log
    assert f'at phase {0.5 + 4 * math.pi:.6f} rad' in out, out


@pytest.mark.parametrize('rule, reason', [
    ('trajectory_node.cycles:=1', "no node here declares a parameter 'trajectory_node.cycles'"),
    ('ik_node:cycles:=1', "ik_node declares no parameter 'cycles'"),
    ('trajectory:cycles:=1', "no node here is named 'trajectory'"),
    ('winch_sim_2:winch:=1', 'winch is fixed here'),
])
def test_bringup_refuses_a_rule_no_node_would_take(tmp_path, rule, reason):
    process = NodeProcess('vcable_bringup', '-p', rule, log_dir=tmp_path)
    process.process.wait(timeout=30)
    code, out, log = process.stop()
    assert code == 2 and out == ''
    # One line naming the rule and why, before any node starts.
    assert log.startswith(f'vcable_bringup: error: -p {rule}: ') and log.count('\n') == 1, log
    assert reason in log


def test_check_mobility_service_over_dds(session, tmp_path):
    probe = session.add(Probe(session.context))
    mobility = NodeProcess('mobility_node', log_dir=tmp_path)
    try:
        client = probe.create_client(Trigger, CHECK_MOBILITY)
        session.spin_until(lambda: client.service_is_ready(), timeout=20.0,
                           what=CHECK_MOBILITY)
        phase = 1.1
        probe.publish_phase(phase, 0.3)
        # The service analyses at the latest phase: ask until it has seen ours.

        def ask():
            future = client.call_async(Trigger.Request())
            session.spin_until(future.done, timeout=10.0, what='check_mobility answer')
            return future.result()
        result = ask()
        session.spin_until(lambda: json.loads(ask().message)['phase'] == phase, timeout=10.0,
                           what='the service to follow ellipse_phase')
        result = ask()
    finally:
        code, _, log = mobility.stop()
    assert code == 0 and 'Traceback' not in log
    assert result.success
    report = json.loads(result.message)
    assert report['dof'] == 1 and report['motion'] == '1R'
    assert (report['bodies'], report['joints'], report['joint_freedoms']) == (8, 10, 10)
    assert report['common_constraints'] == 3 and report['gk_modified'] == 1
    # The rotation axis is the plane normal through the rod's instantaneous centre.
    (axis,) = report['axes']
    assert np.allclose(np.abs(axis['direction']), [0, 0, 1])
    m = Geometry().m
    assert axis['point'][:2] == pytest.approx([m * math.cos(phase), m * math.sin(phase)],
                                              abs=1e-9)


@pytest.mark.parametrize('executable', ['trajectory_node', 'ik_node', 'mobility_node',
                                        'winch_sim_node', 'vcable_bringup'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_clean_shutdown(session, tmp_path, executable, sig):
    probe = session.add(Probe(session.context))
    params = write_params(tmp_path / 'endless.yaml', {'trajectory_node': {'cycles': 0}})
    topic = '/vcable/' + {'trajectory_node': PHASE, 'ik_node': CABLE_SETPOINTS,
                          'mobility_node': PHASE, 'winch_sim_node': WINCH_SETPOINTS[0],
                          'vcable_bringup': CABLE_SETPOINTS}[executable]

    def endpoints():
        return probe.count_publishers(topic) + probe.count_subscribers(topic)
    own = endpoints()
    process = NodeProcess(executable, '--params-file', str(params), log_dir=tmp_path)
    # Up and in the graph: its publisher or subscription is visible.
    session.spin_until(lambda: endpoints() > own, timeout=20.0,
                       what=f'{executable} to join the graph')
    code, _, log = process.stop(sig)
    assert code == 0, log
    assert 'Traceback' not in log


def _proc(pid, name):
    try:
        with open(f'/proc/{pid}/{name}', encoding='ascii', errors='replace') as status:
            return status.read()
    except OSError:
        return ''


def handles_sigterm(pid):
    """Python alone does not handle SIGTERM: the package's entry point has installed its
    stop request, and the slow imports are about to run."""
    caught = next((line for line in _proc(pid, 'status').splitlines()
                   if line.startswith('SigCgt:')), 'SigCgt: 0')
    return bool(int(caught.split()[1], 16) & (1 << (signal.SIGTERM - 1)))


def rclpy_loaded(pid):
    """rclpy's native module is mapped: the imports are under way (a KeyboardInterrupt
    raised from here on used to be swallowed, and the node ran on)."""
    return '_rclpy_pybind11' in _proc(pid, 'maps')


@pytest.mark.parametrize('moment', [handles_sigterm, rclpy_loaded],
                         ids=['entry', 'rclpy_loaded'])
@pytest.mark.parametrize('executable', ['ik_node', 'vcable_bringup', 'vcable_record'])
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_stop_during_start_up_is_honoured(tmp_path, executable, sig, moment):
    """A stop during the imports and the node creation: exit code 0, no traceback.

    Started as a shell starts `ik_node &` in a script, with SIGINT ignored: Python then
    installs no handler of its own, and only the package's entry point can catch it.
    """
    args = ['-o', str(tmp_path / 'bag')] if executable == 'vcable_record' else []
    process = subprocess.Popen([str(BIN / executable), *args], cwd=tmp_path,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    deadline = time.monotonic() + 20.0
    while not moment(process.pid):
        assert process.poll() is None and time.monotonic() < deadline, \
            f'{executable} never reached the moment {moment.__name__}'
    process.send_signal(sig)
    try:
        _, err = process.communicate(timeout=20.0)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        raise AssertionError(f'{executable} kept running after {sig.name}') from None
    assert process.returncode == 0, err
    assert 'Traceback' not in err


# The optimal profile through ik_node, in one process: limits raised so the law lasts about
# two seconds, and timing windows for a phase that waits for the shared executor.  The law
# is jerk-limited (trajectory_node's jerk_max: its α̈ continuous); ik_node keeps no jerk
# limit yet (.inf).
OPTIMAL_LIMITS = {'speed_max': 2.0, 'accel_max': 8.0}
OPTIMAL_JERK = 200.0
OPTIMAL_TIMING = {'lookahead': 2.0, 'max_phase_age': 1.9, 'input_timeout': 1.0}


def test_the_optimal_profile_is_followed_exactly_through_ik_node(session):
    """Issue 24, item 4: trajectory_node's optimal profile (its samples the law at their due
    time expanded back, optimal.py) played through ik_node: 0 refusals, no hold, every
    setpoint of the motion the model at the law at its due time to 1e-9 m (the first, at
    rest, the start), every stream rule and limit kept."""
    shared = [Parameter(k, value=v) for k, v in OPTIMAL_LIMITS.items()] + [
        Parameter('lookahead', value=OPTIMAL_TIMING['lookahead'])]
    ik = activated(session, IkNode(context=session.context, parameter_overrides=[
        *shared, Parameter('max_phase_age', value=OPTIMAL_TIMING['max_phase_age']),
        Parameter('input_timeout', value=OPTIMAL_TIMING['input_timeout']),
        Parameter('require_measured', value=False)]))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node to match')
    trajectory = session.add(TrajectoryNode(context=session.context, parameter_overrides=[
        *shared, Parameter('jerk_max', value=OPTIMAL_JERK), Parameter('profile', value='optimal'),
        Parameter('start_delay', value=0.0),
        Parameter('wait_for_subscribers', value=2)]))
    profile = trajectory._profile
    # (a hold sends no more: the test fails at once rather than on the timeout)
    session.spin_until(lambda: ik.stream.state is State.HELD or trajectory.done and len(
        probe.setpoints[CABLE_SETPOINTS]) >= trajectory.published, timeout=30.0,
        what='the motion to be served')
    refused = {k: ik.counts[k] for k in REFUSALS if ik.counts[k]}
    assert not refused and ik.counts['holds'] == 0, (refused, ik.counts)
    stamps = {stamp_ns(m.header.stamp): m.points[0].time_from_start for m in probe.phases}
    setpoints = probe.setpoints[CABLE_SETPOINTS]
    elapsed = np.array([(lambda d: d.sec + d.nanosec * 1e-9)(stamps[stamp_ns(m.header.stamp)])
                        for m in setpoints])
    moving = elapsed > 0.0
    assert moving.sum() >= profile.duration * 90
    # The law at each setpoint's due time; a sample of time_from_start t is due at t of the
    # law (within the nanosecond time_from_start is rounded to, ~1e-9 rad at most).
    law = np.where(moving[:, None], np.column_stack(profile.batch(elapsed)),
                   profile.start_rest)
    model = CableModel(Geometry())
    expected = np.column_stack(model.batch(*law.T))
    both = np.array([setpoint_values(m) for m in setpoints])
    np.testing.assert_allclose(both[:, :2], expected[:, :2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(both[:, 2:], expected[:, 2:], rtol=0, atol=1e-8)
    assert_stream_kept(probe, Limits(**OPTIMAL_LIMITS))
