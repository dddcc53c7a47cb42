"""Section 7: vcable_record's highest lossless rate, next to the rosbags write floor.

The load is the recorder test's (test/test_record.py): every tick one message on each
of the seven streaming contract topics (ellipse_phase, the three setpoints, the two
winch states, /diagnostics), plus the latched vcable_config.  Here they are
serialised once and only their header stamps are written in per tick, so this
process can publish well past what the recorder takes.  The recorder runs as a
user runs it (`vcable_record`, its own process); after a clean stop its bag's
per-topic counts are compared with the counts sent.  A rate is lossless when
every message sent is in the bag.

The floor is what the rosbags writer alone takes: the same messages written, in
this process, with `rosbags.rosbag2.Writer.write` into a zstd MCAP bag (no DDS, no
recorder), messages per second.  A recorder cannot be faster than its writer; the
ratio says how much of that the DDS receive path leaves.

At 1 kHz the section also kills the recorder (SIGKILL) after a few seconds, recovers
its bag (`vcable_record --recover`) and counts the seconds of phases lost, and compares
the recorded receive times' gaps with the gaps of the phases' own stamps (the
publisher's schedule).
"""

import json
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from vcable_ros.contract import (
    CONFIG,
    CONTRACT,
    DIAGNOSTICS,
    JOINT_NAMES,
    PHASE,
    SETPOINTS,
    STATES,
    resolve,
)

from .stats import Runs, percentile

BIN = Path(sys.executable).parent
STREAMS = (PHASE, *SETPOINTS, *STATES, DIAGNOSTICS)
KILL_RATE = 1000.0


def templates():
    """Serialised messages per topic, realistic sizes; the stamp is bytes 4..12 of each
    (Header is the first field of all three types, after the 4-byte CDR header)."""
    from builtin_interfaces.msg import Duration
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    def trajectory(joints):
        n = len(joints)
        return JointTrajectory(joint_names=list(joints), points=[JointTrajectoryPoint(
            positions=[1.0] * n, velocities=[0.1] * n, accelerations=[0.0] * n,
            time_from_start=Duration())])

    messages = {name: trajectory(JOINT_NAMES[name]) for name in (PHASE, *SETPOINTS)}
    messages.update({name: JointState(name=list(JOINT_NAMES[name]), position=[1.0],
                                      velocity=[0.1]) for name in STATES})
    messages[DIAGNOSTICS] = DiagnosticArray(status=[DiagnosticStatus(
        name='load', message='ok', values=[KeyValue(key='n', value='0')])])
    config = String(data=json.dumps({'node': 'bench', 'parameters': {}}))
    return ({name: bytearray(serialize_message(m)) for name, m in messages.items()},
            serialize_message(config))


def write_floor(seconds):
    """Messages per second the rosbags writer takes for this load (zstd MCAP)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
    from rosbags.typesys import Stores, get_typestore

    typestore = get_typestore(Stores.ROS2_JAZZY)
    messages, _ = templates()
    with tempfile.TemporaryDirectory(prefix='vcable_floor_') as tmp:
        writer = Writer(Path(tmp) / 'floor', version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with writer:
            rows = [(writer.add_connection(resolve(name), CONTRACT[name], typestore=typestore),
                     bytes(data)) for name, data in messages.items()]
            count, stamp = 0, 1_700_000_000_000_000_000
            start = time.perf_counter()
            while time.perf_counter() - start < seconds:
                for _ in range(100):
                    stamp += 1000
                    for connection, data in rows:
                        writer.write(connection, stamp, data)
                count += 100 * len(rows)
            elapsed = time.perf_counter() - start
    return count / elapsed


class _Load:
    """Publishes the load at `rate` ticks per second from a thread of this process."""

    def __init__(self, context):
        from rclpy.node import Node

        from vcable_ros.nodes.common import LATCHED_QOS, STREAM_QOS
        from vcable_ros.nodes.recorder import message_class

        self.node = Node('bench_load', namespace='vcable', context=context)
        self.messages, config = templates()
        publisher = self.node.create_publisher
        self.pubs = {name: publisher(message_class(CONTRACT[name]), name, STREAM_QOS)
                     for name in STREAMS}
        self.config = publisher(message_class(CONTRACT[CONFIG]), CONFIG, LATCHED_QOS)
        self.config.publish(config)
        self.sent = 0          # ticks
        self.stamps = []       # stamp (ns) of each tick's messages

    def matched(self):
        return all(p.get_subscription_count() >= 1 for p in self.pubs.values())

    def run(self, rate, seconds, stop=lambda: False):
        pack = struct.Struct('<iI').pack_into
        rows = [(self.pubs[name].publish, self.messages[name]) for name in STREAMS]
        start = time.monotonic()
        while time.monotonic() - start < seconds and not stop():
            due = int((time.monotonic() - start) * rate) + 1
            while self.sent < due:
                stamp = time.time_ns()
                for publish, data in rows:
                    pack(data, 4, stamp // 1_000_000_000, stamp % 1_000_000_000)
                    publish(bytes(data))
                self.stamps.append(stamp)
                self.sent += 1
            time.sleep(0.0002)
        return self.sent / (time.monotonic() - start)


def _recorder(bag, env, *extra):
    """vcable_record into `bag`, and the topics whose 'matched' line it printed so far."""
    process = subprocess.Popen([str(BIN / 'vcable_record'), '-o', str(bag), '--quiet', *extra],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    matched = set()

    def follow():
        for line in process.stderr:
            if ' matched ' in line and not line.startswith('vcable_record: matched 0 '):
                matched.add(line.split()[-1])
    threading.Thread(target=follow, daemon=True).start()
    return process, matched


def _bag_times(bag):
    """Per topic: (receive times, header stamps) of the bag's messages, ns."""
    from rosbags.rosbag2 import Reader
    times = {}
    with Reader(bag) as reader:
        for connection, received, data in reader.messages():
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            entry = times.setdefault(connection.topic, ([], []))
            entry[0].append(received)
            entry[1].append(sec * 1_000_000_000 + nanosec)
    return times


def _gaps_ms(times):
    gaps = sorted((b - a) / 1e6 for a, b in zip(times, times[1:]))
    return {'p50': percentile(gaps, 50), 'p99': percentile(gaps, 99),
            'max': gaps[-1] if gaps else float('nan')}


# Seconds a recorder may take to close its bag after SIGINT before the run counts as hung.
STOP_TIMEOUT = 120


def record_once(env, rate, seconds, kill=False):
    """One recording of the load at `rate` ticks/s: sent, kept, and (kill) the loss."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    with tempfile.TemporaryDirectory(prefix='vcable_rec_') as tmp:
        bag = Path(tmp) / 'bag'
        process, matched = _recorder(bag, env)
        context = Context()
        rclpy.init(context=context)
        executor = SingleThreadedExecutor(context=context)
        load = _Load(context)
        executor.add_node(load.node)
        topics = {resolve(name) for name in (*STREAMS, CONFIG)}
        try:
            deadline = time.monotonic() + 60.0
            while not (load.matched() and topics <= matched):
                if time.monotonic() > deadline or process.poll() is not None:
                    return {'error': 'the recorder did not match every topic'}
                executor.spin_once(timeout_sec=0.05)
            achieved = load.run(rate, seconds)
            if kill:
                process.kill()
            else:
                process.send_signal(signal.SIGINT)
            try:
                process.communicate(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                # Seen once in a full run at 3000 ticks/s (not reproduced alone): the report
                # says so and the bench goes on.
                return {'rate': rate, 'error': f'the recorder had not stopped {STOP_TIMEOUT} s '
                                               f'after SIGINT'}
        finally:
            if process.poll() is None:
                process.kill()
            executor.shutdown()
            load.node.destroy_node()
            rclpy.try_shutdown(context=context)
        if kill:
            subprocess.run([str(BIN / 'vcable_record'), '--recover', str(bag)], env=env,
                           capture_output=True, check=True, timeout=STOP_TIMEOUT)
        times = _bag_times(bag)
    kept = {topic: len(received) for topic, (received, _) in times.items()}
    sent = {resolve(name): load.sent for name in STREAMS}
    result = {'rate': rate, 'achieved_hz': achieved, 'ticks': load.sent, 'streams': len(STREAMS),
              'sent': sum(sent.values()),
              'kept': sum(kept.get(topic, 0) for topic in sent),
              'lost': sum(max(0, sent[t] - kept.get(t, 0)) for t in sent)}
    phase = times.get(resolve(PHASE), ([], []))
    result['receive_gaps_ms'] = _gaps_ms(phase[0])
    result['stamp_gaps_ms'] = _gaps_ms(phase[1])
    if kill:
        result['lost_s'] = (load.sent - len(phase[0])) / rate
    return result


def bench_recorder(env, rates, seconds, kill_seconds, runs, log):
    """The ladder (up to the first rate that loses a message), SIGKILL at 1 kHz, floor."""
    out = {'floor': Runs(write_floor(min(seconds, 2.0)) for _ in range(runs)), 'ladder': []}
    log(f'recorder: rosbags write floor {out["floor"].median:.0f} msg/s')
    for rate in rates:
        result = record_once(env, rate, seconds)
        out['ladder'].append(result)
        log(f'recorder: {rate:.0f} ticks/s: {result.get("kept")} of {result.get("sent")} kept '
            f'({result.get("achieved_hz", 0):.0f} ticks/s sent)')
        if result.get('lost', 1):
            break
    lossless = [r for r in out['ladder'] if r.get('lost') == 0]
    out['lossless_msg_s'] = (max(r['achieved_hz'] for r in lossless) * len(STREAMS)
                             if lossless else 0.0)
    out['kills'] = [record_once(env, KILL_RATE, kill_seconds, kill=True) for _ in range(runs)]
    out['kill_lost_s'] = Runs(r['lost_s'] for r in out['kills'] if 'lost_s' in r)
    log(f'recorder: SIGKILL at 1 kHz loses {out["kill_lost_s"].fmt(".2f", "s")}')
    return out
