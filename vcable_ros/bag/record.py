"""vcable_record: record the project's topics, raw CDR, into a rosbag2 bag (rosbags writer).

Durability: the bag is written as a sequence of splits.  Every `--split-seconds`
(default 0.5 s) the current split file is closed (a complete mcap / sqlite3 file
with its index) and moved into the bag directory, and `metadata.yaml` is
rewritten atomically to list every closed split.  A SIGKILL therefore loses
only the split being written: at most `--split-seconds` of messages, plus
whatever the recorder had not yet taken from DDS.  SIGINT/SIGTERM stop the
recording cleanly: the recorder first drains what DDS has already delivered,
closes the last split, writes the metadata and prints per-topic counts.
"""

import argparse
import importlib
import os
import shutil
import sys
import time
from datetime import datetime
from pathlib import Path

from .. import stop as stop_request
from .topics import CONTRACT, LATCHED, NAMESPACE, resolve

# Deep enough to hold 10 s of a 1 kHz topic should the recorder stall: nothing is dropped
# by the subscription's history while the recorder catches up.
RECORD_DEPTH = 20000
SPLIT_SECONDS = 0.5
STORAGES = ('mcap', 'sqlite3')
PENDING_DIR = '.pending'


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_record',
        description='Record the vcable topics (raw CDR, offered QoS in the metadata) into a '
                    'rosbag2 bag that `ros2 bag info/play` opens. Stop with Ctrl-C or SIGTERM. '
                    'The bag is rotated into splits every --split-seconds, so a killed '
                    'recorder loses at most the split being written.',
        epilog='ROS arguments may follow --ros-args. Example: vcable_record -o bags/run1')
    parser.add_argument('-o', '--output', help='bag directory to create (must not exist; '
                        'default: vcable_YYYYmmdd-HHMMSS)')
    parser.add_argument('--namespace', default=NAMESPACE,
                        help='namespace of the relative topic names (default: %(default)s)')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='topics to record, relative to --namespace or absolute '
                             f'(default: the contract topics: {", ".join(CONTRACT)})')
    parser.add_argument('--storage', choices=STORAGES, default='mcap',
                        help='storage plugin (default: %(default)s)')
    parser.add_argument('--split-seconds', type=float, default=SPLIT_SECONDS,
                        help='close a split and commit the metadata this often, at most 1 s '
                             '(default: %(default)s)')
    parser.add_argument('--no-compress', action='store_true',
                        help='mcap: do not zstd-compress the chunks')
    parser.add_argument('--no-merge', action='store_true',
                        help='on a clean stop, keep the splits (default: merge them into one '
                             'file)')
    parser.add_argument('--duration', type=float, default=None,
                        help='stop after this many seconds (default: until SIGINT/SIGTERM)')
    parser.add_argument('--quiet', action='store_true',
                        help='no start line on stderr (the "matched N publisher(s) on TOPIC" '
                             'lines stay)')
    return parser


def _message_class(msgtype):
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def _qos_to_rosbags(profile):
    """An rclpy QoSProfile (as the graph reports it) as a rosbags Qos."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)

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


class SplitBag:
    """A rosbag2 bag written as closed splits plus a metadata.yaml that lists them."""

    def __init__(self, path, storage, compress=True):
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already, not overwriting')
        self.path.mkdir(parents=True)
        (self.path / PENDING_DIR).mkdir()
        self.storage = storage
        # mcap chunks compressed with zstd: standard mcap, read by ros2 bag and rosbags alike.
        self.compress = compress and storage == 'mcap'
        self._plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._suffix = '.mcap' if storage == 'mcap' else '.db3'
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self.topics = {}          # topic -> [msgtype, [Qos], total count]
        self.files = []           # closed splits: dicts of the metadata 'files' entries
        self._writer = None
        self._connections = {}
        self._split = 0
        self._split_start = None
        self._split_times = None  # (min, max) timestamps in the split
        self._split_count = 0
        self._committed = {}      # topic -> messages in the closed splits
        self._pending = {}        # topic -> messages in the split being written

    def add_topic(self, topic, msgtype, qos):
        self.topics[topic] = [msgtype, list(qos), 0]

    def _open_split(self):
        from rosbags.rosbag2 import Writer

        name = f'{self.path.name}_{self._split}'
        self._writer = Writer(self.path / PENDING_DIR / name, version=9,
                              storage_plugin=self._plugin)
        if self.compress:
            from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections = {}
        self._split_times = [2**63 - 1, 0]
        self._split_count = 0

    def write(self, topic, timestamp, data):
        if self._writer is None:
            self._open_split()
        connection = self._connections.get(topic)
        if connection is None:
            msgtype, qos, _ = self.topics[topic]
            connection = self._writer.add_connection(topic, msgtype, typestore=self.typestore,
                                                     offered_qos_profiles=qos)
            self._connections[topic] = connection
        self._writer.write(connection, timestamp, data)
        self.topics[topic][2] += 1
        self._pending[topic] = self._pending.get(topic, 0) + 1
        times = self._split_times
        times[0], times[1] = min(times[0], timestamp), max(times[1], timestamp)
        self._split_count += 1

    def rotate(self):
        """Close the split being written (if it holds anything) and commit the metadata."""
        if self._writer is None:
            return
        writer, self._writer = self._writer, None
        writer.close()
        for topic, count in self._pending.items():
            self._committed[topic] = self._committed.get(topic, 0) + count
        self._pending = {}
        name = f'{self.path.name}_{self._split}'
        source = writer.path / f'{name}{self._suffix}'
        target = self.path / f'{name}{self._suffix}'
        os.replace(source, target)
        shutil.rmtree(writer.path, ignore_errors=True)
        start, end = self._split_times
        self.files.append({'path': target.name,
                           'starting_time': {'nanoseconds_since_epoch': start},
                           'duration': {'nanoseconds': end - start},
                           'message_count': self._split_count})
        self._split += 1
        self._commit_metadata()

    def _commit_metadata(self):
        from rosbags.rosbag2.metadata import dump_qos_v9
        from ruamel.yaml import YAML

        # Per-topic counts of the closed splits only: what a reader will find.
        counts = self._committed
        start = min((f['starting_time']['nanoseconds_since_epoch'] for f in self.files),
                    default=0)
        end = max((f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                   for f in self.files), default=0)
        info = {
            'version': 9,
            'storage_identifier': self.storage,
            'relative_file_paths': [f['path'] for f in self.files],
            'duration': {'nanoseconds': max(0, end - start)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(f['message_count'] for f in self.files),
            'topics_with_message_count': [
                {'topic_metadata': {'name': topic, 'type': msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': dump_qos_v9(qos),
                                    'type_description_hash': self.typestore.hash_rihs01(msgtype)},
                 'message_count': counts.get(topic, 0)}
                for topic, (msgtype, qos, _) in self.topics.items() if topic in counts],
            'compression_format': '',
            'compression_mode': '',
            'files': self.files,
            'custom_data': None,
            'ros_distro': 'jazzy',
        }
        yaml = YAML(typ='safe')
        yaml.default_flow_style = False
        tmp = self.path / 'metadata.yaml.tmp'
        with tmp.open('w', encoding='utf-8') as stream:
            yaml.dump({'rosbag2_bagfile_information': info}, stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, self.path / 'metadata.yaml')

    def close(self, merge=True):
        self.rotate()
        if not self.files:
            self._commit_metadata()
        elif merge and len(self.files) > 1:
            self._merge()
        shutil.rmtree(self.path / PENDING_DIR, ignore_errors=True)

    def _merge(self):
        """Rewrite the closed splits as one file; every step leaves a readable bag."""
        from rosbags.rosbag2 import Reader, Writer
        from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

        name = self.path.name
        writer = Writer(self.path / PENDING_DIR / name, version=9, storage_plugin=self._plugin)
        if self.compress:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        connections = {}
        with Reader(self.path) as reader:
            for connection, timestamp, data in reader.messages():
                target = connections.get(connection.topic)
                if target is None:
                    msgtype, qos, _ = self.topics[connection.topic]
                    target = writer.add_connection(connection.topic, msgtype,
                                                   typestore=self.typestore,
                                                   offered_qos_profiles=qos)
                    connections[connection.topic] = target
                writer.write(target, timestamp, data)
        writer.close()
        merged = self.path / f'{name}{self._suffix}'
        os.replace(writer.path / merged.name, merged)
        splits = [self.path / f['path'] for f in self.files]
        start = min(f['starting_time']['nanoseconds_since_epoch'] for f in self.files)
        end = max(f['starting_time']['nanoseconds_since_epoch'] + f['duration']['nanoseconds']
                  for f in self.files)
        self.files = [{'path': merged.name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': end - start},
                       'message_count': sum(f['message_count'] for f in self.files)}]
        self._commit_metadata()
        for split in splits:
            split.unlink()


def _name_problem(namespace, topics):
    """One line on what is wrong with the namespace (as the node gets it) or a resolved
    topic name, or None: checked before anything is created."""
    from rclpy.exceptions import InvalidNamespaceException, InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    from rclpy.validate_namespace import validate_namespace

    try:
        validate_namespace(namespace if namespace.startswith('/') else '/' + namespace)
    except InvalidNamespaceException as error:
        return f'--namespace {namespace!r}: {str(error).splitlines()[0].rstrip(":")}'
    for topic in topics:
        try:
            validate_full_topic_name(topic)
        except InvalidTopicNameException as error:
            return f'topic {topic!r}: {str(error).splitlines()[0].rstrip(":")}'
    return None


def run(argv=None):
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    if not 0 < args.split_seconds <= 1.0:
        print('vcable_record: error: --split-seconds must be in (0, 1]', file=sys.stderr)
        return 2
    output = args.output or datetime.now().strftime('vcable_%Y%m%d-%H%M%S')
    names = args.topics or list(CONTRACT)
    topics = {resolve(name, args.namespace): name for name in names}
    problem = _name_problem(args.namespace, topics)
    if problem:
        print(f'vcable_record: error: {problem}', file=sys.stderr)
        return 2
    try:
        bag = SplitBag(output, args.storage, compress=not args.no_compress)
    except OSError as error:
        print(f'vcable_record: error: cannot create bag {output}: {error}', file=sys.stderr)
        return 2

    stop = stop_request.install()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('vcable_recorder', namespace=args.namespace)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    subscribed = {}      # topic -> msgtype
    qos_known = set()
    received = [0]

    def contract_qos(name):
        latched = name in LATCHED
        return QoSProfile(history=HistoryPolicy.KEEP_LAST,
                          depth=1 if latched else 10,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                      else DurabilityPolicy.VOLATILE))

    def offered_qos(topic):
        infos = node.get_publishers_info_by_topic(topic)
        return [_qos_to_rosbags(info.qos_profile) for info in infos]

    def subscribe(topic, msgtype, offered):
        name = topics[topic]
        durable = (name in LATCHED or any(q.durability.name == 'TRANSIENT_LOCAL'
                                          for q in offered))
        best_effort = offered and all(q.reliability.name == 'BEST_EFFORT' for q in offered)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                         reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                      else ReliabilityPolicy.RELIABLE),
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if durable
                                     else DurabilityPolicy.VOLATILE))
        bag.add_topic(topic, msgtype, offered or [_qos_to_rosbags(contract_qos(name))])
        if offered:
            qos_known.add(topic)

        def callback(data, topic=topic):
            if topic not in qos_known:
                offered_now = offered_qos(topic)
                if offered_now:
                    bag.topics[topic][1] = offered_now
                qos_known.add(topic)
            bag.write(topic, time.time_ns(), data)
            received[0] += 1

        def matched(status, topic=topic):
            # One line per change of the publishers this subscription receives from:
            # a message sent after this line reaches the bag.
            print(f'vcable_record: matched {status.current_count} publisher(s) on {topic}',
                  file=sys.stderr, flush=True)

        node.create_subscription(_message_class(msgtype), topic, callback, qos, raw=True,
                                 event_callbacks=SubscriptionEventCallbacks(matched=matched))
        subscribed[topic] = msgtype

    def discover():
        """Subscribe to the topics not yet subscribed whose type the graph now tells."""
        graph = dict(node.get_topic_names_and_types())
        for topic, name in topics.items():
            if topic in subscribed:
                continue
            types = graph.get(topic)
            if types:
                subscribe(topic, types[0], offered_qos(topic))

    try:
        # The contract topics get their subscriptions at once: nothing sent after the
        # recorder started is missed, even if the graph starts later.
        for topic, name in topics.items():
            if name in CONTRACT:
                subscribe(topic, CONTRACT[name], offered_qos(topic))
        node.create_timer(0.5, discover)
        node.create_timer(args.split_seconds, bag.rotate)
        if not args.quiet:
            print(f'vcable_record: recording {len(topics)} topics into {output} '
                  f'({args.storage}, split every {args.split_seconds} s)', file=sys.stderr,
                  flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.1)
        # Drain what DDS already holds for us (everything sent before the stop), then close.
        for subscription in list(node.subscriptions):
            topic = subscription.topic_name
            if topic not in bag.topics:
                continue
            with subscription.handle:
                while True:
                    taken = subscription.handle.take_message(subscription.msg_type, True)
                    if taken is None:
                        break
                    bag.write(topic, time.time_ns(), taken[0])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        bag.close(merge=not args.no_merge)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    width = max((len(t) for t in topics), default=5)
    print(f'vcable_record: wrote {bag.path} ({len(bag.files)} split(s), {args.storage})')
    print(f'{"topic":{width}} {"messages":>9}')
    for topic in topics:
        count = bag.topics.get(topic, [None, None, 0])[2]
        print(f'{topic:{width}} {count:9d}')
    return 0


def main(argv=None):
    sys.exit(run(argv))
