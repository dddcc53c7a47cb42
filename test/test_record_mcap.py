"""A fresh vcable_record bag read as MCAP tools read it: the official `mcap` reader and the
`mcap-ros2-support` decoder, nothing of rosbags (which the recorder's other tests use).

Every message is decoded with the schema embedded in the file, so the file describes its
own types; the chunk, data-section and summary CRCs are present and hold.
"""

import json
import signal
import struct
import zlib

from mcap.reader import make_reader
from mcap.records import Chunk, DataEnd, Footer
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from ros_helpers import RosSession
from vcable_ros.bag.topics import CONTRACT, resolve
from test_record import _publish, _start

SECONDS = 2.0


def _summary_crc(raw):
    """CRC32 of the summary section through the footer's summary_offset_start field (MCAP
    spec, Footer): the footer record is opcode, length, 8 + 8 + 4 bytes, then the magic."""
    footer = len(raw) - 8 - (1 + 8 + 20)
    summary_start, = struct.unpack_from('<Q', raw, footer + 9)
    return zlib.crc32(raw[summary_start:footer + 9 + 16])


def test_a_recorded_bag_decodes_with_the_official_mcap_libraries(tmp_path):
    session = RosSession()
    try:
        recorder, publisher = _start(session, tmp_path, 'bag')
        _publish(session, publisher, SECONDS)
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=60)
    finally:
        session.close()
    assert recorder.returncode == 0, err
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
    assert footer.summary_crc == _summary_crc(raw) != 0

    types = {resolve(name): msgtype for name, msgtype in CONTRACT.items()}
    with files[0].open('rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()], validate_crcs=True)
        header, summary = reader.get_header(), reader.get_summary()
        decoded = {}
        stamps = []      # (log_time, publish_time)
        for schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            assert schema.name == types[channel.topic]
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            assert 'reliability:' in channel.metadata['offered_qos_profiles']
            decoded.setdefault(channel.topic, []).append(msg)
            stamps.append((message.log_time, message.publish_time))
    assert header.profile == 'ros2'

    # Counts: the file's statistics and the decoded messages, each equal to what was sent.
    sent = {(n if n.startswith('/') else f'/vcable/{n}'): c for n, c in publisher.sent.items()}
    assert {t: len(m) for t, m in decoded.items()} == sent
    channels = {c.id: c.topic for c in summary.channels.values()}
    assert {channels[i]: c for i, c in summary.statistics.channel_message_counts.items()} == sent

    # Field values, as the load publisher wrote them: message n carries n.
    phases = decoded['/vcable/ellipse_phase']
    assert [m.points[0].positions[0] for m in phases] == [float(n) for n in range(len(phases))]
    assert all(m.joint_names == ['ellipse_phase'] for m in phases)
    assert phases[5].points[0].time_from_start.nanosec == 5_000_000
    both = decoded['/vcable/cable_setpoints']
    assert both[7].joint_names == ['cable_1', 'cable_2']
    assert both[7].points[0].positions == [7.0, 7.0]
    state = decoded['/vcable/winch_2/state'][9]
    assert state.name == ['cable_2'] and state.position == [9.0] and state.velocity == [0.1]
    diagnostics = decoded['/diagnostics']
    assert [d.status[0].values[0].value for d in diagnostics[:3]] == ['0', '1', '2']
    assert json.loads(decoded['/vcable/vcable_config'][0].data)['node'] == 'load'

    # Log time is the receive time, publish time the sender's: on one host's clock a message
    # is received after it is sent, and the file is in log-time order.
    assert all(sent_ns <= received_ns for received_ns, sent_ns in stamps)
    log_times = [received_ns for received_ns, _ in stamps]
    assert log_times == sorted(log_times)
