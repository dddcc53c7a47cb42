"""What `ros2 lifecycle` does, from a test's own node over DDS (ros2cli is not installed).

Re-implemented from ros2/ros2cli, branch jazzy (de6cd27): `set` asks
`<node>/get_available_transitions`, takes the one whose label (or else id) is the
requested one, or answers 'Unknown transition requested, available ones are: ...', and
sends it whole on `<node>/change_state` (ros2lifecycle/verb/set.py lines 45-89,
api/__init__.py call_change_states lines 135-170); `get` asks `<node>/get_state`.
Every wait is on a condition with a timeout.
"""

from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from rclpy.node import Node


class LifecycleClient:
    """Lifecycle service calls from a node of its own in `session` (support.ros.RosSession)."""

    def __init__(self, session, timeout=10.0):
        self._session, self._timeout = session, timeout
        self.node = session.add(Node('lifecycle_client', context=session.context))
        self._clients = {}

    def _call(self, node_name, service, srv_type, request):
        key = f'{node_name}/{service}'
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, key)
        client = self._clients[key]
        self._session.spin_until(client.service_is_ready, self._timeout, what=key)
        future = client.call_async(request)
        self._session.spin_until(future.done, self._timeout, what=f'the answer of {key}')
        return future.result()

    def get_state(self, node_name):
        """The label of the node's current state."""
        return self._call(node_name, 'get_state', GetState,
                          GetState.Request()).current_state.label

    def available_states(self, node_name):
        return [s.label for s in self._call(node_name, 'get_available_states',
                                            GetAvailableStates,
                                            GetAvailableStates.Request()).available_states]

    def available_transitions(self, node_name):
        """The transitions from the current state: [(label, goal state label)]."""
        answer = self._call(node_name, 'get_available_transitions', GetAvailableTransitions,
                            GetAvailableTransitions.Request())
        return [(t.transition.label, t.goal_state.label) for t in answer.available_transitions]

    def set_state(self, node_name, transition):
        """`ros2 lifecycle set <node_name> <transition>`: the node's success flag; ValueError
        (ros2lifecycle's message) for a transition not available from the current state."""
        answer = self._call(node_name, 'get_available_transitions', GetAvailableTransitions,
                            GetAvailableTransitions.Request())
        available = [t.transition for t in answer.available_transitions]
        chosen = (next((t for t in available if t.label == transition), None) or
                  next((t for t in available if str(t.id) == transition), None))
        if chosen is None:
            raise ValueError('Unknown transition requested, available ones are:' +
                             ''.join(f'\n- {t.label} [{t.id}]' for t in available))
        return self.change_state(node_name, chosen)

    def change_state(self, node_name, transition):
        """One ChangeState request as given (a Transition, e.g. an id not available now)."""
        return self._call(node_name, 'change_state', ChangeState,
                          ChangeState.Request(transition=transition)).success

    def watch(self, node_name):
        """Every TransitionEvent the node publishes from now on, as (start, goal) labels."""
        events = []
        subscription = self.node.create_subscription(
            TransitionEvent, f'{node_name}/transition_event',
            lambda e: events.append((e.start_state.label, e.goal_state.label)), 100)
        self._session.spin_until(lambda: subscription.get_publisher_count() >= 1,
                                 self._timeout, what=f'{node_name}/transition_event')
        return events


def outcome(session, received, since_ns, before, following=0):
    """The first lifecycle status published from `since_ns` (node clock) on that is not OK
    (a transition refused or failed), and the `following` statuses after it, waited for;
    `received()` gives the statuses received so far as (stamp ns, level, state, status),
    and the statuses are returned.  Counted from a time, not from the statuses received
    so far: one sent before may still be in flight (the previous transition's, or a
    periodic report, racing the service answer).  The statuses before it must be periodic
    reports of the state `before` the transition: the timer may publish one while the
    client asks for the available transitions."""
    def split():
        statuses = [s for s in received() if s[0] >= since_ns]
        k = next((i for i, s in enumerate(statuses) if s[1] != DiagnosticStatus.OK),
                 len(statuses))
        return statuses[:k], statuses[k:]
    session.spin_until(lambda: len(split()[1]) > following, what='the outcome on /diagnostics')
    periodic, failed = split()
    assert all(s[2] == before for s in periodic), periodic
    return [s[3] for s in failed[:following + 1]]
