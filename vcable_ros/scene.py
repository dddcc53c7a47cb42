"""The mechanism as drawn at one phase: points of every part, in the base frame (no rclpy).

One function, `scene`, serves both views: the live `markers` topic (nodes/markers.py) and
`vcable_plot --animate`.  Every point comes from the kinematic model (kinematics.py):
the cross-slide from `trammel`, the platform attachments from
`CableModel.attachment_points`, the anchors from the geometry.
"""

from typing import NamedTuple

import numpy as np

from .kinematics import trammel

# Segments of the drawn ellipse: at the default 0.5 m x 0.25 m a chord strays at most
# a (1 - cos(pi / 128)) ~ 0.15 mm from the curve.
ELLIPSE_SEGMENTS = 128


class Scene(NamedTuple):
    """Points (m, base frame) of the mechanism at one phase; each row an (x, y)."""

    anchors: np.ndarray      # (2, 2): a_1, a_2
    platform: np.ndarray     # (3, 2): B_1, P, B_2 (the platform bar through its centre)
    cables: np.ndarray       # (2, 2, 2): [a_i, B_i] per cable
    rods: np.ndarray         # (3, 2): slider on Y, slider on X, P (rods m then n)
    sliders: np.ndarray      # (2, 2): slider on X, slider on Y
    rails: np.ndarray        # (2, 2, 2): the X and Y guides the sliders run on
    ellipse: np.ndarray      # (ELLIPSE_SEGMENTS + 1, 2): the platform centre's path, closed


def ellipse_path(geometry, segments=ELLIPSE_SEGMENTS):
    """The closed path of P over one cycle: `trammel(...).platform` at evenly spaced phases."""
    phases = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    return np.array([trammel(geometry, float(alpha)).platform for alpha in phases])


def scene(model, alpha, ellipse=None):
    """The mechanism of `model` (a CableModel) at phase α.  `ellipse` reuses a path from
    `ellipse_path(model.geometry)` (it does not change with α)."""
    geometry = model.geometry
    slide = trammel(geometry, float(alpha))
    attachments = model.attachment_points(float(alpha))
    anchors = np.asarray(geometry.anchors, dtype=float)
    centre = np.asarray(geometry.center, dtype=float)
    reach = geometry.m + geometry.n
    rails = np.array([[centre - (reach, 0.0), centre + (reach, 0.0)],
                      [centre - (0.0, reach), centre + (0.0, reach)]])
    return Scene(
        anchors=anchors,
        platform=np.array([attachments[0], slide.platform, attachments[1]]),
        cables=np.stack([anchors, attachments], axis=1),
        rods=np.array([slide.slider_y, slide.slider_x, slide.platform]),
        sliders=np.array([slide.slider_x, slide.slider_y]),
        rails=rails,
        ellipse=ellipse_path(geometry) if ellipse is None else ellipse,
    )
