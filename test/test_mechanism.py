"""Mobility analysis: the paper's Cases 1 and 2 from geometry along a cycle, Eq. (7), the two
methods agreeing, frame independence, and new geometries of the classic families."""

import numpy as np
import pytest

from support.mechanisms import (
    GEOMETRIES,
    PHASES,
    Z,
    axis_errors,
    bennett,
    double_parallelogram,
    four_bar,
    hexagon,
    hexapod,
    paper_report,
    report,
    report_noise,
    report_round_off,
    revolute,
    rotation,
    sarrus,
    three_rps,
    transformed,
)
from support.rounding import EPS, roundings
from support.spans import condition, same_span
from vcable_ros import paper_mechanisms, screws
from vcable_ros.kinematics import Geometry, trammel

# -- helpers ----------------------------------------------------------------------------

SCALARS = ('dof', 'platform_dof', 'local_dof', 'common_constraints', 'order',
           'redundant_constraints', 'loops', 'bodies', 'joints', 'joint_freedoms', 'gk_classic',
           'gk_modified', 'motion', 'singular', 'loop_closure_rank')


def random_rigid_motion(rng):
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(rotation) < 0:
        rotation[:, 0] *= -1
    return rotation, rng.normal(scale=2.0, size=3)


def check_axis_through_instantaneous_centre(mechanism, result, geometry, alpha):
    centre = trammel(geometry, alpha).centre
    (axis,) = result['axes']
    assert axis['kind'] == 'R'
    direction_error, point_error = axis_errors(mechanism, result)
    assert np.allclose(np.abs(axis['direction']), Z, rtol=0, atol=direction_error)
    assert np.allclose(axis['point'], [*centre, 0.0], rtol=0, atol=point_error)
    assert np.linalg.norm(np.subtract(axis['point'][:2], geometry.center)) == pytest.approx(
        geometry.m, rel=0, abs=np.sqrt(2) * point_error)
    # The twist itself: a revolute about the plane normal through the centre (Eq. 7's form).
    assert same_span(result['platform_twists'], screws.revolute([*centre, 0.0], Z),
                     report_noise(mechanism, result, result['platform_twists']))


# -- the paper's mechanisms ------------------------------------------------------------

@pytest.mark.parametrize('geometry', GEOMETRIES, ids=['paper_text', 'paper_eq20', 'other'])
def test_case_1_hybrid_has_the_paper_values_along_the_cycle(geometry):
    for alpha in PHASES:
        mechanism, result = paper_report('hybrid', geometry, alpha)
        # §4 Case 1: λ = 3, d = 3, n = 8, g = 10, Σf = 10, v = 0, ζ = 0, M = 1.
        assert (result['common_constraints'], result['order'], result['bodies'],
                result['joints'], result['joint_freedoms'], result['redundant_constraints'],
                result['local_dof'], result['dof']) == (3, 3, 8, 10, 10, 0, 0, 1), alpha
        assert result['gk_modified'] == 1 and result['gk_classic'] == -8
        assert result['motion'] == '1R' and not result['singular']
        check_axis_through_instantaneous_centre(mechanism, result, geometry, alpha)
        assert result['constraint_method']['constraint_rank'] == 5     # Eq. (13): five
        assert result['constraint_method']['agrees_with_loop_closure']


@pytest.mark.parametrize('geometry', GEOMETRIES, ids=['paper_text', 'paper_eq20', 'other'])
def test_case_2_r_star_has_the_paper_values_along_the_cycle(geometry):
    for alpha in PHASES:
        mechanism, result = paper_report('r_star', geometry, alpha)
        # §4 Case 2: λ = 3, n = 6, g = 7, Σf = 7, v = 0, ζ = 0, M = 1.
        assert (result['common_constraints'], result['bodies'], result['joints'],
                result['joint_freedoms'], result['redundant_constraints'], result['local_dof'],
                result['dof']) == (3, 6, 7, 7, 0, 0, 1), alpha
        assert result['gk_modified'] == 1 and result['gk_classic'] == -5
        check_axis_through_instantaneous_centre(mechanism, result, geometry, alpha)


def test_cases_1_and_2_give_the_platform_the_same_twist():
    for alpha in PHASES[::3]:
        (hybrid, case_1), (r_star, case_2) = (paper_report(builder, Geometry(), alpha)
                                              for builder in ('hybrid', 'r_star'))
        assert same_span(case_1['platform_twists'], case_2['platform_twists'],
                         report_noise(hybrid, case_1, case_1['platform_twists'])
                         + report_noise(r_star, case_2, case_2['platform_twists']))


def test_eq7_the_cross_slide_rotates_about_the_normal_through_the_instantaneous_centre():
    geometry = Geometry()
    for alpha in PHASES:
        mechanism, result = paper_report('prrp', geometry, alpha)
        assert (result['bodies'], result['joints'], result['joint_freedoms'], result['loops'],
                result['common_constraints'], result['dof']) == (4, 4, 4, 1, 3, 1)
        check_axis_through_instantaneous_centre(mechanism, result, geometry, alpha)
        # Both 2-chain constraint systems together have rank 5, leaving one twist (§3).
        assert result['constraint_method']['constraint_rank'] == 5
        assert result['constraint_method']['agrees_with_loop_closure']


def test_the_axis_is_on_the_ellipse_normal_line_of_the_platform_velocity():
    # Independent of screws: the platform point P moves perpendicular to (P − centre).
    geometry = Geometry()
    for alpha in PHASES:
        mechanism, result = paper_report('hybrid', geometry, alpha)
        point = np.array(result['axes'][0]['point'][:2])
        slide = trammel(geometry, alpha)
        a, b = geometry.semi_axes
        velocity = np.array([-a * np.sin(alpha), -b * np.cos(alpha)])    # dP/dα
        # The point's error moves the product by |velocity| times it (two components),
        # the product's own three roundings by 3 eps of its terms.
        error = (np.sqrt(2) * axis_errors(mechanism, result)[1] * np.linalg.norm(velocity)
                 + roundings(3, np.abs(velocity) @ np.abs(slide.platform - point)))
        assert abs(velocity @ (slide.platform - point)) <= error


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
            method = result['constraint_method']
            assert same_span(result['platform_twists'], method['platform_twists'],
                             report_noise(mechanism, result, result['platform_twists'])
                             + report_noise(mechanism, result, method['platform_twists']))


def test_the_report_is_frame_independent():
    rng = np.random.default_rng(11)
    mechanisms = [paper_mechanisms.hybrid(alpha=1.1)] + [m for m, _ in classic_family_samples(rng)]
    for mechanism in mechanisms:
        rotation_matrix, translation = random_rigid_motion(rng)
        moved_mechanism = transformed(mechanism, rotation_matrix, translation)
        here, there = report(mechanism), report(moved_mechanism)
        assert {k: here[k] for k in SCALARS} == {k: there[k] for k in SCALARS}, mechanism['name']
        # The exact singular values are frame-free: each analysis' round-off moves them.
        apart = report_round_off(here) + report_round_off(there)
        for key in ('smallest_kept', 'largest_dropped'):
            values = here['singular_values'][key], there['singular_values'][key]
            if None in values:
                assert values[0] == values[1]
            else:
                assert abs(values[0] - values[1]) <= apart
        # Moving the rows (x -> x M) stretches their turn by κ(M), its rounding a few eps.
        motion = condition(screws.rigid_transform(np.eye(6), rotation_matrix, translation))
        for key in ('platform_twists', 'constraint_wrenches'):
            moved = screws.rigid_transform(np.reshape(here[key], (-1, 6)), rotation_matrix,
                                           translation)
            assert same_span(moved, there[key],
                             (report_noise(mechanism, here, here[key]) + 4 * EPS) * motion
                             + report_noise(moved_mechanism, there, there[key]))


def test_constraint_wrenches_are_reciprocal_to_the_platform_twists():
    rng = np.random.default_rng(5)
    for mechanism, _ in classic_family_samples(rng):
        result = report(mechanism)
        twists, wrenches = (np.array(result['platform_twists']),
                            np.array(result['constraint_wrenches']))
        assert len(twists) + len(wrenches) == 6
        if len(twists) and len(wrenches):
            # Exact spaces are reciprocal; rows turned out of them by θ_t and θ_w give
            # products within |t||w|(θ_t + θ_w + θ_t θ_w), plus the product's 11 roundings.
            turns = [report_noise(mechanism, result, rows) for rows in (twists, wrenches)]
            bound = ((sum(turns) + np.prod(turns) + roundings(11, 1.0))
                     * np.linalg.norm(twists, axis=1)[:, None]
                     * np.linalg.norm(wrenches, axis=1)[None])
            products = screws.reciprocal_product(twists[:, None], wrenches[None])
            assert np.all(np.abs(products) <= bound)


def test_a_closed_sub_loop_inside_a_limb_is_reduced_to_its_equivalent_twists():
    # The cross-slide drives a rod; the platform hangs on the rod by an R and on one RPR cable.
    # Limb 1 holds the PRRP loop: its equivalent twist system is R* plus the extra R.
    cross_slide = paper_mechanisms.prrp(alpha=0.9)['joints']
    for joint in cross_slide:
        joint['from'], joint['to'] = (
            'rod' if body == 'platform' else body for body in (joint['from'], joint['to']))
    mechanism = {'name': 'limb with a sub-loop', 'ground': 'ground', 'platform': 'platform',
                 'joints': cross_slide + [
                     revolute('rod', 'platform', [0.4, 0.1, 0], Z),
                     revolute('ground', 'cable_base', [-0.3, 0.4, 0], Z),
                     {'type': 'P', 'from': 'cable_base', 'to': 'cable_rod',
                      'axis': [0.8, -0.2, 0.0]},
                     revolute('cable_rod', 'platform', [0.5, 0.2, 0], Z)]}
    result = report(mechanism)
    limbs = {len(limb['joints']): limb for limb in result['constraint_method']['limbs']}
    assert limbs[5]['closed_subloops'] == 1 and limbs[5]['twist_rank'] == 2
    assert limbs[3]['closed_subloops'] == 0 and limbs[3]['twist_rank'] == 3
    # Planar: the R*-plus-R limb leaves two in-plane freedoms; the RPR limb constrains nothing
    # more in the plane.
    assert result['dof'] == 2 and result['platform_dof'] == 2
    assert result['constraint_method']['agrees_with_loop_closure']
