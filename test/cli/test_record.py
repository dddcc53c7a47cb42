"""vcable_record under load (1 kHz on every contract topic), clean stop and SIGKILL."""

import json
import os
import signal
import subprocess
import threading
import time

import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from support.package_files import BIN
from vcable_ros.bag.cdr import decode_trajectory
from vcable_ros.bag.reader import read_bag
from vcable_ros.contract import (
    CABLE_JOINTS,
    CABLE_SETPOINTS,
    CONFIG,
    DIAGNOSTICS,
    NAMESPACE,
    PHASE,
    PHASE_JOINT,
    SETPOINTS,
    STATES,
    WINCH_SETPOINTS,
    resolve,
)
from vcable_ros.nodes.common import LATCHED_QOS, STREAM_QOS, duration_msg, trajectory_msg
from vcable_ros.nodes.recorder import RECORD_DEPTH

RATE = 1000.0


class LoadPublisher(Node):
    """Realistic messages on every contract topic; each carries its sequence number."""

    def __init__(self, context):
        super().__init__('load_publisher', namespace=NAMESPACE, context=context)
        self.pubs = {name: self.create_publisher(JointTrajectory, name, STREAM_QOS)
                     for name in (PHASE, *SETPOINTS)}
        for name in STATES:
            self.pubs[name] = self.create_publisher(JointState, name, STREAM_QOS)
        # The nodes publish /diagnostics at 1 Hz with depth 10; at 1 kHz it gets the stream
        # depth like every other topic (a writer's history is what a reliable DDS resends).
        self.pubs[DIAGNOSTICS] = self.create_publisher(DiagnosticArray, DIAGNOSTICS,
                                                          STREAM_QOS)
        self.config_pub = self.create_publisher(String, CONFIG, LATCHED_QOS)
        self.config_pub.publish(String(data=json.dumps({'node': 'load', 'parameters': {}})))
        self.sent = dict.fromkeys(list(self.pubs) + [CONFIG], 0)
        self.sent[CONFIG] = 1
        self.sent_at = []          # wall time (ns) of tick n

    def matched(self):
        return all(p.get_subscription_count() >= 1 for p in self.pubs.values())

    def tick(self, n):
        stamp = self.get_clock().now().to_msg()
        x = float(n)
        self.pubs[PHASE].publish(trajectory_msg(stamp, [PHASE_JOINT], [x], [1.0],
                                                          [0.0], duration_msg(n / RATE)))
        self.pubs[WINCH_SETPOINTS[0]].publish(trajectory_msg(stamp, ['cable_1'], [x], [0.1],
                                                             [0.0]))
        self.pubs[WINCH_SETPOINTS[1]].publish(trajectory_msg(stamp, ['cable_2'], [x], [0.1],
                                                             [0.0]))
        self.pubs[CABLE_SETPOINTS].publish(trajectory_msg(
            stamp, list(CABLE_JOINTS), [x, x], [0.1, 0.1], [0.0, 0.0]))
        for joint, name in zip(CABLE_JOINTS, STATES):
            state = JointState(name=[joint], position=[x], velocity=[0.1])
            state.header.stamp = stamp
            self.pubs[name].publish(state)
        diag = DiagnosticArray(status=[DiagnosticStatus(name='load', message='ok', values=[
            KeyValue(key='n', value=str(n))])])
        diag.header.stamp = stamp
        self.pubs[DIAGNOSTICS].publish(diag)
        for name in self.pubs:
            self.sent[name] += 1
        self.sent_at.append(time.time_ns())


def _record(bag, *extra):
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    return subprocess.Popen([str(BIN / 'vcable_record'), '-o', str(bag), '--quiet', *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _publish(session, publisher, seconds, stop_early=None):
    """Publish at RATE for `seconds` (the count is what matters, not the rate)."""
    start = time.monotonic()
    n = 0
    while time.monotonic() - start < seconds:
        due = int((time.monotonic() - start) * RATE)
        while n <= due:
            publisher.tick(n)
            n += 1
        if stop_early is not None and stop_early(n):
            break
        session.executor.spin_once(timeout_sec=0.0005)
    return n


def _start(session, tmp_path, name, *extra):
    recorder = _record(tmp_path / name, *extra)
    lines = []
    threading.Thread(target=lambda: lines.extend(recorder.stderr), daemon=True).start()
    publisher = session.add(LoadPublisher(session.context))
    topics = [n if n.startswith('/') else f'/vcable/{n}' for n in publisher.sent]

    def both_sides_matched():
        # Our writers see the recorder, and the recorder says its readers see our writers.
        seen = {line.split()[-1] for line in list(lines) if ' matched ' in line
                and not line.startswith('vcable_record: matched 0 ')}
        return publisher.matched() and all(t in seen for t in topics)

    session.spin_until(both_sides_matched, 20.0, 'the recorder to match every topic')
    return recorder, publisher


def test_counts_under_load_equal_counts_published(tmp_path, session):
    recorder, publisher = _start(session, tmp_path, 'load')
    _publish(session, publisher, 10.0)
    recorder.send_signal(signal.SIGINT)
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    bag = tmp_path / 'load'
    with Reader(bag) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
    expected = {(n if n.startswith('/') else f'/vcable/{n}'): c for n, c in publisher.sent.items()}
    assert counts == expected
    assert (publisher.sent[PHASE] >= 9000
            and publisher.sent[PHASE] < RECORD_DEPTH)
    # Offered QoS as the graph reports it, in the Jazzy (v9) format.
    assert qos[resolve(CONFIG)][0].durability.name == 'TRANSIENT_LOCAL'
    assert qos['/vcable/ellipse_phase'][0].reliability.name == 'RELIABLE'
    assert qos['/vcable/ellipse_phase'][0].durability.name == 'VOLATILE'
    # The printed per-topic counts; a clean stop leaves one merged file.
    printed = dict(line.split() for line in out.splitlines()[2:])
    assert {t: int(c) for t, c in printed.items()} == expected
    assert len(list(bag.glob('*.mcap'))) == 1 and not (bag / '.pending').exists()
    # The reader's arrays hold every message, in order.
    arrays = read_bag(bag)
    assert arrays.trajectories[PHASE].positions[:, 0].tolist() == \
        [float(i) for i in range(publisher.sent[PHASE])]


def test_sigkill_loses_at_most_the_last_second(tmp_path, session):
    recorder, publisher = _start(session, tmp_path, 'killed', '--no-merge')
    _publish(session, publisher, 3.0)
    recorder.kill()
    killed_at = time.time_ns()
    recorder.communicate(timeout=30)
    bag = tmp_path / 'killed'
    # It opens (several closed splits listed in the metadata) and holds a gapless prefix.
    with Reader(bag) as r:
        phases = [decode_trajectory(d)[2][0][0][0] for c, _, d in r.messages()
                  if c.topic == '/vcable/ellipse_phase']
        counts = {c.topic: c.msgcount for c in r.connections}
    listed = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert len(listed['rosbag2_bagfile_information']['relative_file_paths']) > 1
    assert phases == [float(i) for i in range(len(phases))]
    before = sum(1 for t in publisher.sent_at if t < killed_at - 1_000_000_000)
    lost = (publisher.sent[PHASE] - len(phases)) / RATE
    print(f'SIGKILL: {len(phases)} of {publisher.sent["ellipse_phase"]} phases kept, '
          f'{lost:.3f} s lost')
    for topic, count in counts.items():
        if topic.endswith(CONFIG):
            assert count == 1
        else:
            assert count >= before, (topic, count, before)
    # The validator's reader reads the split bag as well.
    assert len(read_bag(bag).trajectories[PHASE]) == len(phases)


def test_invalid_namespace_or_topic_is_a_usage_error(tmp_path):
    for args in (['--namespace', 'bad ns'], ['--topics', 'bad topic']):
        out = tmp_path / 'bag'
        result = subprocess.run([str(BIN / 'vcable_record'), '-o', str(out), *args],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('vcable_record: error: ') and \
            'bad ' in lines[0], result.stderr
        assert not out.exists()
