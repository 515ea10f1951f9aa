"""Chamfer distance (squared), F-score and surface sampling of touchsdf_recon.metrics."""

import math

import numpy as np
import pytest
import trimesh
from touchsdf_recon.metrics import (
    chamfer_distance,
    fscore,
    is_empty_mesh,
    mesh_metrics,
    precision_recall,
    sample_surface,
)


def _brute_cd(a, b):
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    return d2.min(1).mean() + d2.min(0).mean()


def _unit_sphere_mesh(radius=0.3):
    m = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    return np.asarray(m.vertices), np.asarray(m.faces)


def test_identical_clouds_have_zero_chamfer():
    a = np.random.default_rng(0).random((500, 3))
    assert chamfer_distance(a, a.copy()) == pytest.approx(0.0, abs=1e-15)


def test_plane_shifted_along_its_normal_gives_two_d_squared():
    # every point of a plane grid is exactly d from the shifted plane, and no closer: CD = 2 d^2
    g = np.linspace(-0.5, 0.5, 30)
    xx, yy = np.meshgrid(g, g)
    a = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    for d in (0.001, 0.01, 0.02):
        b = a + [0.0, 0.0, d]
        assert chamfer_distance(a, b) == pytest.approx(2 * d * d, rel=1e-9), f"shift {d}"


def test_chamfer_uses_squared_distances_and_is_symmetric_in_terms():
    assert chamfer_distance(np.zeros((1, 3)), np.array([[3.0, 4.0, 0.0]])) == pytest.approx(50.0)
    rng = np.random.default_rng(1)
    a, b = rng.random((200, 3)), rng.random((150, 3)) + 0.2
    assert chamfer_distance(a, b) == pytest.approx(_brute_cd(a, b), rel=1e-9)
    assert chamfer_distance(a, b) == pytest.approx(chamfer_distance(b, a), rel=1e-12)


def test_chamfer_of_empty_cloud_is_inf_and_bad_shape_raises():
    assert math.isinf(chamfer_distance(np.zeros((0, 3)), np.zeros((5, 3))))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        chamfer_distance(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        chamfer_distance(np.full((2, 3), np.nan), np.zeros((5, 3)))


def test_fscore_edge_cases():
    a = np.random.default_rng(2).random((300, 3))
    assert fscore(a, a, 0.01) == pytest.approx(1.0)
    assert fscore(a, a + 10.0, 0.01) == 0.0, "clouds 10 apart must score 0"
    assert fscore(np.zeros((0, 3)), a, 0.01) == 0.0
    with pytest.raises(ValueError, match="threshold"):
        fscore(a, a, 0.0)
    # half of pred far away: precision 0.5, recall 1 -> F = 2*0.5/1.5
    pred = np.concatenate([a, a + 10.0])
    p, r = precision_recall(pred, a, 0.01)
    assert (p, r) == (pytest.approx(0.5), pytest.approx(1.0))
    assert fscore(pred, a, 0.01) == pytest.approx(2 * 0.5 / 1.5)
    # distance exactly at the threshold counts as a hit
    assert fscore(np.zeros((1, 3)), np.array([[0.02, 0.0, 0.0]]), 0.02) == pytest.approx(1.0)


def test_sample_surface_is_uniform_by_area_and_on_the_mesh():
    # two triangles of areas 0.5 and 4.5 in z=0 and z=1
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [3, 0, 1], [0, 3, 1]], float)
    f = np.array([[0, 1, 2], [3, 4, 5]])
    pts = sample_surface(v, f, 20000, seed=3)
    assert pts.shape == (20000, 3)
    frac_small = np.mean(pts[:, 2] == 0.0)
    assert frac_small == pytest.approx(0.1, abs=0.01), f"small-triangle share {frac_small}"
    top = pts[pts[:, 2] == 1.0]
    assert np.all(top[:, 0] + top[:, 1] <= 3 + 1e-9) and np.all(top[:, :2] >= -1e-12)
    # uniform inside a triangle: mean is its centroid
    np.testing.assert_allclose(top[:, :2].mean(0), [1.0, 1.0], atol=0.03)
    np.testing.assert_array_equal(pts, sample_surface(v, f, 20000, seed=3))
    assert not np.array_equal(pts, sample_surface(v, f, 20000, seed=4))


def test_sample_surface_rejects_empty_meshes():
    with pytest.raises(ValueError, match="empty"):
        sample_surface(np.zeros((3, 3)), np.zeros((0, 3), int), 10)
    with pytest.raises(ValueError, match="zero area"):
        sample_surface(np.zeros((3, 3)), np.array([[0, 1, 2]]), 10)
    with pytest.raises(ValueError, match="outside"):
        sample_surface(np.zeros((3, 3)), np.array([[0, 1, 5]]), 10)


def test_mesh_metrics_of_same_mesh_and_of_shifted_mesh():
    v, f = _unit_sphere_mesh()
    same = mesh_metrics(v, f, v, f, seed=0)
    assert set(same) == {"chamfer_distance", "chamfer_distance_10k", "chamfer_distance_30k",
                         "chamfer_floor", "chamfer_floor_10k", "chamfer_floor_30k",
                         "fscore_1pct", "fscore_2pct"}
    # a mesh against itself scores its own floor, up to sampling noise, at every sample count
    for suffix in ("", "_10k", "_30k"):
        ratio = same[f"chamfer_distance{suffix}"] / same[f"chamfer_floor{suffix}"]
        assert 0.8 < ratio < 1.25, f"CD{suffix or ' 2048'} of a mesh to itself is {ratio:.2f}x its floor"
    assert same["chamfer_floor_30k"] < same["chamfer_floor_10k"] < same["chamfer_floor"], \
        "the floor must fall with the sample count"
    # sampling noise only: for n uniform samples on area A the mean squared nearest-neighbour
    # distance between two independent samples is ~ A / (pi n) per direction
    area = trimesh.Trimesh(v, f).area
    expected = 2 * area / (np.pi * 2048)
    assert 0.5 * expected < same["chamfer_distance"] < 2 * expected, (same, expected)
    assert same["chamfer_distance_30k"] < same["chamfer_distance"], "more samples, less noise"
    assert same["fscore_2pct"] > 0.99 and same["fscore_1pct"] > 0.95, same
    shifted = mesh_metrics(v + [0.05, 0.0, 0.0], f, v, f, seed=0)
    assert shifted["chamfer_distance_30k"] > 10 * same["chamfer_distance_30k"], shifted
    assert shifted["fscore_1pct"] < same["fscore_1pct"]


def test_mesh_metrics_of_empty_prediction_is_inf_not_a_crash():
    v, f = _unit_sphere_mesh()
    m = mesh_metrics(np.zeros((0, 3)), np.zeros((0, 3), int), v, f)
    assert math.isinf(m["chamfer_distance"]) and math.isinf(m["chamfer_distance_30k"])
    assert m["fscore_1pct"] == 0.0 and m["fscore_2pct"] == 0.0
    assert is_empty_mesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    with pytest.raises(ValueError, match="ground-truth"):
        mesh_metrics(v, f, np.zeros((0, 3)), np.zeros((0, 3), int))
