"""Free space where the sensor stood at a touch (sensor_free_space.py, Reconstructor)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from touchsdf_common.tactip import TacTipGeometry
from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
from touchsdf_recon.sensor_free_space import (
    SensorFreeSpace,
    distance_inside_m,
    free_radius_m,
    sensor_free_samples,
)

GEOMETRY = TacTipGeometry()


def _region_boundary(rho: float, length: float, n: int = 200_000) -> np.ndarray:
    """Dense points on the boundary of G: the cylinder's side and back face, the cap."""
    rng = np.random.default_rng(1)
    k = n // 3
    angle = rng.uniform(0, 2 * np.pi, k)
    side = np.stack([rho * np.cos(angle), rho * np.sin(angle), rng.uniform(-length, 0, k)], 1)
    r = rho * np.sqrt(rng.uniform(0, 1, k))
    back = np.stack([r * np.cos(angle), r * np.sin(angle), np.full(k, -length)], 1)
    cap = rng.normal(size=(k, 3))
    cap = rho * cap / np.linalg.norm(cap, axis=1, keepdims=True)
    cap[:, 2] = np.abs(cap[:, 2])
    return np.concatenate([side, back, cap])


def test_samples_lie_in_the_sensor_and_bound_by_their_distance_to_its_boundary() -> None:
    config = SensorFreeSpace(enabled=True, samples_per_touch=300)
    points, bounds = sensor_free_samples(GEOMETRY, config, np.random.default_rng(0))
    rho = free_radius_m(GEOMETRY, config.skin_margin_m)
    assert points.shape == (300, 3) and bounds.shape == (300,)
    assert rho == pytest.approx(0.015), "20 mm skin less the 5 mm margin"
    radial = np.hypot(points[:, 0], points[:, 1])
    assert (radial <= rho + 1e-12).all() and (points[:, 2] >= -GEOMETRY.body_length_m).all()
    assert (np.linalg.norm(points[points[:, 2] > 0], axis=1) <= rho + 1e-12).all(), (
        "a sample in front of the skin lies beyond the shrunk hemisphere")
    assert (points[:, 2] > 0).any() and (points[:, 2] < -0.05).any(), "cap and body both sampled"
    # the bound is the distance to G's boundary, checked against a dense boundary sampling
    from scipy.spatial import cKDTree

    nearest, _ = cKDTree(_region_boundary(rho, GEOMETRY.body_length_m)).query(points)
    assert np.abs(bounds - nearest).max() < 1e-3, (
        f"bounds off the boundary distance by up to {np.abs(bounds - nearest).max():.4f} m")
    assert (bounds >= 0).all() and bounds.max() <= rho


def test_the_distance_inside_is_zero_on_the_shrunk_skin_and_positive_on_the_axis() -> None:
    rho, length = 0.015, 0.07
    on_cap = np.array([[0.0, 0.0, rho], [rho, 0.0, 0.0]])
    assert np.allclose(distance_inside_m(on_cap, rho, length), 0.0)
    assert distance_inside_m(np.array([[0.0, 0.0, -0.02]]), rho, length)[0] == pytest.approx(rho)


def test_a_margin_that_eats_the_skin_is_refused() -> None:
    with pytest.raises(ValueError):
        free_radius_m(GEOMETRY, 0.02)
    with pytest.raises(ValueError):
        SensorFreeSpace(samples_per_touch=-1)


def _recon(enabled: bool) -> Reconstructor:
    config = ReconConfig.from_yaml()
    config = dataclasses.replace(config, num_threads=1, sensor_free_space=dataclasses.replace(
        config.sensor_free_space, enabled=enabled, samples_per_touch=100))
    recon = Reconstructor(config)
    recon.set_object(np.eye(4), 0.2)  # the normalised frame = world / 0.2
    return recon


def _touch_from_above() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A flat patch at world z = 0.05 (normal +z) and the sensor above it pressing 2 mm down:
    sensor +z = world -z, the skin's tip at 0.048."""
    rng = np.random.default_rng(0)
    points = np.c_[rng.uniform(-0.01, 0.01, (200, 2)), np.full(200, 0.05)]
    normals = np.tile([0.0, 0.0, 1.0], (200, 1))
    pose = np.diag([1.0, -1.0, -1.0, 1.0])  # x kept, y and z flipped: a proper rotation
    pose[:3, 3] = [0.0, 0.0, 0.05 + GEOMETRY.skin_radius_m - 0.002]
    return points, normals, pose


def test_a_touch_with_its_sensor_pose_adds_lower_bounds_above_the_touched_surface() -> None:
    recon = _recon(enabled=True)
    points, normals, pose = _touch_from_above()
    recon.add_patch(3, points, normals, sensor_pose_world=pose)
    patch = recon.patches[3]
    assert len(patch.free_points) == 100 and patch.free_bounds.shape == (100,)
    world = patch.free_points * 0.2
    assert (world[:, 2] > 0.05).all(), "free space must lie above the touched surface"
    gap = world[:, 2] - 0.05  # true distance to the plane, the SDF of a table-like object
    assert (patch.free_bounds * 0.2 <= gap + 1e-9).all(), "a bound exceeds the true SDF"
    pts, sdf, bound = recon.all_samples()
    assert bound is not None and bound.sum() == 100, "the free samples are lower bounds"
    assert np.allclose(np.sort(sdf[bound]), np.sort(patch.free_bounds.astype(np.float32)))
    again = _recon(enabled=True)
    again.add_patch(3, points, normals, sensor_pose_world=pose)
    assert np.array_equal(again.patches[3].free_points, patch.free_points), (
        "the same touch must give the same samples")


def test_no_free_space_when_off_or_without_a_pose_and_a_bad_pose_is_refused() -> None:
    points, normals, pose = _touch_from_above()
    off = _recon(enabled=False)
    off.add_patch(0, points, normals, sensor_pose_world=pose)
    assert len(off.patches[0].free_points) == 0 and off.all_samples()[2] is None
    on = _recon(enabled=True)
    on.add_patch(0, points, normals)
    assert len(on.patches[0].free_points) == 0
    with pytest.raises(ValueError, match="sensor pose"):
        on.add_patch(1, points, normals, sensor_pose_world=np.full((4, 4), np.nan))
    assert 1 not in on.patches, "a refused touch must not be stored"
