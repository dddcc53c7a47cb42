"""An independent implementation of the design note docs/design/model.md, for the tests.

Written straight from model.md's formulas with plain numpy vectors (arrays of
shape (N, 2)), sharing no code with vcable_ros.kinematics or vcable_ros.profiles:
the ellipse p(α), the orientation γ(α) of both models, L_i = R(γ) b_i + p − a_i,
l̇_i = ρ_i·L̇_i and l̈_i = (|L̇_i|² − l̇_i²)/l_i + ρ_i·L̈_i.  The smooth profile
is the quintic smoothstep of the rate, written from docs/model.md.
"""

import numpy as np

PAPER_TEXT = dict(anchors=((-0.05, 0.0), (0.05, 0.0)), attachments=((-0.5, 0.0), (0.5, 0.0)))
PAPER_EQ20 = dict(anchors=((-0.5, 0.0), (0.5, 0.0)), attachments=((-0.05, 0.0), (0.05, 0.0)))
PRESET_POINTS = {'paper_text': PAPER_TEXT, 'paper_eq20': PAPER_EQ20}


def rot(gamma):
    """R(γ) as an array (N, 2, 2)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return np.stack((np.stack((c, -s), -1), np.stack((s, c), -1)), -2)


def pose(alpha, m=0.25, n=0.25, orientation='tangent', center=(0.0, 0.0)):
    """p, p', p'' (N, 2) and γ, γ', γ'' (N,) per unit phase."""
    a, b = m + n, n
    alpha = np.asarray(alpha, dtype=float)
    ca, sa = np.cos(alpha), np.sin(alpha)
    p = np.stack((center[0] + a * ca, center[1] - b * sa), -1)
    dp = np.stack((-a * sa, -b * ca), -1)
    ddp = np.stack((-a * ca, b * sa), -1)
    if orientation == 'tangent':
        gamma = np.arctan2(b * ca, a * sa)        # (cos γ, sin γ) ∝ (a sin α, b cos α)
        D = a**2 * sa**2 + b**2 * ca**2
        dgamma = -a * b / D
        ddgamma = a * b * (a**2 - b**2) * np.sin(2 * alpha) / D**2
    elif orientation == 'rod':
        gamma = -alpha
        dgamma = -np.ones_like(alpha)
        ddgamma = np.zeros_like(alpha)
    else:
        raise ValueError(orientation)
    return p, dp, ddp, gamma, dgamma, ddgamma


def cable_vectors(alpha, alpha_dot, alpha_ddot, anchors, attachments, m=0.25, n=0.25,
                  orientation='tangent'):
    """[(L_i, L̇_i, L̈_i)] for both cables, each (N, 2): Eqs. (17)-(18) and their time
    derivatives."""
    alpha, alpha_dot, alpha_ddot = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (alpha, alpha_dot, alpha_ddot)))
    p, dp, ddp, gamma, dgamma, ddgamma = pose(alpha, m, n, orientation)
    E = np.array([[0.0, -1.0], [1.0, 0.0]])
    R = rot(gamma)
    v = dp * alpha_dot[..., None]
    w = dgamma * alpha_dot
    vdot = ddp * (alpha_dot**2)[..., None] + dp * alpha_ddot[..., None]
    wdot = ddgamma * alpha_dot**2 + dgamma * alpha_ddot
    out = []
    for a_i, b_i in zip(anchors, attachments):
        Rb = R @ np.asarray(b_i, dtype=float)
        L = Rb + p - np.asarray(a_i, dtype=float)
        ERb = Rb @ E.T
        Ldot = w[..., None] * ERb + v
        Lddot = wdot[..., None] * ERb - (w**2)[..., None] * Rb + vdot
        out.append((L, Ldot, Lddot))
    return out


def cables(alpha, alpha_dot, alpha_ddot, anchors, attachments, m=0.25, n=0.25,
           orientation='tangent'):
    """l, l̇, l̈ of both cables, each (N, 2), with model.md's corrected acceleration."""
    out_l, out_v, out_a = [], [], []
    for L, Ldot, Lddot in cable_vectors(alpha, alpha_dot, alpha_ddot, anchors, attachments,
                                        m, n, orientation):
        length = np.linalg.norm(L, axis=-1)
        rho = L / length[..., None]
        ldot = np.sum(rho * Ldot, -1)
        lddot = (np.sum(Ldot * Ldot, -1) - ldot**2) / length + np.sum(rho * Lddot, -1)
        out_l.append(length)
        out_v.append(ldot)
        out_a.append(lddot)
    return np.stack(out_l, -1), np.stack(out_v, -1), np.stack(out_a, -1)


def smooth_profile(t, period, ramp, cycles=1, start=0.0, direction=1):
    """α, α̇, α̈ of the smooth profile: α̇ = ω s(u_in) on the ramp in, ω on the cruise,
    ω s(u_out) on the ramp out, with s(u) = 10u³ − 15u⁴ + 6u⁵ and ∫₀ᵘ s = 2.5u⁴ − 3u⁵ + u⁶."""
    t = np.asarray(t, dtype=float)
    w = direction * 2 * np.pi / period
    T = cycles * period + ramp

    def S(u):
        return 10 * u**3 - 15 * u**4 + 6 * u**5

    def dS(u):
        return 30 * u**2 - 60 * u**3 + 30 * u**4

    def IS(u):
        return 2.5 * u**4 - 3 * u**5 + u**6

    alpha = np.empty_like(t)
    rate = np.empty_like(t)
    acc = np.empty_like(t)
    ramp_in, ramp_out = t < ramp, t > T - ramp
    cruise = ~ramp_in & ~ramp_out
    u = t[ramp_in] / ramp
    alpha[ramp_in] = start + w * ramp * IS(u)
    rate[ramp_in] = w * S(u)
    acc[ramp_in] = w * dS(u) / ramp
    alpha[cruise] = start + w * (ramp * IS(1.0) + t[cruise] - ramp)
    rate[cruise] = w
    acc[cruise] = 0.0
    u = (T - t[ramp_out]) / ramp
    alpha[ramp_out] = start + direction * 2 * np.pi * cycles - w * ramp * IS(u)
    rate[ramp_out] = w * S(u)
    acc[ramp_out] = -w * dS(u) / ramp
    return alpha, rate, acc
