"""vcable_record under load (1 kHz on every contract topic), clean stop and SIGKILL."""

import json
import os
import shutil
import signal
import subprocess
import threading
import time

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rclpy.duration import Duration
from rclpy.node import Node
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from support.bags import summary_crc
from support.disks import small_disk
from support.package_files import BIN
from vcable_ros.bag.cdr import decode_trajectory
from vcable_ros.bag.reader import read_bag
from vcable_ros.bag.storage import UnfinishedMcap
from vcable_ros.bag.writer import PENDING_DIR, SplitBag
from vcable_ros.contract import (
    CABLE_JOINTS,
    CABLE_SETPOINTS,
    CONFIG,
    CONTRACT,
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

RATE = 1000.0                # ticks/s: the contract's highest phase rate
LOAD_TICKS = 10_000          # 10 s at RATE, within the recorder's RECORD_DEPTH
KILL_TICKS = 3_000
MCAP_TICKS = 2_000


def _acked(writers):
    """Every message of `writers` acknowledged by the recorder's readers (reliable): it is
    in their queues, the recorder's to take."""
    assert all(w.wait_for_all_acked(Duration(seconds=30)) for w in writers)


def _stop(recorder, writers):
    """SIGINT `recorder` once its readers have acknowledged every message of `writers`:
    what is still in flight at a SIGINT is no recorder's to keep (a SIGINT right after the
    last message raced its delivery: 9999 of 10000).  Returns its stdout."""
    _acked(writers)
    recorder.send_signal(signal.SIGINT)
    out, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    return out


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

    def writers(self):
        """Every publisher, the configuration's too."""
        return [*self.pubs.values(), self.config_pub]

    def matched(self):
        return all(w.get_subscription_count() >= 1 for w in self.writers())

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


def _publish(session, publisher, ticks, until=lambda: False):
    """Publish `ticks` ticks (or fewer, once `until()`) on the contract's 1 kHz schedule,
    never ahead of it: the load is a count, so a slower machine takes longer to send it
    rather than sending less."""
    start = time.monotonic()
    n = 0
    while n < ticks and not until():
        due = min(ticks, int((time.monotonic() - start) * RATE) + 1)
        while n < due:
            publisher.tick(n)
            n += 1
        session.executor.spin_once(timeout_sec=0.0005)
    return n


def _start(session, tmp_path, name, *extra):
    """The recorder started and matched by a LoadPublisher; returns them and a function
    that returns what the recorder wrote on stderr, once it has exited."""
    recorder = _record(tmp_path / name, *extra)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(recorder.stderr), daemon=True)
    reader.start()
    publisher = session.add(LoadPublisher(session.context))
    topics = [n if n.startswith('/') else f'/vcable/{n}' for n in publisher.sent]

    def both_sides_matched():
        # Our writers see the recorder, and the recorder says its readers see our writers.
        seen = {line.split()[-1] for line in list(lines) if ' matched ' in line
                and not line.startswith('vcable_record: matched 0 ')}
        return publisher.matched() and all(t in seen for t in topics)

    session.spin_until(both_sides_matched, 20.0, 'the recorder to match every topic')

    def stderr():
        reader.join(timeout=30)
        return ''.join(lines)
    return recorder, publisher, stderr


def test_counts_under_load_equal_counts_published(tmp_path, session):
    recorder, publisher, _ = _start(session, tmp_path, 'load')
    _publish(session, publisher, LOAD_TICKS)
    out = _stop(recorder, publisher.writers())
    bag = tmp_path / 'load'
    with Reader(bag) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
    expected = {(n if n.startswith('/') else f'/vcable/{n}'): c for n, c in publisher.sent.items()}
    assert counts == expected
    assert publisher.sent[PHASE] == LOAD_TICKS < RECORD_DEPTH
    # Offered QoS as the graph reports it, in the Jazzy (v9) format.
    assert qos[resolve(CONFIG)][0].durability.name == 'TRANSIENT_LOCAL'
    assert qos['/vcable/ellipse_phase'][0].reliability.name == 'RELIABLE'
    assert qos['/vcable/ellipse_phase'][0].durability.name == 'VOLATILE'
    # The printed per-topic counts, every contract topic (0 for markers: this load has
    # none); a clean stop leaves one merged file.
    printed = dict(line.split() for line in out.splitlines()[2:])
    assert {t: int(c) for t, c in printed.items()} == \
        {resolve(name): expected.get(resolve(name), 0) for name in CONTRACT}
    assert len(list(bag.glob('*.mcap'))) == 1 and not (bag / '.pending').exists()
    # The reader's arrays hold every message, in order.
    arrays = read_bag(bag)
    assert arrays.trajectories[PHASE].positions[:, 0].tolist() == \
        [float(i) for i in range(publisher.sent[PHASE])]


def _phases_and_counts(bag):
    with Reader(bag) as r:
        phases = [decode_trajectory(d)[2][0][0][0] for c, _, d in r.messages()
                  if c.topic == '/vcable/ellipse_phase']
        counts = {c.topic: c.msgcount for c in r.connections}
    return phases, counts


def test_sigkill_loses_at_most_the_last_second(tmp_path, session):
    """Killed: the bag opens as it is (the closed 1 s splits); `--recover` adds what the
    open split had written out (every --chunk-seconds, 0.5 s), and then at most the last
    second is missing."""
    recorder, publisher, _ = _start(session, tmp_path, 'killed', '--max-bag-duration', '1')
    _publish(session, publisher, KILL_TICKS)
    bag = tmp_path / 'killed'
    # The kill comes once every phase sent is written out, the last ones in the open split:
    # killed right after a split began (a 1 s split ends every 1000 ticks) it would have
    # nothing to recover yet, and a split found with a chunk written out can still be
    # closed by the backlog the recorder drains.  With every phase written (the open split
    # read first, so a split closed meanwhile is counted twice, never missed), nothing is
    # left to split the bag again.  What a kill loses of a split not written out is
    # test/bag/test_writer.py's (a kill before each file operation).
    _acked(publisher.writers())

    def phases_written_out():
        splits = map(UnfinishedMcap, (bag / PENDING_DIR).glob('*.mcap'))
        open_split = sum(count for split in splits for topic, _, _, count in split.topics
                         if topic.endswith(PHASE))
        listed = sum(count for topic, count in SplitBag.reopen(bag).listed.items()
                     if topic.endswith(PHASE))
        return open_split > 0 and open_split + listed == publisher.sent[PHASE]
    session.spin_until(phases_written_out, what='every phase written out')
    recorder.kill()
    killed_at = time.time_ns()
    recorder.communicate(timeout=30)
    closed, _ = _phases_and_counts(bag)
    assert closed and closed == [float(i) for i in range(len(closed))]
    recovered = subprocess.run([str(BIN / 'vcable_record'), '--recover', str(bag)],
                               capture_output=True, text=True, timeout=60)
    assert recovered.returncode == 0 and 'recovered' in recovered.stdout, recovered
    # It opens (several splits listed in the metadata) and holds a gapless prefix.
    phases, counts = _phases_and_counts(bag)
    listed = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert len(listed['rosbag2_bagfile_information']['relative_file_paths']) > 1
    assert phases == [float(i) for i in range(len(phases))] and len(phases) > len(closed)
    before = sum(1 for t in publisher.sent_at if t < killed_at - 1_000_000_000)
    lost = (publisher.sent[PHASE] - len(phases)) / RATE
    print(f'SIGKILL: {len(closed)} phases in the closed splits, {len(phases)} of '
          f'{publisher.sent["ellipse_phase"]} after --recover, {lost:.3f} s lost')
    for topic, count in counts.items():
        if topic.endswith(CONFIG):
            assert count == 1
        else:
            assert count >= before, (topic, count, before)
    # The validator's reader reads the split bag as well.
    assert len(read_bag(bag).trajectories[PHASE]) == len(phases)


def test_a_full_disk_ends_the_recording_with_the_summary_and_one_error(tmp_path, session):
    """Recording onto a disk that fills (a 3 MiB tmpfs, 1 MiB of it the bag's reserve): the
    recorder stops by itself, its node shut down, prints the counts of what the bag lists
    and one error line, no traceback, exit status 1; `--recover`, on the disk still full,
    adds what the open split had written out: the phases a gapless prefix.  (Before: the
    OSError escaped, bag.close() raised again in `finally`, the node was not shut down
    and no summary printed.)"""
    with small_disk(tmp_path / 'disk', 3 << 20) as disk:
        recorder, publisher, stderr = _start(session, disk, 'full', '--no-compress',
                                             '--max-bag-duration', '1')
        _publish(session, publisher, 30 * int(RATE), until=lambda: recorder.poll() is not None)
        out, _ = recorder.communicate(timeout=60)
        err = stderr()
        assert recorder.returncode == 1, err
        errors = [line for line in err.splitlines() if line.startswith('vcable_record: error')]
        assert len(errors) == 1 and 'No space left on device' in errors[0] and \
            f'vcable_record --recover {disk / "full"}' in errors[0] and 'Traceback' not in err
        bag = disk / 'full'
        closed, counts = _phases_and_counts(bag)
        printed = dict(line.split() for line in out.splitlines()[2:])
        assert out.startswith(f'vcable_record: wrote {bag} (')
        assert {t: int(c) for t, c in printed.items()} == \
            {resolve(name): counts.get(resolve(name), 0) for name in CONTRACT}
        assert closed == [float(i) for i in range(len(closed))]
        assert shutil.disk_usage(disk).free < 64 << 10
        recovered = subprocess.run([str(BIN / 'vcable_record'), '--recover', str(bag)],
                                   capture_output=True, text=True, timeout=60)
        assert recovered.returncode == 0, recovered
        phases, _ = _phases_and_counts(bag)
        assert phases == [float(i) for i in range(len(phases))] and len(phases) >= len(closed)
        print(f'full disk: {len(closed)} phases listed at the error, {len(phases)} after '
              f'--recover, of {publisher.sent[PHASE]} sent')


class SimClock(Node):
    """A simulation's clock on /clock, and phases stamped on it, as a node under
    use_sim_time stamps them."""

    START_NS = 1000 * 1_000_000_000          # far from the system time
    PERIOD_NS = 10_000_000                   # 100 Hz

    def __init__(self, context):
        super().__init__('sim_clock', namespace=NAMESPACE, context=context)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.phase_pub = self.create_publisher(JointTrajectory, PHASE, STREAM_QOS)
        self.published = []                  # /clock values (ns), in order
        self.phases = 0

    def tick(self, with_phase):
        now = self.START_NS + len(self.published) * self.PERIOD_NS
        stamp = Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)
        self.clock_pub.publish(Clock(clock=stamp))
        self.published.append(now)
        if with_phase:
            self.phase_pub.publish(trajectory_msg(stamp, [PHASE_JOINT], [float(self.phases)],
                                                  [1.0], [0.0]))
            self.phases += 1


def test_use_sim_time_records_on_the_node_clock(tmp_path, session):
    """Under --use-sim-time each message is recorded at the node clock, the /clock value the
    recorder holds when it takes it, as ros2 bag record --use-sim-time records
    (node->now()): every recorded time is one of the published /clock values, on the clock
    of the phases' stamps; the send time stays the sender's (system) time, as there.
    Nothing is subscribed before the first /clock."""
    bag = tmp_path / 'sim'
    recorder = _record(bag, '--use-sim-time', '--topics', PHASE)
    lines = []
    threading.Thread(target=lambda: lines.extend(recorder.stderr), daemon=True).start()
    sim = session.add(SimClock(session.context))
    session.spin_until(lambda: any('waiting for /clock' in line for line in list(lines)),
                       20.0, 'the recorder to wait for /clock')
    wall_from = time.time_ns()

    def matched():
        sim.tick(with_phase=False)
        time.sleep(sim.PERIOD_NS * 1e-9)
        return sim.phase_pub.get_subscription_count() >= 1 and any(
            ' matched 1 ' in line and line.split()[-1] == resolve(PHASE)
            for line in list(lines))
    session.spin_until(matched, 20.0, 'the recorder to subscribe once /clock runs')
    assert not any(' matched ' in line for line in lines[:next(
        i for i, line in enumerate(lines) if '/clock started' in line)])
    start = time.monotonic()
    while sim.phases < 300:                  # 3 s of the simulation, at its real-time rate
        sim.tick(with_phase=True)
        session.executor.spin_once(timeout_sec=0.0)
        time.sleep(max(0.0, start + sim.phases * sim.PERIOD_NS * 1e-9 - time.monotonic()))
    _stop(recorder, [sim.phase_pub])
    wall_to = time.time_ns()
    mcap, = bag.glob('*.mcap')
    with mcap.open('rb') as stream:
        recorded = [(m.log_time, m.publish_time, decode_trajectory(m.data))
                    for _, _, m in make_reader(stream).iter_messages()]
    assert [r[2][2][0][0][0] for r in recorded] == [float(n) for n in range(300)]
    clock_values = set(sim.published)
    assert all(log_time in clock_values for log_time, _, _ in recorded)
    assert all(wall_from <= sent <= wall_to for _, sent, _ in recorded)


def test_a_recorded_bag_decodes_with_the_official_mcap_libraries(tmp_path, session):
    """Read as MCAP tools read it: the official `mcap` reader and the `mcap-ros2-support`
    decoder, nothing of rosbags. Every message decodes with the schema embedded in the file;
    the chunk, data-section and summary CRCs are there and hold."""
    recorder, publisher, _ = _start(session, tmp_path, 'bag')
    _publish(session, publisher, MCAP_TICKS)
    _stop(recorder, publisher.writers())
    files = list((tmp_path / 'bag').glob('*.mcap'))
    assert len(files) == 1
    raw = files[0].read_bytes()

    # Every record, CRCs validated by the reader where it can (chunks, data section); the
    # summary CRC recomputed here. The chunks themselves are seen only when not broken up.
    records = list(StreamReader(str(files[0]), validate_crcs=True).records)
    chunks = [r for r in StreamReader(str(files[0]), emit_chunks=True).records
              if isinstance(r, Chunk)]
    data_end, = [r for r in records if isinstance(r, DataEnd)]
    footer, = [r for r in records if isinstance(r, Footer)]
    assert chunks and all(c.uncompressed_crc != 0 for c in chunks)
    assert data_end.data_section_crc != 0
    assert footer.summary_crc == summary_crc(raw) != 0

    types = {resolve(name): msgtype for name, msgtype in CONTRACT.items()}
    with files[0].open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        decoded = {}
        stamps = []      # (log_time, publish_time, header stamp or None)
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert schema.name == types[channel.topic]
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            assert 'reliability:' in channel.metadata['offered_qos_profiles']
            decoded.setdefault(channel.topic, []).append(msg)
            stamp = getattr(msg, 'header', None)
            stamps.append((message.log_time, message.publish_time, stamp and
                           stamp.stamp.sec * 1_000_000_000 + stamp.stamp.nanosec))
    assert header.profile == 'ros2'

    # Counts: the file's statistics and the decoded messages, each equal to what was sent.
    sent = {resolve(name): count for name, count in publisher.sent.items()}
    assert {t: len(m) for t, m in decoded.items()} == sent
    channels = {c.id: c.topic for c in summary.channels.values()}
    assert {channels[i]: c for i, c in summary.statistics.channel_message_counts.items()} == sent

    # Field values, as the load publisher wrote them: message n carries n.
    phases = decoded[resolve(PHASE)]
    assert [m.points[0].positions[0] for m in phases] == [float(n) for n in range(len(phases))]
    assert all(m.joint_names == [PHASE_JOINT] for m in phases)
    assert phases[5].points[0].time_from_start.nanosec == 5_000_000
    both = decoded[resolve(CABLE_SETPOINTS)]
    assert both[7].joint_names == list(CABLE_JOINTS)
    assert both[7].points[0].positions == [7.0, 7.0]
    state = decoded[resolve(STATES[1])][9]
    assert state.name == [CABLE_JOINTS[1]] and state.position == [9.0] and state.velocity == [0.1]
    diagnostics = decoded[DIAGNOSTICS]
    assert [d.status[0].values[0].value for d in diagnostics[:3]] == ['0', '1', '2']
    assert json.loads(decoded[resolve(CONFIG)][0].data)['node'] == 'load'

    # Log time is the receive time, publish time the sender's (DDS source timestamp): on one
    # host's clock a message is stamped, then sent, then received; the file is in log-time
    # order across topics.
    assert all(sent_ns <= received_ns for received_ns, sent_ns, _ in stamps)
    assert all(stamp <= sent_ns for _, sent_ns, stamp in stamps if stamp is not None)
    log_times = [received_ns for received_ns, _, _ in stamps]
    assert log_times == sorted(log_times)


@pytest.mark.parametrize('args, words', [
    (['--namespace', 'bad ns'], 'bad '),
    (['--topics', 'bad topic'], 'bad '),
    (['--chunk-seconds', '2'], '--chunk-seconds'),
    (['--max-bag-size', '100'], '1024'),
    (['--max-bag-duration', '-1'], '--max-bag-duration'),
    (['--recover', '.'], 'no metadata.yaml'),
])
def test_a_usage_error_is_one_line_and_creates_nothing(tmp_path, args, words):
    out = tmp_path / 'bag'
    result = subprocess.run([str(BIN / 'vcable_record'), '-o', str(out), *args],
                            capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('vcable_record: error: ') and \
        words in lines[0], result.stderr
    assert not out.exists()
