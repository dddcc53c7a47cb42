"""Cable-space inverse: phase_from_lengths (issue 2)."""

import inspect
import math
import zlib

import numpy as np
import pytest

from support.cable_geometries import GEOMETRIES
from support.rounding import EPS, cable_length
from vcable_ros.kinematics import CableModel, Geometry


def round_off(geometry):
    """What a converged inverse leaves in the residual.

    The lengths it compares are each off by `cable_length` (the measured and the modelled).
    Newton's last steps are quadratic, far below that, except where l' = 0: there
    |l − l*|² is quartic in δα and each step (the curvature term included) leaves 2/3 of
    δα, so after the iterations from half a grid step the residual keeps ½|l''|δα².
    """
    defaults = inspect.signature(CableModel.phase_from_lengths).parameters
    grid, iterations = defaults['grid'].default, defaults['iterations'].default
    step = 2 * math.pi / grid * (2 / 3) ** iterations
    _, _, curvature = CableModel(geometry).batch(np.linspace(0, 2 * math.pi, 721), 1.0, 0.0)
    stalled = 0.5 * np.max(np.linalg.norm(curvature, axis=1)) * step ** 2
    return 2 * np.sqrt(2) * cable_length(geometry)[0] + stalled


def wrap(angle):
    return np.angle(np.exp(1j * angle))


def mirror_symmetric(geometry):
    """Rod model, centre, anchors and attachments on the X axis: the whole mechanism is
    symmetric about X, so α and −α give the same lengths and the inverse can only tell ±α."""
    points = (geometry.center, *geometry.anchors, *geometry.attachments)
    return geometry.orientation == 'rod' and all(y == 0.0 for _, y in points)


@pytest.mark.parametrize('name', GEOMETRIES)
def test_round_trip(name):
    geometry = GEOMETRIES[name]
    c = CableModel(geometry)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    alpha = np.concatenate([rng.uniform(0.0, 2 * math.pi, 3000),
                            np.linspace(0.0, 2 * math.pi, 64, endpoint=False)])   # grid points
    lengths, _, _ = c.batch(alpha, 0.0, 0.0)
    found, residual = c.phase_from_lengths(lengths)
    assert found.shape == residual.shape == alpha.shape
    assert np.all((0.0 <= found) & (found < 2 * math.pi))
    noise = round_off(geometry)
    assert np.max(residual) <= noise
    again, _, _ = c.batch(found, 0.0, 0.0)
    assert np.max(np.abs(again - lengths)) <= noise + cable_length(geometry)[0]
    # Phase: exact where the map α -> l is locally injective (|dl/dα| not small): off by the
    # residual over |dl/dα| (first order; the phase's own rounding 2π·eps besides).
    _, dl_dalpha, _ = c.batch(alpha, 1.0, 0.0)
    slope = np.linalg.norm(dl_dalpha, axis=1)
    injective = slope > 1e-3
    error = np.abs(wrap(found - alpha))
    if mirror_symmetric(geometry):
        # cos and sin of ±α agree to 1 ulp each: two lengths' rounding apart at most.
        np.testing.assert_allclose(c.batch(-alpha, 0, 0)[0], lengths, rtol=0,
                                   atol=2 * cable_length(geometry)[0])
        error = np.minimum(error, np.abs(wrap(found + alpha)))
    assert injective.mean() > 0.95
    assert np.all(error[injective] <= 2 * noise / slope[injective] + 4 * np.pi * EPS)


def test_tangent_model_tells_the_halves_apart():
    """The default (tangent) map is not mirror symmetric: α and −α give different lengths."""
    c = CableModel(Geometry())
    alpha = np.linspace(0.1, 3.0, 30)
    up, _, _ = c.batch(alpha, 0, 0)
    down, _, _ = c.batch(-alpha, 0, 0)
    assert np.min(np.linalg.norm(up - down, axis=1)) > 1e-2
    found, _ = c.phase_from_lengths(down)
    _, slope, _ = c.batch(-alpha, 1.0, 0.0)
    error = 2 * round_off(c.geometry) / np.linalg.norm(slope, axis=1) + 4 * np.pi * EPS
    assert np.all(np.abs(wrap(found + alpha)) <= error)


@pytest.mark.parametrize('name', ['paper_text-tangent', 'paper_eq20-rod'])
def test_noise_gives_a_small_residual_and_a_near_phase(name):
    c = CableModel(GEOMETRIES[name])
    rng = np.random.default_rng(5)
    alpha = rng.uniform(0.0, 2 * math.pi, 500)
    lengths, _, _ = c.batch(alpha, 0.0, 0.0)
    noise = rng.normal(0.0, 1e-5, lengths.shape)
    _, residual = c.phase_from_lengths(lengths + noise)
    # No farther than the pose the lengths came from.
    assert np.all(residual <= np.linalg.norm(noise, axis=1) + round_off(c.geometry))


@pytest.mark.parametrize('name', GEOMETRIES)
def test_impossible_lengths_report_a_large_residual(name):
    c = CableModel(GEOMETRIES[name])
    impossible = np.array([[0.0, 0.0], [2.0, 2.0], [0.01, 1.4], [1.4, 0.01], [3.0, 0.5]])
    _, residual = c.phase_from_lengths(impossible)
    # The true distance from each point to the cable-space curve, on a dense grid.
    grid = np.linspace(0.0, 2 * math.pi, 200001)
    curve, dl, ddl = c.batch(grid, 1.0, 0.0)
    distance = np.min(np.linalg.norm(curve[None] - impossible[:, None], axis=-1), axis=1)
    assert np.all(distance > 0.05)
    noise = round_off(c.geometry)
    assert np.all(residual <= distance + noise)       # the nearest pose, not just any pose
    # The grid's minimum is within half a step Δ of the true one, where the distance d(α)
    # is quadratic: it overestimates by ≤ Δ²/8 · max d'', d'' ≤ |l'|²/d + |l''|.
    curvature = (np.max(np.sum(dl * dl, -1)) / distance
                 + np.max(np.linalg.norm(ddl, axis=-1)))
    assert np.all(residual >= distance - (grid[1] ** 2 / 8 * curvature + noise))


def test_bad_shape_raises():
    c = CableModel(Geometry())
    with pytest.raises(ValueError, match='shape'):
        c.phase_from_lengths([[0.5, 0.5, 0.5]])
    found, residual = c.phase_from_lengths([0.514781507, 0.514781507])   # one measurement
    # model.md's nine digits are within 0.5e-9 of the pose at π/2, per cable.
    off = np.hypot(0.5e-9, 0.5e-9) + round_off(c.geometry)
    assert found.shape == (1,) and residual[0] <= off
    _, slope, _ = c.batch(math.pi / 2, 1.0, 0.0)
    assert found[0] == pytest.approx(math.pi / 2, abs=2 * off / np.linalg.norm(slope))


def _crossing(model):
    """Where the default curve crosses itself in cable space: two phases ~3.6 rad apart
    with the same lengths (a brute-force search, independent of poses_within)."""
    a, b = np.linspace(0.5, 0.62, 2001), np.linspace(4.12, 4.25, 2001)
    la, _, _ = model.batch(a, 0.0, 0.0)
    lb, _, _ = model.batch(b, 0.0, 0.0)
    distance = np.linalg.norm(la[:, None, :] - lb[None, :, :], axis=2)
    i, j = np.unravel_index(np.argmin(distance), distance.shape)
    return a[i], b[j], float(distance[i, j]), la[i]


def test_poses_within_finds_both_poses_where_the_curve_crosses_itself():
    model = CableModel(Geometry())
    alpha, beta, gap, lengths = _crossing(model)
    assert gap < 1e-4           # a crossing, to the search's grid
    poses = model.poses_within(lengths, 1e-3)
    assert len(poses) == 2
    found = sorted(p for p, _ in poses)
    assert found[0] == pytest.approx(alpha, abs=1e-3) and found[1] == pytest.approx(beta,
                                                                                   abs=1e-3)
    assert all(r <= gap + 1e-12 for _, r in poses)
    # At each of 24 phases: as many poses as branches the brute force finds within 1 mm
    # (the curve itself, and the other branch near the crossing: 4π/3 is 3 mm along the
    # curve from it); cases within 0.2 mm of the tolerance, the dense sampling's error,
    # are left out.  Far from the curve, none.
    dense = np.linspace(0.0, 2 * np.pi, 40001)
    curve, _, _ = model.batch(dense, 0.0, 0.0)
    for phase in np.linspace(0.0, 2 * np.pi, 25)[:-1]:
        lengths_here = model.sample(phase, 0.0, 0.0)[:2]
        far = np.abs((dense - phase + np.pi) % (2 * np.pi) - np.pi) > 0.3
        other = np.linalg.norm(curve[far] - lengths_here, axis=1).min()
        if abs(other - 1e-3) < 2e-4:
            continue
        poses = model.poses_within(lengths_here, 1e-3)
        assert len(poses) == (2 if other < 1e-3 else 1), (phase, other, poses)
        assert abs((poses[0][0] - phase + np.pi) % (2 * np.pi) - np.pi) < 1e-9
    assert model.poses_within((1.3, 1.3), 1e-3) == []
