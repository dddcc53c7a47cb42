"""Screw core: reciprocal product, reciprocal systems, joint twists, and the paper's
Eqs. (3)–(7)."""

import numpy as np
import pytest

from support.rounding import roundings
from support.spans import condition, same_span, svd_angle
from vcable_ros import screws

X, Y, Z = np.eye(3)


def test_reciprocal_product_is_the_virtual_power_of_a_wrench_on_a_twist():
    rng = np.random.default_rng(1)
    for _ in range(20):
        point, direction, force = rng.normal(size=(3, 3))
        twist = screws.revolute(point, direction)[0]
        omega, v_origin = twist[:3], twist[3:]
        wrench = np.concatenate((force, np.cross(point + rng.normal(), force)))
        # Power = f · v_O + m_O · ω, with v_O the velocity of the point at the origin.
        assert screws.reciprocal_product(twist, wrench) == pytest.approx(
            force @ v_origin + wrench[3:] @ omega)
        assert screws.reciprocal_product(twist, wrench) == pytest.approx(
            screws.reciprocal_product(wrench, twist))


def test_a_force_through_a_revolute_axis_does_no_work_and_a_skew_one_does():
    axis = screws.revolute([0, 0, 0], Z)[0]
    skew = screws.revolute([0.3, 0, 0], Y)[0]             # passes the z axis at distance 0.3
    through = screws.revolute([0, 0, 0.5], X)[0]          # meets the z axis at z = 0.5
    assert screws.reciprocal_product(axis, through) == pytest.approx(0)
    # Two lines at distance 0.3 and angle 90°: moment −d sin θ.
    assert abs(screws.reciprocal_product(axis, skew)) == pytest.approx(0.3)


@pytest.mark.parametrize('kind, freedoms', screws.JOINT_FREEDOMS.items())
def test_joint_twists_have_the_joint_freedoms_and_their_pitch(kind, freedoms):
    point, axes = np.array([0.1, -0.2, 0.3]), (np.array([1.0, 2.0, 2.0]), np.array([0, 1.0, -1.0]))
    twists = screws.joint_twists(kind, point, axes[:2 if kind == 'U' else 1], 0.004)
    assert twists.shape == (freedoms, 6)
    assert np.linalg.matrix_rank(twists) == freedoms
    pitches = screws.pitch(twists)
    expected = {'R': [0], 'P': [np.inf], 'H': [0.004], 'C': [0, np.inf], 'U': [0, 0],
                'S': [0, 0, 0]}[kind]
    assert pitches == pytest.approx(expected)
    # Every rotation passes through the joint point: a force at the point is reciprocal.
    if kind in 'RUS':
        for force in np.eye(3):
            wrench = np.concatenate((force, np.cross(point, force)))
            assert screws.reciprocal_product(twists, wrench) == pytest.approx(0, abs=1e-15)


def test_reciprocal_system_of_random_screws():
    rng = np.random.default_rng(2)
    for k in range(7):
        given = rng.normal(size=(k, 6))
        length_scale, origin = 0.3, rng.normal(size=3)
        system = screws.reciprocal_system(given, length_scale=length_scale, origin=origin)
        assert system.rank == 6 - k
        # The basis is orthonormal in the dimensionless frame, within `moved` of the exact
        # reciprocal there (one SVD); the frame's map to physical units (x -> x T) stretches
        # angles by at most κ(T).
        scaled = screws.dimensionless(given, length_scale, origin)
        frame = screws.dimensional(np.eye(6), length_scale, origin)
        moved = svd_angle(scaled) * condition(frame) if k else 0.0
        # The exact products vanish: each computed one is off by the basis' turn times the
        # screws' lengths, plus its own six products and five sums.
        bound = ((moved + roundings(11, 1.0)) * np.linalg.norm(given, axis=1)[:, None]
                 * np.linalg.norm(system.basis, axis=1)[None])
        products = screws.reciprocal_product(given[:, None], system.basis[None])
        assert np.all(np.abs(products) <= bound)
        # The reciprocal of the reciprocal is the span of the original: the second
        # reciprocal (a null space, which keeps the first's angle) adds its own SVD's.
        if k:
            assert same_span(screws.reciprocal_system(system.basis).basis, given,
                             moved + svd_angle(system.basis))


def test_rank_decision_reports_the_singular_value_gap():
    # Three parallel axes through nearly collinear points: rank 3, barely.
    nearly = np.vstack((screws.revolute([0, 0, 0], Z), screws.revolute([0.5, 1e-7, 0], Z),
                        screws.revolute([1.0, 0, 0], Z)))
    system = screws.span(nearly)
    assert system.rank == 3   # kept, but with a tiny smallest singular value
    assert system.gap.smallest_kept < 1e-6
    assert screws.span(nearly, rtol=1e-5).rank == 2
    assert screws.span(nearly, rtol=1e-5).gap.largest_dropped < 1e-6


def test_a_matrix_of_round_off_has_rank_zero_against_its_reference():
    rank, gap = screws.rank_gap([3e-17, 1e-18], reference=1.0)
    assert rank == 0 and gap.smallest_kept is None and gap.largest_dropped == pytest.approx(3e-17)


def test_rigid_transform_keeps_reciprocity_and_pitch():
    rng = np.random.default_rng(3)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    translation = rng.normal(size=3)
    a, b = rng.normal(size=(2, 6))
    moved = screws.rigid_transform(np.vstack((a, b)), rotation, translation)
    assert screws.reciprocal_product(*moved) == pytest.approx(screws.reciprocal_product(a, b))
    assert screws.pitch(moved) == pytest.approx(screws.pitch(np.vstack((a, b))))


# -- the paper's cross-slide analysis in its own frame (Fig. 5: x along the R axes) ----------

Q22 = 0.17   # any non-zero common-normal distance
S11, S12 = np.array([0, 0, 0, 0, 1, 0.0]), np.array([1, 0, 0, 0, 0, 0.0])       # Eq. (3)
EQ4_LISTED = np.array([[0, 1, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],
                       [0, 0, 0, 0, 0, 1.0]])
# Eq. (4)'s text: forces along x, z and moments about y, z.
EQ4_TEXT = np.array([[1, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 0, 1, 0],
                     [0, 0, 0, 0, 0, 1.0]])
S21 = np.array([0, 0, 0, 0, 0, 1.0])                                               # Eq. (5)
S22_LISTED = np.array([1, 0, 0, Q22, 0, 0])
EQ6_LISTED = np.array([[0, 1, 0, -Q22, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 0, 1, 0, 0],
                       [0, 0, 0, 0, 1, 0.0]])
EQ7 = np.array([1, 0, 0, 0, Q22, 0])


def test_eq4_listed_screw_is_not_reciprocal_to_s11_but_the_text_basis_is():
    assert screws.reciprocal_product(S11, EQ4_LISTED[0]) == pytest.approx(1.0)
    chain_1 = np.vstack((S11, S12))
    assert np.allclose(screws.reciprocal_product(chain_1[:, None], EQ4_TEXT[None]), 0)
    assert same_span(screws.reciprocal_system(chain_1).basis, EQ4_TEXT, svd_angle(chain_1))


def test_eq5_s22_is_not_a_zero_pitch_screw():
    assert screws.pitch(S22_LISTED) == pytest.approx(Q22)   # s · s⁰ ≠ 0: not a revolute
    # A revolute about x through (0, 0, q22) is (1, 0, 0; 0, q22, 0), the form of Eq. (7).
    revolute = screws.revolute([0, 0, Q22], X)[0]
    assert revolute == pytest.approx(EQ7)
    assert screws.pitch(revolute) == pytest.approx(0)


def test_eq6_holds_only_two_screws_reciprocal_to_chain_2():
    chain_2 = np.vstack((S21, screws.revolute([0, 0, Q22], X)[0]))
    products = screws.reciprocal_product(chain_2[:, None], EQ6_LISTED[None])
    # $21^r and $24^r are reciprocal; the force along z works on P_z, the couple about x on R_x.
    assert np.allclose(products[:, [0, 3]], 0)
    assert not np.allclose(products[:, 1], 0) and not np.allclose(products[:, 2], 0)


def test_eq7_follows_from_the_corrected_constraints_and_not_from_the_listed_ones():
    chain_1 = np.vstack((S11, S12))
    chain_2 = np.vstack((S21, screws.revolute([0, 0, Q22], X)[0]))
    union = np.vstack([screws.reciprocal_system(c).basis for c in (chain_1, chain_2)])
    assert np.linalg.matrix_rank(union) == 5                      # "the rank r ... is 5"
    # Each block is an orthonormal basis within its SVD's angle θ of an exact one, so the
    # union is within √2 (θ₁ + θ₂) of an exact union (‖union‖ ≥ 1): relative perturbation.
    perturbation = np.sqrt(2) * (svd_angle(chain_1) + svd_angle(chain_2))
    assert same_span(screws.reciprocal_system(union).basis, EQ7,
                     svd_angle(union, 5, perturbation))
    # The printed Eqs. (4) and (6), taken literally, give a translation along x instead.
    listed = np.vstack((EQ4_LISTED, EQ6_LISTED))
    printed = screws.reciprocal_system(listed).basis
    assert same_span(printed, [0, 0, 0, 1, 0, 0], svd_angle(listed, 5))
