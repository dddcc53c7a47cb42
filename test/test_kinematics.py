"""The kinematic core against numerical derivatives, model.md's check values,
the paper's closed forms and the trammel geometry (issue 2)."""

import math

import numpy as np
import pytest

from support import reference_model as ref
from support.finite_differences import central, stencil_rounding
from support.rounding import cable_length, roundings
from vcable_ros.kinematics import (
    ORIENTATIONS,
    PRESETS,
    CableModel,
    Geometry,
    GeometryError,
    trammel,
)
from vcable_ros.profiles import PhaseProfile

RATE = 2.0 * math.pi / 20.0
TOLERANCE = 1e-8          # relative to each signal's peak (issue 2), besides rounding
H_PHASE = 2e-3            # stencil spacing in phase (rad), 13-point central stencil
# Truncation at H_PHASE: the error grows as h¹² and is 2·10⁻⁴ of the peak at h = 0.01 (a
# cable passing close to its anchor bends l(α) sharply), so ~10⁻¹² here, inside TOLERANCE.
# Rounding is not: l'' divides it by h², up to 1.3·10⁻⁸ of the peak (`stencil_noise`).

PROFILES = {
    'constant': PhaseProfile(profile='constant', period=20.0, cycles=1),
    'smooth': PhaseProfile(profile='smooth', period=20.0, cycles=1, ramp_time=2.0),
    'smooth_reverse_2cycles': PhaseProfile(profile='smooth', period=7.0, cycles=2, ramp_time=3.0,
                                           start_phase=1.3, direction=-1),
}


def model(preset, orientation):
    return CableModel(Geometry.from_preset(preset, orientation=orientation))


def whole_cycles(profile, samples=2001):
    """Times over the whole motion, ramp ends included, and (α, α̇, α̈) there."""
    t = np.linspace(0.0, profile.duration, samples)
    if profile.ramp:
        t = np.unique(np.concatenate([t, [profile.ramp, profile.duration - profile.ramp]]))
    return t, profile.batch(t)


def numerical(cable_model, alpha, alpha_dot, alpha_ddot):
    """dl/dt and d²l/dt² of the composition l(t) = l(α(t)), from the model's lengths only.

    l(α) is analytic in α, so a 13-point central stencil in α needs no one-sided
    stencils at the profile's ramp ends; the chain rule then gives
    dl/dt = l'(α) α̇ and d²l/dt² = l''(α) α̇² + l'(α) α̈.
    """
    d1, d2 = central(lambda a: cable_model.batch(a, 0.0, 0.0)[0], alpha, H_PHASE)
    return (d1 * alpha_dot[:, None],
            d2 * (alpha_dot ** 2)[:, None] + d1 * alpha_ddot[:, None])


def relative_error(value, truth):
    """Max error of each column relative to that column's peak."""
    return np.max(np.abs(value - truth), axis=0) / np.max(np.abs(truth), axis=0)


def stencil_noise(cable_model, alpha_dot, alpha_ddot):
    """Bounds on the rounding in `numerical`'s speed and acceleration.

    Each length is off by `cable_length`; the stencils amplify it (stencil_rounding), the
    chain rule multiplies by α̇, α̇² and α̈.
    """
    error, magnitude = cable_length(cable_model.geometry)
    offsets = range(-6, 7)
    first, second = (stencil_rounding(d, error, magnitude, H_PHASE, offsets) for d in (1, 2))
    return (first * np.max(np.abs(alpha_dot)),
            second * np.max(np.square(alpha_dot)) + first * np.max(np.abs(alpha_ddot)))


def check_derivatives(cable_model, alpha, alpha_dot, alpha_ddot):
    """The model's l̇, l̈ equal `numerical`'s within TOLERANCE of their peaks plus rounding."""
    _, speed, accel = cable_model.batch(alpha, alpha_dot, alpha_ddot)
    numbers = numerical(cable_model, alpha, alpha_dot, alpha_ddot)
    for value, number, noise in zip((speed, accel), numbers,
                                    stencil_noise(cable_model, alpha_dot, alpha_ddot)):
        peak = np.max(np.abs(number), axis=0)
        assert np.all(np.max(np.abs(value - number), axis=0) <= TOLERANCE * peak + noise), (
            relative_error(value, number))
    return speed, accel, numbers[1]


@pytest.mark.parametrize('profile', PROFILES)
@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('preset', PRESETS)
def test_speed_and_acceleration_are_derivatives_of_length(preset, orientation, profile):
    p = PROFILES[profile]
    t, (alpha, alpha_dot, alpha_ddot) = whole_cycles(p)
    if p.profile == 'smooth':
        assert np.max(np.abs(alpha_ddot)) > 0.1 * abs(p.rate) / p.ramp_time   # α̈ ≠ 0 included
    assert abs(alpha[-1] - alpha[0]) == pytest.approx(2 * math.pi * p.cycles)  # whole cycles
    check_derivatives(model(preset, orientation), alpha, alpha_dot, alpha_ddot)


def paper_eq30(alpha, alpha_dot, alpha_ddot, anchors, attachments, orientation='tangent'):
    """Eq. (30) as printed: l̈ = |ω × R b_i + v|² / l_i + ρ_i·(Ṡ R b_i + S² R b_i + v̇),
    i.e. l̈ = |L̇|²/l + ρ·L̈ (it drops the −l̇²/l term)."""
    out = []
    for L, Ldot, Lddot in ref.cable_vectors(alpha, alpha_dot, alpha_ddot, anchors, attachments,
                                            orientation=orientation):
        length = np.linalg.norm(L, axis=-1)
        rho = L / length[:, None]
        out.append(np.sum(Ldot * Ldot, -1) / length + np.sum(rho * Lddot, -1))
    return np.stack(out, -1)


@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('preset', PRESETS)
def test_paper_eq30_as_printed_fails_the_same_check(preset, orientation):
    """The check has teeth: Eq. (30) misses the derivative check by orders of magnitude."""
    p = PROFILES['smooth']
    _, (alpha, alpha_dot, alpha_ddot) = whole_cycles(p)
    points = ref.PRESET_POINTS[preset]
    printed = paper_eq30(alpha, alpha_dot, alpha_ddot, orientation=orientation, **points)
    _, num_accel = numerical(model(preset, orientation), alpha, alpha_dot, alpha_ddot)
    assert np.all(relative_error(printed, num_accel) > 1e4 * TOLERANCE)


def test_paper_eq30_error_on_the_default_preset():
    """model.md: off by up to 0.057 m/s² against a peak of 0.133 m/s² (43 %)."""
    alpha = np.linspace(0.0, 2 * math.pi, 100001)
    c = CableModel(Geometry())
    speed, accel, num_accel = check_derivatives(c, alpha, np.full_like(alpha, RATE),
                                                np.zeros_like(alpha))
    printed = paper_eq30(alpha, RATE, 0.0, **ref.PAPER_TEXT)
    error = np.max(np.abs(printed - num_accel))
    peak = np.max(np.abs(num_accel))
    assert error == pytest.approx(0.057364, abs=1e-5)
    assert peak == pytest.approx(0.132578, abs=1e-5)
    assert error / peak == pytest.approx(0.4327, abs=1e-3)
    # The whole difference is the dropped term l̇²/l: the model's and the reference's
    # accelerations are each ≤ 20 roundings of terms ≤ (|L̇|² + |L||L̈|)/l, the term 4.
    terms = max(np.max((np.sum(Ld * Ld, -1) + np.linalg.norm(L, axis=-1)
                        * np.linalg.norm(Ldd, axis=-1)) / np.linalg.norm(L, axis=-1))
                for L, Ld, Ldd in ref.cable_vectors(alpha, RATE, 0.0, **ref.PAPER_TEXT))
    np.testing.assert_allclose(printed - accel, speed ** 2 / c.batch(alpha, 0, 0)[0], rtol=0,
                               atol=roundings(44, terms))


# model.md's check values: paper_text, tangent, α̇ = 2π/20 s⁻¹, α̈ = 0.
CHECK_VALUES = [
    (math.pi / 2, (0.514781507, 0.514781507), (0.099169997, -0.099169997),
     (0.018041965, 0.018041965)),
    (0.7, (0.416290088, 0.768167335), (-0.061282287, -0.051654902),
     (0.085327829, -0.054562127)),
]


@pytest.mark.parametrize('alpha, lengths, speeds, accels', CHECK_VALUES)
def test_check_values_of_model_md(alpha, lengths, speeds, accels):
    expected = np.array([*lengths, *speeds, *accels])
    got = np.array(CableModel(Geometry()).sample(alpha, RATE, 0.0))
    # Nine digits: the table is the rounding of the model, which is itself ≤ 40 roundings of
    # terms ≤ 1 (the acceleration's count; lengths and speeds take fewer).
    assert np.max(np.abs(got - expected)) <= 0.5e-9 + roundings(40, 1.0)
    independent = np.concatenate([v[0] for v in ref.cables([alpha], RATE, 0.0, **ref.PAPER_TEXT)])
    assert np.max(np.abs(independent - expected)) <= 0.5e-9 + roundings(40, 1.0)


@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('preset', PRESETS)
def test_jacobian_form_equals_direct_speed(preset, orientation):
    rng = np.random.default_rng(7)
    alpha = rng.uniform(-2 * math.pi, 4 * math.pi, 500)
    alpha_dot = rng.uniform(-1.0, 1.0, 500)
    c = model(preset, orientation)
    jac = c.jacobian(alpha)
    tangent = c.path_tangent(alpha)
    assert jac.shape == (500, 2, 3) and tangent.shape == (500, 3)
    via_jacobian = np.einsum('nij,nj->ni', jac, tangent) * alpha_dot[:, None]
    _, direct, _ = c.batch(alpha, alpha_dot, 0.0)
    # Both from the same pose values: ρ (3), J·t (5) and ×α̇ against L̇ (4) and ρ·L̇/l (5),
    # all of terms ≤ (|p'| + |γ'||b|)|α̇|.
    b = np.max(np.linalg.norm(c.geometry.attachments, axis=-1))
    terms = (np.linalg.norm(tangent[:, :2], axis=-1) + np.abs(tangent[:, 2]) * b) * np.abs(
        alpha_dot)
    np.testing.assert_allclose(via_jacobian, direct, rtol=0, atol=roundings(17, np.max(terms)))
    # J's rows are [ρ_iᵀ, (R b_i × ρ_i)] of Eq. (27), built here from the reference vectors.
    points = ref.PRESET_POINTS[preset]
    _, _, _, gamma, _, _ = ref.pose(alpha, orientation=orientation)
    for i, (L, _, _) in enumerate(ref.cable_vectors(alpha, 0, 0, orientation=orientation,
                                                    **points)):
        length = np.linalg.norm(L, axis=-1)
        rho = L / length[:, None]
        rb = ref.rot(gamma) @ np.asarray(points['attachments'][i])
        moment = rb[:, 0] * rho[:, 1] - rb[:, 1] * rho[:, 0]
        # L on each side is ≤ 12 roundings of its terms |R b| + |p| + |a|, which turn ρ by
        # that over l; normalising takes 3, the moment 3 of |R b| more.
        terms = np.linalg.norm(rb, axis=-1) + np.max(np.abs(points['anchors'])) + 0.5 + 0.25
        turn = roundings(24, terms) / length + roundings(6, 1.0)
        error = np.column_stack((turn, turn, turn * (1 + np.linalg.norm(rb, axis=-1))))
        assert np.all(np.abs(jac[:, i] - np.column_stack((rho, moment))) <= error)
    # [v; ω] = t α̇ is the path derivative of the pose.
    p, dp, _, _, dgamma, _ = ref.pose(alpha, orientation=orientation)
    # p' is the same products of sin and cos on both sides; γ' = −ab/D is ≤ 9 roundings of
    # its size on each (D's squares and sums, the quotient).
    error = np.column_stack((roundings(2, np.abs(dp)), roundings(18, np.abs(dgamma))))
    assert np.all(np.abs(tangent - np.column_stack((dp, dgamma))) <= error)


# In Eq. (20) e is the half-width on the fixed side (A_i = (∓e, 0)) and f on the
# moving side (B_i = (∓f, 0)); the presets give them the values below.
EQ20_HALF_WIDTHS = {'paper_eq20': (0.5, 0.05), 'paper_text': (0.05, 0.5)}


def eq20_lengths(alpha, e, f, m=0.25, n=0.25, orientation='tangent'):
    """Eq. (20) in closed form, with y = −n sin α (Eq. 31's sign; Eq. 20 prints +n sin α)
    and γ from Eq. (21) on the branch (cos γ, sin γ) ∝ ((m+n) sin α, n cos α)."""
    x, y = (m + n) * np.cos(alpha), -n * np.sin(alpha)
    if orientation == 'tangent':
        gamma = np.arctan2(n * np.cos(alpha), (m + n) * np.sin(alpha))
    else:
        gamma = -alpha
    l1 = np.sqrt((-f * np.cos(gamma) + x + e) ** 2 + (-f * np.sin(gamma) + y) ** 2)
    l2 = np.sqrt((f * np.cos(gamma) + x - e) ** 2 + (f * np.sin(gamma) + y) ** 2)
    return np.column_stack((l1, l2))


@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('preset', PRESETS)
def test_eq20_closed_form_equals_vector_form(preset, orientation):
    alpha = np.linspace(0.0, 2 * math.pi, 3601)
    lengths, _, _ = model(preset, orientation).batch(alpha, 0.0, 0.0)
    e, f = EQ20_HALF_WIDTHS[preset]
    assert PRESETS[preset] == (((-e, 0.0), (e, 0.0)), ((-f, 0.0), (f, 0.0)))
    # Each side ≤ 12 roundings of terms ≤ e + f + m + n (the pose's, the sums, the norm).
    np.testing.assert_allclose(lengths, eq20_lengths(alpha, e, f, orientation=orientation),
                               rtol=0, atol=roundings(24, e + f + 0.5 + 0.25))


def test_eq21_holds_for_the_tangent_model():
    """tan γ = n/(m+n) · cot α (Eq. 21), away from the poles of cot α and tan γ."""
    alpha = np.linspace(0.01, 2 * math.pi - 0.01, 2000)
    alpha = alpha[np.abs(np.cos(alpha)) > 0.01]
    alpha = alpha[np.abs(np.sin(alpha)) > 0.01]
    c = CableModel(Geometry())
    b = c.attachment_points(alpha)
    axis = b[:, 1] - b[:, 0]
    # Each B_i is ≤ 6 roundings of |B_i| + |p| per component, the difference one more: the
    # ratio's relative error is that over each component, plus the quotient's and tan's 5.
    error = roundings(13, np.max(np.abs(b), axis=(1, 2)) + 0.5)
    relative = error / np.abs(axis[:, 0]) + error / np.abs(axis[:, 1]) + roundings(5, 1.0)
    expected = 0.25 / 0.5 / np.tan(alpha)
    assert np.all(np.abs(axis[:, 1] / axis[:, 0] - expected) <= relative * np.abs(expected))


@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('preset', PRESETS)
def test_sample_equals_batch(preset, orientation):
    rng = np.random.default_rng(11)
    alpha = rng.uniform(-10.0, 10.0, 300)
    alpha_dot = rng.uniform(-2.0, 2.0, 300)
    alpha_ddot = rng.uniform(-2.0, 2.0, 300)
    c = model(preset, orientation)
    lengths, speeds, accels = c.batch(alpha, alpha_dot, alpha_ddot)
    batch = np.column_stack((lengths, speeds, accels))
    single = np.array([c.sample(*args) for args in zip(alpha, alpha_dot, alpha_ddot)])
    assert all(isinstance(v, float) for v in c.sample(0.3, 0.1, 0.01))
    # math's and numpy's cos and sin may differ by 2 ulp, then each side rounds alike: ≤ 2
    # × (the acceleration's 40 roundings) of terms ≤ (|b| + |p| + |a|)(1 + |α̇| + |α̈|)².
    g = c.geometry
    terms = (np.max(np.abs(g.attachments)) + 0.75 + np.max(np.abs(g.anchors))) * (
        1 + np.abs(alpha_dot) + np.abs(alpha_ddot)) ** 2
    assert np.all(np.abs(single - batch) <= roundings(80, terms)[:, None])


def test_batch_broadcasts_scalars():
    c = CableModel(Geometry())
    lengths, speeds, accels = c.batch(np.linspace(0, 1, 5), RATE, 0.0)
    assert lengths.shape == speeds.shape == accels.shape == (5, 2)


@pytest.mark.parametrize('orientation', ORIENTATIONS)
@pytest.mark.parametrize('center', [(0.0, 0.0), (0.3, -0.2)])
def test_trammel_geometry(center, orientation):
    g = Geometry(m=0.2, n=0.35, center=center, orientation=orientation)
    a, b = g.semi_axes
    assert (a, b) == (0.55, 0.35)
    c = np.asarray(center)
    c_model = CableModel(g)
    # A coordinate is c + (one product of a cos or sin): ≤ 4 roundings of |c| + a, and a
    # difference of two, or its norm (3 more), ≤ 11; the ellipse's terms take that over a
    # and b, twice; the cable model's attachment points are ≤ 6 more of |b_i| + |c| + a.
    size = np.max(np.abs(c)) + a
    coordinate, distance = roundings(4, size), roundings(11, size)
    for alpha in np.linspace(-math.pi, 3 * math.pi, 97):
        tr = trammel(g, alpha)
        assert np.linalg.norm(tr.centre - c) == pytest.approx(g.m, abs=distance)
        assert tr.slider_x[1] == c[1] and tr.slider_y[0] == c[0]     # on the X and Y axes
        assert np.linalg.norm(tr.slider_x - tr.slider_y) == pytest.approx(g.m, abs=distance)
        assert np.linalg.norm(tr.platform - tr.slider_x) == pytest.approx(g.n, abs=distance)
        rel = tr.platform - c
        assert (rel[0] / a) ** 2 + (rel[1] / b) ** 2 == pytest.approx(
            1.0, abs=2 * distance * (1 / a + 1 / b) + roundings(5, 1.0))
        # The rod's instantaneous centre: perpendicular to each slider's axis through it (the
        # same product on both sides: exact).
        assert tr.centre[0] == tr.slider_x[0] and tr.centre[1] == tr.slider_y[1]
        # The platform centre is the midpoint of symmetric attachments.
        pts = c_model.attachment_points(alpha)
        spread = np.max(np.abs(g.attachments))
        np.testing.assert_allclose(pts.mean(axis=0), tr.platform, rtol=0,
                                   atol=2 * coordinate + roundings(8, spread + size))


def cross2(u, v):
    return u[0] * v[1] - u[1] * v[0]


def test_orientation_models():
    """tangent: the platform axis is the ellipse tangent, so the V bisector toward the
    foci is the ellipse normal (reflection property); rod: the axis is the trammel rod."""
    g = Geometry(m=0.25, n=0.25)
    a, b = g.semi_axes
    focus = math.sqrt(a * a - b * b)
    # The attachment points are ≤ 7 roundings of |B| ≤ |b| + a per component; their
    # difference (one more) has length |Δb|, so its direction turns by 2·8u(|b| + a)/|Δb|,
    # normalising adds 3u; dp/|dp| 5u (its sin or cos and product, normalising); the cross
    # product 2u.  The bisector's unit legs are 8u each (the platform point's 4, the leg's 1,
    # normalising 3) over its length, plus 3u normalising.
    spread = np.linalg.norm(np.subtract(*g.attachments))
    axis_turn = roundings(16, np.max(np.abs(g.attachments)) + a) / spread + roundings(3, 1.0)
    for alpha in np.linspace(0.0, 2 * math.pi, 73):
        tr = trammel(g, alpha)
        tangent_axis = np.diff(CableModel(g).attachment_points(alpha), axis=0)[0]
        tangent_axis /= np.linalg.norm(tangent_axis)
        dp = np.array([-a * math.sin(alpha), -b * math.cos(alpha)])
        assert abs(cross2(tangent_axis, dp / np.linalg.norm(dp))) <= axis_turn + roundings(
            7, 1.0)
        to_f1 = (-focus, 0.0) - tr.platform
        to_f2 = (focus, 0.0) - tr.platform
        bisector = to_f1 / np.linalg.norm(to_f1) + to_f2 / np.linalg.norm(to_f2)
        legs = roundings(16, 1.0) / np.linalg.norm(bisector) + roundings(3, 1.0)
        assert abs(np.dot(bisector / np.linalg.norm(bisector), tangent_axis)) <= (
            legs + axis_turn + roundings(2, 1.0))
        rod_axis = np.diff(CableModel(g.with_orientation('rod')).attachment_points(alpha),
                           axis=0)[0]
        rod = tr.platform - tr.slider_y
        # Unnormalised: |rod_axis| = |Δb| off by 16u(|b| + a), rod = n off by 3u(|c| + a).
        assert abs(cross2(rod_axis, rod)) <= (
            roundings(16, np.max(np.abs(g.attachments)) + a) * g.n
            + spread * roundings(3, a) + roundings(2, spread * g.n))
        assert np.dot(rod_axis, rod) > 0


@pytest.mark.parametrize('make, words', [
    (lambda: Geometry.from_preset('bogus'), ('preset', 'bogus')),
    (lambda: Geometry(m=-0.25), ('m', '-0.25')),
    (lambda: Geometry(n=0.0), ('n',)),
    (lambda: Geometry(m=float('nan')), ('m',)),
    (lambda: Geometry(anchors=((float('nan'), 0.0), (0.05, 0.0))), ('anchors[0]', 'finite')),
    (lambda: Geometry(attachments=((0.0, 0.0),)), ('attachments', 'two points')),
    (lambda: Geometry(anchors=((0.0,), (1.0, 0.0))), ('anchors[0]', 'pair')),
    (lambda: Geometry(center=(0.0, float('inf'))), ('center', 'finite')),
    (lambda: Geometry(orientation='sideways'), ('orientation', 'sideways')),
])
def test_geometry_errors_name_the_value(make, words):
    with pytest.raises(GeometryError) as info:
        make()
    assert all(w in str(info.value) for w in words), str(info.value)
