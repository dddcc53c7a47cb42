"""The mechanism's drawn parts computed independently, for the view tests (scene.py,
markers_node, vcable_plot --animate): from support/reference_model.py (written from
docs/model.md, no code shared with vcable_ros) and the trammel of model.md section 1,
slider on X at c + (m cos α, 0), on Y at c + (0, m sin α).
"""

import math

import numpy as np

from vcable_ros.kinematics import Geometry
from vcable_ros.scene import ELLIPSE_SEGMENTS

from . import reference_model as ref
from .rounding import cable_length, roundings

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


def point_rounding(g):
    """How far a drawn point may be from `expected`'s: each side is ≤ 8 roundings of terms
    at most the cable lengths' size (cos, sin, the pose's products and sums, R(γ) b)."""
    return roundings(16, cable_length(geometry_of(g))[1])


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
