"""mobility_node: a geometry the engine cannot build is reported, not a crash."""

import json

from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from support.ros import Probe
from vcable_ros.contract import CHECK_MOBILITY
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
