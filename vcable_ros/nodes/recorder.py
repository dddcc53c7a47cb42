"""The recorder node: every message of its topics, raw CDR, into a SplitBag (bag/writer.py).

The contract topics are subscribed at once (nothing sent after the recorder started is
missed, even if the graph starts later); any other topic as soon as the graph tells its
type.  Each subscription follows the QoS its publishers offer (transient-local for the
latched configuration), and the bag's metadata notes that offered QoS.
"""

import functools
import importlib
import sys
import time

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import contract
from ..contract import CONTRACT, LATCHED

# Deep enough to hold 10 s of a 1 kHz topic should the recorder stall: nothing is dropped
# by the subscription's history while the recorder catches up.
RECORD_DEPTH = 20000
# How often the graph is asked for the types of the topics not yet subscribed (s).
DISCOVERY_PERIOD = 0.5


def message_class(msgtype):
    """The rclpy message class of 'package/msg/Name'."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def rclpy_qos_as_rosbags(profile):
    """An rclpy QoSProfile (as the graph reports it) as a rosbags Qos."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    def enum(kind, policy):
        return kind.__members__.get(policy.name, kind.UNKNOWN)

    def duration(value):
        ns = value.nanoseconds
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)

    return Qos(history=enum(QosHistory, profile.history), depth=int(profile.depth),
               reliability=enum(QosReliability, profile.reliability),
               durability=enum(QosDurability, profile.durability),
               deadline=duration(profile.deadline), lifespan=duration(profile.lifespan),
               liveliness=enum(QosLiveliness, profile.liveliness),
               liveliness_lease_duration=duration(profile.liveliness_lease_duration),
               avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def _contract_qos(name):
    """The rosbags Qos the contract promises for `name`, noted until a publisher offers one."""
    from .common import qos_profile

    return rclpy_qos_as_rosbags(qos_profile(
        contract.LATCHED_QOS if name in LATCHED else contract.MINIMUM_QOS))


class Recorder(Node):
    """Writes every message of `topics` (resolved name -> name as given) into `bag`."""

    def __init__(self, bag, topics, split_seconds, *, namespace, **kwargs):
        super().__init__('vcable_recorder', namespace=namespace, **kwargs)
        self.bag, self.topics = bag, topics
        self.subscribed = {}           # topic -> msgtype
        self._qos_known = set()        # topics whose offered QoS the bag notes
        for topic, name in topics.items():
            if name in CONTRACT:
                self._subscribe(topic, CONTRACT[name], self._offered_qos(topic))
        self.create_timer(DISCOVERY_PERIOD, self._discover)
        self.create_timer(split_seconds, bag.rotate)

    def _offered_qos(self, topic):
        return [rclpy_qos_as_rosbags(info.qos_profile)
                for info in self.get_publishers_info_by_topic(topic)]

    def _subscribe(self, topic, msgtype, offered):
        name = self.topics[topic]
        durable = name in LATCHED or any(q.durability.name == 'TRANSIENT_LOCAL' for q in offered)
        best_effort = offered and all(q.reliability.name == 'BEST_EFFORT' for q in offered)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                         reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                      else ReliabilityPolicy.RELIABLE),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if durable
                                     else DurabilityPolicy.VOLATILE))
        self.bag.add_topic(topic, msgtype, offered or [_contract_qos(name)])
        if offered:
            self._qos_known.add(topic)
        self.create_subscription(
            message_class(msgtype), topic, functools.partial(self._write, topic), qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(
                matched=functools.partial(self._matched, topic)))
        self.subscribed[topic] = msgtype

    def _write(self, topic, data):
        if topic not in self._qos_known:
            offered = self._offered_qos(topic)
            if offered:
                self.bag.topics[topic][1] = offered
            self._qos_known.add(topic)
        self.bag.write(topic, time.time_ns(), data)

    @staticmethod
    def _matched(topic, status):
        # One line per change of the publishers this subscription receives from:
        # a message sent after this line reaches the bag.
        print(f'vcable_record: matched {status.current_count} publisher(s) on {topic}',
              file=sys.stderr, flush=True)

    def _discover(self):
        """Subscribe to the topics not yet subscribed whose type the graph now tells."""
        graph = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            types = graph.get(topic)
            if topic not in self.subscribed and types:
                self._subscribe(topic, types[0], self._offered_qos(topic))

    def drain(self):
        """Write what DDS already holds for the subscriptions (everything sent before a stop).

        rclpy 7.1's Subscription has no take() of its own (rclpy/subscription.py); this
        takes as its executor does (Executor._take_subscription, rclpy/executors.py).
        """
        for subscription in self.subscriptions:
            if subscription.topic_name not in self.bag.topics:
                continue
            with subscription.handle:
                while (taken := subscription.handle.take_message(
                        subscription.msg_type, subscription.raw)) is not None:
                    self.bag.write(subscription.topic_name, time.time_ns(), taken[0])
