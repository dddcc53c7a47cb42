"""ζ, local freedoms (mechanisms.md, issue #14): only spins of S–…–S chains of two-joint bodies.

Every value is checked against reasoning that shares no code with the engine: finite motions
of four-bars solved from their circle intersections, and an independent rank count in body
twists (each joint: the child's twist minus the parent's lies in the joint's span) with the
spin lines written down by hand for each mechanism.
"""

import numpy as np
import pytest

from support.mechanisms import (
    GEOMETRIES,
    PHASES,
    axis_errors,
    four_bar,
    hexagon,
    hexapod,
    paper_report,
    report,
    revolute,
    rotation,
)
from support.package_files import ROOT
from support.spans import null_rows, rank
from vcable_ros.mechanism import load_mechanism

LIBRARY = ROOT / 'config' / 'mechanisms'
CRANK_ROCKER = (0.4, 0.1, 0.35, 0.2)     # ground, crank, coupler, rocker (m)
DOUBLE_ROCKER = (0.4, 0.3, 0.1, 0.35)    # Grashof with the coupler shortest
STEP = 1e-4                              # rad, finite motions of the crank angle


# -- independent kinematics -------------------------------------------------------------

def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _rotation_about(point, axis):
    u = _unit(axis)
    return np.r_[u, np.cross(point, u)]


def _joint_span(joint):
    """The joint's twists (ω; v at the origin), from the screw definitions."""
    point = np.asarray(joint.get('point', (0.0, 0.0, 0.0)), float)
    kind = joint['type']
    if kind == 'R':
        return np.array([_rotation_about(point, joint['axis'])])
    if kind == 'P':
        return np.array([np.r_[0.0, 0.0, 0.0, _unit(joint['axis'])]])
    if kind == 'U':
        return np.array([_rotation_about(point, a) for a in joint['axes']])
    assert kind == 'S'
    return np.array([_rotation_about(point, e) for e in np.eye(3)])


def _complement(rows):
    """Rows spanning the orthogonal complement of `rows` in R⁶."""
    if len(rows) == 0:
        return np.eye(6)
    return null_rows(rows)


def motion_space(mechanism):
    """(basis (6·bodies, k), body names): every assignment of body twists (ground still) that
    every joint allows; k is the instantaneous freedom (the engine's null-space dimension)."""
    bodies = sorted({b for j in mechanism['joints'] for b in (j['from'], j['to'])}
                    - {mechanism['ground']})
    column = {b: 6 * i for i, b in enumerate(bodies)}
    rows = []
    for joint in mechanism['joints']:
        across = _complement(_joint_span(joint))
        row = np.zeros((len(across), 6 * len(bodies)))
        for body, sign in ((joint['to'], 1.0), (joint['from'], -1.0)):
            if body in column:
                row[:, column[body]:column[body] + 6] += sign * across
        rows.append(row)
    return null_rows(np.vstack(rows)).T, bodies


def spin_dimension(basis, bodies, spin_lines):
    """The dimension of the motions in which every body is still except those named in
    `spin_lines` (body -> list of (centre, centre) lines), each turning about its lines,
    in the motion space `basis` over `bodies`."""
    rows = []
    for i, body in enumerate(bodies):
        allowed = np.array([_rotation_about(a, np.subtract(b, a))
                            for a, b in spin_lines.get(body, ())]).reshape(-1, 6)
        rows.append(_complement(allowed) @ basis[6 * i:6 * i + 6])
    # Body twists over an orthonormal basis are O(1): measured against 1, still bodies give 0.
    return basis.shape[1] - rank(np.vstack(rows), reference=1.0)


def check_against_independent_count(mechanism, spin_lines, dof=None, result=None):
    """The engine's M and ζ (its `result`, analysed here unless given) against the hand count
    (M = freedom − spins); both methods agree."""
    result = report(mechanism) if result is None else result
    basis, bodies = motion_space(mechanism)
    local = spin_dimension(basis, bodies, spin_lines)
    freedom = basis.shape[1]
    assert (result['dof'], result['local_dof'], result['gk_modified']) == (
        freedom - local, local, freedom - local)
    assert dof is None or result['dof'] == dof
    assert result['constraint_method']['agrees_with_loop_closure']
    return result


# -- four-bars at their toggle positions --------------------------------------------------

def toggle_angle(ground, crank, coupler, rocker, folded):
    """Crank angle at which crank and coupler are collinear: |AC| = crank ± coupler."""
    reach = crank - coupler if folded else crank + coupler
    return np.arccos((reach ** 2 + ground ** 2 - rocker ** 2) / (2 * reach * ground))


def toggle_branch(lengths, folded):
    """The circle-intersection branch on which C is collinear with A and B at the toggle."""
    angle = toggle_angle(*lengths, folded)
    reach = lengths[1] - lengths[2] if folded else lengths[1] + lengths[2]
    for branch in (1, -1):
        c = np.array(four_bar(*lengths, angle, branch)['joints'][2]['point'][:2])
        if np.linalg.norm(c - reach * np.array([np.cos(angle), np.sin(angle)])) < 1e-12:
            return branch
    raise AssertionError('no branch puts C on the crank line')


def link_angles(lengths, crank_angle, branch):
    """Absolute angles of crank A→B, coupler B→C and rocker D→C, from the circle intersection."""
    a, b, c, d = (np.array(j['point'][:2])
                  for j in four_bar(*lengths, crank_angle, branch)['joints'])
    return {name: np.arctan2(*(q - p)[::-1])
            for name, (p, q) in (('crank', (a, b)), ('coupler', (b, c)), ('rocker', (d, c)))}


def finite_rates(lengths, folded):
    """d(link angle)/d(crank angle) and the second difference, by central differences."""
    angle, branch = toggle_angle(*lengths, folded), toggle_branch(lengths, folded)
    here, up, down = (link_angles(lengths, angle + h, branch) for h in (0.0, STEP, -STEP))

    def turn(a, b):   # a − b, wrapped to (−π, π]
        return np.angle(np.exp(1j * (a - b)))
    return ({k: turn(up[k], down[k]) / (2 * STEP) for k in here},
            {k: (turn(up[k], here[k]) - turn(here[k], down[k])) / STEP ** 2 for k in here})


def toggle_four_bar(lengths, folded, platform):
    angle = toggle_angle(*lengths, folded)
    return {**four_bar(*lengths, angle, toggle_branch(lengths, folded)), 'platform': platform}


@pytest.mark.parametrize('lengths', [CRANK_ROCKER, DOUBLE_ROCKER],
                         ids=['crank_rocker', 'double_rocker'])
@pytest.mark.parametrize('folded', [False, True], ids=['extended', 'folded'])
@pytest.mark.parametrize('platform', ['crank', 'coupler', 'rocker'])
def test_a_four_bar_at_a_toggle_moves_with_each_link_as_platform(lengths, folded, platform):
    first, second = finite_rates(lengths, folded)
    # The finite motion: turning the crank moves the mechanism; the rocker is at the end of its
    # swing (rate 0 to first order, but it does move at second order), the others turn.
    assert abs(first['rocker']) < 1e-6 and abs(second['rocker']) > 0.1
    assert abs(first['coupler']) > 0.1 and first['crank'] == pytest.approx(1.0)
    moves = abs(first[platform]) > 1e-6
    mechanism = toggle_four_bar(lengths, folded, platform)
    result = check_against_independent_count(mechanism, {}, dof=1)
    assert result['platform_dof'] == int(moves)
    assert result['platform_still'] is (not moves) and result['singular'] is (not moves)
    if moves:
        # Crank about A; the coupler about C, which the still rocker holds.
        centre = mechanism['joints'][0 if platform == 'crank' else 2]['point']
        (axis,) = result['axes']
        point_error = axis_errors(mechanism, result)[1]
        assert np.allclose(axis['point'], centre, rtol=0, atol=point_error)
        assert result['motion'] == '1R'
    else:
        assert (result['motion'], result['axes'], result['platform_twists']) == ('none', [], [])
        assert any('platform instantaneously still' in w for w in result['warnings'])


def reaches_every_angle(ground, link, coupler, other):
    return all(four_bar(ground, link, coupler, other, angle) is not None
               for angle in np.linspace(0.0, 2 * np.pi, 721))


def test_the_linkages_are_a_crank_rocker_and_a_double_rocker():
    ground, crank, coupler, rocker = CRANK_ROCKER
    assert reaches_every_angle(*CRANK_ROCKER)
    assert not reaches_every_angle(ground, rocker, coupler, crank)      # seen from D
    ground, first, coupler, second = DOUBLE_ROCKER
    assert not reaches_every_angle(*DOUBLE_ROCKER)
    assert not reaches_every_angle(ground, second, coupler, first)


def test_the_library_toggle_is_the_extended_crank_rocker_toggle():
    assert load_mechanism(LIBRARY / 'four_bar_toggle.yaml').joints == load_mechanism(
        toggle_four_bar(CRANK_ROCKER, False, 'rocker')).joints


# -- spin chains ---------------------------------------------------------------------------

def sps_spin_lines(mechanism):
    """Legs of three joints (lower, slide, top): an S-P-S leg's two bodies turn about the line
    through its sphere centres."""
    joints, lines = mechanism['joints'], {}
    for lower, slide, top in zip(joints[0::3], joints[1::3], joints[2::3]):
        if lower['type'] == 'S' and top['type'] == 'S':
            lines[lower['to']] = lines[slide['to']] = [(lower['point'], top['point'])]
    return lines


def _hexapod(sps_legs, seed=3):
    rng = np.random.default_rng(seed)
    base = hexagon(0.3, 0.2) + rng.normal(0, 0.01, (6, 3))
    top = hexagon(0.15, 0.5, np.pi / 3) @ rotation(0.1, -0.2, 0.15).T + [0.02, -0.01, 0.4]
    ups, sps = hexapod(base, top, 'U')['joints'], hexapod(base, top, 'S')['joints']
    joints = []
    for leg in range(6):
        joints += (sps if leg in sps_legs else ups)[3 * leg:3 * leg + 3]
    return {'name': f'{len(sps_legs)} S-P-S legs', 'ground': 'ground', 'platform': 'platform',
            'joints': joints}


@pytest.mark.parametrize('sps_legs', [(), (2,), (0, 3, 5), tuple(range(6))])
def test_hexapod_legs_spin_only_when_both_ends_are_spherical(sps_legs):
    mechanism = _hexapod(sps_legs)
    result = check_against_independent_count(mechanism, sps_spin_lines(mechanism), 6)
    assert result['local_dof'] == len(sps_legs) and result['platform_dof'] == 6


@pytest.mark.parametrize('lower, local', [('S', 1), ('U', 0)])
def test_one_leg_s_p_s_spins_and_u_p_s_does_not(lower, local):
    # The U holds the lower body's spin about the leg; the S-P-S leg turns about it freely.
    mechanism = hexapod(np.array([[0.1, 0.0, 0.0]]), np.array([[0.0, 0.05, 0.3]]), lower)
    assert bool(sps_spin_lines(mechanism)) is (lower == 'S')
    result = check_against_independent_count(mechanism, sps_spin_lines(mechanism), 6)
    assert result['local_dof'] == local


def _s(parent, child, point):
    return {'type': 'S', 'from': parent, 'to': child, 'point': list(point)}


HUB_A, HUB_B = (0.1, 0.02, 0.05), (-0.06, 0.09, -0.03)
ROCKER_A, ROCKER_B = (0.42, 0.1, 0.2), (-0.3, 0.35, 0.1)


def hub_with_two_rods():
    """A hub (three joints: R to the ground, S to each rod) drives two R–S–S–R rockers; the
    S–S rods are binary links, rocker_a is the platform."""
    return {'name': 'hub', 'ground': 'ground', 'platform': 'rocker_a', 'joints': [
        revolute('ground', 'hub', (0, 0, 0), (0, 0, 1)),
        _s('hub', 'rod_a', HUB_A), _s('rod_a', 'rocker_a', ROCKER_A),
        revolute('rocker_a', 'ground', (0.4, -0.1, 0.0), (0.3, 1.0, 0.2)),
        _s('hub', 'rod_b', HUB_B), _s('rod_b', 'rocker_b', ROCKER_B),
        revolute('rocker_b', 'ground', (-0.35, 0.2, -0.1), (1.0, -0.2, 0.4))]}


def _rocker_angle_after_hub_turn(turn, sphere, pivot, axis, hub_sphere):
    """Finite motion: the rocker angle keeping the rod length when the hub turns by `turn`."""
    u, length = _unit(axis), np.linalg.norm(np.subtract(sphere, hub_sphere))
    c, s = np.cos(turn), np.sin(turn)
    moved_hub = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ hub_sphere
    arm = np.subtract(sphere, pivot)

    def gap(psi):   # Rodrigues' rotation of the rocker's sphere centre
        p = pivot + arm * np.cos(psi) + np.cross(u, arm) * np.sin(psi) \
            + u * (u @ arm) * (1 - np.cos(psi))
        return np.linalg.norm(p - moved_hub) - length

    psi = 0.0
    for _ in range(30):
        psi -= gap(psi) / ((gap(psi + 1e-7) - gap(psi - 1e-7)) / 2e-7)
    assert abs(gap(psi)) < 1e-13
    return psi


def test_s_s_rods_hung_from_a_three_joint_hub_spin_and_the_hub_drives_both_rockers():
    mechanism = hub_with_two_rods()
    for rocker, (sphere, hub_sphere) in ((3, (ROCKER_A, HUB_A)), (6, (ROCKER_B, HUB_B))):
        joint = mechanism['joints'][rocker]
        rate = _rocker_angle_after_hub_turn(STEP, sphere, joint['point'], joint['axis'],
                                            hub_sphere) / STEP
        assert abs(rate) > 1e-3     # the hub's turn moves the rocker: one real freedom
    lines = {'rod_a': [(HUB_A, ROCKER_A)], 'rod_b': [(HUB_B, ROCKER_B)]}
    result = check_against_independent_count(mechanism, lines, 1)
    # rod_b and rocker_b form one chain R–S–S–R; the rod's own S–S run still spins.
    assert result['local_dof'] == 2 and result['platform_dof'] == 1


def test_each_s_to_s_run_of_a_chain_spins_about_its_own_line():
    # ground –S– b1 –S– b2 –S– platform, with a platform on an R: the middle sphere swings
    # about the end-to-end line and each body spins about its own, three freedoms.
    c1, c2, c3 = (0, 0, 0), (0.2, 0.1, 0.05), (0.35, -0.05, 0.1)
    mechanism = {'name': 'S-S-S', 'ground': 'ground', 'platform': 'platform', 'joints': [
        _s('ground', 'b1', c1), _s('b1', 'b2', c2), _s('b2', 'platform', c3),
        revolute('platform', 'ground', (0.5, 0.2, 0.0), (0, 0, 1))]}
    lines = {'b1': [(c1, c2), (c1, c3)], 'b2': [(c2, c3), (c1, c3)]}
    result = check_against_independent_count(mechanism, lines, 1)
    assert result['local_dof'] == 3


def test_a_rod_between_coincident_spheres_turns_every_way_about_the_point():
    mechanism = {'name': 'ball', 'ground': 'ground', 'platform': 'platform', 'joints': [
        _s('ground', 'rod', (0.1, 0.2, 0.3)), _s('rod', 'platform', (0.1, 0.2, 0.3))]}
    point = np.array([0.1, 0.2, 0.3])
    lines = {'rod': [(point, point + e) for e in np.eye(3)]}
    result = check_against_independent_count(mechanism, lines, 3)
    assert result['local_dof'] == 3 and result['motion'] == '3R'


def test_a_pendulum_is_mobility_not_a_local_freedom():
    # A body on one R joint is no S–S spin: it counts in M even with the platform still.
    mechanism = toggle_four_bar(CRANK_ROCKER, False, 'coupler')
    mechanism['joints'].append(revolute('ground', 'pendulum', (0.2, -0.3, 0), (0, 0, 1)))
    result = check_against_independent_count(mechanism, {}, 2)
    assert result['platform_dof'] == 1


# -- unchanged: the library and the paper's mechanisms --------------------------------------

def _as_dict(mechanism):
    joints = []
    for joint in mechanism.joints:
        entry = {'type': joint.type, 'from': joint.parent, 'to': joint.child}
        if joint.point is not None:
            entry['point'] = joint.point
        if joint.type == 'U':
            entry['axes'] = joint.axes
        elif joint.axes:
            entry['axis'] = joint.axes[0]
        joints.append(entry)
    return {'name': mechanism.name, 'ground': mechanism.ground, 'platform': mechanism.platform,
            'joints': joints}


@pytest.mark.parametrize('path', sorted(LIBRARY.glob('*.yaml')), ids=lambda p: p.stem)
def test_library_counts_match_the_independent_count(path):
    # Only 6-SPS has S-S chains; every other file's ζ is 0 (test_mechanism_files states them).
    mechanism = _as_dict(load_mechanism(path))
    check_against_independent_count(mechanism, sps_spin_lines(mechanism) if path.stem == '6sps'
                                    else {})


@pytest.mark.parametrize('builder', ['prrp', 'hybrid', 'r_star'])
@pytest.mark.parametrize('geometry', GEOMETRIES, ids=['paper_text', 'paper_eq20', 'other'])
def test_the_papers_mechanisms_keep_one_dof_and_no_local_freedom(builder, geometry):
    for alpha in PHASES:
        mechanism, result = paper_report(builder, geometry, alpha)
        check_against_independent_count(mechanism, {}, 1, result)
        assert result['platform_dof'] == 1 and not result['platform_still'], alpha
