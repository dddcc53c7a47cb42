"""vcable_record: record the project's topics, raw CDR, into a rosbag2 bag.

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
import math
import sys
from datetime import datetime

import rclpy
from rclpy.exceptions import InvalidNamespaceException, InvalidTopicNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.utilities import remove_ros_args
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_namespace import validate_namespace

from ..bag.writer import STORAGES, SplitBag
from ..contract import CONTRACT, NAMESPACE, resolve
from ..nodes.common import init_with_stop_signals
from ..nodes.recorder import Recorder

SPLIT_SECONDS = 0.5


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


def _name_problem(namespace, topics):
    """One line on what is wrong with the namespace (as the node gets it) or a resolved
    topic name, or None: checked before anything is created."""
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


def main(argv=None):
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

    stop = init_with_stop_signals(argv)
    recorder = Recorder(bag, topics, args.split_seconds, namespace=args.namespace)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    try:
        if not args.quiet:
            print(f'vcable_record: recording {len(topics)} topics into {output} '
                  f'({args.storage}, split every {args.split_seconds} s)', file=sys.stderr,
                  flush=True)
        recorder.record(executor, stop,
                        timeout=math.inf if args.duration is None else args.duration)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        bag.close(merge=not args.no_merge)
        executor.shutdown()
        recorder.destroy_node()
        rclpy.try_shutdown()
    width = max((len(t) for t in topics), default=5)
    print(f'vcable_record: wrote {bag.path} ({len(bag.files)} split(s), {args.storage})')
    print(f'{"topic":{width}} {"messages":>9}')
    for topic in topics:
        count = bag.topics.get(topic, [None, None, 0])[2]
        print(f'{topic:{width}} {count:9d}')
    return 0
