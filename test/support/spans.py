"""Whether two sets of screws span the same system, against a derived noise level.

Two computed bases of one space differ by their rounding, so "the same span" is
a bound on the largest principal angle between the row spaces, not an exact rank
count at numpy's default tolerance (which reads round-off of one CPU's kernels as
a rank).  The bounds come from Wedin's theorem (BIT 12, 1972): a perturbation E
of a full-row-rank A moves its row space, and its null space, by sin θ ≤ ‖E‖/σ_r(A);
an SVD's backward error is ‖E‖ ≤ max(m, n)·eps·‖A‖ (numpy's `matrix_rank`
convention), so one SVD of A, itself known to a relative perturbation δ, moves them by
at most `svd_angle(A, r, δ)` = (δ + max(m, n)·eps)·σ₁/σ_r.
"""

import numpy as np

from support.rounding import EPS


def condition(matrix, rank=None):
    """σ₁/σ_r of a rank-r matrix (r its row count unless given); 1 for no rows."""
    matrix = np.atleast_2d(matrix)
    if matrix.size == 0:
        return 1.0
    values = np.linalg.svd(matrix, compute_uv=False)
    return float(values[0] / values[(rank or len(values)) - 1])


def svd_angle(matrix, rank=None, perturbation=0.0):
    """Bound on the sine of the angle an SVD moves the row or null space of a rank-r matrix
    by, for a matrix within `perturbation` (relative, in the 2-norm) of the exact one."""
    matrix = np.atleast_2d(matrix)
    return (perturbation + max(matrix.shape) * EPS) * condition(matrix, rank)


def rank(matrix, reference=0.0, values=None):
    """The rank at the largest gap between consecutive singular values (`values`, if the
    caller has them): above them stands max(σ₁, reference) (a matrix that should be
    O(reference) but is all round-off has rank 0), below them the round-off floor
    max(m, n)·eps of that, which no value counts under."""
    matrix = np.atleast_2d(matrix)
    if matrix.size == 0:
        return 0
    values = np.linalg.svd(matrix, compute_uv=False) if values is None else values
    top = max(values[0], reference)
    floor = max(matrix.shape) * EPS * top
    steps = np.concatenate(([top], np.maximum(values, floor), [floor]))
    return int(np.argmax(steps[:-1] / steps[1:]))


def null_rows(matrix, reference=0.0):
    """Orthonormal rows spanning the null space of `matrix`, its rank taken at the gap."""
    matrix = np.atleast_2d(matrix)
    _, values, vt = np.linalg.svd(matrix)
    return vt[rank(matrix, reference, values):]


def _orthonormal(rows):
    _, values, vt = np.linalg.svd(rows, full_matrices=False)
    assert values[-1] > max(rows.shape) * EPS * values[0], 'rows are not independent'
    return vt


def same_span(a, b, noise=0.0):
    """Whether the independent rows of a and of b span the same space: as many rows, and
    the sine of the largest principal angle within `noise` (what the computations that
    made a and b may have moved them by) plus this check's own two SVDs."""
    a, b = np.atleast_2d(a).astype(float), np.atleast_2d(b).astype(float)
    if a.size == 0 or b.size == 0:
        return a.size == b.size
    if len(a) != len(b):
        return False
    qa, qb = _orthonormal(a), _orthonormal(b)
    sine = np.linalg.norm(qa - (qa @ qb.T) @ qb, 2)
    return bool(sine <= noise + svd_angle(a) + svd_angle(b))
