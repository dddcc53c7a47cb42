"""The cable geometries the cable-space tests run over: each preset with each orientation
model, and two off-axis ones."""

from vcable_ros.kinematics import ORIENTATIONS, PRESETS, Geometry

GEOMETRIES = {f'{p}-{o}': Geometry.from_preset(p, orientation=o)
              for p in PRESETS for o in ORIENTATIONS}
# Not symmetric about the X axis: the rod model's mirror ambiguity (test_inverse) goes away.
GEOMETRIES['offset-rod'] = Geometry(anchors=((-0.05, 0.1), (0.05, 0.1)), orientation='rod')
GEOMETRIES['offset-tangent'] = Geometry(m=0.2, n=0.3, center=(0.1, -0.05),
                                        anchors=((-0.3, 0.4), (0.2, 0.5)),
                                        attachments=((-0.4, 0.05), (0.35, -0.02)))
