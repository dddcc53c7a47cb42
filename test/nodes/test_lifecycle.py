"""nodes.common.ManagedVcableNode spun by the package's executor (EventsExecutor), driven
from outside over DDS as `ros2 lifecycle` drives a node (support/lifecycle.py), with the
test node of support/managed_node.py."""

import itertools
import signal
import subprocess
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import Transition
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from support.lifecycle import LifecycleClient, outcome
from support.managed_node import OUTPUT, PERIOD, STOP_POINTS, ManagedDemoNode
from support.ros import BIN, RosSession, write_params
from vcable_ros.contract import DIAGNOSTICS, NAMESPACE
from vcable_ros.nodes.common import STREAM_QOS, StartFailed, make_executor, stamp_ns

# A name of its own for each test's node: a client created after a node of the same name
# went away was seen to wait out its timeout for a service of the new one (rmw graph).
SERIAL = itertools.count()
# The primary and transition states of the managed-node design (design.ros2.org,
# "Managed nodes"), with rcl's 'unknown'.
STATES = {'unknown', 'unconfigured', 'inactive', 'active', 'finalized', 'configuring',
          'cleaningup', 'shuttingdown', 'activating', 'deactivating', 'errorprocessing'}


class Listener(Node):
    """What a driver of the demo node's output would see, and the /diagnostics."""

    def __init__(self, context):
        super().__init__('demo_listener', context=context)
        self.received = []          # ('tick' | 'stop', n), in arrival order
        self.diagnostics = []       # (name, level, message, values, array stamp ns)
        self.create_subscription(String, OUTPUT, self._on_output, STREAM_QOS)
        self.create_subscription(DiagnosticArray, DIAGNOSTICS, self._on_diagnostics, 50)

    def _on_output(self, msg):
        kind, n = msg.data.split()
        self.received.append((kind, int(n)))

    def _on_diagnostics(self, array):
        stamp = stamp_ns(array.header.stamp)
        self.diagnostics.extend((s.name, s.level, s.message, {v.key: v.value for v in s.values},
                                 stamp) for s in array.status)

    def lifecycle_statuses(self):
        return [d for d in self.diagnostics if d[0].endswith(': lifecycle')]


@pytest.fixture
def graph():
    """The demo node (autostart false), a listener, a lifecycle client and the node's full
    name, all spun by the package's executor."""
    session = RosSession(executor=make_executor)
    node = session.add(ManagedDemoNode(
        node_name=f'{ManagedDemoNode.NODE_NAME}_{next(SERIAL)}', context=session.context,
        parameter_overrides=[Parameter('autostart', value=False)]))
    listener = session.add(Listener(session.context))
    session.spin_until(lambda: node.output.get_subscription_count() >= 1, what='the listener')
    client = LifecycleClient(session)
    yield session, node, listener, client, node.get_fully_qualified_name()
    session.close()


def outcome_after(session, listener, since_ns, before, following=0):
    """support.lifecycle.outcome over the listener's lifecycle statuses."""
    return outcome(session, lambda: [(d[4], d[1], d[3]['state'], d)
                                     for d in listener.lifecycle_statuses()],
                   since_ns, before, following)


def test_an_outside_client_drives_every_transition(graph):
    session, node, listener, client, name = graph
    events = client.watch(name)
    assert client.get_state(name) == 'unconfigured'
    assert set(client.available_states(name)) == STATES
    assert client.available_transitions(name) == [('configure', 'configuring'),
                                                   ('shutdown', 'shuttingdown')]

    assert client.set_state(name, 'configure')
    assert client.get_state(name) == 'inactive' and node.model == 'built'
    assert not node.active
    # Inactive: the node counts and sends, the lifecycle publisher drops every count.
    session.spin_until(lambda: node.attempts >= 5, what='counts while inactive')
    assert client.set_state(name, 'activate')
    assert client.get_state(name) == 'active' and node.active
    session.spin_until(lambda: len(listener.received) >= 5, what='counts while active')
    # Nothing from before the activation arrived: the first count is one sent after it.
    assert listener.received[0] == ('tick', listener.received[0][1])
    assert listener.received[0][1] >= node.activated_at[-1]

    assert client.set_state(name, 'deactivate')
    assert client.get_state(name) == 'inactive' and not node.active
    # The stop was streamed from the hook, before the publisher was disabled, one point
    # a PERIOD on the node clock.
    session.spin_until(lambda: ('stop', STOP_POINTS - 1) in listener.received,
                       what='the stop points')
    stops = [r for r in listener.received if r[0] == 'stop']
    assert stops == [('stop', k) for k in range(STOP_POINTS)]
    period_ns = round(PERIOD * 1e9)
    assert [t - node.stop_times[0] for t in node.stop_times] == [
        k * period_ns for k in range(STOP_POINTS)]
    deactivated_at = node.attempts
    session.spin_until(lambda: node.attempts >= deactivated_at + 5, what='counts, inactive')
    # Re-activated: the message after the last stop point is a count sent after that.
    assert client.set_state(name, 'activate')
    session.spin_until(lambda: listener.received[-1][0] == 'tick' and listener.received.index(
        ('stop', STOP_POINTS - 1)) < len(listener.received) - 1, what='counts again')
    after_stop = listener.received[listener.received.index(('stop', STOP_POINTS - 1)) + 1]
    assert after_stop[0] == 'tick' and after_stop[1] >= node.activated_at[-1]

    assert client.set_state(name, 'deactivate')
    assert client.set_state(name, 'cleanup')
    assert client.get_state(name) == 'unconfigured' and node.model is None
    assert client.set_state(name, 'shutdown')
    assert client.get_state(name) == 'finalized'
    assert node.calls == ['configure', 'activate', 'deactivate', 'activate', 'deactivate',
                          'release', 'release']
    transitions = [('unconfigured', 'configuring'), ('configuring', 'inactive'),
                   ('inactive', 'activating'), ('activating', 'active'),
                   ('active', 'deactivating'), ('deactivating', 'inactive')]
    expected = [*transitions, *transitions[2:], ('inactive', 'cleaningup'),
                ('cleaningup', 'unconfigured'), ('unconfigured', 'shuttingdown'),
                ('shuttingdown', 'finalized')]
    session.spin_until(lambda: len(events) >= len(expected), what='every transition event')
    assert events == expected


def test_a_transition_not_available_is_refused_and_the_node_keeps_serving(graph):
    session, node, listener, client, name = graph
    with pytest.raises(ValueError, match='(?s)Unknown transition requested.*configure'):
        client.set_state(name, 'activate')
    # By id, as a lifecycle manager sends it: rclpy 7.1.5 alone would end the spin here.
    assert not client.change_state(name, Transition(id=Transition.TRANSITION_ACTIVATE))
    assert not client.change_state(name, Transition(label='activate'))
    assert client.get_state(name) == 'unconfigured'
    assert client.set_state(name, 'configure') and client.get_state(name) == 'inactive'


def test_a_refused_configure_stays_unconfigured_released_with_the_reason(graph):
    session, node, listener, client, name = graph
    node.refuse.add('configure')
    since = node.get_clock().now().nanoseconds
    assert not client.set_state(name, 'configure')
    assert client.get_state(name) == 'unconfigured'
    assert node.model is None and node.calls == ['configure', 'release']
    (_, level, message, values, _), = outcome_after(session, listener, since, 'unconfigured')
    assert (level, message) == (DiagnosticStatus.WARN,
                                'configure refused: configure refused on purpose')
    assert values['state'] == 'unconfigured' and values['from'] == 'unconfigured'
    node.refuse.clear()
    assert client.set_state(name, 'configure') and node.model == 'built'


def test_configure_judges_the_parameters_set_while_unconfigured(graph):
    """Unconfigured, each value rclpy's descriptors admit is taken; configure validates
    them as a whole and refuses with the reason; configured, a change is judged at once."""
    session, node, listener, client, name = graph
    assert node.set_parameters([Parameter('length_min', value=2.0)])[0].successful
    assert node.applied == [] and node.parameters.values is None
    since = node.get_clock().now().nanoseconds
    assert not client.set_state(name, 'configure')
    message = outcome_after(session, listener, since, 'unconfigured')[0][2]
    assert message.startswith('configure refused: ') and 'length_min' in message, message
    assert node.calls == ['release'] and node.model is None
    assert node.set_parameters([Parameter('length_min', value=0.05)])[0].successful
    assert client.set_state(name, 'configure')
    assert node.applied[-1]['length_min'] == 0.05 and node.parameters.values['autostart'] is False
    refused = node.set_parameters([Parameter('length_min', value=2.0)])[0]
    assert not refused.successful and 'length_min' in refused.reason
    assert client.set_state(name, 'cleanup') and node.parameters.values is None


def test_a_refused_activate_stays_inactive_and_sends_nothing(graph):
    session, node, listener, client, name = graph
    assert client.set_state(name, 'configure')
    node.refuse.add('activate')
    assert not client.set_state(name, 'activate')
    assert client.get_state(name) == 'inactive' and not node.output.is_activated
    assert not node.active
    assert node.model == 'built'      # still configured: no release
    session.spin_until(lambda: node.attempts >= 5, what='counts while inactive')
    node.refuse.clear()
    assert client.set_state(name, 'activate')
    session.spin_until(lambda: listener.received, what='a count once active')
    assert listener.received[0][1] >= node.activated_at[-1]


@pytest.mark.parametrize('hook', ['configure', 'activate', 'deactivate'])
def test_an_exception_goes_through_error_processing_to_unconfigured(graph, hook):
    session, node, listener, client, name = graph
    events = client.watch(name)
    path = ['configure', 'activate', 'deactivate'][:['configure', 'activate',
                                                     'deactivate'].index(hook) + 1]
    node.fail.add(hook)
    for transition in path[:-1]:
        assert client.set_state(name, transition)
    since = node.get_clock().now().nanoseconds
    assert not client.set_state(name, hook)
    assert client.get_state(name) == 'unconfigured'
    # From active, ErrorProcessing first brings the node to rest (its whole stop).
    rest = ['rest'] if hook == 'deactivate' else []
    assert node.calls == [*path, *rest, 'release'] and node.model is None
    assert not node.output.is_activated and not node.active
    # The failure, the end of its processing, then the next periodic report.
    before = {'configure': 'unconfigured', 'activate': 'inactive', 'deactivate': 'active'}
    failed, processed, periodic = outcome_after(session, listener, since, before[hook], 2)
    assert failed[1:3] == (DiagnosticStatus.ERROR, f'{hook} failed: {hook} broke on purpose')
    assert failed[3]['state'] == 'errorprocessing'
    done = 'at rest, released' if rest else 'released'
    assert processed[1:3] == (DiagnosticStatus.ERROR,
                              f'{hook} failed: {hook} broke on purpose; {done}')
    assert processed[3]['state'] == 'unconfigured'
    session.spin_until(lambda: ('errorprocessing', 'unconfigured') in events,
                       what='the end of error processing')
    # The ERROR level stays in every report until the next transition succeeds.
    assert periodic[1] == DiagnosticStatus.ERROR and periodic[3]['state'] == 'unconfigured'
    node.fail.clear()
    assert client.set_state(name, 'configure')


@pytest.mark.parametrize('transition', ['deactivate', 'shutdown'])
def test_a_stop_that_breaks_midway_is_finished_before_error_processing_releases(
        graph, transition):
    session, node, listener, client, name = graph
    for step in ('configure', 'activate'):
        assert client.set_state(name, step)
    node.break_stop_after = 2
    since = node.get_clock().now().nanoseconds
    assert not client.set_state(name, transition)
    assert client.get_state(name) == 'unconfigured' and not node.active
    assert node.calls == ['configure', 'activate', 'deactivate', 'rest', 'release']
    # Every point of the stop, once each and in order: the driver got it to rest.
    session.spin_until(lambda: ('stop', STOP_POINTS - 1) in listener.received,
                       what='the stop points')
    assert [r for r in listener.received if r[0] == 'stop'] == [
        ('stop', k) for k in range(STOP_POINTS)]
    _, processed = outcome_after(session, listener, since, 'active', 1)
    assert processed[1:3] == (DiagnosticStatus.ERROR, f'{transition} failed: the stop broke '
                                                      'midway on purpose; at rest, released')


def test_a_refused_deactivate_stays_active_and_serving(graph):
    session, node, listener, client, name = graph
    for transition in ('configure', 'activate'):
        assert client.set_state(name, transition)
    node.refuse.add('deactivate')
    assert not client.set_state(name, 'deactivate')
    assert client.get_state(name) == 'active' and node.active and node.output.is_activated
    node.refuse.clear()
    assert client.set_state(name, 'deactivate') and not node.active


def test_shutdown_from_active_stops_first(graph):
    session, node, listener, client, name = graph
    for transition in ('configure', 'activate'):
        assert client.set_state(name, transition)
    assert client.set_state(name, 'shutdown')
    assert client.get_state(name) == 'finalized'
    assert node.calls == ['configure', 'activate', 'deactivate', 'release']
    session.spin_until(lambda: ('stop', STOP_POINTS - 1) in listener.received,
                       what='the stop points')


def test_a_refused_shutdown_still_finalizes(graph):
    """rcl_lifecycle's rule: shuttingdown goes to finalized on failure too."""
    session, node, listener, client, name = graph
    for transition in ('configure', 'activate'):
        assert client.set_state(name, transition)
    node.refuse.add('deactivate')
    since = node.get_clock().now().nanoseconds
    assert not client.set_state(name, 'shutdown')
    assert client.get_state(name) == 'finalized' and not node.active
    (_, level, message, values, _), = outcome_after(session, listener, since, 'active')
    assert (level, message, values['state']) == (
        DiagnosticStatus.WARN, 'shutdown refused: deactivate refused on purpose', 'finalized')


@pytest.fixture
def events_session():
    """A session spun by the package's executor, for nodes that autostart."""
    session = RosSession(executor=make_executor)
    yield session
    session.close()


def autostarted(session, refuse=()):
    """A demo node with autostart (its default) whose hooks in `refuse` refuse."""
    node = ManagedDemoNode(context=session.context)
    node.refuse.update(refuse)
    return session.add(node)


def test_destroying_an_active_node_shuts_it_down_with_its_stop(events_session):
    session = events_session
    listener = session.add(Listener(session.context))
    node = autostarted(session)
    session.spin_until(lambda: node.lifecycle_state == 'active', what='autostart')
    session.spin_until(lambda: node.output.get_subscription_count() >= 1, what='the listener')
    session.executor.remove_node(node)
    session.nodes.remove(node)
    node.destroy_node()
    assert node.calls[-2:] == ['deactivate', 'release']
    session.spin_until(lambda: ('stop', STOP_POINTS - 1) in listener.received,
                       what='the stop points')


def test_autostart_configures_then_activates_at_the_first_spin(events_session):
    node = autostarted(events_session)
    assert node.lifecycle_state == 'unconfigured'     # nothing before the spin
    events_session.spin_until(lambda: node.lifecycle_state == 'active', what='autostart')
    assert node.calls == ['configure', 'activate']


def test_autostart_with_a_refused_configure_ends_the_spin_with_the_reason(events_session):
    node = autostarted(events_session, refuse={'configure'})
    with pytest.raises(StartFailed, match='configure refused: configure refused on'):
        events_session.spin_until(lambda: False, timeout=10.0, what='StartFailed')
    assert node.lifecycle_state == 'unconfigured'


def test_autostart_with_a_refused_activate_stays_inactive(events_session):
    node = autostarted(events_session, refuse={'activate'})
    events_session.spin_until(lambda: node.calls == ['configure', 'activate'],
                              what='autostart')
    assert node.lifecycle_state == 'inactive'


def test_paced_yields_the_node_clock_grid_no_sooner_than_the_steady_clock(graph):
    session, node, listener, client, name = graph
    period, limit = 0.02, 0.1
    began = time.monotonic()
    times, reached = [], []
    with pytest.raises(TimeoutError, match='still streaming after 0.1 s'):
        for now_ns in node.paced(period, limit):
            times.append(now_ns)
            reached.append(time.monotonic() - began)
    count = 6      # the offsets 0, 20, ..., 100 ms: every one within the limit
    assert [t - times[0] for t in times] == [k * round(period * 1e9) for k in range(count)]
    assert all(at >= k * period for k, at in enumerate(reached))


@pytest.mark.parametrize('option, expected', [(['--autostart', 'false'], False), ([], True)])
def test_vcable_bringup_passes_autostart_to_ik_node(session, tmp_path, option, expected):
    params = write_params(tmp_path / 'endless.yaml', {'trajectory_node': {'cycles': 0}})
    process = subprocess.Popen([str(BIN / 'vcable_bringup'), *option, '--ros-args',
                                '--params-file', str(params)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        probe = session.add(Node('autostart_probe', context=session.context))
        client = probe.create_client(GetParameters, f'/{NAMESPACE}/ik_node/get_parameters')
        session.spin_until(client.service_is_ready, timeout=30.0, what='ik_node')
        future = client.call_async(GetParameters.Request(names=['autostart']))
        session.spin_until(future.done, what='the answer')
        assert [v.bool_value for v in future.result().values] == [expected]
    finally:
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=30.0)
    assert process.returncode == 0 and 'Traceback' not in err, err


def test_vcable_bringup_refuses_an_autostart_that_is_no_boolean():
    result = subprocess.run([str(BIN / 'vcable_bringup'), '--autostart', 'maybe'],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "argument --autostart: expected true or false, got 'maybe'" in result.stderr
