"""vcable_ros.curve: whether a setpoint (l, l̇, l̈) is a motion along the cable-space curve,
with the tolerances its module doc derives from the length tolerance."""

import zlib

import numpy as np
import pytest

from support.cable_geometries import GEOMETRIES
from vcable_ros.curve import LENGTH_TOLERANCE, curve_fit, curve_residual, on_curve
from vcable_ros.kinematics import CableModel

EPS = LENGTH_TOLERANCE


def motions(name, n=4000):
    """Random motions along the curve of geometry `name`: (model, α, α̇, α̈, l, l̇, l̈)."""
    model = CableModel(GEOMETRIES[name])
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    alpha = rng.uniform(-20.0, 20.0, n)
    alpha_dot, alpha_ddot = rng.uniform(-3.0, 3.0, n), rng.uniform(-5.0, 5.0, n)
    return (model, alpha, alpha_dot, alpha_ddot, *model.batch(alpha, alpha_dot, alpha_ddot))


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def across(model, alpha):
    """The unit normal to the curve at α (perpendicular to l′)."""
    tangent = model.batch(alpha, 1.0, 0.0)[1]
    return unit(np.stack((-tangent[..., 1], tangent[..., 0]), -1))


@pytest.mark.parametrize('name', GEOMETRIES)
def test_motions_along_the_curve_are_on_it(name):
    model, alpha, alpha_dot, alpha_ddot, lengths, speeds, accels = motions(name)
    fit = curve_fit(model, lengths, speeds, accels)
    assert fit.on_curve.all(), fit.ratio.max()
    # The fitted motion reproduces the point (the rod model's mirror-symmetric geometries
    # give ±α, with α̇ of the other sign: the same point).
    again = model.batch(fit.alpha, fit.alpha_dot, fit.alpha_ddot)
    for got, want in zip(again, (lengths, speeds, accels)):
        assert np.abs(got - want).max() < 1e-8
    if GEOMETRIES[name].orientation == 'tangent':
        # One branch through each pose: the phase and its rates are the generating ones,
        # within the phase error the length tolerance allows (ε/|l′|) and the errors it
        # makes of the least-squares rates (the tolerances over |l′|).
        slope = np.linalg.norm(model.batch(alpha, 1.0, 0.0)[1], axis=-1)
        assert np.all(np.abs(np.angle(np.exp(1j * (fit.alpha - alpha)))) * slope <= EPS)
        assert np.all(np.abs(fit.alpha_dot - alpha_dot) * slope <= fit.tolerance_v)
        assert np.all(np.abs(fit.alpha_ddot - alpha_ddot) * slope <= fit.tolerance_a)


@pytest.mark.parametrize('name', GEOMETRIES)
def test_the_tolerances_are_the_bound_of_a_phase_error(name):
    """The derivation's case: a point within ε of the pose l(α*) along the curve, carrying
    the exact motion at α*.  It passes, and the speed and acceleration residuals reach a
    good part of their tolerances: the bounds are neither too tight nor far too loose."""
    model, alpha, _, _, lengths, speeds, accels = motions(name)
    tangent = unit(model.batch(alpha, 1.0, 0.0)[1])
    share = np.random.default_rng(7).uniform(-0.9, 0.9, len(alpha))
    fit = curve_fit(model, lengths + (share * EPS)[:, None] * tangent, speeds, accels)
    assert fit.on_curve.all(), fit.ratio.max()
    assert (fit.residual_v / fit.tolerance_v).max() > 0.5
    assert (fit.residual_a / fit.tolerance_a).max() > 0.3


@pytest.mark.parametrize('name', GEOMETRIES)
def test_off_the_curve_and_speeds_across_it_fail(name):
    model, alpha, _, _, lengths, speeds, accels = motions(name, 1000)
    normal = across(model, alpha)
    fit = curve_fit(model, lengths + 1e-6 * normal, speeds, accels)
    assert not fit.on_curve.any()
    # The distance to the curve is the offset, to the curvature's 1e-12 (one branch can
    # pass closer: the global search would find it, so it never exceeds the offset).
    assert np.all(fit.residual_l <= 1e-6 + 1e-15) and np.all(fit.residual_l > 0.99e-6)
    tangent = GEOMETRIES[name].orientation == 'tangent'
    fit = curve_fit(model, lengths, speeds + 1e-6 * normal, accels)
    assert np.all(fit.residual_l <= EPS)
    # Near a cusp of the rod model (|l′| → 0) the tolerances grow as 1/|l′|: a few pass.
    assert (~fit.on_curve).mean() == 1.0 if tangent else (~fit.on_curve).mean() > 0.95
    assert np.abs(fit.residual_v[~fit.on_curve] - 1e-6).max() < 1e-12
    # 1e-3 m/s² across l′ (0.1 % of the default accel_max): beyond the tolerance even where
    # it is widest (|l′| 0.07 of offset-tangent at |α̇| 3: 4e-4).
    fit = curve_fit(model, lengths, speeds, accels + 1e-3 * normal)
    assert (~fit.on_curve).mean() == 1.0 if tangent else (~fit.on_curve).mean() > 0.95


@pytest.mark.parametrize('name', GEOMETRIES)
def test_far_points_get_their_true_distance(name):
    """Points mm to cm off the curve: their residual is the global search's distance."""
    model, _, _, _, lengths, speeds, accels = motions(name, 300)
    rng = np.random.default_rng(11)
    far = lengths + unit(rng.normal(size=lengths.shape)) * rng.uniform(1e-3, 3e-2, (300, 1))
    fit = curve_fit(model, far, speeds, accels)
    _, distance = model.phase_from_lengths(far)
    assert np.abs(fit.residual_l - distance).max() < 1e-12
    assert not fit.on_curve.any()


def test_a_point_gives_the_same_bits_in_any_batch():
    """The validator's report is the same for any window: a point's fit does not depend on
    the batch it comes in (nor on the points off the curve beside it)."""
    model, alpha, _, _, lengths, speeds, accels = motions('paper_text-tangent', 600)
    lengths[::50] += 1e-5 * across(model, alpha[::50])
    whole = curve_fit(model, lengths, speeds, accels)
    cuts = [0, 1, 3, 10, 77, 300, 600]
    parts = [curve_fit(model, *(x[a:b] for x in (lengths, speeds, accels)))
             for a, b in zip(cuts, cuts[1:])]
    for k, field in enumerate(whole):
        assert np.array_equal(np.concatenate([p[k] for p in parts]), field), whole._fields[k]


def test_one_point_and_a_start():
    model, alpha, _, _, lengths, speeds, accels = motions('paper_eq20-tangent', 50)
    fit = curve_fit(model, lengths, speeds, accels)
    moved = lengths[7] + 1e-6 * across(model, alpha[7])
    for k in range(50):
        assert on_curve(model, lengths[k], speeds[k], accels[k]) is True
        one = curve_fit(model, lengths[k], speeds[k], accels[k], start=alpha[k] + 1e-3)
        assert isinstance(one.residual_l, float)
        assert abs(one.alpha - fit.alpha[k]) < 1e-12 and one.residual_l <= EPS
    assert on_curve(model, moved, speeds[7], accels[7]) is False
    assert on_curve(model, moved, speeds[7], accels[7], start=alpha[7]) is False
    assert abs(curve_fit(model, moved, speeds[7], accels[7]).residual_l - 1e-6) < 1e-12
    residual = curve_residual(model, lengths, speeds, accels)
    assert residual._fields == ('alpha', 'alpha_dot', 'alpha_ddot', 'residual_l',
                                'residual_v', 'residual_a')
    assert all(np.array_equal(a, b) for a, b in zip(residual, fit))


@pytest.mark.parametrize('shapes', [((3,), (3,), (3,)), ((4, 2), (3, 2), (4, 2)),
                                    ((2, 2, 2), (2, 2, 2), (2, 2, 2))])
def test_bad_shapes_are_a_clear_error(shapes):
    model = CableModel(GEOMETRIES['paper_text-tangent'])
    with pytest.raises(ValueError, match=r'shape \(N, 2\) or \(2,\)'):
        curve_fit(model, *(np.ones(s) for s in shapes))
