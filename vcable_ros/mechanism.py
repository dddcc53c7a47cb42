"""Mechanism files and the mobility report of docs/design/mechanisms.md.

`load_mechanism` reads the YAML format strictly: any bad input raises one
`MechanismError` whose one-line message names the joint (index and type) and
the field.  `analyse` computes every term of the modified Grübler–Kutzbach
formula from the geometry at the configuration given, twice for the platform:
by loop closure over the whole joint graph, and by the paper's constraint-screw
method over the limbs (§3).  Nothing here imports rclpy.
"""

import math
from collections import deque
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import yaml

from . import screws
from .screws import JOINT_FREEDOMS, RANK_RTOL, Gap, round_off

# A kept singular value below this (relative to the largest) marks a configuration
# close to one where the rank, and so the mobility, changes.
NEAR_SINGULAR_RTOL = 1e-4
# Second-order closure residual (dimensionless) above which a first-order motion
# does not extend to a finite one: the configuration is a singular point.  Round-off
# leaves `round_off` times the O(1) bracket terms: below 1e-8 for matrices of up to 500
# rows or columns while no kept value is near-singular, far below this.
SECOND_ORDER_TOL = 1e-6
# The most SVDs an analysis chains, each taking the last one's basis: the constraint
# method's limb closure, limb twists, limb wrenches, their union and its reciprocal
# (loop closure chains three: the null space, the platform twists, the wrenches).
CHAINED_DECISIONS = 5
# The report writes entries smaller than this (m, or 1 for directions) as 0, for reading.
WRITTEN_ZERO = 1e-12
# Body twists over an orthonormal null space of unit joint twists are O(1): their
# ranks are measured against 1, so a body that does not move gets rank 0.
UNIT = 1.0

TOP_KEYS = ('name', 'ground', 'platform', 'joints')
COMMON_KEYS = ('type', 'from', 'to', 'name')
# The geometric keys each joint type takes; P's point is optional.
JOINT_KEYS = {
    'R': ('point', 'axis'),
    'P': ('axis', 'point'),
    'H': ('point', 'axis', 'pitch'),
    'C': ('point', 'axis'),
    'U': ('point', 'axes'),
    'S': ('point',),
}
OPTIONAL_KEYS = {('P', 'point'), ('R', 'name'), ('P', 'name'), ('H', 'name'), ('C', 'name'),
                 ('U', 'name'), ('S', 'name')}
ZERO_AXIS = 1e-12
# Two sphere centres closer than this (relative to the length scale) are one point.
COINCIDENT_RTOL = 1e-9
PARALLEL_SINE = 1e-9


class MechanismError(ValueError):
    """A mechanism file that cannot be analysed; one line naming the joint and field."""


@dataclass(frozen=True)
class Joint:
    index: int
    type: str
    parent: str          # the `from` body
    child: str           # the `to` body
    point: tuple         # (x, y, z) or None (a P without a point)
    axes: tuple          # one axis (R, P, H, C), two (U), none (S)
    pitch: float = 0.0   # H only, m/rad
    label: str = None

    @property
    def freedoms(self):
        return JOINT_FREEDOMS[self.type]

    @cached_property
    def twists(self):
        """(f, 6) unit twists of `child` relative to `parent`, ground frame."""
        return screws.joint_twists(self.type, self.point, self.axes, self.pitch)

    def describe(self):
        return f'joints[{self.index}] ({self.type})'


@dataclass(frozen=True)
class Mechanism:
    name: str
    ground: str
    platform: str
    joints: tuple

    @property
    def bodies(self):
        """Body names, ground first, then in order of first use."""
        names = {self.ground: None}
        for joint in self.joints:
            names.setdefault(joint.parent)
            names.setdefault(joint.child)
        return tuple(names)


# -- loading ------------------------------------------------------------------------

def _number(value, where, field):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MechanismError(f'{where}: {field} must be a number, got {value!r}')
    if not math.isfinite(value):
        raise MechanismError(f'{where}: {field} must be finite, got {value!r}')
    return float(value)


def _vector(value, where, field):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise MechanismError(f'{where}: {field} must be a list of 3 numbers [x, y, z], '
                             f'got {value!r}')
    return tuple(_number(v, where, field) for v in value)


def _axis(value, where, field):
    axis = _vector(value, where, field)
    if math.hypot(*axis) < ZERO_AXIS:
        raise MechanismError(f'{where}: {field} is a zero vector')
    return axis


def _body_name(entry, key, where):
    if key not in entry:
        raise MechanismError(f'{where}: {key!r} is missing')
    value = entry[key]
    if not isinstance(value, str) or not value:
        raise MechanismError(f'{where}: {key!r} must be a body name, got {value!r}')
    return value


def _joint(index, entry):
    if not isinstance(entry, dict):
        raise MechanismError(f'joints[{index}]: must be a mapping with type, from, to, ..., '
                             f'got {entry!r}')
    kind = entry.get('type')
    if kind is None:
        raise MechanismError(f'joints[{index}]: \'type\' is missing')
    if kind not in JOINT_KEYS:
        raise MechanismError(f'joints[{index}]: \'type\' must be one of '
                             f'{", ".join(JOINT_KEYS)}, got {kind!r}')
    where = f'joints[{index}] ({kind})'
    allowed = COMMON_KEYS + JOINT_KEYS[kind]
    for key in entry:
        if key not in allowed:
            raise MechanismError(f'{where}: unknown key {key!r} (a {kind} joint takes '
                                 f'{", ".join(allowed)})')
    for key in JOINT_KEYS[kind]:
        if key not in entry and (kind, key) not in OPTIONAL_KEYS:
            raise MechanismError(f'{where}: {key!r} is missing')
    parent, child = _body_name(entry, 'from', where), _body_name(entry, 'to', where)
    if parent == child:
        raise MechanismError(f'{where}: \'from\' and \'to\' are the same body {parent!r}')
    point = _vector(entry['point'], where, "'point'") if 'point' in entry else None
    if kind == 'U':
        axes = entry['axes']
        if not isinstance(axes, (list, tuple)) or len(axes) != 2:
            raise MechanismError(f"{where}: 'axes' must be a list of two axes, got {axes!r}")
        axes = tuple(_axis(a, where, f"'axes'[{i}]") for i, a in enumerate(axes))
        sine = (np.linalg.norm(np.cross(*axes))
                / (np.linalg.norm(axes[0]) * np.linalg.norm(axes[1])))
        if sine < PARALLEL_SINE:
            raise MechanismError(f"{where}: 'axes' are parallel; a U needs two distinct axes")
    elif kind == 'S':
        axes = ()
    else:
        axes = (_axis(entry['axis'], where, "'axis'"),)
    pitch = _number(entry['pitch'], where, "'pitch'") if kind == 'H' else 0.0
    label = entry.get('name')
    if label is not None and not isinstance(label, str):
        raise MechanismError(f"{where}: 'name' must be text, got {label!r}")
    return Joint(index, kind, parent, child, point, axes, pitch, label)


def _read(source):
    if isinstance(source, dict):
        return source, 'mechanism'
    path = Path(source)
    try:
        text = path.read_text()
    except OSError as error:
        raise MechanismError(f'cannot read {path}: {error.strerror or error}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        at = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        problem = getattr(error, 'problem', None) or 'syntax error'
        raise MechanismError(f'{path}: invalid YAML{at}: {problem}') from None
    if not isinstance(data, dict):
        raise MechanismError(f'{path}: must be a YAML mapping with name, ground, platform, joints')
    return data, path.stem


def load_mechanism(source):
    """A `Mechanism` from a YAML file path or an already parsed dict."""
    data, default_name = _read(source)
    for key in data:
        if key not in TOP_KEYS:
            raise MechanismError(f'unknown top-level key {key!r} (expected {", ".join(TOP_KEYS)})')
    for key in ('ground', 'platform', 'joints'):
        if key not in data:
            raise MechanismError(f'{key!r} is missing')
    ground = _body_name(data, 'ground', 'mechanism')
    platform = _body_name(data, 'platform', 'mechanism')
    if ground == platform:
        raise MechanismError(f"'platform' must differ from 'ground' (both {ground!r})")
    entries = data['joints']
    if not isinstance(entries, list) or not entries:
        raise MechanismError(f"'joints' must be a non-empty list, got {entries!r}")
    joints = tuple(_joint(i, entry) for i, entry in enumerate(entries))
    name = data.get('name', default_name)
    if not isinstance(name, str):
        raise MechanismError(f"'name' must be text, got {name!r}")
    mechanism = Mechanism(name, ground, platform, joints)
    _check_connected(mechanism)
    return mechanism


def _check_connected(mechanism):
    bodies = mechanism.bodies
    for role in ('ground', 'platform'):
        name = getattr(mechanism, role)
        if not any(name in (j.parent, j.child) for j in mechanism.joints):
            raise MechanismError(f"{role!r}: body {name!r} is not used by any joint")
    graph = _Graph.of(mechanism)
    routes = _tree_routes(graph, 0)
    for joint in mechanism.joints:
        for key, body in (('from', joint.parent), ('to', joint.child)):
            if routes[bodies.index(body)] is None:
                raise MechanismError(f'{joint.describe()}: {key!r} body {body!r} is not '
                                     f'connected to the ground {mechanism.ground!r}')


# -- the joint graph ----------------------------------------------------------------

@dataclass(frozen=True)
class _Graph:
    """Bodies as indices (ground 0), joints as (parent, child) index pairs."""

    bodies: tuple
    ends: tuple          # per joint: (parent index, child index)
    columns: tuple       # per joint: its twist columns, an index array

    @classmethod
    def of(cls, mechanism):
        bodies = mechanism.bodies
        index = {name: i for i, name in enumerate(bodies)}
        ends = tuple((index[j.parent], index[j.child]) for j in mechanism.joints)
        stops = np.cumsum([0] + [j.freedoms for j in mechanism.joints])
        columns = tuple(np.arange(a, b) for a, b in zip(stops[:-1], stops[1:]))
        return cls(bodies, ends, columns)


def _tree_routes(graph, root, joints=None):
    """Per body, the joints (index, ±1) of a spanning-tree path from `root`; None if unreached.

    +1 where the path crosses a joint from its `from` to its `to` body.  Only
    `joints` (default all) are used.
    """
    joints = range(len(graph.ends)) if joints is None else joints
    neighbours = {}
    for j in joints:
        a, b = graph.ends[j]
        neighbours.setdefault(a, []).append((j, b, 1))
        neighbours.setdefault(b, []).append((j, a, -1))
    routes = [None] * len(graph.bodies)
    routes[root] = ()
    queue = deque([root])
    while queue:
        body = queue.popleft()
        for j, other, sign in neighbours.get(body, ()):
            if routes[other] is None:
                routes[other] = routes[body] + ((j, sign),)
                queue.append(other)
    return routes


def _fundamental_loops(graph, routes, joints):
    """One loop per chord of the spanning tree: the ordered (joint, ±1) sequence around it."""
    tree = {j for route in routes if route for j, _ in route}
    loops = []
    for j in joints:
        if j in tree:
            continue
        a, b = graph.ends[j]
        out, back = routes[a], routes[b]
        shared = 0
        while shared < min(len(out), len(back)) and out[shared] == back[shared]:
            shared += 1
        loops.append(out[shared:] + ((j, 1),) + tuple((k, -s) for k, s in reversed(back[shared:])))
    return loops


def _signed_columns(graph, sequence, n_columns):
    """(n_columns,) ±1 weights of a joint sequence, and its ordered (column, sign) list."""
    weights = np.zeros(n_columns)
    ordered = []
    for j, sign in sequence:
        cols = graph.columns[j]
        weights[cols] = sign
        # Crossed backwards, a multi-freedom joint's twists come in reverse order.
        ordered.extend((c, sign) for c in (cols if sign > 0 else cols[::-1]))
    return weights, ordered


@dataclass(frozen=True)
class _Closure:
    """Loop closure of (part of) the graph on dimensionless unit-column twists."""

    loops: list          # ordered (column, sign) lists
    matrix: np.ndarray   # (6L, F)
    null: np.ndarray     # (F, m) joint rates the loops allow
    rank: int
    gap: Gap
    paths: np.ndarray    # (bodies, F) ±1: tree path from the root to each body


def _closure(graph, twists, joints=None, rtol=RANK_RTOL):
    joints = range(len(graph.ends)) if joints is None else list(joints)
    routes = _tree_routes(graph, 0, joints)
    n_columns = len(twists)
    loops = [_signed_columns(graph, s, n_columns)
             for s in _fundamental_loops(graph, routes, joints)]
    weights = np.array([w for w, _ in loops]).reshape(len(loops), n_columns)
    # Loop ℓ: Σ_k w_ℓk $_k q̇_k = 0, six rows per loop.
    matrix = (weights[:, None, :] * twists.T[None]).reshape(-1, n_columns)
    used = np.zeros(n_columns, bool)
    for j in joints:
        used[graph.columns[j]] = True
    null, rank, gap = screws.null_space(matrix[:, used], rtol)
    full_null = np.zeros((n_columns, null.shape[1]))
    full_null[used] = null
    paths = np.array([_signed_columns(graph, r or (), n_columns)[0] for r in routes])
    return _Closure([o for _, o in loops], matrix, full_null, rank, gap, paths)


def _body_twists(closure, twists, body):
    """(6, m) twists of one body (relative to the root) over the closure's null space."""
    return (closure.paths[body][:, None] * twists).T @ closure.null


def _orthonormal_joint_twists(raw, graph):
    """Each joint's twists replaced by an orthonormal basis of their span, and the map back.

    A change of joint-rate units or of an S joint's three axes then only mixes
    a joint's columns orthogonally, so no singular value depends on them (nor
    on the frame).  Returns (twists (F, 6), rates (F, F)) with q̇_raw = rates · q̇.
    """
    twists = np.empty_like(raw)
    rates = np.zeros((len(raw), len(raw)))
    by_freedoms = {}
    for cols in graph.columns:
        by_freedoms.setdefault(len(cols), []).append(cols)
    for group in by_freedoms.values():
        cols = np.array(group)                                   # (joints, f)
        u, singular_values, vt = np.linalg.svd(raw[cols], full_matrices=False)
        twists[cols] = vt
        rows, columns = cols[:, :, None], cols[:, None, :]
        rates[rows, columns] = u / singular_values[:, None, :]
    return twists, rates


def _second_order_defect(closure, twists, rates):
    """Largest second-order closure residual over first-order motions (dimensionless).

    Around a loop, d/dt Σ s_k $_k q̇_k = Σ s_k $_k q̈_k + Σ_{i<k} s_i s_k q̇_i q̇_k [$_i, $_k]
    (a joint screw moves with the body before it), on the joints' own unit twists
    (`rates` maps the closure's joint rates to theirs).  A first-order motion q̇
    extends to a finite one only if the bracket term lies in the range of the
    closure matrix; at a regular configuration that holds for every q̇.
    """
    null = rates @ closure.null
    if not closure.loops or null.shape[1] == 0:
        return 0.0
    left, _, _ = screws.null_space(closure.matrix.T)
    if left.shape[1] == 0:
        return 0.0
    brackets = screws.bracket(twists[:, None], twists[None, :])        # (F, F, 6)
    forms = []
    for ordered in closure.loops:
        cols = np.array([c for c, _ in ordered])
        signs = np.array([s for _, s in ordered], float)
        weight = np.triu(np.outer(signs, signs), 1)
        pairs = weight[:, :, None] * brackets[cols][:, cols]           # (p, p, 6)
        along = null[cols]                                             # (p, m)
        forms.append(np.einsum('ika,ip,kq->apq', pairs, along, along))
    forms = np.concatenate(forms)                                      # (6L, m, m)
    projected = np.einsum('ar,apq->rpq', left, forms)
    return float(np.max(np.abs(projected + projected.transpose(0, 2, 1))) / 2)


# -- reporting -----------------------------------------------------------------------

def _canonical(system, rtol=RANK_RTOL):
    """A readable basis of a dimensionless orthonormal screw system.

    Rows with a primary part s first (orthogonal s, |s| = 1, free of the pure
    dual part), then the pure duals (s = 0; orthonormal s⁰): for twists,
    rotations/screw motions then translations; for wrenches, forces then couples.
    """
    if len(system) == 0:
        return system, 0
    u, primary, _ = np.linalg.svd(system[:, :3])
    rotated = u.T @ system
    n_primary = int(np.count_nonzero(primary > rtol))
    pure = rotated[n_primary:]
    pure_dual, _ = screws.row_space(pure[:, 3:], rtol)
    heads = rotated[:n_primary]
    heads = heads - (heads[:, 3:] @ pure_dual.T) @ np.hstack((np.zeros_like(pure_dual), pure_dual))
    heads = heads / np.linalg.norm(heads[:, :3], axis=1, keepdims=True)
    rows = np.vstack((heads, np.hstack((np.zeros_like(pure_dual), pure_dual))))
    # Sign: the largest component of each row's leading part positive.
    lead = np.where(np.arange(len(rows))[:, None] < n_primary, rows[:, :3], rows[:, 3:])
    signs = np.sign(lead[np.arange(len(rows)), np.argmax(np.abs(lead), axis=1)])
    return rows * signs[:, None], n_primary


def _axes(canonical, n_rotations, frame):
    """Motion label and axes of a canonical dimensionless twist basis."""
    axes, counts = [], {'R': 0, 'H': 0, 'T': 0}
    for row in canonical[:n_rotations]:
        w, v = row[:3], row[3:]
        h = float(w @ v)                      # |w| = 1; dimensionless pitch
        kind = 'H' if abs(h) > 1e-9 else 'R'
        point = frame.origin + frame.scale * np.cross(w, v)   # foot from the mechanism's origin
        entry = {'kind': kind, 'direction': _rows([w])[0], 'point': _rows([point])[0]}
        if kind == 'H':
            entry['pitch'] = h * frame.scale
        axes.append(entry)
        counts[kind] += 1
    for row in canonical[n_rotations:]:
        axes.append({'kind': 'T', 'direction': _rows([row[3:]])[0], 'point': None})
        counts['T'] += 1
    if n_rotations > 1:
        # Several rotations: the listed axes are one basis; their pitches are not unique.
        counts = {'R': n_rotations, 'T': counts['T']}
    label = ''.join(f'{n}{k}' for k, n in counts.items() if n)
    return label or 'none', axes


@dataclass(frozen=True)
class _Frame:
    """Origin and length scale that make screws dimensionless: the joints' centroid and
    their largest distance from it, so both follow the mechanism in any frame."""

    origin: np.ndarray
    scale: float

    @classmethod
    def of(cls, mechanism):
        points = np.array([j.point for j in mechanism.joints if j.point is not None]
                          or [(0.0, 0.0, 0.0)])
        origin = points.mean(axis=0)
        scale = float(np.max(np.linalg.norm(points - origin, axis=1)))
        return cls(origin, scale if scale > 0 else 1.0)

    def physical(self, rows, n_primary):
        """Canonical rows in the ground frame and SI units, pure duals of unit length."""
        rows = screws.dimensional(rows, self.scale, self.origin)
        rows[n_primary:] /= np.linalg.norm(rows[n_primary:, 3:], axis=1, keepdims=True)
        return rows


def _worst(gaps):
    kept = [g.smallest_kept for g in gaps if g.smallest_kept is not None]
    dropped = [g.largest_dropped for g in gaps if g.largest_dropped is not None]
    return Gap(min(kept) if kept else None, max(dropped) if dropped else None)


def _rows(array, tiny=WRITTEN_ZERO):
    """Nested lists for JSON, round-off below `tiny` written as 0."""
    array = np.where(np.abs(array) < tiny, 0.0, array)
    return [[float(x) for x in row] for row in array]


def _limbs(mechanism, graph):
    """Limbs: per connected group of bodies between ground and platform, its joints.

    A joint straight from ground to platform is a limb on its own.  Groups that
    touch only one of the two constrain nothing on the platform and are left out.
    """
    ground, platform = 0, graph.bodies.index(mechanism.platform)
    inner = {}
    for j, (a, b) in enumerate(graph.ends):
        for body in (a, b):
            if body not in (ground, platform):
                inner.setdefault(body, set()).add(j)
    limbs, seen = [], set()
    for start in inner:
        if start in seen:
            continue
        group, joints, queue = {start}, set(), deque([start])
        while queue:
            body = queue.popleft()
            for j in inner[body]:
                joints.add(j)
                for other in graph.ends[j]:
                    if other not in (ground, platform) and other not in group:
                        group.add(other)
                        queue.append(other)
        seen |= group
        touched = {b for j in joints for b in graph.ends[j]}
        if ground in touched and platform in touched:
            limbs.append((sorted(group), sorted(joints)))
    limbs += [([], [j]) for j, ends in enumerate(graph.ends) if set(ends) == {ground, platform}]
    return limbs


def _constraint_method(mechanism, graph, twists, rtol):
    """The paper's §3: limb twist systems -> limb constraints -> union -> reciprocal.

    A limb with closed sub-loops is first reduced to its equivalent twist
    system: the platform twists its own loop closure allows.
    """
    platform = graph.bodies.index(mechanism.platform)
    limbs, constraints, gaps = [], [], []
    for group, joints in _limbs(mechanism, graph):
        closure = _closure(graph, twists, joints, rtol)
        limb_twists, twist_gap = screws.row_space(_body_twists(closure, twists, platform).T, rtol,
                                                  UNIT)
        limb_wrenches = screws.reciprocal_system(limb_twists, rtol=rtol)
        constraints.append(limb_wrenches.basis)
        gaps += [closure.gap, twist_gap, limb_wrenches.gap]
        limbs.append({'bodies': [graph.bodies[b] for b in group], 'joints': joints,
                      'closed_subloops': len(closure.loops), 'twist_rank': len(limb_twists),
                      'constraint_rank': limb_wrenches.rank})
    union, union_gap = screws.row_space(np.vstack(constraints), rtol)
    platform_twists = screws.reciprocal_system(union, rtol=rtol)
    return limbs, union, platform_twists, gaps + [union_gap, platform_twists.gap]


def _across(graph, joint, body):
    """The body at the other end of `joint` from `body`."""
    parent, child = graph.ends[joint]
    return child if body == parent else parent


def _spin_chains(mechanism, graph):
    """Per maximal chain of two-joint bodies (not ground, not platform): its joints in order
    along it, end to end, and its bodies, body k between joints k and k + 1."""
    platform = graph.bodies.index(mechanism.platform)
    degree = np.bincount(np.ravel(graph.ends), minlength=len(graph.bodies))
    links = {b for b in range(len(graph.bodies)) if degree[b] == 2 and b not in (0, platform)}
    touching = {b: [j for j, ends in enumerate(graph.ends) if b in ends] for b in links}
    chains, seen = [], set()
    for start in sorted(links):
        if start in seen:
            continue
        # Walk to one end of the chain, then collect it from there to the other end (a
        # chain cannot close on itself: it would not be connected to the ground).
        body, joint = start, touching[start][0]
        while _across(graph, joint, body) in links:
            body = _across(graph, joint, body)
            joint = next(j for j in touching[body] if j != joint)
        joints, bodies = [joint], []
        while body in links:
            bodies.append(body)
            joint = next(j for j in touching[body] if j != joint)
            joints.append(joint)
            body = _across(graph, joint, body)
        seen |= set(bodies)
        chains.append((joints, bodies))
    return chains


def _spin_twists(centre_a, centre_b, frame):
    """Dimensionless twists of a spin about the line through two sphere centres; all
    rotations about the point if the centres coincide (every line through it qualifies)."""
    line = np.subtract(centre_b, centre_a)
    if np.linalg.norm(line) <= COINCIDENT_RTOL * frame.scale:
        return screws.dimensionless(screws.spherical(centre_a), frame.scale, frame.origin)
    return screws.dimensionless(screws.revolute(centre_a, line), frame.scale, frame.origin)


def _local_freedoms(mechanism, graph, closure, twists, frame, rtol):
    """ζ (mechanisms.md): the dimension of the null-space motions in which every body is
    still except bodies of a chain of two-joint bodies with S joints at both ends, each
    spinning about the line through those two sphere centres.

    Every run of consecutive bodies of a chain between two of its S joints is such a
    chain (the S–S coupler of an R–S–S–R loop is one inside the R-ended chain), so a
    body may spin about any of its runs' lines.  Returns (ζ, Gap).
    """
    spins = {}
    for joints, bodies in _spin_chains(mechanism, graph):
        spheres = [k for k, j in enumerate(joints) if mechanism.joints[j].type == 'S']
        for i, first in enumerate(spheres):
            for last in spheres[i + 1:]:
                spin = _spin_twists(mechanism.joints[joints[first]].point,
                                    mechanism.joints[joints[last]].point, frame)
                for body in bodies[first:last]:
                    spins.setdefault(body, []).append(spin)
    # A body's twist must lie in the span of its spins: zero across their orthogonal
    # complement (all six directions for a body with none, so it stays still).
    conditions = []
    for body in range(1, len(graph.bodies)):
        across, _, _ = screws.null_space(np.vstack(spins.get(body, [np.zeros((0, 6))])), rtol)
        conditions.append(across.T @ _body_twists(closure, twists, body))
    _, rank, gap = screws.null_space(np.vstack(conditions), rtol, UNIT)
    return closure.null.shape[1] - rank, gap


def _same_span(a, b, rtol):
    if len(a) != len(b):
        return False
    if len(a) == 0:
        return True
    return len(screws.row_space(np.vstack((a, b)), rtol)[0]) == len(a)


def analyse(mechanism, rtol=RANK_RTOL):
    """The mobility report (mechanisms.md) of a `Mechanism`, a JSON-serialisable dict."""
    graph = _Graph.of(mechanism)
    frame = _Frame.of(mechanism)
    physical = np.vstack([j.twists for j in mechanism.joints])
    # Unit columns: the choice of rate units moves no rank, and keeps the SVD balanced.
    raw = screws.dimensionless(physical, frame.scale, frame.origin)
    twists, rates = _orthonormal_joint_twists(raw, graph)

    n, g, f = len(graph.bodies), len(mechanism.joints), len(twists)
    loops = g - n + 1
    _, all_rank, all_gap = screws.null_space(twists.T, rtol)
    common = 6 - all_rank
    order = 6 - common

    closure = _closure(graph, twists, rtol=rtol)
    mobility_space = closure.null.shape[1]
    platform = graph.bodies.index(mechanism.platform)
    local, local_gap = _local_freedoms(mechanism, graph, closure, twists, frame, rtol)
    redundant = order * loops - closure.rank
    dof = mobility_space - local

    platform_basis, platform_gap = screws.row_space(_body_twists(closure, twists, platform).T,
                                                    rtol, UNIT)
    wrenches = screws.reciprocal_system(platform_basis, rtol=rtol)
    twist_rows, n_rotations = _canonical(platform_basis, rtol)
    wrench_rows, n_forces = _canonical(wrenches.basis, rtol)
    motion, axes = _axes(twist_rows, n_rotations, frame)

    limbs, union, method_twists, method_gaps = _constraint_method(
        mechanism, graph, twists, rtol)
    method_rows, method_rotations = _canonical(method_twists.basis, rtol)

    decisions = {'all_twists': all_gap, 'loop_closure': closure.gap,
                 'local_freedoms': local_gap, 'platform_twists': platform_gap,
                 'constraint_wrenches': wrenches.gap}
    worst = _worst([*decisions.values(), *method_gaps])
    defect = _second_order_defect(closure, raw, rates)
    warnings = []
    if worst.smallest_kept is not None and worst.smallest_kept < NEAR_SINGULAR_RTOL:
        warnings.append(f'near-singular: a kept singular value is only {worst.smallest_kept:.3g} '
                        f'of the largest, the mobility changes close to this configuration')
    if defect > SECOND_ORDER_TOL:
        warnings.append(f'singular configuration: some first-order motions do not extend to '
                        f'second order (residual {defect:.3g}); dof counts instantaneous freedoms')
    platform_still = dof > 0 and len(platform_basis) == 0
    if platform_still:
        warnings.append(f'platform instantaneously still: the mechanism moves (dof {dof}) but '
                        f'the platform has no twist here, a singular configuration for it '
                        f'(a toggle or dead-centre position)')
    noise = round_off(max(6 * n, 6 * loops, f), worst.smallest_kept, CHAINED_DECISIONS)
    if worst.largest_dropped is not None and worst.largest_dropped > noise:
        warnings.append(f'a dropped singular value is {worst.largest_dropped:.3g} of the largest, '
                        f'above round-off ({noise:.2g}): the loops close only approximately')

    return {
        'name': mechanism.name,
        'dof': dof,
        'platform_dof': len(platform_basis),
        'local_dof': local,
        'common_constraints': common,
        'order': order,
        'redundant_constraints': redundant,
        'loops': loops,
        'bodies': n,
        'joints': g,
        'joint_freedoms': f,
        'gk_classic': 6 * (n - g - 1) + f,
        'gk_modified': order * (n - g - 1) + f + redundant - local,
        'platform_twists': _rows(frame.physical(twist_rows, n_rotations)),
        'constraint_wrenches': _rows(frame.physical(wrench_rows, n_forces)),
        'motion': motion,
        'axes': axes,
        'singular_values': worst._asdict(),
        'singular': bool(defect > SECOND_ORDER_TOL or platform_still
                         or (worst.smallest_kept is not None
                             and worst.smallest_kept < NEAR_SINGULAR_RTOL)),
        'platform_still': platform_still,
        'warnings': warnings,
        'rank_decisions': {k: v._asdict() for k, v in decisions.items()},
        'loop_closure_rank': closure.rank,
        'second_order_residual': defect,
        'length_scale': frame.scale,
        'constraint_method': {
            'limbs': limbs,
            'constraint_rank': len(union),
            'platform_dof': method_twists.rank,
            'platform_twists': _rows(frame.physical(method_rows, method_rotations)),
            'agrees_with_loop_closure': _same_span(method_twists.basis, platform_basis, rtol),
        },
    }
