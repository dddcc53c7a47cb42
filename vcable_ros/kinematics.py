"""Cable inverse kinematics of the planar hybrid mechanism (docs/model.md).

The platform centre runs on the trammel ellipse p(α); two cables join fixed
anchors a_i to platform attachments b_i.  `CableModel` evaluates l, l̇, l̈ of
both cables from (α, α̇, α̈) with one set of formulas that serves two callers:
`sample()` on Python floats through `math` (one tick of a node, where numpy's
per-call overhead would dominate) and `batch()` on arrays through numpy (whole
cycles, bag validation).  Nothing here imports rclpy.
"""

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

ORIENTATIONS = ('tangent', 'rod')

# (anchors a_1, a_2 in the base frame; attachments b_1, b_2 in the platform frame)
PRESETS = {
    'paper_text': (((-0.05, 0.0), (0.05, 0.0)), ((-0.5, 0.0), (0.5, 0.0))),
    'paper_eq20': (((-0.5, 0.0), (0.5, 0.0)), ((-0.05, 0.0), (0.05, 0.0))),
}
DEFAULT_PRESET = 'paper_text'

# batch(): samples per pass.  One pass's temporaries (about 30 arrays) stay in the
# core's L2 cache instead of streaming N-long arrays through memory once per
# operation: 1.5-2x on one core, and the peak memory is the outputs plus a
# constant (docs/benchmarks.md, section 1).
BATCH_CHUNK = 4096


class GeometryError(ValueError):
    """A geometry that the model cannot use; the message says which value and why."""


def _point(value, name):
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise GeometryError(f'{name} must be a pair of numbers (x, y), got {value!r}') from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise GeometryError(f'{name} must be finite, got {value!r}')
    return (x, y)


@dataclass(frozen=True)
class Geometry:
    """Trammel rods m, n (m), ellipse centre, cable anchors and attachments, orientation model."""

    m: float = 0.25
    n: float = 0.25
    center: tuple = (0.0, 0.0)
    anchors: tuple = PRESETS[DEFAULT_PRESET][0]
    attachments: tuple = PRESETS[DEFAULT_PRESET][1]
    orientation: str = 'tangent'

    def __post_init__(self):
        for name in ('m', 'n'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise GeometryError(f'{name} must be a positive length in metres, got {value!r}')
            object.__setattr__(self, name, float(value))
        if self.orientation not in ORIENTATIONS:
            raise GeometryError(
                f'orientation must be one of {", ".join(ORIENTATIONS)}, got {self.orientation!r}')
        object.__setattr__(self, 'center', _point(self.center, 'center'))
        for name in ('anchors', 'attachments'):
            points = getattr(self, name)
            if len(points) != 2:
                raise GeometryError(f'{name} must hold two points, got {len(points)}')
            object.__setattr__(
                self, name, tuple(_point(p, f'{name}[{i}]') for i, p in enumerate(points)))

    @classmethod
    def from_preset(cls, preset=DEFAULT_PRESET, **overrides):
        if preset not in PRESETS:
            raise GeometryError(f'preset must be one of {", ".join(PRESETS)}, got {preset!r}')
        anchors, attachments = PRESETS[preset]
        return cls(**{'anchors': anchors, 'attachments': attachments, **overrides})

    def with_orientation(self, orientation):
        return replace(self, orientation=orientation)

    def as_dict(self):
        """Plain JSON-able values (what the IK node publishes on vcable_config)."""
        return {'m': self.m, 'n': self.n, 'center': list(self.center),
                'anchors': [list(p) for p in self.anchors],
                'attachments': [list(p) for p in self.attachments],
                'orientation': self.orientation}

    @classmethod
    def from_dict(cls, values):
        """The inverse of as_dict; GeometryError for missing or bad values."""
        try:
            return cls(m=values['m'], n=values['n'], center=tuple(values['center']),
                       anchors=tuple(map(tuple, values['anchors'])),
                       attachments=tuple(map(tuple, values['attachments'])),
                       orientation=values['orientation'])
        except (KeyError, TypeError) as error:
            raise GeometryError(f'geometry needs m, n, center, anchors, attachments and '
                                f'orientation ({error!r})') from None

    @property
    def semi_axes(self):
        """(a, b) = (m + n, n): the ellipse's semi-axes along X and Y."""
        return self.m + self.n, self.n


class Trammel(NamedTuple):
    """Positions of the cross-slide at one phase (base frame, metres)."""

    slider_x: np.ndarray   # slider on the X axis
    slider_y: np.ndarray   # slider on the Y axis
    platform: np.ndarray   # platform centre P on the ellipse
    centre: np.ndarray     # instantaneous centre of the rod, on the circle of radius m


def trammel(geometry, alpha):
    """Cross-slide positions at phase α (scalar)."""
    c = np.asarray(geometry.center)
    ca, sa = math.cos(alpha), math.sin(alpha)
    a, b = geometry.semi_axes
    m = geometry.m
    return Trammel(
        slider_x=c + (m * ca, 0.0),
        slider_y=c + (0.0, m * sa),
        platform=c + (a * ca, -b * sa),
        centre=c + (m * ca, m * sa),
    )


class CableModel:
    """l, l̇, l̈ of both cables, and the Jacobian of Eq. (27), for one geometry.

    One `_evaluate` holds the formulas; `sample` feeds it floats and `math`,
    `batch` feeds it arrays and numpy.
    """

    def __init__(self, geometry):
        self.geometry = geometry
        self._a, self._b = geometry.semi_axes
        self._cx, self._cy = geometry.center
        (self._a1x, self._a1y), (self._a2x, self._a2y) = geometry.anchors
        (self._b1x, self._b1y), (self._b2x, self._b2y) = geometry.attachments
        self._tangent = geometry.orientation == 'tangent'

    # -- the model -----------------------------------------------------------------

    def _pose(self, cos, sin, sqrt, alpha):
        """p, p', p'' (per unit phase) and cos γ, sin γ, γ', γ'' along the ellipse."""
        a, b = self._a, self._b
        ca, sa = cos(alpha), sin(alpha)
        px, py = self._cx + a * ca, self._cy - b * sa
        dpx, dpy = -a * sa, -b * ca
        ddpx, ddpy = -a * ca, b * sa
        if self._tangent:
            # Platform axis along the ellipse tangent (Eq. 21 with the sign of Eq. 31).
            d = a * a * sa * sa + b * b * ca * ca
            root = sqrt(d)
            cg, sg = a * sa / root, b * ca / root
            dg = -a * b / d
            ddg = 2.0 * a * b * (a * a - b * b) * sa * ca / (d * d)
        else:
            # Platform rigid with the trammel rod: γ = −α.
            cg, sg, dg, ddg = ca, -sa, -1.0, 0.0
        return px, py, dpx, dpy, ddpx, ddpy, cg, sg, dg, ddg

    def _evaluate(self, cos, sin, sqrt, alpha, alpha_dot, alpha_ddot):
        px, py, dpx, dpy, ddpx, ddpy, cg, sg, dg, ddg = self._pose(cos, sin, sqrt, alpha)
        ad2 = alpha_dot * alpha_dot
        vx, vy = dpx * alpha_dot, dpy * alpha_dot
        w = dg * alpha_dot
        ax, ay = ddpx * ad2 + dpx * alpha_ddot, ddpy * ad2 + dpy * alpha_ddot
        wd = ddg * ad2 + dg * alpha_ddot
        w2 = w * w
        out = []
        for bx, by, anx, any_ in ((self._b1x, self._b1y, self._a1x, self._a1y),
                                  (self._b2x, self._b2y, self._a2x, self._a2y)):
            rbx, rby = cg * bx - sg * by, sg * bx + cg * by      # R(γ) b_i
            lx, ly = rbx + px - anx, rby + py - any_              # L_i, Eq. (18)
            length = sqrt(lx * lx + ly * ly)
            dlx, dly = vx - w * rby, vy + w * rbx                 # L̇_i = ω E R b_i + v
            speed = (lx * dlx + ly * dly) / length                # ρ_i · L̇_i, Eq. (25)
            ddlx = ax - wd * rby - w2 * rbx                       # L̈_i = ω̇ E R b_i − ω² R b_i + v̇
            ddly = ay + wd * rbx - w2 * rby
            # d/dt (l l̇ = L·L̇): l̇² + l l̈ = |L̇|² + L·L̈ (Eq. 30 drops the l̇²).
            accel = (dlx * dlx + dly * dly - speed * speed + lx * ddlx + ly * ddly) / length
            out.append((length, speed, accel))
        (l1, v1, a1), (l2, v2, a2) = out
        return l1, l2, v1, v2, a1, a2

    # -- entry points --------------------------------------------------------------

    def sample(self, alpha, alpha_dot, alpha_ddot):
        """One tick: (l1, l2, l̇1, l̇2, l̈1, l̈2) as floats."""
        return self._evaluate(math.cos, math.sin, math.sqrt, alpha, alpha_dot, alpha_ddot)

    def batch(self, alpha, alpha_dot, alpha_ddot):
        """Arrays of phases: (lengths, speeds, accels), each of shape (..., 2).

        The same `_evaluate` as `sample`, pass by pass over BATCH_CHUNK samples
        written into the outputs.
        """
        alpha, alpha_dot, alpha_ddot = (np.asarray(v, dtype=float)
                                        for v in (alpha, alpha_dot, alpha_ddot))
        shape = np.broadcast_shapes(alpha.shape, alpha_dot.shape, alpha_ddot.shape)
        size = math.prod(shape)
        # Flat inputs; a single value stays a scalar (no N-long copy of a constant).
        flat = [float(v.reshape(-1)[0]) if v.size == 1 else
                np.broadcast_to(v, shape).reshape(-1) for v in (alpha, alpha_dot, alpha_ddot)]
        if all(isinstance(v, float) for v in flat):
            flat[0] = np.full(size, flat[0])
        outputs = tuple(np.empty(shape + (2,)) for _ in range(3))
        flat_outputs = [o.reshape(-1, 2) for o in outputs]
        for start in range(0, size, BATCH_CHUNK):
            stop = min(start + BATCH_CHUNK, size)
            part = [v if isinstance(v, float) else v[start:stop] for v in flat]
            values = self._evaluate(np.cos, np.sin, np.sqrt, *part)
            for k, value in enumerate(values):   # l1, l2, v1, v2, a1, a2
                flat_outputs[k // 2][start:stop, k % 2] = value
        return outputs

    def derivatives(self, alpha):
        """l, l′ = ∂l/∂α and l″ = ∂²l/∂α² at the phases α, each of shape α.shape + (2,):
        `batch` at α̇ = 1, α̈ = 0, or for a scalar α `sample` (numpy's per-call overhead
        would be most of the cost; an array, even of one phase, always goes through numpy,
        so a phase gives the same bits in any batch)."""
        if np.ndim(alpha) != 0:
            return self.batch(alpha, 1.0, 0.0)
        l1, l2, d1, d2, dd1, dd2 = self.sample(float(alpha), 1.0, 0.0)
        return np.array((l1, l2)), np.array((d1, d2)), np.array((dd1, dd2))

    def jacobian(self, alpha):
        """J of Eq. (27), shape (..., 2, 3), acting on [v_x, v_y, ω]."""
        alpha = np.asarray(alpha, dtype=float)
        px, py, _, _, _, _, cg, sg, _, _ = self._pose(np.cos, np.sin, np.sqrt, alpha)
        rows = []
        for (bx, by), (anx, any_) in zip(self.geometry.attachments, self.geometry.anchors):
            rbx, rby = cg * bx - sg * by, sg * bx + cg * by
            lx, ly = rbx + px - anx, rby + py - any_
            length = np.sqrt(lx * lx + ly * ly)
            rx, ry = lx / length, ly / length
            rows.append(np.stack((rx, ry, rbx * ry - rby * rx), -1))
        return np.stack(rows, -2)

    def attachment_points(self, alpha):
        """World positions of the attachments B_i = R(γ) b_i + p at phase α, shape (..., 2, 2)."""
        alpha = np.asarray(alpha, dtype=float)
        px, py, _, _, _, _, cg, sg, _, _ = self._pose(np.cos, np.sin, np.sqrt, alpha)
        return np.stack([np.stack((cg * bx - sg * by + px, sg * bx + cg * by + py), -1)
                         for bx, by in self.geometry.attachments], -2)

    def path_tangent(self, alpha):
        """t = [p'; γ'] (per unit phase), shape (..., 3): [v; ω] = t α̇."""
        alpha = np.asarray(alpha, dtype=float)
        _, _, dpx, dpy, _, _, _, _, dg, _ = self._pose(np.cos, np.sin, np.sqrt, alpha)
        return np.stack(np.broadcast_arrays(dpx, dpy, dg), -1)

    def phase_from_lengths(self, lengths, grid=2048, iterations=20, candidates=4):
        """The phase that best explains measured lengths (N, 2), and the residual.

        The residual is the distance in cable space (m) from the measurement to
        the nearest pose on the ellipse.  A coarse grid over one cycle finds the
        basins: the `candidates` best local minima of the grid distance, since
        the cable-space curve can pass closer to itself than the grid spacing
        (the nearest grid point may lie on the wrong branch).  Newton steps on
        |l(α) − l_meas|² refine each from half a grid step either side (a grid
        point can sit exactly where dl/dα = 0, where Newton cannot move), and the
        refined phase with the smallest residual wins.  dl/dα and d²l/dα² are
        the model's l̇ and l̈ at α̇ = 1, α̈ = 0.
        """
        measured = np.atleast_2d(np.asarray(lengths, dtype=float))
        alpha, residual = self._pose_candidates(measured, grid, iterations, candidates)
        choice = np.argmin(residual, axis=1)
        rows = np.arange(len(measured))
        return alpha[rows, choice], residual[rows, choice]

    def poses_within(self, lengths, tolerance, grid=2048, iterations=20, candidates=4):
        """Every distinct pose within `tolerance` (m, in cable space) of one measurement
        (2,): [(phase, residual)], nearest first.  Two or more where the cable-space curve
        passes within the tolerance of itself (paper_text's crosses itself at lengths
        0.45196, 0.78515 m, phases 0.561 and 4.186 rad): the lengths alone do not tell
        the mechanism's pose there.  Poses closer in phase than a few grid steps are one."""
        alpha, residual = (a[0] for a in self._pose_candidates(
            np.atleast_2d(np.asarray(lengths, dtype=float)), grid, iterations, candidates))
        poses = []
        for k in np.argsort(residual):
            if residual[k] > tolerance:
                break
            if all(abs((alpha[k] - other + np.pi) % (2.0 * np.pi) - np.pi)
                   > 4.0 * (2.0 * np.pi / grid) for other, _ in poses):
                poses.append((float(alpha[k]), float(residual[k])))
        return poses

    def _pose_candidates(self, measured, grid, iterations, candidates):
        """phase_from_lengths' refined candidates of measurements (N, 2): phases in
        [0, 2π) and residuals, each (N, 2·candidates)."""
        if measured.ndim != 2 or measured.shape[-1] != 2:
            raise ValueError(f'lengths must have shape (N, 2), got {measured.shape}')
        spacing = 2.0 * np.pi / grid
        phases = np.arange(grid) * spacing
        table, _, _ = self.batch(phases, 0.0, 0.0)
        # |l_grid − l_meas|² without an N × grid × 2 temporary.
        distance2 = (measured[:, None, 0] - table[None, :, 0]) ** 2
        distance2 += (measured[:, None, 1] - table[None, :, 1]) ** 2
        local_min = ((distance2 <= np.roll(distance2, 1, axis=1))
                     & (distance2 <= np.roll(distance2, -1, axis=1)))
        k = min(candidates, grid)
        best = np.argpartition(np.where(local_min, distance2, np.inf), k - 1, axis=1)[:, :k]
        alpha = (phases[best][..., None] + np.array([-0.5, 0.5]) * spacing).reshape(-1)
        target = np.repeat(measured, 2 * k, axis=0)
        alpha = self.refine_phase(alpha, target, iterations, 2.0 * spacing)
        length, _, _ = self.batch(alpha, 0.0, 0.0)
        residual = np.linalg.norm(length - target, axis=-1).reshape(len(measured), 2 * k)
        return np.mod(alpha.reshape(len(measured), 2 * k), 2.0 * np.pi), residual

    def refine_phase(self, alpha, lengths, iterations, max_step):
        """`iterations` Newton steps on |l(α) − lengths|² from the phases `alpha` (N,) toward
        the lengths (N, 2), each step clipped to ±max_step (a local search: it stays on the
        branch of the curve it starts on).  Where the curvature of the distance is not
        positive (off the curve, past its centre of curvature) the Gauss-Newton step."""
        for _ in range(iterations):
            length, d_length, dd_length = self.derivatives(alpha)
            error = length - lengths
            gradient = np.sum(error * d_length, -1)
            gauss_newton = np.sum(d_length * d_length, -1)
            curvature = gauss_newton + np.sum(error * dd_length, -1)
            curvature = np.where(curvature > 0, curvature, gauss_newton)
            step = np.where(curvature > 0, gradient / np.where(curvature > 0, curvature, 1.0),
                            0.0)
            alpha = alpha - np.clip(step, -max_step, max_step)
        return alpha
