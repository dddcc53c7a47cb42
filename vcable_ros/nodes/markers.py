"""markers_node: the mechanism at the latest phase as a visualization_msgs/MarkerArray, for
RViz2 and Foxglove.

It draws what ik_node computes: the geometry from ik_node's latched `vcable_config`, the
phase from `ellipse_phase`, the points from scene.py.  It publishes `markers` at
`marker_rate_hz` (not at the phase rate: a viewer needs tens of frames a second, not a
thousand) in the frame `frame_id`, stamped with the phase's stamp.
"""

import json
import math

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, String
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from .. import contract
from ..contract import CONFIG, MARKERS, PHASE
from ..kinematics import CableModel, Geometry
from ..scene import ellipse_path, scene
from .common import (
    LATCHED_QOS,
    STREAM_QOS,
    SchemaParameters,
    VcableNode,
    main_for,
    phase_of,
    qos_profile,
)

# (namespace, Marker type, Scene field, line width or point size (m), RGBA)
PARTS = (
    ('ellipse', Marker.LINE_STRIP, 'ellipse', 0.004, (0.6, 0.6, 0.6, 1.0)),
    ('trammel_rails', Marker.LINE_LIST, 'rails', 0.004, (0.4, 0.4, 0.4, 1.0)),
    ('trammel_rods', Marker.LINE_STRIP, 'rods', 0.012, (0.9, 0.6, 0.1, 1.0)),
    ('trammel_sliders', Marker.CUBE_LIST, 'sliders', 0.04, (0.9, 0.6, 0.1, 1.0)),
    ('cables', Marker.LINE_LIST, 'cables', 0.006, (0.1, 0.4, 0.9, 1.0)),
    ('anchors', Marker.SPHERE_LIST, 'anchors', 0.04, (0.2, 0.2, 0.2, 1.0)),
    ('platform', Marker.LINE_STRIP, 'platform', 0.02, (0.8, 0.1, 0.1, 1.0)),
)


def marker_array(drawn, frame_id, stamp):
    """One Marker per part of a Scene, each point at z = 0."""
    markers = []
    for ns, kind, field, size, rgba in PARTS:
        marker = Marker(ns=ns, id=0, type=kind, action=Marker.ADD)
        marker.header.frame_id = frame_id
        marker.header.stamp = stamp
        marker.pose.orientation.w = 1.0
        marker.scale.x = marker.scale.y = marker.scale.z = size
        marker.color = ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        marker.points = [Point(x=float(x), y=float(y), z=0.0)
                         for x, y in getattr(drawn, field).reshape(-1, 2)]
        markers.append(marker)
    return MarkerArray(markers=markers)


class MarkersNode(VcableNode):
    NODE_NAME = 'markers_node'

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._model = self._ellipse = None
        self._phase = None            # (α, header.stamp) of the latest phase
        self._timer = None
        self.published = 0
        self._pub = self.create_publisher(MarkerArray, MARKERS,
                                          qos_profile(contract.MARKERS_QOS))
        self.parameters = SchemaParameters(self, self.NODE_NAME, self._configure)
        self.create_subscription(String, CONFIG, self._on_config, LATCHED_QOS)
        self.create_subscription(JointTrajectory, PHASE, self._on_phase, STREAM_QOS)

    def _configure(self, values):
        self._frame_id = values['frame_id']
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(1.0 / values['marker_rate_hz'], self._publish)

    def _on_config(self, msg):
        try:
            geometry = Geometry.from_dict(json.loads(msg.data)['geometry'])
        except (ValueError, KeyError, TypeError) as error:   # GeometryError is a ValueError
            self.get_logger().warning(f'ignored a {CONFIG} without a usable geometry: '
                                      f'{error}')
            return
        self._model = CableModel(geometry)
        self._ellipse = ellipse_path(geometry)

    def _on_phase(self, msg):
        try:
            alpha = phase_of(msg)[0]
        except ValueError:
            return   # ik_node reports malformed phases; the view keeps the last good one
        if math.isfinite(alpha):
            self._phase = (alpha, msg.header.stamp)

    def _publish(self):
        if self._model is None or self._phase is None:
            return
        alpha, stamp = self._phase
        self._pub.publish(marker_array(scene(self._model, alpha, self._ellipse), self._frame_id,
                                       stamp))
        self.published += 1

    def report(self):
        state = ('publishing' if self.published else
                 f'waiting for {CONFIG}' if self._model is None else
                 f'waiting for {PHASE}')
        values = {'published': self.published,
                  'rate_hz': self.rate('published', self.published),
                  'frame_id': self._frame_id}
        if self._phase is not None:
            values['phase'] = self._phase[0]
        self.publish_diagnostics('markers', DiagnosticStatus.OK, state, values)


def main(args=None):
    return main_for(MarkersNode, args)
