"""ik_node's tension check over real DDS (issue 13): warn serves and counts, refuse stops
and holds like a limit (the stream rules still hold), off does nothing; the margin and the
count on /diagnostics; bad dynamics parameters refused with the reason."""

import functools
import math
import time

import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from support.ros import Probe, activated, assert_stream_kept
from vcable_ros.contract import CABLE_SETPOINTS, SETPOINTS
from vcable_ros.dynamics import Dynamics, TensionModel
from vcable_ros.kinematics import Geometry
from vcable_ros.nodes.common import stamp_ns
from vcable_ros.nodes.ik import IkNode
from vcable_ros.stream import phase_at

RATE = 2 * math.pi / 20
LOOKAHEAD = 2.0     # s: past input_timeout + a period (params.timing_violation)
TENSIONS = TensionModel(Geometry(), Dynamics())
# The default geometry at the default rate: taut tensions exist up to about α = 0.46 and
# not from there to about 0.94 (J_1 J_2 > 0, docs/model.md section 6).  The motion starts
# 0.8 s of phases before the slack stretch and runs until the node has served what a test
# needs of it, within MOTION_TIMEOUT.
SLACK_END = 0.94
# (the first phase due where a 0.2 s lookahead from 0.20 rad would put it)
START = 0.20 + RATE * (0.2 - LOOKAHEAD)
MOTION_TIMEOUT = 10.0      # s


@pytest.fixture
def graph(request, session):
    check = request.node.get_closest_marker('tension_check').args[0]
    ik = activated(session, IkNode(context=session.context, parameter_overrides=[
        # (a stall of the test process is no stall: timing within params.timing_violation)
        Parameter('lookahead', value=LOOKAHEAD), Parameter('max_phase_age', value=1.9),
        Parameter('input_timeout', value=1.9), Parameter('tension_check', value=check),
        Parameter('require_measured', value=False)]))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node to match')
    return session, ik, probe


def run_motion(session, probe, until):
    """Phases at RATE from START, one per 10 ms of the probe clock, until `until(published)`:
    {stamp: (α, α̇, α̈)}.  The phase follows the clock, so a stall of this process skips
    phases and makes the node refuse those it then gets too late (stamp_age): the motion
    ends on what the node served, not at a phase, and a stall lengthens it."""
    published, first = {}, None
    deadline = time.monotonic() + MOTION_TIMEOUT
    while not until(published):
        assert time.monotonic() < deadline, f'not served within {MOTION_TIMEOUT} s'
        now = probe.get_clock().now().nanoseconds
        if now >= probe._stamp + 10_000_000:
            stamp = probe.next_stamp()
            first = stamp if first is None else first
            alpha = START + RATE * (stamp - first) * 1e-9
            assert phase_at(alpha, RATE, 0.0, LOOKAHEAD)[0] < SLACK_END, \
                'the motion left the slack stretch before the node served enough of it'
            probe.publish_phase(alpha, RATE, 0.0, stamp=stamp)
            published[stamp] = (alpha, RATE, 0.0)
        session.executor.spin_once(timeout_sec=0.002)
    return published


def slack_served(probe, count):
    """A condition for run_motion: the node served more than `count` phases without taut
    tensions at their due phase."""
    return lambda published: sum(not due_tensions(p).feasible
                                 for p in served(probe, published)) > count


@functools.cache
def due_tensions(phase):
    """The tension analysis at the phase a setpoint is served for (the timing contract)."""
    return TENSIONS.sample(*phase_at(*phase, LOOKAHEAD))


def served(probe, published):
    """The published phases the node served, by the stamps of its cable_setpoints."""
    stamps = [stamp_ns(m.header.stamp) for m in probe.setpoints[CABLE_SETPOINTS]]
    return [published[s] for s in stamps if s in published]


def wait_all_arrived(session, ik, probe):
    session.spin_until(lambda: len(probe.setpoints[CABLE_SETPOINTS]) >= ik.counts['setpoints'],
                       what='every setpoint sent to arrive')


def diagnostic_with(session, probe, key):
    session.spin_until(lambda: key in (probe.latest_diagnostic('ik_node') or {}), timeout=5.0,
                       what=f'/diagnostics with {key}')
    return probe.latest_diagnostic('ik_node')


@pytest.mark.tension_check('warn')
def test_warn_serves_every_phase_and_counts_the_slack_ones(graph):
    session, ik, probe = graph
    published = run_motion(session, probe, slack_served(probe, 10))
    wait_all_arrived(session, ik, probe)
    phases = served(probe, published)
    infeasible = sum(not due_tensions(p).feasible for p in phases)
    assert 10 < infeasible < len(phases) - 10      # the motion crossed into the slack stretch
    assert ik.counts['tension_infeasible'] == infeasible
    assert ik.counts['tension'] == 0 and ik.stream.state.value == 'tracking'
    diagnostic_with(session, probe, 'tension_margin')
    session.spin_until(lambda: probe.latest_diagnostic('ik_node')['tension_infeasible']
                       == str(infeasible), timeout=5.0, what='the final count on /diagnostics')
    values = probe.latest_diagnostic('ik_node')
    assert float(values['tension_margin']) == pytest.approx(due_tensions(phases[-1]).margin,
                                                            rel=1e-5)
    assert float(values['tension_margin']) < 0
    assert values['tension_check'] == 'warn'
    assert_stream_kept(probe)


class Counted:
    """A model whose `sample` records the phases it is asked for."""

    def __init__(self, model):
        self.model, self.phases = model, []

    def __call__(self, alpha, *args):
        self.phases.append(alpha)
        return self.model.__class__.sample(self.model, alpha, *args)


@pytest.mark.tension_check('warn')
def test_warn_evaluates_the_cable_model_once_per_phase(graph):
    """The tension check takes J from the point's own evaluation of the cable model: per
    served phase one evaluation at its due phase, none by the tension model itself."""
    session, ik, probe = graph
    points, tensions = Counted(ik._model), Counted(ik._tensions.cables)
    ik._model.sample, ik._tensions.cables.sample = points, tensions
    published = run_motion(session, probe, slack_served(probe, 10))
    wait_all_arrived(session, ik, probe)
    phases = served(probe, published)
    assert ik.counts['tension_infeasible'] > 10 and len(phases) > 20
    assert tensions.phases == []
    due = [phase_at(*p, LOOKAHEAD)[0] for p in phases]
    assert all(points.phases.count(alpha) == 1 for alpha in due)


@pytest.mark.tension_check('refuse')
def test_refuse_stops_at_the_first_slack_phase_and_holds(graph):
    session, ik, probe = graph
    published = run_motion(session, probe, lambda _: ik.counts['tension'] > 0)
    assert ik.counts['tension'] == 1, 'the motion never reached the slack stretch'
    session.spin_until(lambda: ik.stream.state.value == 'held', what='the stop to end')
    wait_all_arrived(session, ik, probe)
    phases = served(probe, published)
    assert len(phases) > 10
    assert all(due_tensions(p).feasible for p in phases)     # nothing slack was sent
    assert ik.counts['holds'] == 1 and ik.counts['tension_infeasible'] == 1
    assert ik.last_refusal.startswith('no taut cable tensions')
    assert_stream_kept(probe)          # the stop keeps the stream rules
    diagnostic_with(session, probe, 'tension')
    session.spin_until(lambda: probe.latest_diagnostic('ik_node')['state'] == 'held',
                       timeout=5.0, what='/diagnostics to report the hold')
    values = probe.latest_diagnostic('ik_node')
    assert values['tension'] == '1' and values['refused'] == '1'


@pytest.mark.tension_check('off')
def test_off_does_nothing(graph):
    session, ik, probe = graph
    published = run_motion(session, probe, slack_served(probe, 0))
    wait_all_arrived(session, ik, probe)
    phases = served(probe, published)
    assert any(not due_tensions(p).feasible for p in phases)
    assert ik.counts['tension_infeasible'] == 0 and ik.counts['tension'] == 0
    values = diagnostic_with(session, probe, 'tension_check')
    assert values['tension_check'] == 'off' and 'tension_margin' not in values


@pytest.mark.tension_check('warn')
@pytest.mark.parametrize('changes, words', [
    ([Parameter('mass', value=-1.0)], 'mass'),
    ([Parameter('tension_min', value=200.0)], 'tension_max'),
    ([Parameter('gravity', value=[math.nan, 0.0])], 'gravity'),
    ([Parameter('tension_check', value='sometimes')], 'tension_check'),
])
def test_bad_dynamics_parameters_are_refused_with_the_reason(graph, changes, words):
    session, ik, probe = graph
    client = AsyncParameterClient(probe, 'ik_node')
    session.spin_until(client.services_are_ready, what='parameter services')
    before = dict(ik.parameters.values)
    future = client.set_parameters(changes)
    session.spin_until(future.done, what='the change')
    result = future.result().results[0]
    assert not result.successful and words in result.reason, result.reason
    assert ik.parameters.values == before
    assert all(len(probe.setpoints[t]) == 0 for t in SETPOINTS)
