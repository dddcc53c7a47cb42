"""The live view: scene.py's points and markers_node's MarkerArray against the model.

The expected points are computed independently, from test/reference_model.py (written
straight from docs/model.md, no code shared with vcable_ros) and the trammel of model.md
section 1: slider on X at c + (m cos α, 0), on Y at c + (0, m sin α).
"""

import json
import math

import numpy as np
import pytest
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

import reference_model as ref
from ros_helpers import Probe, RosSession, stamp_msg
from vcable_ros.kinematics import CableModel, Geometry
from vcable_ros.nodes.common import CONFIG_TOPIC, LATCHED_QOS, stamp_ns
from vcable_ros.nodes.markers import MARKERS_TOPIC, PARTS, MarkersNode
from vcable_ros.scene import ELLIPSE_SEGMENTS, scene

PHASES = (0.0, 0.4, math.pi / 2, 2.3, math.pi, 4.0, 3 * math.pi / 2, 5.9, -7.1, 20.0)
GEOMETRIES = (
    dict(m=0.25, n=0.25, center=(0.0, 0.0), orientation='tangent', **ref.PAPER_TEXT),
    dict(m=0.3, n=0.15, center=(0.1, -0.05), orientation='rod', **ref.PAPER_EQ20),
    dict(m=0.2, n=0.35, center=(-0.02, 0.03), orientation='tangent',
         anchors=((-0.4, 0.6), (0.5, 0.55)), attachments=((-0.1, 0.02), (0.12, -0.03))),
)


def geometry_of(g):
    return Geometry(m=g['m'], n=g['n'], center=g['center'], anchors=g['anchors'],
                    attachments=g['attachments'], orientation=g['orientation'])


def expected(g, alpha):
    """Every drawn part at phase α, from the reference model: {part: (N, 2) points}."""
    m, n, c = g['m'], g['n'], np.asarray(g['center'])
    p, _, _, gamma, _, _ = ref.pose(np.array([alpha]), m, n, g['orientation'], g['center'])
    p, R = p[0], ref.rot(gamma)[0]
    attachments = [R @ np.asarray(b) + p for b in g['attachments']]
    anchors = [np.asarray(a, dtype=float) for a in g['anchors']]
    slider_x = c + (m * math.cos(alpha), 0.0)
    slider_y = c + (0.0, m * math.sin(alpha))
    reach = m + n
    theta = np.linspace(0.0, 2 * math.pi, ELLIPSE_SEGMENTS + 1)
    return {
        'anchors': np.array(anchors),
        'platform': np.array([attachments[0], p, attachments[1]]),
        'cables': np.array([anchors[0], attachments[0], anchors[1], attachments[1]]),
        'rods': np.array([slider_y, slider_x, p]),
        'sliders': np.array([slider_x, slider_y]),
        'rails': np.array([c - (reach, 0), c + (reach, 0), c - (0, reach), c + (0, reach)]),
        'ellipse': np.stack((c[0] + reach * np.cos(theta), c[1] - n * np.sin(theta)), -1),
    }


@pytest.mark.parametrize('g', GEOMETRIES)
def test_scene_equals_the_reference_model(g):
    model = CableModel(geometry_of(g))
    worst = 0.0
    for alpha in PHASES:
        drawn = scene(model, alpha)
        for part, points in expected(g, alpha).items():
            got = getattr(drawn, part).reshape(-1, 2)
            assert got.shape == points.shape, part
            worst = max(worst, float(np.abs(got - points).max()))
        # The drawn cables are as long as the reference model's cables at that phase (its
        # ellipse is centred on the origin: the anchors move by -centre instead).
        anchors = np.asarray(g['anchors']) - g['center']
        lengths = ref.cables([alpha], [0.0], [0.0], anchors, g['attachments'], g['m'],
                             g['n'], g['orientation'])[0][0]
        assert np.linalg.norm(drawn.cables[:, 1] - drawn.cables[:, 0], axis=-1) == \
            pytest.approx(lengths, abs=1e-12)
        # The rods are one straight bar: m between the sliders, n on to P.
        rods = drawn.rods
        assert np.linalg.norm(rods[1] - rods[0]) == pytest.approx(g['m'], abs=1e-12)
        assert np.linalg.norm(rods[2] - rods[1]) == pytest.approx(g['n'], abs=1e-12)
    assert worst < 1e-12, worst


def test_the_drawn_ellipse_is_the_closed_path_of_the_platform():
    g = GEOMETRIES[1]
    drawn = scene(CableModel(geometry_of(g)), 0.0).ellipse
    a, b = g['m'] + g['n'], g['n']
    x, y = (drawn - g['center']).T
    assert (x / a) ** 2 + (y / b) ** 2 == pytest.approx(1.0, abs=1e-12)
    assert drawn[0] == pytest.approx(drawn[-1], abs=1e-12)


def marker_points(marker):
    return np.array([(p.x, p.y) for p in marker.points])


def test_markers_node_draws_the_model_at_each_phase():
    """Over DDS: a probe sends ik_node's latched vcable_config and one phase at a time;
    every MarkerArray that markers_node publishes for that phase equals the reference."""
    g = GEOMETRIES[2]
    geometry = geometry_of(g)
    session = RosSession()
    try:
        node = session.add(MarkersNode(context=session.context))
        probe = session.add(Probe(session.context))
        config_pub = probe.create_publisher(String, CONFIG_TOPIC, LATCHED_QOS)
        config_pub.publish(String(data=json.dumps({'geometry': geometry.as_dict()})))
        received = []
        probe.create_subscription(MarkerArray, MARKERS_TOPIC, received.append, 10)
        session.spin_until(lambda: probe.phase_pub.get_subscription_count() >= 2 and
                           probe.count_publishers(f'/vcable/{MARKERS_TOPIC}') >= 1,
                           what='markers_node and the probe to match')
        worst = 0.0
        for alpha in PHASES:
            stamp = probe.publish_phase(alpha, 0.3)

            def drawn(stamp=stamp):
                return [a for a in received if a.markers and
                        stamp_ns(a.markers[0].header.stamp) == stamp]
            session.spin_until(lambda: drawn(), what=f'markers at phase {alpha}')
            want = expected(g, alpha)
            array = drawn()[-1]
            assert [m.ns for m in array.markers] == [part[0] for part in PARTS]
            for marker, (_, kind, field, _, _) in zip(array.markers, PARTS):
                assert marker.header.frame_id == 'vcable_base'
                assert marker.type == kind and marker.action == Marker.ADD
                assert marker.header.stamp == stamp_msg(stamp)
                points = marker_points(marker)
                assert points.shape == want[field].shape, field
                worst = max(worst, float(np.abs(points - want[field]).max()))
        print(f'markers vs reference model, {len(PHASES)} phases: max |deviation| '
              f'{worst:.3g} m')
        assert worst < 1e-12, worst
        assert node.published >= len(PHASES)
    finally:
        session.close()
