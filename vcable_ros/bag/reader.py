"""Read a rosbag2 bag of the vcable topics into numpy arrays (no rclpy).

One reading path for the validator, the plot and the tests.  `open_bag(path)`
opens the bag (rosbags' rosbag2 reader: metadata v1..v9, mcap or sqlite3, one
file or several splits, written here or by `ros2 bag record`), takes the last
`vcable_config` message, and `windows(size)` streams the messages in receive-time
order as windows of at most `size` messages, each only that stretch's arrays: per
JointTrajectory topic the stamps, receive times, positions, velocities and
accelerations; per JointState topic stamps, positions and velocities.  The
validator works window by window in bounded memory; `read_bag(path)` concatenates
the windows into one Bag (the plot and the tests).

JointTrajectory messages are decoded by hand (cdr.decode_trajectory); the first
message of each topic is cross-checked against the rosbags typestore, and a topic whose
bytes do not decode the same falls back to it.  Anything wrong with the bag raises
`BagError` with one line that says what.
"""

import json
import math
import struct
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..contract import (
    CONFIG,
    CONTRACT,
    JOINT_NAMES,
    JOINT_STATE,
    JOINT_TRAJECTORY,
    NAMESPACE,
    PHASE,
    STRING,
    TRANSITION_EVENT,
    TRANSITIONS,
    relative,
)
from .cdr import decode_state, decode_string, decode_trajectory, decode_trajectory_rosbags
from .errors import BagError, one_line

BATCH = 4096        # messages decoded into arrays at a time, per topic
WINDOW = 65536      # messages (all topics) per window of BagStream.windows


@contextmanager
def corrupt_as_bag_error(path):
    """Anything the storage or a decoder raises becomes one BagError naming the bag."""
    try:
        yield
    except BagError:
        raise
    except Exception as error:
        raise BagError(f'{path}: corrupt or truncated bag: {one_line(error)}') from None


# -- arrays --------------------------------------------------------------------------

@dataclass
class _Messages:
    """What every recorded topic holds, row i being its i-th message as recorded."""

    topic: str
    names: tuple = ()
    recv_ns: np.ndarray = None
    stamp_ns: np.ndarray = None
    positions: np.ndarray = None
    velocities: np.ndarray = None
    problems: dict = field(default_factory=dict)   # message index -> what is wrong with it
    first: int = 0                     # the topic's message index of row 0 (in a window)

    def __len__(self):
        return 0 if self.stamp_ns is None else len(self.stamp_ns)


@dataclass
class Trajectories(_Messages):
    """One JointTrajectory topic.

    `well_formed[i]`: one point, joint names as in `names` (the contract's for a
    contract topic, those of the first message for any other), positions, velocities
    and accelerations of len(names) each; other rows hold NaN.
    """

    from_start_ns: np.ndarray = None
    accelerations: np.ndarray = None
    well_formed: np.ndarray = None


@dataclass
class States(_Messages):
    """One JointState topic: measured positions and velocities (NaN where absent, and in
    the rows whose joint names are not `names`, which `problems` lists)."""


@dataclass
class Bag:
    path: Path
    storage: str
    namespace: str
    counts: dict                       # recorded topic -> messages in the bag
    trajectories: dict                 # contract name -> Trajectories
    states: dict                       # contract name -> States
    config: dict = None                # the last vcable_config message, parsed
    requests: tuple = ()               # receipts of the IK node's transitions out of active
    start_ns: int = 0
    end_ns: int = 0


class _Collector:
    """Decodes one topic's messages BATCH at a time; `take()` hands over what it holds.

    `names`: the joint names every message must carry; None takes the first message's
    (a topic outside the contract)."""

    def __init__(self, topic, kind, names=None):
        self.topic, self.kind = topic, kind
        self.pending = []              # (recv_ns, bytes)
        self.parts = []
        self.names = names
        self.decode = decode_trajectory
        self.checked = False
        self.problems = {}
        self.count = 0                 # messages decoded so far
        self.taken = 0                 # messages handed over so far

    def add(self, recv_ns, data):
        self.pending.append((recv_ns, data))
        if len(self.pending) >= BATCH:
            self.flush()

    def flush(self):
        if not self.pending:
            return
        if self.kind == JOINT_TRAJECTORY:
            self.parts.append(self._trajectories())
        else:
            self.parts.append(self._states())
        self.count += len(self.pending)
        self.pending = []

    def _check_fast_decoder(self, data):
        try:
            fast = decode_trajectory(data)
        except (ValueError, struct.error):
            fast = None
        slow = decode_trajectory_rosbags(data)
        if fast != slow:
            self.decode = decode_trajectory_rosbags
        self.checked = True

    def _decoded(self, decode, i, data):
        """decode(data) of pending message i; a message that does not decode ends the read."""
        try:
            return decode(data)
        except Exception as error:
            raise BagError(f'{self.topic}: message {self.count + i} does not decode as '
                           f'{self.kind}: {error}') from None

    def _trajectories(self):
        n = len(self.pending)
        recv = np.empty(n, np.int64)
        stamp = np.empty(n, np.int64)
        from_start = np.full(n, -1, np.int64)
        rows, ok = [], np.zeros(n, bool)
        for i, (recv_ns, data) in enumerate(self.pending):
            if not self.checked:
                self._check_fast_decoder(data)
            recv[i] = recv_ns
            stamp[i], names, points = self._decoded(self.decode, i, data)
            if self.names is None:
                self.names = tuple(names)
            k = len(self.names)
            row = None
            if tuple(names) != self.names:
                self.problems[self.count + i] = f'joint_names {names}'
            elif len(points) != 1:
                self.problems[self.count + i] = f'{len(points)} trajectory points'
            else:
                p, v, a, _e, t = points[0]
                if len(p) == len(v) == len(a) == k:
                    row = (*p, *v, *a)
                    from_start[i] = t
                else:
                    self.problems[self.count + i] = (f'{len(p)} positions, {len(v)} velocities, '
                                                     f'{len(a)} accelerations for {k} joints')
            ok[i] = row is not None
            rows.append(row if row is not None else (math.nan,) * (3 * k))
        k = len(self.names)
        values = np.array(rows, float).reshape(n, 3 * k)
        return recv, stamp, from_start, values, ok

    def _states(self):
        n = len(self.pending)
        recv = np.empty(n, np.int64)
        stamp = np.empty(n, np.int64)
        rows = []
        for i, (recv_ns, data) in enumerate(self.pending):
            recv[i] = recv_ns
            stamp[i], names, position, velocity = self._decoded(decode_state, i, data)
            if self.names is None:
                self.names = tuple(names)
            k = len(self.names)
            if tuple(names) != self.names:
                self.problems[self.count + i] = f'joint_names {names}'
                position = velocity = ()
            p = position if len(position) == k else np.full(k, np.nan)
            v = velocity if len(velocity) == k else np.full(k, np.nan)
            rows.append(np.concatenate((p, v)))
        values = np.array(rows, float).reshape(n, -1)
        return recv, stamp, values

    def take(self):
        """The Trajectories or States of the messages since the last take (rows numbered
        from `first`, the topic's message index of row 0)."""
        self.flush()
        parts, self.parts = self.parts, []
        problems, self.problems = self.problems, {}
        first, self.taken = self.taken, self.count
        return _assemble(self.topic, self.kind, self.names or (), parts, problems, first)


def _assemble(topic, kind, names, parts, problems, first=0):
    k = len(names)
    if kind == JOINT_TRAJECTORY:
        if not parts:
            parts = [(np.empty(0, np.int64),) * 3 + (np.empty((0, 3 * k)), np.empty(0, bool))]
        recv, stamp, from_start, values, ok = (
            x[0] if len(parts) == 1 else np.concatenate(x) for x in zip(*parts))
        return Trajectories(topic=topic, names=names, recv_ns=recv, stamp_ns=stamp,
                            from_start_ns=from_start, positions=values[:, :k],
                            velocities=values[:, k:2 * k], accelerations=values[:, 2 * k:],
                            well_formed=ok, problems=problems, first=first)
    if not parts:
        parts = [(np.empty(0, np.int64),) * 2 + (np.empty((0, 2 * k)),)]
    recv, stamp, values = (x[0] if len(parts) == 1 else np.concatenate(x) for x in zip(*parts))
    return States(topic=topic, names=names, recv_ns=recv, stamp_ns=stamp,
                  positions=values[:, :k], velocities=values[:, k:2 * k], problems=problems,
                  first=first)


def _bag_dir(path):
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_file():
        if path.name == 'metadata.yaml' or path.suffix in ('.mcap', '.db3'):
            path = path.parent
        else:
            raise BagError(f'{path}: not a bag (give the bag directory)')
    if not (path / 'metadata.yaml').is_file():
        storage = sorted(p.name for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))
        hint = (f'; it holds {", ".join(storage)}: rebuild the metadata with '
                f'`ros2 bag reindex {path}`' if storage else '')
        raise BagError(f'{path}: not a bag: no metadata.yaml{hint}')
    return path


def find_namespace(topics, namespace=None):
    """The namespace of the recorded contract topics ('vcable' for '/vcable/ellipse_phase')."""
    if namespace is not None:
        return namespace.strip('/')
    for topic in topics:
        if topic.endswith('/' + PHASE):
            return topic[:-len(PHASE) - 1].strip('/')
    return NAMESPACE


@dataclass
class Window:
    """Consecutive messages of the bag in receive-time order: per contract name the
    Trajectories / States of this stretch (every topic of the bag, possibly empty)."""

    trajectories: dict
    states: dict
    recv_max: int                      # the latest receive time read so far


class BagStream:
    """A bag opened for reading in windows: `windows(size)` yields Window after Window of
    at most `size` messages, in receive-time order, holding only that window's arrays.

    The header (path, storage, namespace, counts, config) is known once opened: the
    configuration comes from a first pass over the vcable_config messages only (the
    storage reads just the chunks that hold them).  start_ns / end_ns grow as windows are
    read and are final after the last one.
    """

    def __init__(self, path, namespace=None):
        from rosbags.rosbag2 import Reader

        self.path = path = _bag_dir(path)
        try:
            self._reader = Reader(path)
            self._reader.open()
        except Exception as error:
            raise BagError(f'{path}: cannot open bag: {one_line(error)}') from None
        try:
            connections = self._reader.connections
            self.namespace = ns = find_namespace([c.topic for c in connections], namespace)
            self.counts, self._collectors, self._wanted, configs = {}, {}, [], []
            transitions = []
            for connection in connections:
                name = relative(connection.topic, ns)
                self.counts[connection.topic] = (self.counts.get(connection.topic, 0) +
                                                 connection.msgcount)
                if connection.msgtype in (JOINT_TRAJECTORY, JOINT_STATE):
                    self._collectors.setdefault(connection.topic, _Collector(
                        connection.topic, connection.msgtype,
                        JOINT_NAMES.get(name) if CONTRACT.get(name) == connection.msgtype
                        else None))
                    self._wanted.append(connection)
                elif name == CONFIG and connection.msgtype == STRING:
                    self._wanted.append(connection)
                    configs.append(connection)
                elif name == TRANSITIONS and connection.msgtype == TRANSITION_EVENT:
                    transitions.append(connection)
            self.requests = self._requests(transitions)
            self.config = None
            for connection, _, data in (self._guard(self._reader.messages(
                    connections=configs)) if configs else ()):
                text = decode_string(data)
                try:
                    self.config = json.loads(text)
                except ValueError:
                    raise BagError(f'{connection.topic}: the configuration is not JSON') from None
            self.storage = getattr(getattr(self._reader, 'metadata', None), 'get',
                                   lambda *_: None)('storage_identifier') or (
                'mcap' if any(path.glob('*.mcap')) else 'sqlite3')
        except BaseException:
            self.close()
            raise
        self.start_ns = self.end_ns = 0
        self.read = 0                    # messages read so far

    def _requests(self, connections):
        """The receipt times (ns) of the IK node's transitions out of active (deactivate,
        shutdown): each begins a stop on request."""
        if not connections:
            return ()
        from rosbags.typesys import Stores, get_typestore
        typestore = get_typestore(Stores.ROS2_JAZZY)
        times = []
        for _, recv, data in self._guard(self._reader.messages(connections=connections)):
            try:
                event = typestore.deserialize_cdr(data, TRANSITION_EVENT)
            except Exception as error:
                raise BagError(f'{TRANSITIONS}: a message that is no TransitionEvent: '
                               f'{one_line(error)}') from None
            if event.start_state.label == 'active':
                times.append(int(recv))
        return tuple(sorted(times))

    def _guard(self, iterator):
        """Messages of `iterator`; anything the storage raises becomes one BagError."""
        with corrupt_as_bag_error(self.path):
            yield from iterator

    def names(self):
        """contract name -> message type of the JointTrajectory / JointState topics read."""
        return {relative(t, self.namespace): c.kind for t, c in self._collectors.items()}

    def _window(self, recv_max):
        trajectories, states = {}, {}
        for topic, collector in self._collectors.items():
            with corrupt_as_bag_error(self.path):
                part = collector.take()
            (trajectories if collector.kind == JOINT_TRAJECTORY else states)[
                relative(topic, self.namespace)] = part
        return Window(trajectories, states, recv_max)

    def windows(self, size=WINDOW):
        start = end = None
        in_window = 0
        collectors = self._collectors
        for connection, timestamp, data in self._guard(self._reader.messages(
                connections=self._wanted)):
            if start is None:
                start = end = timestamp
            elif timestamp > end:
                end = timestamp
            elif timestamp < start:
                start = timestamp
            collector = collectors.get(connection.topic)
            if collector is not None:
                with corrupt_as_bag_error(self.path):
                    collector.add(timestamp, data)
            self.read += 1
            in_window += 1
            if in_window >= size:
                self.start_ns, self.end_ns = start, end
                yield self._window(end)
                in_window = 0
        self.start_ns, self.end_ns = start or 0, end or 0
        yield self._window(self.end_ns)

    def close(self):
        try:
            self._reader.close()
        except Exception:
            pass

    def __enter__(self):
        return self

    def __exit__(self, *_):
        self.close()


def open_bag(path, namespace=None):
    """The BagStream of `path` (raises BagError)."""
    return BagStream(path, namespace)


def read_bag(path, namespace=None, window=WINDOW):
    """The whole Bag at `path` in memory (for the plot and the tests): the windows of
    `open_bag` concatenated."""
    with open_bag(path, namespace) as stream:
        parts = {}
        for w in stream.windows(window):
            for name, part in (*w.trajectories.items(), *w.states.items()):
                parts.setdefault(name, []).append(part)
        trajectories, states = {}, {}
        for name, pieces in parts.items():
            kind = trajectories if isinstance(pieces[0], Trajectories) else states
            kind[name] = _concatenate(pieces)
    return Bag(path=stream.path, storage=stream.storage, namespace=stream.namespace,
               counts=stream.counts, trajectories=trajectories, states=states,
               config=stream.config, requests=stream.requests, start_ns=stream.start_ns,
               end_ns=stream.end_ns)


def _concatenate(pieces):
    last = pieces[-1]
    problems = {}
    for piece in pieces:
        problems.update(piece.problems)
    if isinstance(last, Trajectories):
        k = len(last.names)
        parts = [(p.recv_ns, p.stamp_ns, p.from_start_ns,
                  np.hstack((p.positions, p.velocities, p.accelerations)).reshape(-1, 3 * k),
                  p.well_formed) for p in pieces]
        return _assemble(last.topic, JOINT_TRAJECTORY, last.names, parts, problems)
    k = len(last.names)
    parts = [(p.recv_ns, p.stamp_ns, np.hstack((p.positions, p.velocities)).reshape(-1, 2 * k))
             for p in pieces]
    return _assemble(last.topic, JOINT_STATE, last.names, parts, problems)

