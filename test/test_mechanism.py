"""Mobility analysis: the paper's Cases 1 and 2 from geometry along a cycle, Eq. (7), the two
methods agreeing, frame independence, and new geometries of the classic families."""

import numpy as np
import pytest

from vcable_ros import paper_mechanisms, screws
from vcable_ros.kinematics import Geometry, trammel
from vcable_ros.mechanism import analyse, load_mechanism

# -- builders of the classic families at closed configurations ------------------------
# (config/mechanisms/*.yaml were written from these with the parameters in their headers)

Z = np.array([0.0, 0.0, 1.0])


def _list(v):
    return [float(x) for x in v]


def _r(parent, child, point, axis):
    return {'type': 'R', 'from': parent, 'to': child, 'point': _list(point), 'axis': _list(axis)}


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
        _r('ground', 'crank', points[0], Z), _r('crank', 'coupler', points[1], Z),
        _r('coupler', 'rocker', points[2], Z), _r('rocker', 'ground', points[3], Z)]}


def double_parallelogram(spacing, length, angle):
    """Three equal parallel bars between ground and coupler: one loop is redundant."""
    offset = length * np.array([np.cos(angle), np.sin(angle), 0.0])
    joints = []
    for i in range(3):
        foot = np.array([i * spacing, 0.0, 0.0])
        joints += [_r('ground', f'bar_{i + 1}', foot, Z),
                   _r(f'bar_{i + 1}', 'coupler', foot + offset, Z)]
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
    joints = [_r(bodies[i - 1], bodies[i], frames[i][:3, 3], frames[i][:3, 2])
              for i in range(1, 4)]
    joints.append(_r('link_3', 'ground', frames[0][:3, 3], frames[0][:3, 2]))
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
        joints += [_r('ground', lower, foot, axis), _r(lower, upper, knee, axis),
                   _r(upper, 'platform', top, axis)]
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
        joints += [_r('ground', lower, base[i], axes[i]),
                   {'type': 'P', 'from': lower, 'to': upper, 'point': _list(base[i]),
                    'axis': _list(top[i] - base[i])},
                   {'type': 'S', 'from': upper, 'to': 'platform', 'point': _list(top[i])}]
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
            joints.append({'type': 'U', 'from': 'ground', 'to': lower, 'point': _list(b),
                           'axes': [_list(first), _list(np.cross(leg, first))]})
        else:
            joints.append({'type': 'S', 'from': 'ground', 'to': lower, 'point': _list(b)})
        joints += [{'type': 'P', 'from': lower, 'to': upper, 'point': _list(b),
                    'axis': _list(leg)},
                   {'type': 'S', 'from': upper, 'to': 'platform', 'point': _list(t)}]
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
            out['point'] = _list(rotation_matrix @ joint['point'] + translation)
        if 'axis' in joint:
            out['axis'] = _list(rotation_matrix @ joint['axis'])
        if 'axes' in joint:
            out['axes'] = [_list(rotation_matrix @ a) for a in joint['axes']]
        return out
    return {**mechanism, 'joints': [move(j) for j in mechanism['joints']]}


# -- helpers ----------------------------------------------------------------------------

SCALARS = ('dof', 'platform_dof', 'local_dof', 'common_constraints', 'order',
           'redundant_constraints', 'loops', 'bodies', 'joints', 'joint_freedoms', 'gk_classic',
           'gk_modified', 'motion', 'singular', 'loop_closure_rank')
PHASES = np.linspace(0.0, 2 * np.pi, 37)[:-1] + 0.013   # a cycle, off the axis-aligned phases
GEOMETRIES = [Geometry(), Geometry.from_preset('paper_eq20'),
              Geometry(m=0.3, n=0.12, center=(0.2, -0.1), anchors=((-0.4, 0.3), (0.5, 0.35)),
                       attachments=((-0.2, 0.05), (0.25, -0.02)))]


def report(mechanism_dict):
    return analyse(load_mechanism(mechanism_dict))


def same_span(a, b):
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    if a.size == 0 or b.size == 0:
        return a.size == b.size
    rank = np.linalg.matrix_rank
    return rank(a, 1e-9) == rank(b, 1e-9) == rank(np.vstack((a, b)), 1e-9)


def random_rigid_motion(rng):
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    return rotation, rng.normal(scale=2.0, size=3)


def check_axis_through_instantaneous_centre(result, geometry, alpha):
    centre = trammel(geometry, alpha).centre
    (axis,) = result['axes']
    assert axis['kind'] == 'R'
    assert np.allclose(np.abs(axis['direction']), Z, atol=1e-12)
    assert np.allclose(axis['point'], [*centre, 0.0], atol=1e-12)
    assert np.linalg.norm(np.subtract(axis['point'][:2], geometry.center)) == pytest.approx(
        geometry.m, rel=1e-12)
    # The twist itself: a revolute about the plane normal through the centre (Eq. 7's form).
    assert same_span(result['platform_twists'], screws.revolute([*centre, 0.0], Z))


# -- the paper's mechanisms ------------------------------------------------------------

@pytest.mark.parametrize('geometry', GEOMETRIES, ids=['paper_text', 'paper_eq20', 'other'])
def test_case_1_hybrid_has_the_paper_values_along_the_cycle(geometry):
    for alpha in PHASES:
        result = report(paper_mechanisms.hybrid(geometry, alpha))
        # §4 Case 1: λ = 3, d = 3, n = 8, g = 10, Σf = 10, v = 0, ζ = 0, M = 1.
        assert (result['common_constraints'], result['order'], result['bodies'],
                result['joints'], result['joint_freedoms'], result['redundant_constraints'],
                result['local_dof'], result['dof']) == (3, 3, 8, 10, 10, 0, 0, 1), alpha
        assert result['gk_modified'] == 1 and result['gk_classic'] == -8
        assert result['motion'] == '1R' and not result['singular']
        check_axis_through_instantaneous_centre(result, geometry, alpha)
        assert result['constraint_method']['constraint_rank'] == 5     # Eq. (13): five
        assert result['constraint_method']['agrees_with_loop_closure']


@pytest.mark.parametrize('geometry', GEOMETRIES, ids=['paper_text', 'paper_eq20', 'other'])
def test_case_2_r_star_has_the_paper_values_along_the_cycle(geometry):
    for alpha in PHASES:
        result = report(paper_mechanisms.r_star(geometry, alpha))
        # §4 Case 2: λ = 3, n = 6, g = 7, Σf = 7, v = 0, ζ = 0, M = 1.
        assert (result['common_constraints'], result['bodies'], result['joints'],
                result['joint_freedoms'], result['redundant_constraints'], result['local_dof'],
                result['dof']) == (3, 6, 7, 7, 0, 0, 1), alpha
        assert result['gk_modified'] == 1 and result['gk_classic'] == -5
        check_axis_through_instantaneous_centre(result, geometry, alpha)


def test_cases_1_and_2_give_the_platform_the_same_twist():
    for alpha in PHASES[::3]:
        case_1 = report(paper_mechanisms.hybrid(alpha=alpha))
        case_2 = report(paper_mechanisms.r_star(alpha=alpha))
        assert same_span(case_1['platform_twists'], case_2['platform_twists'])


def test_eq7_the_cross_slide_rotates_about_the_normal_through_the_instantaneous_centre():
    geometry = Geometry()
    for alpha in PHASES:
        result = report(paper_mechanisms.prrp(geometry, alpha))
        assert (result['bodies'], result['joints'], result['joint_freedoms'], result['loops'],
                result['common_constraints'], result['dof']) == (4, 4, 4, 1, 3, 1)
        check_axis_through_instantaneous_centre(result, geometry, alpha)
        # Both 2-chain constraint systems together have rank 5, leaving one twist (§3).
        assert result['constraint_method']['constraint_rank'] == 5
        assert result['constraint_method']['agrees_with_loop_closure']


def test_the_axis_is_on_the_ellipse_normal_line_of_the_platform_velocity():
    # Independent of screws: the platform point P moves perpendicular to (P − centre).
    geometry = Geometry()
    for alpha in PHASES:
        result = report(paper_mechanisms.hybrid(geometry, alpha))
        point = np.array(result['axes'][0]['point'][:2])
        slide = trammel(geometry, alpha)
        a, b = geometry.semi_axes
        velocity = np.array([-a * np.sin(alpha), -b * np.cos(alpha)])    # dP/dα
        assert velocity @ (slide.platform - point) == pytest.approx(0, abs=1e-12)


# -- two methods, frames, new geometries -----------------------------------------------

def classic_family_samples(rng):
    """Random members of each family (not the library files)."""
    samples = []
    while len(samples) < 3:
        lengths = rng.uniform(0.05, 0.3, size=4)
        mechanism = four_bar(*lengths, rng.uniform(0, 2 * np.pi), branch=rng.choice([-1, 1]))
        if mechanism is not None:
            samples.append((mechanism, 1))
    for _ in range(2):
        alpha, beta = rng.uniform(0.2, 1.3, size=2)
        if abs(alpha - beta) > 0.2:
            mechanism, residual = bennett(rng.uniform(0.05, 0.2), alpha, beta,
                                          rng.uniform(0.4, 2.5))
            if residual < 1e-12:
                samples.append((mechanism, 1))
    samples.append((double_parallelogram(*rng.uniform(0.05, 0.3, 2), rng.uniform(0.3, 2.8)), 1))
    samples.append((sarrus(*rng.uniform(0.05, 0.2, 2), rng.uniform(0.3, 1.2)), 1))
    for _ in range(2):
        mechanism, residual = three_rps(rng.uniform(0.15, 0.3), rng.uniform(0.05, 0.14),
                                        rng.uniform(0.2, 0.4), *rng.uniform(-0.3, 0.3, 2))
        assert residual < 1e-12
        samples.append((mechanism, 3))
    for lower in ('U', 'S'):
        base = hexagon(rng.uniform(0.2, 0.4), rng.uniform(0.1, 0.4)) + rng.normal(0, 0.01, (6, 3))
        top = hexagon(rng.uniform(0.1, 0.2), rng.uniform(0.3, 0.6), np.pi / 3)
        pose = rotation(*rng.uniform(-0.3, 0.3, 3))
        samples.append((hexapod(base, top @ pose.T + [*rng.uniform(-0.05, 0.05, 2),
                                                      rng.uniform(0.3, 0.5)], lower), 6))
    return samples


def test_new_geometries_of_the_classic_families_get_their_known_mobility():
    rng = np.random.default_rng(7)
    for _ in range(3):
        for mechanism, dof in classic_family_samples(rng):
            result = report(mechanism)
            assert result['dof'] == dof, mechanism['name']
            assert result['gk_modified'] == dof
            assert result['local_dof'] == (6 if mechanism['name'] == '6-SPS' else 0)
            assert not result['singular'], mechanism['name']
            assert result['constraint_method']['agrees_with_loop_closure'], mechanism['name']
            assert same_span(result['platform_twists'],
                             result['constraint_method']['platform_twists'])


def test_the_report_is_frame_independent():
    rng = np.random.default_rng(11)
    mechanisms = [paper_mechanisms.hybrid(alpha=1.1)] + [m for m, _ in classic_family_samples(rng)]
    for mechanism in mechanisms:
        rotation_matrix, translation = random_rigid_motion(rng)
        here = report(mechanism)
        there = report(transformed(mechanism, rotation_matrix, translation))
        assert {k: here[k] for k in SCALARS} == {k: there[k] for k in SCALARS}, mechanism['name']
        for key in ('smallest_kept', 'largest_dropped'):
            if here['singular_values'][key] is not None and here['singular_values'][key] > 1e-9:
                assert there['singular_values'][key] == pytest.approx(
                    here['singular_values'][key], rel=1e-6)
        moved = screws.rigid_transform(np.reshape(here['platform_twists'], (-1, 6)),
                                       rotation_matrix, translation)
        assert same_span(moved, there['platform_twists'])
        moved = screws.rigid_transform(np.reshape(here['constraint_wrenches'], (-1, 6)),
                                       rotation_matrix, translation)
        assert same_span(moved, there['constraint_wrenches'])


def test_constraint_wrenches_are_reciprocal_to_the_platform_twists():
    rng = np.random.default_rng(5)
    for mechanism, _ in classic_family_samples(rng):
        result = report(mechanism)
        twists, wrenches = (np.array(result['platform_twists']),
                            np.array(result['constraint_wrenches']))
        assert len(twists) + len(wrenches) == 6
        if len(twists) and len(wrenches):
            assert np.allclose(screws.reciprocal_product(twists[:, None], wrenches[None]), 0,
                               atol=1e-9)


def test_a_closed_sub_loop_inside_a_limb_is_reduced_to_its_equivalent_twists():
    # The cross-slide drives a rod; the platform hangs on the rod by an R and on one RPR cable.
    # Limb 1 holds the PRRP loop: its equivalent twist system is R* plus the extra R.
    cross_slide = paper_mechanisms.prrp(alpha=0.9)['joints']
    for joint in cross_slide:
        joint['from'], joint['to'] = (
            'rod' if body == 'platform' else body for body in (joint['from'], joint['to']))
    mechanism = {'name': 'limb with a sub-loop', 'ground': 'ground', 'platform': 'platform',
                 'joints': cross_slide + [
                     _r('rod', 'platform', [0.4, 0.1, 0], Z),
                     _r('ground', 'cable_base', [-0.3, 0.4, 0], Z),
                     {'type': 'P', 'from': 'cable_base', 'to': 'cable_rod',
                      'axis': [0.8, -0.2, 0.0]},
                     _r('cable_rod', 'platform', [0.5, 0.2, 0], Z)]}
    result = report(mechanism)
    limbs = {len(limb['joints']): limb for limb in result['constraint_method']['limbs']}
    assert limbs[5]['closed_subloops'] == 1 and limbs[5]['twist_rank'] == 2
    assert limbs[3]['closed_subloops'] == 0 and limbs[3]['twist_rank'] == 3
    # Planar: the R*-plus-R limb leaves two in-plane freedoms; the RPR limb constrains nothing
    # more in the plane.
    assert result['dof'] == 2 and result['platform_dof'] == 2
    assert result['constraint_method']['agrees_with_loop_closure']
