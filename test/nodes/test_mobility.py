"""mobility_node: a geometry the engine cannot build is reported, not a crash; the service
answers by the DoF."""

import json

from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from support.package_files import ROOT
from support.ros import Probe
from vcable_ros.contract import CHECK_MOBILITY
from vcable_ros.mechanism import analyse, load_mechanism
from vcable_ros.nodes.mobility import MobilityNode


def test_degenerate_geometry_gives_an_error_report_and_the_service_still_answers(session):
    # Rod model at phase 0: attachment 1 is at P + (−0.5, 0) = (0, 0), on this anchor.
    mobility = session.add(MobilityNode(context=session.context, parameter_overrides=[
        Parameter('preset', value='custom'),
        Parameter('anchors', value=[0.0, 0.0, 0.05, 0.0])]))
    probe = session.add(Probe(session.context))
    report = mobility.analysis()
    assert set(report) == {'error', 'phase'} and report['phase'] == 0.0
    client = probe.create_client(Trigger, CHECK_MOBILITY)
    session.spin_until(client.service_is_ready, what=CHECK_MOBILITY)
    future = client.call_async(Trigger.Request())
    session.spin_until(future.done, what='the answer')
    assert not future.result().success
    assert json.loads(future.result().message)['error'] == report['error']
    session.spin_until(lambda: any(
        s.name == 'mobility_node: mobility' and s.level == s.ERROR
        for a in probe.diagnostics for s in a.status), timeout=5.0,
        what='an ERROR on /diagnostics')


def test_check_mobility_answers_by_the_dof_even_when_the_platform_is_still(session):
    # A toggle four-bar: dof 1 with the platform instantaneously still (issue #14).  The service
    # succeeds on the DoF; the still platform shows as singular on /diagnostics.
    toggle = analyse(load_mechanism(ROOT / 'config' / 'mechanisms' / 'four_bar_toggle.yaml'))
    assert toggle['dof'] == 1 and toggle['platform_still'] and toggle['singular']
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
