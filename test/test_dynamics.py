"""The dynamics and tension core (issue 13) against an independent Lagrangian, the
constraint the tensions must satisfy, an independent segment projection, model.md's
check values and the feasible fractions of the design note."""

import math
from decimal import Decimal

import numpy as np
import pytest

from support import reference_model as ref
from support.finite_differences import central, stencil_rounding
from support.rounding import cable_length, roundings
from vcable_ros.dynamics import Dynamics, DynamicsError, TensionModel, same_sense_fraction
from vcable_ros.kinematics import ORIENTATIONS, PRESETS, CableModel, Geometry

RATE = 2.0 * math.pi / 20.0
CASES = [(p, o) for p in PRESETS for o in ORIENTATIONS]


def tension_model(preset='paper_text', orientation='tangent', **dynamics):
    return TensionModel(Geometry.from_preset(preset, orientation=orientation),
                        Dynamics(**dynamics))


# -- the equation of motion ----------------------------------------------------------

def lagrangian(alpha, alpha_dot, mass, inertia, gravity, orientation):
    """L = T − V from positions only: the platform velocity and spin are finite
    differences of the reference model's p(α) and γ(α) along the path (ref.pose shares
    no code with vcable_ros), T = ½ mass |ṗ|² + ½ inertia γ̇², V = −mass g·p."""
    alpha, alpha_dot = np.broadcast_arrays(np.asarray(alpha, float), np.asarray(alpha_dot, float))
    h = 1e-2

    def p(x):
        return ref.pose(x, orientation=orientation)[0]

    def gamma_step(x):
        # γ(x) − γ(α), wrapped: continuous along the stencil around α.
        step = (ref.pose(x, orientation=orientation)[3]
                - ref.pose(alpha, orientation=orientation)[3])
        return np.angle(np.exp(1j * step))

    dp, _ = central(p, alpha, h)
    dgamma, _ = central(gamma_step, alpha, h)
    v = dp * alpha_dot[..., None]
    w = dgamma * alpha_dot
    T = 0.5 * mass * np.sum(v * v, -1) + 0.5 * inertia * w * w
    V = -mass * (p(alpha) @ np.asarray(gravity, float))
    return T - V


@pytest.mark.parametrize('orientation', ORIENTATIONS)
def test_equation_of_motion_is_euler_lagrange(orientation):
    """Q_req = d/dt ∂L/∂α̇ − ∂L/∂α along α(t) = α0 + ω t + ½ β t², every derivative a
    finite difference of L."""
    mass, inertia, gravity = 1.7, 0.05, (2.0, -9.81)
    model = tension_model(orientation=orientation, mass=mass, inertia=inertia, gravity=gravity)
    alpha0, omega, beta = 0.3, 0.9, -0.4
    t = np.linspace(0.0, 6.0, 61)

    def state(time):
        return alpha0 + omega * time + 0.5 * beta * time**2, omega + beta * time

    def dL_dalphadot(time):
        a, ad = state(time)
        return central(lambda x: lagrangian(a, x, mass, inertia, gravity, orientation),
                       ad, 0.25, width=5)[0]

    a, ad = state(t)
    d_dt, _ = central(dL_dalphadot, t, 1e-2)
    dL_dalpha, _ = central(lambda x: lagrangian(x, ad, mass, inertia, gravity, orientation),
                           a, 1e-2)
    expected = d_dt - dL_dalpha
    Q = model.batch(a, ad, beta).Q
    scale = np.max(np.abs(expected))
    assert scale > 1.0
    # Truncation bounds this, not rounding (≈ 10⁻¹⁰ of the scale through the nested
    # stencils, measured 2·10⁻¹³): the 5-point stencil in α̇ is exact (L is quadratic in α̇),
    # but the 13-point one in t sees γ's poles at |Im α| = atanh(b/a) ≈ 0.55, so
    # |Im t| ≥ 0.55 / max|ω + βt| ≈ 0.17, and Cauchy's estimate bounds its error by
    # (6!)²/13! · 13!/ρ¹³ · h¹² ≈ 5·10⁵ (h/ρ)¹²/ρ ≈ 6·10⁻⁹ of its input's size there.
    np.testing.assert_allclose(Q, expected, rtol=0, atol=1e-7 * scale)


def test_sample_and_batch_are_one_implementation():
    model = tension_model(mass=2.0, inertia=0.1, gravity=(0.5, -9.81), tension_min=2.0,
                          tension_max=40.0)
    alpha = np.linspace(0.0, 2 * np.pi, 257)
    alpha_dot = 0.3 + np.sin(alpha)
    alpha_ddot = np.cos(3 * alpha)
    batch = model.batch(alpha, alpha_dot, alpha_ddot)
    for k in range(0, alpha.size, 16):
        one = model.sample(float(alpha[k]), float(alpha_dot[k]), float(alpha_ddot[k]))
        for name, value in one._asdict().items():
            assert isinstance(value, (float, bool)), name
            np.testing.assert_allclose(value, getattr(batch, name)[k], rtol=1e-13, atol=1e-13,
                                       err_msg=name)


def test_J_is_the_derivative_of_the_lengths():
    """J_i = ∂l_i/∂α, a finite difference of the reference model's lengths."""
    for preset, orientation in CASES:
        alpha = np.linspace(0.0, 2 * np.pi, 97)
        points = ref.PRESET_POINTS[preset]
        dl, _ = central(lambda x: ref.cables(x, 0.0, 0.0, orientation=orientation,
                                             **points)[0], alpha, 1e-3)
        out = tension_model(preset, orientation).batch(alpha, 0.0, 0.0)
        # Truncation at h = 1e-3 is (1e-3/0.01)¹² of its 2·10⁻⁴ at 0.01 (test_kinematics),
        # nothing; rounding: the reference's lengths are ≤ cable_length off, the stencil
        # amplifies it; J itself (ρ·L̇ at α̇ = 1) is ≤ 10 roundings of terms ≤ the same size.
        error, magnitude = cable_length(Geometry.from_preset(preset, orientation=orientation))
        bound = stencil_rounding(1, error, magnitude, 1e-3, range(-6, 7)) + roundings(
            10, magnitude)
        np.testing.assert_allclose(np.stack((out.J1, out.J2), -1), dl, rtol=0, atol=bound)


# -- the tensions --------------------------------------------------------------------

def nearest_on_segment(J, F, lo, hi):
    """Independent of the code: the feasible set is the segment where the line J·τ = F
    crosses the box; its ends are where the line meets the box edges (τ_k = lo or hi).
    The nearest point to the mid tensions is the segment projection.  None if empty."""
    c = np.full(2, 0.5 * (lo + hi))
    ends = []
    for k in (0, 1):
        other = 1 - k
        if J[other] == 0:
            continue
        for value in (lo, hi):
            tau = np.empty(2)
            tau[k] = value
            tau[other] = (F - J[k] * value) / J[other]
            # Three roundings of the quotient's terms, and one of F's own four (its sum).
            slack = roundings(4, abs(F) + abs(J[k]) * value) / abs(J[other])
            if lo - slack <= tau[other] <= hi + slack:
                ends.append(tau)
    if not ends:
        return None
    ends = np.array(ends)
    direction = np.array([-J[1], J[0]])
    along = ends @ direction
    p, q = ends[np.argmin(along)], ends[np.argmax(along)]
    span = q - p
    s = 0.0 if not span.any() else np.clip((c - p) @ span / (span @ span), 0.0, 1.0)
    return p + s * span


@pytest.mark.parametrize('preset,orientation', CASES)
def test_tensions_satisfy_the_constraint_and_the_box(preset, orientation):
    rng = np.random.default_rng(13)
    n = 4000
    alpha = rng.uniform(0, 2 * np.pi, n)
    alpha_dot = rng.uniform(-3.0, 3.0, n)
    alpha_ddot = rng.uniform(-5.0, 5.0, n)
    lo, hi = 1.0, 30.0
    out = tension_model(preset, orientation, mass=1.3, inertia=0.04, gravity=(1.0, -9.81),
                        tension_min=lo, tension_max=hi).batch(alpha, alpha_dot, alpha_ddot)
    ok = out.feasible
    assert 0.2 < ok.mean() < 0.95            # both kinds of sample are exercised
    J = np.stack((out.J1, out.J2), -1)
    tau = np.stack((out.tension1, out.tension2), -1)
    scale = hi * np.abs(J).sum(-1)
    # r = F − mid ΣJ, the solve's δ and τ = mid + δ, and this sum: ≤ 12 roundings each of
    # terms ≤ |F| + hi Σ|J| ≤ 2 hi Σ|J| where feasible.
    residual = np.abs(np.sum(tau * J, -1) - out.F)
    assert np.all(residual[ok] <= roundings(24, scale[ok]))
    # A clipped cable sits on the box to a rounding of hi; the other, δ_B = (r − J_A δ_A)/J_B,
    # is off by ≤ 6 roundings of the numerator over |J_B| (the smaller |J|).
    numerator = np.abs(out.F) + scale
    box = roundings(2, hi) + roundings(6, numerator) / np.min(np.abs(J), -1)
    assert np.all(tau[ok] >= lo - box[ok, None]) and np.all(tau[ok] <= hi + box[ok, None])
    assert np.all(np.isnan(tau[~ok]))
    # Interval and margin, from their definition: the same operations, so the same numbers
    # (fl(a − b) = −fl(b − a) exactly).
    np.testing.assert_array_equal(out.F_min, np.sum(np.minimum(lo * J, hi * J), -1))
    np.testing.assert_array_equal(out.F_max, np.sum(np.maximum(lo * J, hi * J), -1))
    outside = np.maximum(out.F_min - out.F, out.F - out.F_max)
    np.testing.assert_array_equal(out.margin[~ok], -outside[~ok])
    assert np.all(out.margin[ok] >= 0)
    # The nearest feasible pair to the mid tensions, against the segment projection: both
    # solves divide by the smaller |J|, each off by `box` in τ (the projection, 8 roundings
    # of the segment's size, besides).  A margin below −12 roundings of its terms is beyond
    # what the reference's slack (its ends' rounding) can accept.
    expected = [nearest_on_segment(J[k], out.F[k], lo, hi) for k in range(n)]
    found = np.array([e is not None for e in expected])
    assert np.all(found[ok])
    assert not np.any(found[~ok & (out.margin < -roundings(12, numerator))])
    nearest = np.array([e for e, k in zip(expected, ok) if k])
    assert np.all(np.abs(tau[ok] - nearest) <= (2 * box[ok] + roundings(8, hi))[:, None])


def test_tensions_at_a_drive_singularity():
    """Where J_2 = 0 (found by bisection), cable 2 has no authority: it stays at the mid
    tension and cable 1 carries F alone, to rounding."""
    model = tension_model(gravity=(3.0, -9.81), tension_min=2.0, tension_max=60.0)
    alpha = np.linspace(0.0, 2 * np.pi, 4001)
    J2 = model.batch(alpha, 0.0, 0.0).J2
    k = np.flatnonzero(np.sign(J2[:-1]) != np.sign(J2[1:]))
    assert k.size >= 2
    for lo, hi in zip(alpha[k], alpha[k + 1]):
        for _ in range(60):
            middle = 0.5 * (lo + hi)
            if np.sign(model.sample(middle, 0.0, 0.0).J2) == np.sign(
                    model.sample(lo, 0.0, 0.0).J2):
                lo = middle
            else:
                hi = middle
        out = model.sample(lo, 0.3, 0.0)
        # Bisected to adjacent phases: J_2 is within a phase ulp times its slope, and its
        # own rounding (≤ 10 of terms ≤ the lengths' size), of zero.
        _, _, slope = model.cables.batch(lo, 1.0, 0.0)
        error, magnitude = cable_length(model.cables.geometry)
        assert abs(out.J2) <= 2 * np.spacing(lo) * abs(slope[1]) + roundings(10, magnitude)
        if out.feasible:
            # Unclipped (|r| ≤ |J_1| h): δ_2 = r J_2 / |J|², plus τ's rounding.
            r = out.F - 31.0 * (out.J1 + out.J2)
            assert out.tension2 == pytest.approx(
                31.0, abs=abs(r * out.J2) / (out.J1 ** 2 + out.J2 ** 2) + roundings(2, 31.0))
            scale = 60.0 * (abs(out.J1) + abs(out.J2))
            assert out.tension1 * out.J1 + out.tension2 * out.J2 == pytest.approx(
                out.F, abs=roundings(24, scale))


# -- model.md's check values ---------------------------------------------------------

CHECK = [  # α, gravity, J1, J2, F, F_min, F_max, feasible
    (0.7, (0.0, 0.0), -0.19506758, -0.16442266, -0.007055273, -35.949023984, -0.359490240, False),
    (0.7, (0.0, -9.81), -0.19506758, -0.16442266, 1.868720191, -35.949023984, -0.359490240,
     False),
    (2.0, (0.0, 0.0), 0.31659774, -0.14495119, 0.006577319, -14.178520860, 31.514823055, True),
    (2.0, (0.0, -9.81), 0.31659774, -0.14495119, -1.014022798, -14.178520860, 31.514823055,
     True),
]


@pytest.mark.parametrize('alpha,gravity,J1,J2,F,F_min,F_max,feasible', CHECK)
def test_model_md_check_values(alpha, gravity, J1, J2, F, F_min, F_max, feasible):
    out = tension_model(mass=1.0, inertia=0.02, gravity=gravity, tension_min=1.0,
                        tension_max=100.0).sample(alpha, RATE, 0.0)
    # Half a unit of the table's last digit (8 decimals for J, 9 for F), and the model's
    # own rounding: J ≤ 10 of terms ≤ 1 m, F ≤ 20 of 10 N m, F_min, F_max 3 of 100 |J| and
    # 100 times each J's.
    J_error = roundings(10, 1.0)
    interval = 5e-10 + roundings(3, 100.0) + 200 * J_error
    assert out.J1 == pytest.approx(J1, abs=5e-9 + J_error)
    assert out.J2 == pytest.approx(J2, abs=5e-9 + J_error)
    assert out.F == pytest.approx(F, abs=5e-10 + roundings(20, 10.0))
    assert out.F_min == pytest.approx(F_min, abs=interval)
    assert out.F_max == pytest.approx(F_max, abs=interval)
    assert out.feasible is feasible
    assert math.isnan(out.tension1) is not feasible
    if feasible:
        assert out.violation() is None
    else:
        assert out.violation() == (f'no taut cable tensions: F = {F:.6g} N m/rad outside '
                                   f'[{F_min:.6g}, {F_max:.6g}] (J = {J1:.4g}, {J2:.4g} m/rad)')


# -- the fractions of the design note ------------------------------------------------

def counted_fraction_error(printed, crossings, samples):
    """How far a fraction of evenly spaced samples may be from its printed value: half a
    unit of the last printed digit, and one sample per crossing of the condition's boundary
    (the only samples rounding can move across it)."""
    return 0.5 * 10.0 ** Decimal(printed).as_tuple().exponent + crossings / samples


@pytest.mark.parametrize('preset,orientation,fraction', [
    ('paper_text', 'tangent', '0.238'), ('paper_text', 'rod', '0.0365'),
    ('paper_eq20', 'tangent', '0.115'), ('paper_eq20', 'rod', '0')])
def test_same_sense_fractions(preset, orientation, fraction):
    """J_1 J_2 > 0 on 23.8 %, 3.65 %, 11.5 % and 0 % of the cycle (model.md gives 3.7 % for
    rod; the measured 3.646 % rounds to 3.6 %)."""
    geometry = Geometry.from_preset(preset, orientation=orientation)
    measured = same_sense_fraction(geometry)
    samples = 100000                                  # same_sense_fraction's default
    _, J, _ = CableModel(geometry).batch(np.arange(samples) * (2 * np.pi / samples), 1.0, 0.0)
    same = J[:, 0] * J[:, 1] > 0
    crossings = np.count_nonzero(same != np.roll(same, 1))
    assert measured == pytest.approx(float(fraction), abs=counted_fraction_error(
        fraction, crossings, samples))


def test_slow_horizontal_motion_is_infeasible_where_both_cables_pull_one_way():
    """The default run (α̇ = 2π/20, no gravity, τ_min 1 N): infeasible wherever J_1 J_2 > 0,
    and elsewhere only next to a drive singularity (min |J_i| < 4 mm/rad), where a cable
    at τ_min already pulls more than F asks."""
    alpha = np.arange(20000) * (2 * np.pi / 20000)
    out = tension_model().batch(alpha, RATE, 0.0)
    same_sense = out.J1 * out.J2 > 0
    assert np.all(~out.feasible[same_sense])
    extra = ~out.feasible & ~same_sense
    assert np.all(np.minimum(abs(out.J1), abs(out.J2))[extra] < 4e-3)
    infeasible = ~out.feasible
    crossings = np.count_nonzero(infeasible != np.roll(infeasible, 1))
    assert np.mean(infeasible) == pytest.approx(0.2423, abs=counted_fraction_error(
        '0.2423', crossings, alpha.size))


# -- bad parameters ------------------------------------------------------------------

@pytest.mark.parametrize('kwargs,words', [
    (dict(mass=-1.0), 'mass must not be negative'),
    (dict(inertia=-0.1), 'inertia must not be negative'),
    (dict(tension_min=5.0, tension_max=1.0), 'tension_min (5.0) must not exceed tension_max'),
    (dict(tension_min=-1.0), 'tension_min must not be negative'),
    (dict(gravity=(math.nan, 0.0)), 'gravity x must be a finite number'),
    (dict(gravity=(0.0,)), 'gravity must be a pair'),
    (dict(mass=math.inf), 'mass must be a finite number'),
    (dict(mass='1'), 'mass must be a finite number'),
])
def test_bad_parameters_are_one_clear_error(kwargs, words):
    with pytest.raises(DynamicsError) as error:
        Dynamics(**kwargs)
    assert isinstance(error.value, ValueError)
    assert words in str(error.value) and '\n' not in str(error.value)
