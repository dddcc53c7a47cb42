"""The recorder node: every message of its topics, raw CDR, into a SplitBag (bag/writer.py).

The contract topics are subscribed at once (nothing sent after the recorder started is
missed, even if the graph starts later); any other topic as soon as the graph tells its
type.  Each subscription follows the QoS its publishers offer (transient-local for the
latched configuration), and the bag's metadata notes that offered QoS.

Receive path.  Each message's receive and send times are the middleware's (rmw message
info `received_timestamp`, `source_timestamp`), as rosbag2's recorder takes them
(rosbag2_transport 0.26.5, src/rosbag2_transport/recorder.cpp,
RecorderImpl::create_subscription, l. 613-614): the time a sample reached the reader, so
a recorder busy closing a split delays when a message is written, never the time it is
recorded at.  `drain()` takes every subscription's queue dry with `take_message` (about
2 µs a message, against some 35 µs for an executor round per message), so the cost per
message falls as a backlog grows: a recorder that falls behind catches up.

Under use_sim_time the bag's times are the node clock's, as `ros2 bag record
--use-sim-time` records them (rosbag2_transport 0.26.5, recorder.cpp,
RecorderImpl::create_subscription, l. 590-601: `node->now()` at the callback as the
receive time, the rmw `source_timestamp`, the sender's system time, kept as the send
time), and, as there (RecorderImpl::topics_discovery, l. 468-481), nothing is subscribed
before the first /clock message: a header stamp on the node clock and the time it was
recorded at are then on one clock.  Here the node clock is read when a message is taken
(by drain(), at most DRAIN_PERIOD after rosbag2's callback would have run).

Durability: every `chunk_seconds` of wall time the open split is written out
(SplitBag.flush, bag/writer.py); the bag splits by `--max-bag-duration` (in the times
recorded, so in sim time under use_sim_time, as rosbag2) and `--max-bag-size`.
"""

import functools
import importlib
import math
import sys
import time
from bisect import bisect_right
from operator import itemgetter

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import contract
from ..contract import CONTRACT, LATCHED
from .common import STOP_LATENCY
from .wire import take_queue

# Deep enough to hold 10 s of a 1 kHz topic should the recorder stall: nothing is dropped
# by the subscription's history while the recorder catches up.
RECORD_DEPTH = 20000
# The recorder wakes at most this often (s).  Every wake-up is an executor round (some
# 35 µs with eight subscriptions) whatever it finds; meanwhile messages wait in the
# readers' histories with their receive times already taken, so at 1 kHz a drain finds
# some 35 messages instead of one (recorder CPU at 1 kHz: 8.8 s -> 2.2 s per 10 s run).
DRAIN_PERIOD = 0.005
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

    def __init__(self, bag, topics, chunk_seconds, *, namespace, **kwargs):
        super().__init__('vcable_recorder', namespace=namespace, **kwargs)
        self.bag, self.topics = bag, topics
        self.subscribed = {}           # topic -> msgtype
        self._readers = []             # (topic, subscription) of this recorder's own
        self._qos_known = set()        # topics whose offered QoS the bag notes
        self._taken = []               # (received ns, sent ns, order, topic, data)
        self._order = 0                # equal receive times keep the order of taking
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_started = not self.sim_time
        if self.sim_time:
            print('vcable_record: use_sim_time: waiting for /clock; nothing is recorded '
                  'before it', file=sys.stderr, flush=True)
        self._discover()
        # Wall-clock timers: the node clock may be a simulation's, stopped or not started.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(DISCOVERY_PERIOD, self._discover, clock=steady)
        self.create_timer(chunk_seconds, bag.flush, clock=steady)

    def _now(self):
        """Now on the clock the bag's times are on: the node clock under use_sim_time, else
        the system time (the middleware's receive times are on it)."""
        return self.get_clock().now().nanoseconds if self.sim_time else time.time_ns()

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
        # A callback of (data, info): rclpy passes the message info along.
        subscription = self.create_subscription(
            message_class(msgtype), topic, functools.partial(self._take, topic), qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(
                matched=functools.partial(self._matched, topic)))
        self._readers.append((topic, subscription))
        self.subscribed[topic] = msgtype

    def _take(self, topic, data, info):
        """A message and its rmw message info (0 where an rmw has no such time: the time
        now stands in; under use_sim_time the node clock is the receive time); written by
        the next drain()."""
        self._order += 1
        received = self._now() if self.sim_time else (info['received_timestamp']
                                                      or time.time_ns())
        self._taken.append((received, info['source_timestamp'] or received, self._order,
                            topic, data))

    def _write(self, topic, received_ns, sent_ns, data):
        if topic not in self._qos_known:
            offered = self._offered_qos(topic)
            if offered:
                self.bag.topics[topic][1] = offered
            self._qos_known.add(topic)
        self.bag.write(topic, received_ns, sent_ns, data)

    @staticmethod
    def _matched(topic, status):
        # One line per change of the publishers this subscription receives from:
        # a message sent after this line reaches the bag.
        print(f'vcable_record: matched {status.current_count} publisher(s) on {topic}',
              file=sys.stderr, flush=True)

    def _discover(self):
        """Subscribe to the topics not yet subscribed: a contract topic at once, any other
        once the graph tells its type; under use_sim_time none before /clock has started."""
        if not self._clock_started:
            if self.get_clock().now().nanoseconds == 0:
                return
            self._clock_started = True
            print(f'vcable_record: /clock started at {self._now() * 1e-9:.3f} s; recording',
                  file=sys.stderr, flush=True)
        graph = None
        for topic, name in self.topics.items():
            if topic in self.subscribed:
                continue
            msgtype = CONTRACT.get(name)
            if msgtype is None:
                graph = dict(self.get_topic_names_and_types()) if graph is None else graph
                msgtype = (graph.get(topic) or [None])[0]
            if msgtype is not None:
                self._subscribe(topic, msgtype, self._offered_qos(topic))

    def drain(self, flush=False):
        """Take what DDS holds for every subscription; write, in receive-time order, what was
        received before this drain began (everything if `flush`: at a stop).

        A message received after the drain began may still have an earlier companion on a
        topic already drained: it waits for the next drain, so the bag gets one stream
        ordered by receive time across topics (the takes: wire.take_queue).
        """
        began = self._now()
        # Its own readers only: not the /clock subscription rclpy's TimeSource holds.
        for topic, subscription in self._readers:
            for data, info in take_queue(subscription):
                self._take(topic, data, info)
        taken = sorted(self._taken)
        ready = len(taken) if flush else bisect_right(taken, began, key=itemgetter(0))
        for received_ns, sent_ns, _, topic, data in taken[:ready]:
            self._write(topic, received_ns, sent_ns, data)
        self._taken = taken[ready:]

    def record(self, executor, stop, timeout=math.inf):
        """Spin (timers, match events) and drain until the timeout or a stop request, then
        write what DDS already holds (everything sent before the stop)."""
        deadline = time.monotonic() + timeout
        while not stop.is_set() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=STOP_LATENCY)
            self.drain()
            stop.wait(DRAIN_PERIOD)
        self.drain(flush=True)
