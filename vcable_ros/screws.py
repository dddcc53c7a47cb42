"""Screws in the paper's order (s; s⁰) = (l, m, n; p, q, r) (Wu et al. 2023, §2).

A screw is a row of six numbers: a twist (ω; v) with v the velocity of the
point at the origin, or a wrench (f; m) with m the moment about the origin.
Sets of screws are (k, 6) arrays.  Ranks come from an SVD of screws made
dimensionless, (s; (s⁰ − o × s) / L) about an origin o of the mechanism with a
length scale L, so that neither the choice of frame nor of units moves a
singular value; a singular value counts as zero below `RANK_RTOL` times the
largest.  Nothing here imports rclpy.
"""

from typing import NamedTuple

import numpy as np

# ≈ √eps, the geometric mean of round-off and 1: the round-off of an analysis' five
# chained decisions (`round_off`) stays below it up to 500 rows or columns while no kept
# value is below 1e-4 (mechanism.NEAR_SINGULAR_RTOL); a geometry closer than this to
# singular is analysed as singular, and its gap shows it.
RANK_RTOL = 1e-8
JOINT_FREEDOMS = {'R': 1, 'P': 1, 'H': 1, 'C': 2, 'U': 2, 'S': 3}
_SWAP = np.r_[3:6, 0:3]   # (s; s⁰) -> (s⁰; s): the reciprocal product is a · b[_SWAP]


class Gap(NamedTuple):
    """The singular values on either side of a rank decision, relative to the largest.

    None where there is no such value (nothing kept, or nothing dropped).
    """

    smallest_kept: float = None
    largest_dropped: float = None


class ScrewSystem(NamedTuple):
    basis: np.ndarray   # (k, 6): orthonormal rows in dimensionless form, physical units here
    gap: Gap

    @property
    def rank(self):
        return len(self.basis)


def cross(a, b):
    """a × b over the last axis (np.cross's axis handling costs more than the product)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), -1)


def unit(vector):
    vector = np.asarray(vector, dtype=float)
    return vector / np.linalg.norm(vector)


def reciprocal_product(a, b):
    """Eq. (2): s · s_r⁰ + s_r · s⁰, broadcast over leading dimensions."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.sum(a * b[..., _SWAP], axis=-1)


def pitch(screw):
    """s · s⁰ / s · s (zero for a line vector, infinite for a pure couple or translation)."""
    screw = np.asarray(screw, dtype=float)
    s, s0 = screw[..., :3], screw[..., 3:]
    norm2 = np.sum(s * s, -1)
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(norm2 > 0, np.sum(s * s0, -1) / norm2, np.inf)


def bracket(a, b):
    """Lie bracket of twists, [a, b] = (ω_a × ω_b; ω_a × v_b − ω_b × v_a), broadcast."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    wa, va, wb, vb = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    return np.concatenate((cross(wa, wb), cross(wa, vb) - cross(wb, va)), -1)


def rigid_transform(screws, rotation, translation):
    """The same screws seen after moving the whole mechanism by x -> R x + t."""
    screws = np.asarray(screws, dtype=float)
    s = screws[..., :3] @ np.asarray(rotation).T
    s0 = screws[..., 3:] @ np.asarray(rotation).T + cross(translation, s)
    return np.concatenate((s, s0), -1)


def dimensionless(screws, length_scale=1.0, origin=np.zeros(3)):
    """(s; (s⁰ − o × s) / L): moments about o in units of L."""
    screws = np.asarray(screws, dtype=float)
    s = screws[..., :3]
    return np.concatenate((s, (screws[..., 3:] - cross(origin, s)) / length_scale), -1)


def dimensional(screws, length_scale=1.0, origin=np.zeros(3)):
    """Inverse of `dimensionless`."""
    screws = np.asarray(screws, dtype=float)
    s = screws[..., :3]
    return np.concatenate((s, screws[..., 3:] * length_scale + cross(origin, s)), -1)


def rank_gap(singular_values, rtol=RANK_RTOL, reference=0.0):
    """(rank, Gap) of a matrix from its singular values (descending).

    Values are relative to the largest, or to `reference` if that is larger: a
    matrix that should be O(reference) but is all round-off then has rank 0.
    """
    singular_values = np.asarray(singular_values, dtype=float)
    scale = max(singular_values[0], reference) if singular_values.size else reference
    if singular_values.size == 0 or scale == 0.0:
        return 0, Gap(None, 0.0 if singular_values.size else None)
    relative = singular_values / scale
    rank = int(np.count_nonzero(relative > rtol))
    return rank, Gap(float(relative[rank - 1]) if rank else None,
                     float(relative[rank]) if rank < relative.size else None)


def round_off(size, smallest_kept, decisions=1):
    """The largest relative singular value, or turn of a basis (sine), that round-off alone
    can leave after `decisions` chained SVDs of matrices of up to `size` rows or columns.

    An SVD's backward error is max(m, n)·eps of the largest singular value (numpy's
    matrix_rank convention): it bounds a dropped value (Weyl) and turns a kept space by
    that over the smallest kept value (Wedin, BIT 12, 1972), which the next decision takes
    as its input's error.
    """
    return decisions * size * np.finfo(float).eps / (smallest_kept or 1.0)


def null_space(matrix, rtol=RANK_RTOL, reference=0.0):
    """(basis (cols, k) of the null space, rank, Gap) of a (rows, cols) matrix by SVD."""
    matrix = np.asarray(matrix, dtype=float)
    if matrix.size == 0:
        return np.eye(matrix.shape[1]), 0, Gap()
    _, singular_values, vt = np.linalg.svd(matrix)
    rank, gap = rank_gap(singular_values, rtol, reference)
    return vt[rank:].T, rank, gap


def row_space(matrix, rtol=RANK_RTOL, reference=0.0):
    """(orthonormal basis rows of the row space, Gap)."""
    matrix = np.asarray(matrix, dtype=float)
    if matrix.size == 0:
        return np.zeros((0, matrix.shape[1])), Gap()
    _, singular_values, vt = np.linalg.svd(matrix, full_matrices=False)
    rank, gap = rank_gap(singular_values, rtol, reference)
    return vt[:rank], gap


def span(screws, length_scale=1.0, origin=np.zeros(3), rtol=RANK_RTOL):
    """The system the screws span: an orthonormal (dimensionless) basis, in physical units."""
    basis, gap = row_space(dimensionless(np.reshape(screws, (-1, 6)), length_scale, origin), rtol)
    return ScrewSystem(dimensional(basis, length_scale, origin), gap)


def reciprocal_system(screws, length_scale=1.0, origin=np.zeros(3), rtol=RANK_RTOL):
    """Every screw whose reciprocal product with all the given screws is zero.

    The reciprocal system of A is (s⁰; s)-swapped null space of A, taken on the
    dimensionless screws (the swap and the scaling commute: both halves of a
    reciprocal pair scale the same way).
    """
    kernel, _, gap = null_space(
        dimensionless(np.reshape(screws, (-1, 6)), length_scale, origin), rtol)
    return ScrewSystem(dimensional(kernel.T[:, _SWAP], length_scale, origin), gap)


# -- joint twists (unit rates: rad/s for rotations, m/s for translations) ---------

def revolute(point, axis):
    u = unit(axis)
    return np.concatenate((u, cross(point, u)))[None]


def prismatic(axis):
    return np.concatenate((np.zeros(3), unit(axis)))[None]


def helical(point, axis, pitch_m_per_rad):
    u = unit(axis)
    return np.concatenate((u, cross(point, u) + pitch_m_per_rad * u))[None]


def cylindrical(point, axis):
    return np.vstack((revolute(point, axis), prismatic(axis)))


def universal(point, axes):
    return np.vstack([revolute(point, axis) for axis in axes])


def spherical(point):
    return np.vstack([revolute(point, axis) for axis in np.eye(3)])


def joint_twists(kind, point=None, axes=(), pitch_m_per_rad=0.0):
    """The (f, 6) unit twists of one joint, f = JOINT_FREEDOMS[kind].

    `axes` holds one axis (R, P, H, C), two (U) or none (S); a U's first axis is
    fixed in the `from` body, its second in the `to` body.
    """
    if kind == 'R':
        return revolute(point, axes[0])
    if kind == 'P':
        return prismatic(axes[0])
    if kind == 'H':
        return helical(point, axes[0], pitch_m_per_rad)
    if kind == 'C':
        return cylindrical(point, axes[0])
    if kind == 'U':
        return universal(point, axes)
    if kind == 'S':
        return spherical(point)
    raise ValueError(f'unknown joint type {kind!r}')
