"""vcable_record: record the project's topics, raw CDR, into a rosbag2 bag.

Splits as `ros2 bag record` makes them (ros2bag 0.26.5, verb/record.py, --max-bag-size and
--max-bag-duration; the rule: bag/writer.py): a new split file when the open one has
reached --max-bag-size bytes or spans more than --max-bag-duration seconds of recorded
time (default 60 s: 60 files an hour).  Each closed split is moved into the bag
directory and `metadata.yaml` rewritten atomically to list it, so a killed recorder
leaves a bag that opens, without the split it was writing.

Durability: every --chunk-seconds (default 0.5 s, at most 1 s) the open split's MCAP
chunk is written out and fsynced.  `vcable_record --recover BAG` then turns what a
killed recorder had written of its open split into a closed split (bag/recover.py): a
SIGKILL loses at most the last --chunk-seconds, plus whatever the recorder had not yet
taken from DDS (with --storage sqlite3, whose splits commit only when closed, the open
split).  SIGINT/SIGTERM stop the recording cleanly: the recorder drains what DDS has
already delivered, closes the last split, writes the metadata and prints per-topic
counts; --merge then rewrites the splits as one file (a cost in the length of the run),
crash-safe: `--recover` after a kill at any point of it leaves every message once.

A write that fails (a full disk) ends the recording: the node is shut down, the counts of
what the bag lists are printed, then one error line; exit status 1.  What the open split
had written out is then recoverable with `--recover`, on the full disk too (the bag keeps
a reserve for it, bag/writer.py).

--use-sim-time records on the node clock (/clock), as `ros2 bag record --use-sim-time`
(nodes/recorder.py).
"""

import argparse
import errno
import math
import sys
from datetime import datetime
from pathlib import Path

import rclpy
from rclpy.exceptions import InvalidNamespaceException, InvalidTopicNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_namespace import validate_namespace

from ..bag.recover import recover
from ..bag.writer import MIN_SPLIT_SIZE, STORAGES, SplitBag
from ..contract import CONTRACT, NAMESPACE, resolve
from ..nodes.common import init_with_stop_signals
from ..nodes.recorder import Recorder

CHUNK_SECONDS = 0.5
MAX_BAG_DURATION = 60.0


def build_parser():
    parser = argparse.ArgumentParser(
        prog='vcable_record',
        description='Record the vcable topics (raw CDR, offered QoS in the metadata) into a '
                    'rosbag2 bag that `ros2 bag info/play` opens. Stop with Ctrl-C or SIGTERM. '
                    'The bag is split by duration and size as ros2 bag record splits it; the '
                    'open split is written out every --chunk-seconds, so a killed recorder '
                    'loses at most that much once its bag is recovered with --recover.',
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
    parser.add_argument('-d', '--max-bag-duration', type=float, default=MAX_BAG_DURATION,
                        metavar='S', help='start a new split when the open one spans more than '
                        'this many seconds of recorded time; 0: never by duration (default: '
                        '%(default)s)')
    parser.add_argument('-b', '--max-bag-size', type=int, default=0, metavar='BYTES',
                        help='start a new split when the open one holds this many bytes '
                             f'(at least {MIN_SPLIT_SIZE}); 0: never by size (default: '
                             '%(default)s)')
    parser.add_argument('--chunk-seconds', type=float, default=CHUNK_SECONDS, metavar='S',
                        help='write the open split out (its MCAP chunk, fsynced) this often, '
                             'at most 1 s: what a crash loses (default: %(default)s)')
    parser.add_argument('--no-compress', action='store_true',
                        help='mcap: do not zstd-compress the chunks')
    parser.add_argument('--merge', action='store_true',
                        help='on a clean stop, rewrite the splits as one file')
    parser.add_argument('--use-sim-time', action='store_true',
                        help='record on the node clock (/clock), as ros2 bag record '
                             '--use-sim-time; nothing is recorded before the first /clock')
    parser.add_argument('--duration', type=float, default=None,
                        help='stop after this many seconds (default: until SIGINT/SIGTERM)')
    parser.add_argument('--quiet', action='store_true',
                        help='no start line on stderr (the "matched N publisher(s) on TOPIC" '
                             'lines stay)')
    parser.add_argument('--recover', metavar='BAG',
                        help='instead of recording: make what a killed recorder had written '
                             'of its open split a closed split of BAG, listed in its '
                             'metadata.yaml, and finish or undo a --merge it was killed in')
    return parser


def _option_problem(args):
    """One line on what is wrong with the splitting options, or None."""
    if not 0 < args.chunk_seconds <= 1.0:
        return '--chunk-seconds must be in (0, 1]'
    if not args.max_bag_duration >= 0 or not math.isfinite(args.max_bag_duration):
        return '--max-bag-duration must be 0 or a positive number of seconds'
    if args.max_bag_size != 0 and args.max_bag_size < MIN_SPLIT_SIZE:
        return f'--max-bag-size must be 0 or at least {MIN_SPLIT_SIZE} bytes'
    return None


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


def _recover(path):
    try:
        done = recover(Path(path))
    except (OSError, ValueError, KeyError) as error:
        again = ('; it still opens: free some space and run --recover again'
                 if getattr(error, 'errno', None) == errno.ENOSPC else '')
        print(f'vcable_record: error: cannot recover {path}: {error}{again}', file=sys.stderr)
        return 2
    if done.messages:
        print(f'vcable_record: recovered {done.messages} message(s) of the open split '
              f'(received {done.first_ns * 1e-9:.3f} to {done.last_ns * 1e-9:.3f} s); '
              f'{path} lists {done.splits} split(s)')
    else:
        print(f'vcable_record: nothing to recover; {path} lists {done.splits} split(s)')
    return 0


def main(argv=None):
    argv = sys.argv if argv is None else argv
    args = build_parser().parse_args(remove_ros_args(argv)[1:])
    if args.recover is not None:
        return _recover(args.recover)
    problem = _option_problem(args)
    if problem:
        print(f'vcable_record: error: {problem}', file=sys.stderr)
        return 2
    output = args.output or datetime.now().strftime('vcable_%Y%m%d-%H%M%S')
    names = args.topics or list(CONTRACT)
    topics = {resolve(name, args.namespace): name for name in names}
    problem = _name_problem(args.namespace, topics)
    if problem:
        print(f'vcable_record: error: {problem}', file=sys.stderr)
        return 2
    try:
        bag = SplitBag(output, args.storage, compress=not args.no_compress,
                       max_duration_ns=round(args.max_bag_duration * 1e9),
                       max_size=args.max_bag_size)
    except OSError as error:
        print(f'vcable_record: error: cannot create bag {output}: {error}', file=sys.stderr)
        return 2

    stop = init_with_stop_signals(argv)
    overrides = [Parameter('use_sim_time', Parameter.Type.BOOL, True)] if args.use_sim_time \
        else []
    recorder = Recorder(bag, topics, args.chunk_seconds, namespace=args.namespace,
                        parameter_overrides=overrides)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    failure = None
    try:
        if not args.quiet:
            print(f'vcable_record: recording {len(topics)} topics into {output} '
                  f'({args.storage}, {_splits(args)}, written out every {args.chunk_seconds} '
                  f's)', file=sys.stderr, flush=True)
        try:
            recorder.record(executor, stop,
                            timeout=math.inf if args.duration is None else args.duration)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        bag.close(merge=args.merge)
    except OSError as error:           # a write failed: a full disk, most likely
        failure = _failure(bag, error, bag.abandon())
    finally:
        executor.shutdown()
        recorder.destroy_node()
        rclpy.try_shutdown()
    width = max((len(t) for t in topics), default=5)
    print(f'vcable_record: wrote {bag.path} ({len(bag.files)} split(s), {args.storage})')
    print(f'{"topic":{width}} {"messages":>9}')
    listed = bag.listed
    for topic in topics:
        print(f'{topic:{width}} {listed.get(topic, 0):9d}')
    if failure:
        print(f'vcable_record: error: {failure}', file=sys.stderr)
        return 1
    return 0


def _failure(bag, error, open_split):
    """The error line of a write that failed: what the bag holds, and what to do."""
    what = (f'writing {bag.path} failed ({error.strerror or error}): the recording stopped; '
            f'it lists {len(bag.files)} split(s)')
    if not open_split:              # no split open: the merge failed
        return f'{what}, not merged'
    if bag.storage == 'sqlite3':
        return f'{what}; the open split is lost (sqlite3 commits a split only when it closes)'
    return (f'{what}; `vcable_record --recover {bag.path}` adds what the open split had '
            f'written out')


def _splits(args):
    rules = ([f'split every {args.max_bag_duration:g} s'] if args.max_bag_duration else []) + \
        ([f'split at {args.max_bag_size} bytes'] if args.max_bag_size else [])
    return ', '.join(rules) or 'one split'
