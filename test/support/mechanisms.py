"""Builders of mechanisms at closed configurations (config/mechanisms/*.yaml were written from
these with the parameters in their headers), the cycle of phases and the geometries the tests
analyse, and `report`."""

import copy
import functools

import numpy as np

from support.rounding import EPS
from support.spans import condition
from vcable_ros import paper_mechanisms, screws
from vcable_ros.kinematics import Geometry
from vcable_ros.mechanism import CHAINED_DECISIONS, WRITTEN_ZERO, analyse, load_mechanism

Z = np.array([0.0, 0.0, 1.0])


def as_list(v):
    return [float(x) for x in v]


def revolute(parent, child, point, axis):
    """An R joint entry from `parent` to `child`."""
    return {'type': 'R', 'from': parent, 'to': child, 'point': as_list(point),
            'axis': as_list(axis)}


def _circle_intersection(c0, r0, c1, r1, branch=1):
    """One intersection of two circles in the plane (None if they do not meet)."""
    d = np.linalg.norm(c1 - c0)
    a = (r0 ** 2 - r1 ** 2 + d ** 2) / (2 * d)
    h2 = r0 ** 2 - a ** 2
    if h2 < 0:
        return None
    base = c0 + a * (c1 - c0) / d
    perp = np.array([-(c1 - c0)[1], (c1 - c0)[0]]) / d
    return base + branch * np.sqrt(h2) * perp


def four_bar(ground, crank, coupler, rocker, crank_angle, branch=1):
    """Planar four-bar A (0,0), D (ground, 0), crank A-B, coupler B-C, rocker C-D; None if
    it does not assemble at `crank_angle`."""
    a, d = np.zeros(2), np.array([ground, 0.0])
    b = crank * np.array([np.cos(crank_angle), np.sin(crank_angle)])
    c = _circle_intersection(b, coupler, d, rocker, branch)
    if c is None:
        return None
    points = [np.append(p, 0.0) for p in (a, b, c, d)]
    return {'name': 'four_bar', 'ground': 'ground', 'platform': 'coupler', 'joints': [
        revolute('ground', 'crank', points[0], Z), revolute('crank', 'coupler', points[1], Z),
        revolute('coupler', 'rocker', points[2], Z), revolute('rocker', 'ground', points[3], Z)]}


def double_parallelogram(spacing, length, angle):
    """Three equal parallel bars between ground and coupler: one loop is redundant."""
    offset = length * np.array([np.cos(angle), np.sin(angle), 0.0])
    joints = []
    for i in range(3):
        foot = np.array([i * spacing, 0.0, 0.0])
        joints += [revolute('ground', f'bar_{i + 1}', foot, Z),
                   revolute(f'bar_{i + 1}', 'coupler', foot + offset, Z)]
    return {'name': 'double_parallelogram', 'ground': 'ground', 'platform': 'coupler',
            'joints': joints}


def _dh(theta, a, alpha):
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct],
                     [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, 0],
                     [0, 0, 0, 1.0]])


def _bennett_closure(thetas, links, twists):
    t = np.eye(4)
    for theta, a, alpha in zip(thetas, links, twists):
        t = t @ _dh(theta, a, alpha)
    return np.concatenate(((t[:3, :3] - np.eye(3)).ravel(), t[:3, 3]))


def bennett(a, alpha, beta, theta1):
    """Bennett linkage: links a, b, a, b with twists α, β, α, β and a/sin α = b/sin β.

    Joint angles θ2..θ4 solve the loop closure ∏ Rz(θ_i) Tx(a_i) Rx(α_i) = I by
    Newton's method; the residual is returned with the mechanism.
    """
    b = a * np.sin(beta) / np.sin(alpha)
    links, twists = (a, b, a, b), (alpha, beta, alpha, beta)
    theta2 = 2 * np.arctan(np.sin((beta + alpha) / 2) / np.sin((beta - alpha) / 2)
                           / np.tan(theta1 / 2))
    unknown = np.array([theta2, 2 * np.pi - theta1, 2 * np.pi - theta2])
    for _ in range(50):
        f = _bennett_closure(np.r_[theta1, unknown], links, twists)
        jac = np.column_stack([
            (_bennett_closure(np.r_[theta1, unknown + 1e-7 * e], links, twists) - f) / 1e-7
            for e in np.eye(3)])
        unknown = unknown - np.linalg.lstsq(jac, f, rcond=None)[0]
    residual = np.linalg.norm(_bennett_closure(np.r_[theta1, unknown], links, twists))
    frames, t = [], np.eye(4)
    for theta, link, twist in zip(np.r_[theta1, unknown], links, twists):
        frames.append(t)
        t = t @ _dh(theta, link, twist)
    bodies = ['ground', 'link_1', 'coupler', 'link_3']
    joints = [revolute(bodies[i - 1], bodies[i], frames[i][:3, 3], frames[i][:3, 2])
              for i in range(1, 4)]
    joints.append(revolute('link_3', 'ground', frames[0][:3, 3], frames[0][:3, 2]))
    return ({'name': 'bennett', 'ground': 'ground', 'platform': 'coupler', 'joints': joints},
            residual)


def sarrus(width, link, angle):
    """Two planar RRR limbs with axes along X and along Y: the platform translates along Z."""
    height = 2 * link * np.sin(angle)
    joints = []
    for limb, (axis, out) in enumerate(((np.array([1.0, 0, 0]), np.array([0, -1.0, 0])),
                                        (np.array([0, 1.0, 0]), np.array([1.0, 0, 0]))), start=1):
        foot = width * out
        knee = foot + link * (np.cos(angle) * out + np.sin(angle) * Z)
        top = foot + height * Z
        lower, upper = f'limb_{limb}_lower', f'limb_{limb}_upper'
        joints += [revolute('ground', lower, foot, axis), revolute(lower, upper, knee, axis),
                   revolute(upper, 'platform', top, axis)]
    return {'name': 'sarrus', 'ground': 'ground', 'platform': 'platform', 'joints': joints}


def rotation(rx, ry, rz):
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return z @ y @ x


def three_rps(base_radius, platform_radius, height, roll, pitch):
    """3-RPS at a pose whose parasitic x, y, yaw satisfy the three R-plane constraints."""
    angles = np.pi / 2 + 2 * np.pi / 3 * np.arange(3)
    radial = np.column_stack((np.cos(angles), np.sin(angles), np.zeros(3)))
    base = base_radius * radial
    axes = np.column_stack((-np.sin(angles), np.cos(angles), np.zeros(3)))

    def tops(x):
        return ((rotation(roll, pitch, x[2]) @ (platform_radius * radial).T).T
                + [x[0], x[1], height])

    x = np.zeros(3)
    for _ in range(50):   # Newton on (S_i − B_i) · axis_i = 0
        f = np.sum((tops(x) - base) * axes, axis=1)
        jac = np.column_stack([(np.sum((tops(x + 1e-7 * e) - base) * axes, 1) - f) / 1e-7
                               for e in np.eye(3)])
        x = x - np.linalg.solve(jac, f)
    top = tops(x)
    joints = []
    for i in range(3):
        lower, upper = f'leg_{i + 1}_lower', f'leg_{i + 1}_upper'
        joints += [revolute('ground', lower, base[i], axes[i]),
                   {'type': 'P', 'from': lower, 'to': upper, 'point': as_list(base[i]),
                    'axis': as_list(top[i] - base[i])},
                   {'type': 'S', 'from': upper, 'to': 'platform', 'point': as_list(top[i])}]
    residual = np.max(np.abs(np.sum((top - base) * axes, axis=1)))
    return ({'name': '3-RPS', 'ground': 'ground', 'platform': 'platform', 'joints': joints},
            residual)


def hexapod(base, top, lower_joint='U'):
    """Six legs base[i] -> top[i]: U (or S) at the base, P along the leg, S at the top."""
    joints = []
    for i, (b, t) in enumerate(zip(base, top)):
        leg = t - b
        lower, upper = f'leg_{i + 1}_lower', f'leg_{i + 1}_upper'
        if lower_joint == 'U':
            first = np.cross(leg, [0.3, -0.2, 1.0])
            joints.append({'type': 'U', 'from': 'ground', 'to': lower, 'point': as_list(b),
                           'axes': [as_list(first), as_list(np.cross(leg, first))]})
        else:
            joints.append({'type': 'S', 'from': 'ground', 'to': lower, 'point': as_list(b)})
        joints += [{'type': 'P', 'from': lower, 'to': upper, 'point': as_list(b),
                    'axis': as_list(leg)},
                   {'type': 'S', 'from': upper, 'to': 'platform', 'point': as_list(t)}]
    return {'name': f'6-{lower_joint}PS', 'ground': 'ground', 'platform': 'platform',
            'joints': joints}


def hexagon(radius, half_angle, phase=0.0):
    """Six points in pairs ±half_angle about three directions 120° apart, in the XY plane."""
    centres = phase + 2 * np.pi / 3 * np.arange(3)
    angles = np.ravel(np.column_stack((centres - half_angle, centres + half_angle)))
    return radius * np.column_stack((np.cos(angles), np.sin(angles), np.zeros(6)))


def transformed(mechanism, rotation_matrix, translation):
    """The same mechanism moved as a whole by x -> R x + t."""
    def move(joint):
        out = dict(joint)
        if 'point' in joint:
            out['point'] = as_list(rotation_matrix @ joint['point'] + translation)
        if 'axis' in joint:
            out['axis'] = as_list(rotation_matrix @ joint['axis'])
        if 'axes' in joint:
            out['axes'] = [as_list(rotation_matrix @ a) for a in joint['axes']]
        return out
    return {**mechanism, 'joints': [move(j) for j in mechanism['joints']]}


PHASES = np.linspace(0.0, 2 * np.pi, 37)[:-1] + 0.013   # a cycle, off the axis-aligned phases
GEOMETRIES = [Geometry(), Geometry.from_preset('paper_eq20'),
              Geometry(m=0.3, n=0.12, center=(0.2, -0.1), anchors=((-0.4, 0.3), (0.5, 0.35)),
                       attachments=((-0.2, 0.05), (0.25, -0.02)))]


def report(mechanism_dict):
    return analyse(load_mechanism(mechanism_dict))


@functools.cache
def _paper_report(builder, geometry, alpha):
    mechanism = getattr(paper_mechanisms, builder)(geometry, alpha)
    return mechanism, report(mechanism)


def paper_report(builder, geometry, alpha):
    """(mechanism dict, report) of one of the paper's mechanisms (`paper_mechanisms.<builder>`),
    analysed once per session: test_mechanism and test_mechanism_local_freedoms walk the
    same cycles.  Copies, so a test may change what it gets."""
    return copy.deepcopy(_paper_report(builder, geometry, float(alpha)))


def report_noise(mechanism_dict, result, rows):
    """Bound on the sine by which a report's twist or wrench `rows` may be turned from the
    exact space.

    The analysis' chained decisions leave `screws.round_off` in its dimensionless frame
    (origin the joints' centroid, scale `length_scale`), whose map to the ground frame
    (x -> x T) stretches angles by at most κ(T); the entries written as 0 move the rows by
    ‖E‖ ≤ √size · WRITTEN_ZERO, their space by that over the smallest singular value (Wedin).
    """
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    if rows.size == 0:
        return 0.0
    points = [j['point'] for j in mechanism_dict['joints'] if 'point' in j] or [np.zeros(3)]
    frame = screws.dimensional(np.eye(6), result['length_scale'], np.mean(points, axis=0))
    smallest = np.linalg.svd(rows, compute_uv=False)[-1]
    written = np.sqrt(rows.size) * WRITTEN_ZERO / smallest
    return report_round_off(result) * condition(frame) + written


def axis_errors(mechanism, result):
    """Bounds on the errors of the one axis' direction and point (per component).

    The twist row r = (w; s⁰), |w| = 1, is turned by at most θ = report_noise: rescaled
    to |w| = 1 that moves w by ≤ 2θ|r| and the foot w × s⁰ by ≤ 2θ|r|(1 + |s⁰|) ≤ 4θ|r|²;
    each entry written also loses up to WRITTEN_ZERO, and the foot's and the expected
    point's few roundings are 8 eps of their size.
    """
    theta = report_noise(mechanism, result, result['platform_twists'])
    r2 = 1.0 + np.sum(np.square(result['platform_twists'][0][3:]))
    foot = np.linalg.norm(result['axes'][0]['point'])
    return (2 * theta * np.sqrt(r2) + WRITTEN_ZERO,
            4 * theta * r2 + WRITTEN_ZERO + 8 * EPS * (1 + foot))


def report_round_off(result):
    """screws.round_off of the analysis behind a report: what round-off may move any of its
    relative singular values by (Weyl), or turn a basis by in its dimensionless frame."""
    size = max(6 * result['bodies'], 6 * result['loops'], result['joint_freedoms'])
    return screws.round_off(size, result['singular_values']['smallest_kept'], CHAINED_DECISIONS)
