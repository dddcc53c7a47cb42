"""High-order finite differences on piecewise-smooth signals, for the tests.

`derivatives(f, t, pieces, h)` returns f'(t) and f''(t) from a 9-point stencil
of spacing h that never straddles a piece boundary (where the signal is only
C³, e.g. the smooth profile's ramp ends): near a boundary the stencil slides to
one side.  Weights come from Fornberg's algorithm, in exact rationals.
`stencil_rounding` bounds what floating point puts into such a difference, for
tests whose truncation error is zero or far below it.
"""

from fractions import Fraction

import numpy as np

from support.rounding import roundings

WIDTH = 9


def fornberg(offsets, order):
    """Weights w_k with f^(d)(0) ≈ Σ w_k f(x_k) / h^d for d = 0..order, exact."""
    x = [Fraction(o) for o in offsets]
    n = len(x)
    c = [[Fraction(0)] * (order + 1) for _ in range(n)]
    c[0][0] = Fraction(1)
    c1 = Fraction(1)
    for i in range(1, n):
        c2 = Fraction(1)
        for j in range(i):
            c3 = x[i] - x[j]
            c2 *= c3
            for k in range(min(i, order), -1, -1):
                c[i][k] = c1 * ((k * c[i - 1][k - 1] if k else 0) - (x[i - 1]) * c[i - 1][k]) / c2
            for k in range(min(i, order), -1, -1):
                c[j][k] = ((x[i]) * c[j][k] - (k * c[j][k - 1] if k else 0)) / c3
        c1 = c2
    return [[float(c[i][d]) for i in range(n)] for d in range(order + 1)]


def derivatives(f, t, pieces, h):
    """(f'(t), f''(t)) of a vectorised f: t (N,) -> (N, ...), smooth on each [lo, hi] of pieces."""
    t = np.asarray(t, dtype=float)
    first = second = None
    starts = np.empty(t.shape, dtype=int)
    for i, tk in enumerate(t):
        lo, hi = next((lo, hi) for lo, hi in pieces if lo - 1e-12 <= tk <= hi + 1e-12)
        j0 = max(-(WIDTH // 2), int(np.ceil((lo - tk) / h - 1e-9)))
        j0 = min(j0, int(np.floor((hi - tk) / h + 1e-9)) - (WIDTH - 1))
        assert j0 <= 0 <= j0 + WIDTH - 1, 'piece shorter than the stencil'
        starts[i] = j0
    for j0 in np.unique(starts):
        sel = starts == j0
        offsets = np.arange(j0, j0 + WIDTH)
        _, w1, w2 = fornberg(offsets.tolist(), 2)
        values = np.stack([np.asarray(f(t[sel] + h * o)) for o in offsets])
        d1 = np.tensordot(w1, values, 1) / h
        d2 = np.tensordot(w2, values, 1) / h**2
        if first is None:
            first = np.empty((t.size,) + d1.shape[1:])
            second = np.empty_like(first)
        first[sel], second[sel] = d1, d2
    return first, second


def central(f, x, h, width=13):
    """(f'(x), f''(x)) from a central stencil of `width` points: for analytic f (no pieces)."""
    offsets = list(range(-(width // 2), width // 2 + 1))
    _, w1, w2 = fornberg(offsets, 2)
    x = np.asarray(x, dtype=float)
    values = np.stack([np.asarray(f(x + h * o)) for o in offsets])
    return np.tensordot(w1, values, 1) / h, np.tensordot(w2, values, 1) / h**2


def gain(offsets, order):
    """Σ|w| of one stencil's weights for the order-th derivative: its error amplification."""
    return sum(abs(w) for w in fornberg(list(offsets), order)[order])


def stencil_rounding(order, error, magnitude, h, offsets=None):
    """Bound on the rounding in an order-th difference of samples each within `error` of
    the exact value and at most `magnitude` in size: Σ|w| (error + (n + 1) u magnitude) / hᵈ.

    The n + 1 roundings are the weighted sum's (n products, n − 1 additions; Higham,
    Accuracy and Stability, §3.1) and its rounded weights.  `offsets` default to the
    worst of `derivatives`' sliding stencils, the one-sided one.
    """
    stencils = ([offsets] if offsets is not None
                else [range(j0, j0 + WIDTH) for j0 in range(1 - WIDTH, 1)])
    worst = max(gain(o, order) for o in stencils)
    n = len(stencils[0])
    return worst * (error + roundings(n + 1, magnitude)) / h ** order
