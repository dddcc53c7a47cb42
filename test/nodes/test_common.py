"""vcable_ros.nodes.common: the executor the package spins and its spin loop.

rclpy 7.1.5's EventsExecutor cannot run two kinds of entity (measured): a subscription
callback that takes the message info (it raises SystemError) and a guard condition (it
refuses the node).  Every node it spins must have neither."""

import threading
import time

import pytest
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

from vcable_ros.nodes.bringup import Monitor
from vcable_ros.nodes.common import make_executor, spin_until
from vcable_ros.nodes.ik import IkNode
from vcable_ros.nodes.markers import MarkersNode
from vcable_ros.nodes.mobility import MobilityNode
from vcable_ros.nodes.trajectory import TrajectoryNode
from vcable_ros.nodes.winch_sim import WinchSimNode

NODES = {
    'ik_node': IkNode,
    'trajectory_node': TrajectoryNode,
    'winch_sim_node': lambda **kw: WinchSimNode(
        parameter_overrides=[Parameter('winch', value=2)], **kw),
    'markers_node': MarkersNode,
    'mobility_node': MobilityNode,
    'vcable_monitor': Monitor,
}


@pytest.mark.parametrize('name', NODES)
def test_every_node_spun_by_the_package_executor_has_what_it_can_run(session, name):
    node = session.add(NODES[name](context=session.context))
    assert list(node.guards) == []
    callbacks = {s.topic_name: s._callback_type for s in node.subscriptions}
    assert callbacks and all(kind is Subscription.CallbackType.MessageOnly
                             for kind in callbacks.values()), callbacks


def test_spin_until_returns_on_the_condition_on_a_stop_and_at_the_timeout(session):
    node = TrajectoryNode(context=session.context)
    executor = make_executor(context=session.context)
    executor.add_node(node)
    stop = threading.Event()
    fired = []
    try:
        # A timer callback makes the condition true: spin_until sees it at once.
        timer = node.create_timer(0.01, lambda: fired.append(time.monotonic()))
        assert spin_until(executor, stop, lambda: len(fired) >= 3, timeout=10.0)
        node.destroy_timer(timer)
        # A stop request ends the loop although the condition never holds.
        stopper = node.create_timer(0.01, stop.set)
        assert not spin_until(executor, stop, lambda: False, timeout=10.0)
        assert stop.is_set()
        # Without either, the loop runs to its timeout, not shorter.
        stop.clear()
        node.destroy_timer(stopper)
        began = time.monotonic()
        assert not spin_until(executor, stop, lambda: False, timeout=0.3)
        assert time.monotonic() - began >= 0.3
    finally:
        executor.shutdown()
        node.destroy_node()
