"""markers_node over DDS: every point of every marker equals the independently computed
mechanism (support/scene_reference.py) at each phase, and vcable_record records them."""

import json
import os
import signal
import subprocess
import threading

import numpy as np
from rosbags.rosbag2 import Reader
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from support.package_files import BIN
from support.ros import Probe, stamp_msg
from support.scene_reference import GEOMETRIES, PHASES, expected, geometry_of, point_rounding
from vcable_ros.bag.cdr import typestore
from vcable_ros.contract import CONFIG, MARKER_ARRAY, MARKERS, resolve
from vcable_ros.nodes.common import LATCHED_QOS, stamp_ns
from vcable_ros.nodes.markers import PARTS, MarkersNode

G = GEOMETRIES[2]   # off-centre, asymmetric anchors and attachments


def marker_points(marker):
    return np.array([(p.x, p.y) for p in marker.points])


def deviation(array, alpha):
    """Largest |point - reference| (m) over every marker of a MarkerArray at phase α."""
    want = expected(G, alpha)
    assert [m.ns for m in array.markers] == [part[0] for part in PARTS]
    worst = 0.0
    for marker, (_, kind, field, _, _) in zip(array.markers, PARTS):
        assert marker.header.frame_id == 'vcable_base'
        assert marker.type == kind and marker.action == Marker.ADD and marker.id == 0
        points = marker_points(marker)
        assert points.shape == want[field].shape, field
        worst = max(worst, float(np.abs(points - want[field]).max()))
    return worst


def drive(session, probe, received):
    """Send the geometry (as ik_node's latched vcable_config) and one phase at a time, each
    until its markers arrive; returns {stamp: α} and the largest deviation."""
    config_pub = probe.create_publisher(String, CONFIG, LATCHED_QOS)
    config_pub.publish(String(data=json.dumps({'geometry': geometry_of(G).as_dict()})))
    sent, worst = {}, 0.0
    for alpha in PHASES:
        stamp = probe.publish_phase(alpha, 0.3)
        sent[stamp] = alpha

        def drawn(stamp=stamp):
            return [a for a in received if stamp_ns(a.markers[0].header.stamp) == stamp]
        session.spin_until(drawn, what=f'markers at phase {alpha}')
        for array in drawn():
            assert all(m.header.stamp == stamp_msg(stamp) for m in array.markers)
            worst = max(worst, deviation(array, alpha))
    return sent, worst


def listen(session):
    node = session.add(MarkersNode(context=session.context))
    probe = session.add(Probe(session.context))
    received = []
    probe.create_subscription(MarkerArray, MARKERS, received.append, 10)
    session.spin_until(lambda: probe.phase_pub.get_subscription_count() >= 1 and
                       probe.count_publishers(resolve(MARKERS)) >= 1,
                       what='markers_node and the probe to match')
    return node, probe, received


def test_markers_node_draws_the_model_at_each_phase(session):
    node, probe, received = listen(session)
    _, worst = drive(session, probe, received)
    print(f'markers vs reference, {len(PHASES)} phases: max |deviation| {worst:.3g} m')
    assert worst <= point_rounding(G), worst
    assert node.published >= len(PHASES)


def test_vcable_record_records_the_markers(session, tmp_path):
    bag = tmp_path / 'markers'
    recorder = subprocess.Popen(
        [str(BIN / 'vcable_record'), '-o', str(bag), '--quiet', '--topics', MARKERS, CONFIG],
        env=dict(os.environ, PYTHONUNBUFFERED='1'), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        threading.Thread(target=lambda: lines.extend(recorder.stderr), daemon=True).start()
        node, probe, received = listen(session)
        session.spin_until(lambda: any(f'on {resolve(MARKERS)}' in line and 'matched 1' in line
                                       for line in list(lines)), 20.0,
                           'the recorder to match markers_node')
        sent, _ = drive(session, probe, received)
    finally:
        recorder.send_signal(signal.SIGINT)
        _, err = recorder.communicate(timeout=60)
    assert recorder.returncode == 0, err
    store = typestore()
    recorded = {}
    with Reader(bag) as reader:
        connections = [c for c in reader.connections if c.topic == resolve(MARKERS)]
        assert [c.msgtype for c in connections] == [MARKER_ARRAY]
        for _, _, data in reader.messages(connections=connections):
            array = store.deserialize_cdr(data, MARKER_ARRAY)
            stamp = array.markers[0].header.stamp
            recorded.setdefault(stamp.sec * 1_000_000_000 + stamp.nanosec, []).append(array)
    # Every phase the probe saw drawn is in the bag, drawn as the model says.
    assert set(sent) <= set(recorded)
    worst = 0.0
    for stamp, alpha in sent.items():
        for array in recorded[stamp]:
            want = expected(G, alpha)
            for marker, (_, _, field, _, _) in zip(array.markers, PARTS):
                points = np.array([(p.x, p.y) for p in marker.points])
                worst = max(worst, float(np.abs(points - want[field]).max()))
    assert worst <= point_rounding(G), worst
