"""The paper's mechanisms (§3–4) as mechanism dicts, built from the model's geometry.

The planar model lives in the XY plane: every R axis is the plane normal +Z,
every P axis in the plane.  Positions come from `kinematics` (the trammel and
the platform rigid with its rod, γ = −α) at any ellipse phase α.

- `prrp`: the cross-slide loop of Eqs. (3)–(7): ground, slider on Y, slider on
  X, rod (the platform).
- `hybrid`: 2RPR-PRRP, Case 1 of §4: the PRRP loop plus, per cable, an R at
  the anchor, a P along the cable and an R at the attachment.
- `r_star`: Case 2: the PRRP loop replaced by one R* joint between ground and
  platform about the plane normal through the rod's instantaneous centre.
"""

import numpy as np

from .kinematics import CableModel, Geometry, trammel

NORMAL = [0.0, 0.0, 1.0]
# The ellipse phase the built-in mechanisms are analysed at unless told (rad).
DEFAULT_PHASE = 0.7


def _point(xy):
    return [float(xy[0]), float(xy[1]), 0.0]


def _revolute(parent, child, xy, name):
    return {'type': 'R', 'from': parent, 'to': child, 'point': _point(xy), 'axis': NORMAL,
            'name': name}


def _cross_slide(geometry, alpha):
    """The PRRP loop: P ground→slider_x along X, R slider_x–rod, R rod–slider_y, P along Y."""
    slide = trammel(geometry, alpha)
    return [
        {'type': 'P', 'from': 'ground', 'to': 'slider_x', 'point': _point(slide.slider_x),
         'axis': [1.0, 0.0, 0.0], 'name': 'P on the X axis'},
        _revolute('slider_x', 'platform', slide.slider_x, 'R at slider on X'),
        _revolute('platform', 'slider_y', slide.slider_y, 'R at slider on Y'),
        {'type': 'P', 'from': 'slider_y', 'to': 'ground', 'point': _point(slide.slider_y),
         'axis': [0.0, 1.0, 0.0], 'name': 'P on the Y axis'},
    ]


def _cables(geometry, alpha):
    """Per cable an RPR chain: R at the anchor A_i, P along A_i→B_i, R at the attachment B_i."""
    attachments = CableModel(geometry.with_orientation('rod')).attachment_points(alpha)
    joints = []
    for i, (anchor, attachment) in enumerate(zip(geometry.anchors, attachments), start=1):
        base, rod = f'cable_{i}_base', f'cable_{i}_rod'
        direction = np.subtract(attachment, anchor)
        joints += [
            _revolute('ground', base, anchor, f'R at anchor A_{i}'),
            {'type': 'P', 'from': base, 'to': rod, 'point': _point(anchor),
             'axis': _point(direction), 'name': f'P along cable {i}'},
            _revolute(rod, 'platform', attachment, f'R at attachment B_{i}'),
        ]
    return joints


def _mechanism(name, joints):
    return {'name': name, 'ground': 'ground', 'platform': 'platform', 'joints': joints}


def prrp(geometry=None, alpha=DEFAULT_PHASE):
    geometry = geometry or Geometry()
    return _mechanism(f'prrp (alpha={alpha:g})', _cross_slide(geometry, alpha))


def hybrid(geometry=None, alpha=DEFAULT_PHASE):
    geometry = geometry or Geometry()
    return _mechanism(f'hybrid 2RPR-PRRP (alpha={alpha:g})',
                      _cross_slide(geometry, alpha) + _cables(geometry, alpha))


def r_star(geometry=None, alpha=DEFAULT_PHASE):
    geometry = geometry or Geometry()
    centre = trammel(geometry, alpha).centre
    return _mechanism(f'r_star (alpha={alpha:g})',
                      [_revolute('ground', 'platform', centre, 'R* at the instantaneous centre')]
                      + _cables(geometry, alpha))


BUILDERS = {'prrp': prrp, 'hybrid': hybrid, 'r_star': r_star}


def build(name, geometry=None, alpha=DEFAULT_PHASE):
    """One of BUILDERS by name."""
    if name not in BUILDERS:
        raise ValueError(f'unknown built-in mechanism {name!r} '
                         f'(choose from {", ".join(BUILDERS)})')
    return BUILDERS[name](geometry, alpha)
