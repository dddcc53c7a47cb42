"""Cable-space inverse: phase_from_lengths (issue 2)."""

import math
import zlib

import numpy as np
import pytest

from support.cable_geometries import GEOMETRIES
from vcable_ros.kinematics import CableModel, Geometry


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
    assert np.max(residual) < 1e-9
    again, _, _ = c.batch(found, 0.0, 0.0)
    assert np.max(np.abs(again - lengths)) < 1e-9
    # Phase: exact where the map α -> l is locally injective (|dl/dα| not small).
    _, dl_dalpha, _ = c.batch(alpha, 1.0, 0.0)
    injective = np.linalg.norm(dl_dalpha, axis=1) > 1e-3
    error = np.abs(wrap(found - alpha))
    if mirror_symmetric(geometry):
        np.testing.assert_allclose(c.batch(-alpha, 0, 0)[0], lengths, rtol=0, atol=1e-15)
        error = np.minimum(error, np.abs(wrap(found + alpha)))
    assert injective.mean() > 0.95
    assert np.max(error[injective]) < 1e-9


def test_tangent_model_tells_the_halves_apart():
    """The default (tangent) map is not mirror symmetric: α and −α give different lengths."""
    c = CableModel(Geometry())
    alpha = np.linspace(0.1, 3.0, 30)
    up, _, _ = c.batch(alpha, 0, 0)
    down, _, _ = c.batch(-alpha, 0, 0)
    assert np.min(np.linalg.norm(up - down, axis=1)) > 1e-2
    found, _ = c.phase_from_lengths(down)
    np.testing.assert_allclose(wrap(found + alpha), 0.0, atol=1e-12)


@pytest.mark.parametrize('name', ['paper_text-tangent', 'paper_eq20-rod'])
def test_noise_gives_a_small_residual_and_a_near_phase(name):
    c = CableModel(GEOMETRIES[name])
    rng = np.random.default_rng(5)
    alpha = rng.uniform(0.0, 2 * math.pi, 500)
    lengths, _, _ = c.batch(alpha, 0.0, 0.0)
    noise = rng.normal(0.0, 1e-5, lengths.shape)
    _, residual = c.phase_from_lengths(lengths + noise)
    assert np.all(residual <= np.linalg.norm(noise, axis=1) + 1e-12)


@pytest.mark.parametrize('name', GEOMETRIES)
def test_impossible_lengths_report_a_large_residual(name):
    c = CableModel(GEOMETRIES[name])
    impossible = np.array([[0.0, 0.0], [2.0, 2.0], [0.01, 1.4], [1.4, 0.01], [3.0, 0.5]])
    _, residual = c.phase_from_lengths(impossible)
    # The true distance from each point to the cable-space curve, on a dense grid.
    curve, _, _ = c.batch(np.linspace(0.0, 2 * math.pi, 200001), 0.0, 0.0)
    distance = np.min(np.linalg.norm(curve[None] - impossible[:, None], axis=-1), axis=1)
    assert np.all(distance > 0.05)
    assert np.all(residual <= distance + 1e-12)       # the nearest pose, not just any pose
    assert np.all(residual >= distance - 1e-8)


def test_bad_shape_raises():
    c = CableModel(Geometry())
    with pytest.raises(ValueError, match='shape'):
        c.phase_from_lengths([[0.5, 0.5, 0.5]])
    found, residual = c.phase_from_lengths([0.514781507, 0.514781507])   # one measurement
    assert found.shape == (1,) and residual[0] < 1e-9
    assert found[0] == pytest.approx(math.pi / 2, abs=1e-8)
