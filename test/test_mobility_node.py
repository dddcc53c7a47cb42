"""mobility_node: a geometry the engine cannot build is reported, not a crash; the service
answers by the DoF."""

import json
from pathlib import Path

from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from ros_helpers import Probe, RosSession
from vcable_ros.mechanism import analyse, load_mechanism
from vcable_ros.nodes.mobility import MobilityNode

ROOT = Path(__file__).resolve().parent.parent


def test_degenerate_geometry_gives_an_error_report_and_the_service_still_answers():
    # Rod model at phase 0: attachment 1 is at P + (−0.5, 0) = (0, 0), on this anchor.
    session = RosSession()
    try:
        mobility = session.add(MobilityNode(context=session.context, parameter_overrides=[
            Parameter('preset', value='custom'),
            Parameter('anchors', value=[0.0, 0.0, 0.05, 0.0])]))
        probe = session.add(Probe(session.context))
        report = mobility.analysis()
        assert set(report) == {'error', 'phase'} and report['phase'] == 0.0
        client = probe.create_client(Trigger, 'check_mobility')
        session.spin_until(client.service_is_ready, what='check_mobility')
        future = client.call_async(Trigger.Request())
        session.spin_until(future.done, what='the answer')
        assert not future.result().success
        assert json.loads(future.result().message)['error'] == report['error']
        session.spin_until(lambda: any(
            s.name == 'mobility_node: mobility' and s.level == s.ERROR
            for a in probe.diagnostics for s in a.status), timeout=5.0,
            what='an ERROR on /diagnostics')
    finally:
        session.close()


def test_check_mobility_answers_by_the_dof_even_when_the_platform_is_still():
    # A toggle four-bar: dof 1 with the platform instantaneously still (issue #14).  The service
    # succeeds on the DoF; the still platform shows as singular on /diagnostics.
    toggle = analyse(load_mechanism(ROOT / 'config' / 'mechanisms' / 'four_bar_toggle.yaml'))
    assert toggle['dof'] == 1 and toggle['platform_still'] and toggle['singular']
    session = RosSession()
    try:
        mobility = session.add(MobilityNode(context=session.context))
        probe = session.add(Probe(session.context))
        mobility.analysis = lambda: {**toggle, 'phase': 0.0}
        response = mobility._check_mobility(Trigger.Request(), Trigger.Response())
        assert response.success and json.loads(response.message)['platform_still']
        session.spin_until(lambda: any(
            s.name == 'mobility_node: mobility' and s.level == s.ERROR
            for a in probe.diagnostics for s in a.status), timeout=5.0,
            what='an ERROR on /diagnostics for the singular configuration')
        mobility._expected_dof = 0
        assert not mobility._check_mobility(Trigger.Request(), Trigger.Response()).success
    finally:
        session.close()
