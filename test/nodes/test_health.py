"""/diagnostics as monitors read it: levels from a recent window, a stale winch stream,
one hardware_id per node and winch, names that diagnostic_aggregator groups.

diagnostic_aggregator does not install here (no PyPI wheel), so
`test_the_aggregator_groups_every_status` re-implements its matching rule, not the
aggregator: GenericAnalyzer::match (ros/diagnostics ros2-jazzy,
diagnostic_aggregator/src/generic_analyzer.cpp lines 186-239: `startswith` is a prefix test
on the status name, `contains` a substring test) over items keyed by name
(generic_analyzer_base.hpp line 151).
"""

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory

from support.package_files import ROOT
from support.ros import Probe, RosSession, activated, is_lifecycle, stamp_msg
from vcable_ros.contract import WINCH_SETPOINTS
from vcable_ros.nodes.common import STREAM_QOS, stamp_ns, trajectory_msg
from vcable_ros.nodes.health import RECENT_WINDOW, RecentCount, setpoint_input
from vcable_ros.nodes.ik import IkNode
from vcable_ros.nodes.markers import MarkersNode
from vcable_ros.nodes.mobility import MobilityNode
from vcable_ros.nodes.trajectory import TrajectoryNode
from vcable_ros.nodes.winch_sim import HOLD_AFTER_STEPS, WinchSimNode

S = 1_000_000_000
RECENT_KEY = f'refused_last_{RECENT_WINDOW:g}s'


def statuses(probe, node_name):
    """Every status of `node_name` received so far, with its array's stamp (ns), but a
    managed node's lifecycle status."""
    return [(stamp_ns(array.header.stamp), status) for array in probe.diagnostics
            for status in array.status
            if status.name.startswith(f'{node_name}:') and not is_lifecycle(status)]


def values(status):
    return {kv.key: kv.value for kv in status.values}


def test_recent_count_keeps_an_event_for_one_window_then_drops_it():
    window = RecentCount(5.0, start_ns=0)
    # Reports every second; one event between the reports at 2 s and 3 s.
    totals = {1: 0, 2: 0, 3: 1, 4: 1, 5: 1, 6: 1, 7: 1, 8: 1, 9: 1}
    seen = {t: window.update(t * S, total) for t, total in totals.items()}
    assert seen == {1: 0, 2: 0, 3: 1, 4: 1, 5: 1, 6: 1, 7: 1, 8: 0, 9: 0}
    # Events add up within the window, whatever the report spacing.
    window = RecentCount(5.0, start_ns=0)
    assert [window.update(t * S, n) for t, n in ((1, 2), (1.5, 5), (6.2, 5), (7, 6))] == \
        [2, 5, 3, 1]


def test_setpoint_input_warns_only_when_the_stream_stopped_mid_motion():
    assert setpoint_input(0.04, 0.05, True, 0.6) == (False, 'tracking')
    assert setpoint_input(0.06, 0.05, True, 0.6) == (
        True, 'setpoints stale (0.06 s) while moving: holding at 0.600000 m')
    assert setpoint_input(30.0, 0.05, False, 0.6) == (False, 'at rest: holding at 0.600000 m')


def test_ik_node_warns_for_a_refusal_for_one_window_then_is_ok_again(session):
    ik = activated(session, IkNode(context=session.context))
    probe = session.add(Probe(session.context))
    session.spin_until(probe.matched, what='probe and ik_node to match')
    sent_ns = ik.get_clock().now().nanoseconds
    probe.publish_phase(float('nan'))
    session.spin_until(lambda: ik.counts['non_finite'] == 1, what='the refusal')

    def levels():
        return [(t, s.level) for t, s in statuses(probe, 'ik_node') if t > sent_ns]
    session.spin_until(lambda: any(level == DiagnosticStatus.WARN for _, level in levels()),
                       what='a WARN for the refusal')
    session.spin_until(lambda: levels()[-1][1] == DiagnosticStatus.OK,
                       timeout=RECENT_WINDOW + 10.0, what='OK again after the window')
    reports = levels()
    first_warn = next(t for t, level in reports if level == DiagnosticStatus.WARN)
    # WARN from the first report after the refusal until the window has passed...
    for t, level in reports:
        if first_warn <= t <= sent_ns + RECENT_WINDOW * S:
            assert level == DiagnosticStatus.WARN, (t - sent_ns) / S
    # ...then OK, with the lifetime count kept and the window's count back to 0.
    ok = [s for t, s in statuses(probe, 'ik_node') if t > sent_ns][-1]
    assert values(ok)['non_finite'] == '1' and values(ok)['refused'] == '1'
    assert values(ok)[RECENT_KEY] == '0' and ok.message == 'ok'
    warned = next(s for t, s in statuses(probe, 'ik_node') if t == first_warn)
    assert values(warned)[RECENT_KEY] == '1'
    assert warned.message == f'1 phases refused in the last {RECENT_WINDOW:g} s'


def test_winch_sim_reports_setpoints_that_stopped_mid_motion(session):
    winch = session.add(WinchSimNode(context=session.context))
    probe = session.add(Probe(session.context))
    pub = probe.create_publisher(JointTrajectory, WINCH_SETPOINTS[0], STREAM_QOS)
    stream = {'speed': 0.05, 'on': True, 'length': 0.6, 'stamp': None, 'sent': 0}

    def send():
        # The length moves with the stamps at the stated speed: a stream within the
        # winch's limits (winch_sim checks the stream rules on what it receives).
        if stream['on']:
            stamp = probe.next_stamp()
            if stream['stamp'] is not None:
                stream['length'] += stream['speed'] * (stamp - stream['stamp']) * 1e-9
            stream['stamp'] = stamp
            pub.publish(trajectory_msg(stamp_msg(stamp), ['cable_1'], [stream['length']],
                                       [stream['speed']], [0.0]))
            stream['sent'] += 1
    probe.create_timer(0.01, send)

    def latest():
        reports = statuses(probe, 'winch_sim_node')
        return reports[-1][1] if reports else None
    session.spin_until(lambda: latest() is not None and latest().message == 'tracking',
                       what='tracking while the setpoints flow')
    assert latest().level == DiagnosticStatus.OK
    assert latest().hardware_id == '/vcable/winch_1'
    stream['on'] = False
    sent = stream['sent']
    # The WARN of a report made once the last setpoint sent had arrived: a report made
    # while it was still in flight (a late burst) finds the one before it stale as well.
    session.spin_until(lambda: winch.received == sent, what='every setpoint sent to arrive')
    arrived_ns = winch.get_clock().now().nanoseconds

    def stale():
        reports = [s for t, s in statuses(probe, 'winch_sim_node') if t >= arrived_ns]
        return reports[-1] if reports and reports[-1].level == DiagnosticStatus.WARN else None
    session.spin_until(stale, what='a WARN for the stale setpoints')
    warned = stale()
    assert warned.message.startswith('setpoints stale (')
    assert 'while moving: holding at' in warned.message
    age = float(values(warned)['setpoint_age'])
    assert age > HOLD_AFTER_STEPS * 0.01 and winch.received == sent
    # A last setpoint at rest (a hold, the end of a run) is not a fault.
    stream.update(speed=0.0, on=True)
    send()
    stream['on'] = False
    session.spin_until(lambda: latest().message.startswith('at rest: holding at'),
                       what='at rest once the last setpoint is a rest')
    assert latest().level == DiagnosticStatus.OK


@pytest.fixture(scope='module')
def every_status():
    """One status from each node of the graph, as vcable_bringup names them."""
    session = RosSession()
    try:
        c = session.context
        nodes = [IkNode(context=c), MobilityNode(context=c), MarkersNode(context=c),
                 TrajectoryNode(context=c, parameter_overrides=[
                     Parameter('wait_for_subscribers', value=1000)]),
                 *(WinchSimNode(node_name=f'winch_sim_{i}', context=c,
                                parameter_overrides=[Parameter('winch', value=i)])
                   for i in (1, 2))]
        for node in nodes:
            session.add(node)
        probe = session.add(Probe(c))
        names = [node.get_name() for node in nodes]
        session.spin_until(lambda: all(statuses(probe, name) for name in names),
                           what='a status from every node')
        return {name: statuses(probe, name)[-1][1] for name in names}
    finally:
        session.close()


def test_names_are_diagnostic_updaters_and_hardware_ids_distinct(every_status):
    names = [status.name for status in every_status.values()]
    assert len(set(names)) == len(names)
    for node_name, status in every_status.items():
        # '<node name>: <task name>' (diagnostic_updater Updater.publish, use_fqn false).
        prefix, task = status.name.split(': ', 1)
        assert prefix == node_name and task and ':' not in task
    ids = {name: status.hardware_id for name, status in every_status.items()}
    assert len(set(ids.values())) == len(ids), ids
    assert ids['winch_sim_1'] == '/vcable/winch_1' and ids['winch_sim_2'] == '/vcable/winch_2'
    assert ids['ik_node'] == '/vcable/ik_node'


def match(analyzer, name):
    """GenericAnalyzer::match for the keys config/diagnostic_aggregator.yaml uses."""
    return (any(name.find(s) == 0 for s in analyzer.get('startswith', ())) or
            any(c in name for c in analyzer.get('contains', ())))


def test_the_aggregator_groups_every_status(every_status):
    config = yaml.safe_load((ROOT / 'config' / 'diagnostic_aggregator.yaml').read_text())
    analyzers = {key: value for key, value in config['analyzers']['ros__parameters'].items()
                 if isinstance(value, dict)}
    groups = {}
    for node_name, status in every_status.items():
        matched = [value['path'] for value in analyzers.values() if match(value, status.name)]
        assert len(matched) == 1, (status.name, matched)
        groups[node_name] = matched[0]
    assert groups == {'ik_node': 'Motion', 'mobility_node': 'Motion',
                      'trajectory_node': 'Motion', 'markers_node': 'View',
                      'winch_sim_1': 'Winches', 'winch_sim_2': 'Winches'}
