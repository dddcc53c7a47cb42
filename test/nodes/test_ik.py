"""ik_node over real DDS (localhost): setpoints, each refusal, the watchdog, parameter changes."""

import math

import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from support.ros import Probe, setpoint_values, stamp_msg
from vcable_ros.contract import (
    CABLE_SETPOINTS,
    PHASE_JOINT,
    SETPOINTS,
    WINCH_SETPOINTS,
)
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import stamp_ns, trajectory_msg
from vcable_ros.nodes.ik import IkNode

RATE = 2 * math.pi / 20


@pytest.fixture
def graph(request, session):
    """ik_node and a probe; the watchdog only fires in the tests that mark a short timeout."""
    marker = request.node.get_closest_marker('input_timeout')
    timeout = marker.args[0] if marker else 60.0
    ik = session.add(IkNode(context=session.context, parameter_overrides=[
        Parameter('input_timeout', value=timeout)]))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node to match')
    return session, ik, probe


def wait_setpoints(session, probe, count):
    session.spin_until(lambda: all(len(probe.setpoints[t]) >= count for t in SETPOINTS),
                       what=f'{count} setpoints on every topic')


def assert_setpoints_match_model(probe, phases, model):
    """Each topic holds one setpoint per phase, in order, equal to the model at that phase."""
    for topic in SETPOINTS:
        assert len(probe.setpoints[topic]) == len(phases), topic
    for index, (stamp, alpha, alpha_dot, alpha_ddot) in enumerate(phases):
        expected = model.sample(alpha, alpha_dot, alpha_ddot)
        lengths, speeds, accels = expected[0:2], expected[2:4], expected[4:6]
        both = probe.setpoints[CABLE_SETPOINTS][index]
        assert stamp_ns(both.header.stamp) == stamp
        assert list(both.joint_names) == ['cable_1', 'cable_2']
        assert setpoint_values(both) == pytest.approx([*lengths, *speeds, *accels], abs=1e-12)
        for cable in (0, 1):
            msg = probe.setpoints[SETPOINTS[cable]][index]
            assert stamp_ns(msg.header.stamp) == stamp
            assert list(msg.joint_names) == [f'cable_{cable + 1}']
            assert setpoint_values(msg) == pytest.approx(
                [lengths[cable], speeds[cable], accels[cable]], abs=1e-12)


def test_setpoints_equal_the_model_with_stamps_preserved(graph):
    session, ik, probe = graph
    model = CableModel(Geometry())
    phases = []
    for k in range(50):
        alpha, alpha_dot, alpha_ddot = 0.13 * k, RATE * (1 + 0.01 * k), 0.002 * k
        phases.append((probe.publish_phase(alpha, alpha_dot, alpha_ddot), alpha, alpha_dot,
                       alpha_ddot))
    wait_setpoints(session, probe, len(phases))
    assert_setpoints_match_model(probe, phases, model)


def msg_factory(probe):
    def msg(joint_names=(PHASE_JOINT,), positions=(0.5,), velocities=(RATE,),
            accelerations=(0.0,), points=1, stamp=None):
        ns = probe.next_stamp() if stamp is None else stamp
        m = trajectory_msg(stamp_msg(ns), list(joint_names), list(positions), list(velocities),
                           list(accelerations))
        m.points = m.points * points
        return m
    return msg


# One malformed or unsafe phase per refusal kind: (kind, keyword arguments of the message).
BAD_PHASES = [
    ('non_finite', dict(positions=(math.nan,))),
    ('non_finite', dict(velocities=(math.inf,))),
    ('non_finite', dict(accelerations=(-math.inf,))),
    ('shape', dict(joint_names=('phase',))),
    ('shape', dict(joint_names=(PHASE_JOINT, 'extra'))),
    ('shape', dict(velocities=())),
    ('shape', dict(accelerations=())),
    ('shape', dict(points=2)),
    ('shape', dict(points=0)),
    ('stale_stamp', dict(stamp='older')),
    ('limit', dict(velocities=(50.0,))),            # cables far beyond speed_max
    ('limit', dict(accelerations=(100.0,))),        # beyond accel_max
]


@pytest.mark.parametrize('kind, fields', BAD_PHASES)
def test_each_refusal_sends_nothing_counts_and_serves_the_next_phase(graph, kind, fields):
    session, ik, probe = graph
    good_before = probe.publish_phase(0.4, RATE)
    wait_setpoints(session, probe, 1)
    if fields.get('stamp') == 'older':
        fields = dict(stamp=good_before - 5_000_000)
    probe.publish_phase(None, msg=msg_factory(probe)(**fields))
    good_after = probe.publish_phase(0.41, RATE)
    # DDS keeps one publisher's order: a setpoint for the bad phase would come before this one.
    wait_setpoints(session, probe, 2)
    for topic in SETPOINTS:
        assert [stamp_ns(m.header.stamp) for m in probe.setpoints[topic]] == [good_before,
                                                                              good_after]
    assert ik.counts[kind] == 1
    assert sum(ik.counts[k] for k in ('shape', 'non_finite', 'stale_stamp', 'limit')) == 1
    session.spin_until(lambda: (probe.latest_diagnostic('ik_node') or {}).get(kind) == '1',
                       timeout=5.0, what=f'/diagnostics to count the {kind} refusal')
    assert probe.latest_diagnostic('ik_node')['refused'] == '1'


def test_a_phase_that_breaks_a_limit_is_refused_on_every_topic_at_the_boundary(graph):
    """paper_eq20 brings cable 2 to 8.97 mm of its anchor: below length_min, so refused."""
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    future = client.set_parameters([Parameter('preset', value='paper_eq20')])
    session.spin_until(future.done, what='preset change')
    assert future.result().results[0].successful
    model = CableModel(Geometry.from_preset('paper_eq20'))
    near_anchor = 0.18912388    # closest approach of cable 2 (docs/model.md)
    assert model.sample(near_anchor, 0.0, 0.0)[1] < 0.05
    ok = probe.publish_phase(1.5, RATE)
    probe.publish_phase(near_anchor, RATE)
    ok2 = probe.publish_phase(1.6, RATE)
    wait_setpoints(session, probe, 2)
    assert [stamp_ns(m.header.stamp) for m in probe.setpoints[WINCH_SETPOINTS[1]]] == [ok, ok2]
    assert 'below length_min' in ik.last_refusal


@pytest.mark.input_timeout(0.1)
def test_watchdog_holds_once_then_serves_again(graph):
    session, ik, probe = graph
    model = CableModel(Geometry())
    for k in range(20):
        probe.publish_phase(0.5 + 0.01 * k, RATE)
    wait_setpoints(session, probe, 20)
    last = setpoint_values(probe.setpoints[CABLE_SETPOINTS][-1])[0:2]
    # Phases stop while moving: one hold setpoint arrives within input_timeout.
    wait_setpoints(session, probe, 21)
    hold = probe.setpoints[CABLE_SETPOINTS][20]
    assert setpoint_values(hold) == [*last, 0.0, 0.0, 0.0, 0.0]
    for cable in (0, 1):
        assert setpoint_values(probe.setpoints[SETPOINTS[cable]][20]) == [
            last[cable], 0.0, 0.0]
    assert ik.stale
    session.spin_until(lambda: (probe.latest_diagnostic('ik_node') or {}).get('input') == 'stale',
                       timeout=5.0, what='/diagnostics to report stale input')
    # A diagnostics report after the hold still counts one hold: no repeated holds.
    assert probe.latest_diagnostic('ik_node')['holds'] == '1'
    assert all(len(probe.setpoints[t]) == 21 for t in SETPOINTS)
    # Phases return (at rest, so the watchdog has nothing more to hold).
    resumed = probe.publish_phase(0.8, 0.0)
    wait_setpoints(session, probe, 22)
    msg = probe.setpoints[CABLE_SETPOINTS][21]
    assert stamp_ns(msg.header.stamp) == resumed
    assert setpoint_values(msg) == pytest.approx(model.sample(0.8, 0.0, 0.0), abs=1e-12)
    assert not ik.stale
    session.spin_until(lambda: (probe.latest_diagnostic('ik_node') or {}).get('input') == 'ok',
                       timeout=5.0, what='/diagnostics to report the input back')


@pytest.mark.input_timeout(0.1)
def test_no_hold_when_the_platform_is_at_rest(graph):
    session, ik, probe = graph
    probe.publish_phase(0.5, 0.0, 0.0)
    wait_setpoints(session, probe, 1)
    # Wait past several timeouts on a diagnostics report, not a sleep.
    first = len(probe.diagnostics)
    session.spin_until(lambda: len(probe.diagnostics) > first + 1, timeout=5.0,
                       what='two diagnostics reports')
    assert ik.counts['holds'] == 0
    assert all(len(probe.setpoints[t]) == 1 for t in SETPOINTS)


def test_parameter_changes_refused_with_reason_or_applied_to_the_next_setpoint(graph):
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(lambda: client.services_are_ready(), what='parameter services')
    for bad, reason in ((Parameter('length_min', value=2.0), 'must be below length_max'),
                        (Parameter('orientation', value='sideways'), 'orientation must be one of'),
                        (Parameter('m', value=-0.1), None),
                        (Parameter('anchors', value=[0.0, 0.0, 1.0]), None)):
        future = client.set_parameters([bad])
        session.spin_until(future.done, what=f'set {bad.name}')
        result = future.result().results[0]
        assert not result.successful, bad.name
        if reason:
            assert reason in result.reason
    assert ik.parameters.values['length_min'] == 0.05
    first = probe.publish_phase(0.7, RATE)
    wait_setpoints(session, probe, 1)
    assert setpoint_values(probe.setpoints[CABLE_SETPOINTS][0]) == pytest.approx(
        CableModel(Geometry()).sample(0.7, RATE, 0.0), abs=1e-12)
    assert stamp_ns(probe.setpoints[CABLE_SETPOINTS][0].header.stamp) == first
    # Accepted: a new trammel rod and the rod orientation change the very next setpoint.
    future = client.set_parameters([Parameter('m', value=0.3),
                                    Parameter('orientation', value='rod')])
    session.spin_until(future.done, what='accepted change')
    assert all(r.successful for r in future.result().results)
    probe.publish_phase(0.7, RATE)
    wait_setpoints(session, probe, 2)
    expected = CableModel(Geometry(m=0.3, orientation='rod')).sample(0.7, RATE, 0.0)
    assert setpoint_values(probe.setpoints[CABLE_SETPOINTS][1]) == pytest.approx(expected,
                                                                                abs=1e-12)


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
    probe.publish_phase(0.0, RATE)
    served = probe.publish_phase(2.0, 0.0)
    wait_setpoints(session, probe, 1)
    assert ik.counts['limit'] == 1 and 'zero length' in ik.last_refusal
    assert [stamp_ns(m.header.stamp) for m in probe.setpoints[CABLE_SETPOINTS]] == [served]


def test_new_length_limits_must_contain_the_last_setpoint_while_moving(graph):
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(client.services_are_ready, what='parameter services')
    probe.publish_phase(0.7, RATE)   # cable 2 at 0.768 m, moving
    wait_setpoints(session, probe, 1)
    future = client.set_parameters([Parameter('length_max', value=0.7)])
    session.spin_until(future.done, what='length_max change')
    result = future.result().results[0]
    assert not result.successful and 'a hold there would break them' in result.reason
    assert ik.parameters.values['length_max'] == 1.5
    probe.publish_phase(0.7, 0.0)    # at rest: the same change is fine
    wait_setpoints(session, probe, 2)
    future = client.set_parameters([Parameter('length_max', value=0.7)])
    session.spin_until(future.done, what='length_max change at rest')
    assert future.result().results[0].successful
