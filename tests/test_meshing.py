"""Coarse-to-fine marching cubes vs dense, winding, empty SDFs, transforms and mesh writers."""

import numpy as np
import pytest
import torch
import trimesh
from touchsdf_recon.decoder import Decoder, DecoderConfig, freeze_for_inference
from touchsdf_recon.losses import clamped_l1
from touchsdf_recon.meshing import (
    MeshingConfig,
    extract_mesh,
    mesh_decoder,
    transform_vertices,
    write_mesh,
    write_obj,
    write_ply,
)
from touchsdf_recon.metrics import chamfer_distance
from touchsdf_recon.sdf_data import mesh_volume, sample_balanced


def _torus_sdf(p, major=0.3, minor=0.12):
    q = np.stack([np.linalg.norm(p[:, [0, 2]], axis=1) - major, p[:, 1]], axis=1)
    return np.linalg.norm(q, axis=1) - minor


def _sphere_sdf(p, r=0.3, c=(0.1, 0.0, 0.0)):
    return np.linalg.norm(p - np.asarray(c), axis=1) - r


def _f32(fn):
    return lambda p: fn(p.astype(np.float64)).astype(np.float32)


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """Tiny tensors: on a shared 2-core machine OpenMP barriers cost more than the math."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def torus_decoder():
    """A tiny decoder fitted for about a second to a torus SDF (one latent code)."""
    torch.manual_seed(0)
    cfg = DecoderConfig(latent_size=4, hidden_width=32, num_layers=3, skip_layers=(),
                        num_frequencies=3, weight_norm=False)
    dec = Decoder(cfg)
    z = torch.zeros(4)
    rng = np.random.default_rng(0)
    pool = np.concatenate([rng.uniform(-1, 1, (20000, 3)), rng.uniform(-0.45, 0.45, (60000, 3))])
    sdf = _torus_sdf(pool).astype(np.float32)
    x_all, t_all = torch.from_numpy(pool.astype(np.float32)), torch.from_numpy(sdf)
    opt = torch.optim.Adam(dec.parameters(), lr=1e-2)
    for _ in range(300):
        idx = torch.from_numpy(sample_balanced(sdf, 1024, rng))  # half inside: no dead clamp
        loss = clamped_l1(dec(x_all[idx], z), t_all[idx], 0.1)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return freeze_for_inference(dec), z


@pytest.mark.parametrize("fn", [_sphere_sdf, _torus_sdf])
def test_coarse_to_fine_equals_dense_on_analytic_sdfs(fn):
    dense = extract_mesh(_f32(fn), MeshingConfig(resolution=128, mode="dense"))
    c2f = extract_mesh(_f32(fn), MeshingConfig(resolution=128, coarse_resolution=16))
    assert len(c2f.faces) == len(dense.faces) and len(dense.faces) > 1000
    assert chamfer_distance(c2f.vertices, dense.vertices) < 1e-12
    assert c2f.num_evaluations < dense.num_evaluations / 8, c2f.num_evaluations


def test_mesh_lies_on_the_surface_and_is_wound_outwards():
    m = extract_mesh(_f32(_sphere_sdf), MeshingConfig(resolution=64, coarse_resolution=16))
    r = np.linalg.norm(m.vertices - [0.1, 0.0, 0.0], axis=1)
    assert np.abs(r - 0.3).max() < 2e-3, "vertices must lie on the zero level set"
    vol = mesh_volume(m.vertices, m.faces)
    assert vol == pytest.approx(4 / 3 * np.pi * 0.3**3, rel=0.02), f"signed volume {vol}"
    assert trimesh.Trimesh(m.vertices, m.faces, process=False).is_watertight


def test_coarse_to_fine_equals_dense_on_a_decoder(torus_decoder):
    dec, z = torus_decoder
    cfg = dict(resolution=128, coarse_resolution=16, bf16=False)
    dense = mesh_decoder(dec, z, MeshingConfig(mode="dense", **cfg))
    c2f = mesh_decoder(dec, z, MeshingConfig(**cfg))
    assert not dense.empty and len(dense.faces) > 1000
    cd = chamfer_distance(c2f.vertices, dense.vertices)
    assert cd < 1e-5, f"coarse-to-fine differs from dense: CD {cd:.2e}"
    assert c2f.num_evaluations < dense.num_evaluations / 5
    # and it is the torus
    assert np.abs(_torus_sdf(c2f.vertices)).mean() < 0.01


def test_no_zero_crossing_gives_an_empty_mesh(caplog):
    res = extract_mesh(lambda p: np.full(len(p), 0.5, np.float32), MeshingConfig(resolution=32))
    assert res.empty and res.vertices.shape == (0, 3) and res.faces.shape == (0, 3)
    assert "no zero crossing" in res.message and "positive" in res.message
    inside = extract_mesh(lambda p: np.full(len(p), -0.5, np.float32),
                          MeshingConfig(resolution=32, mode="dense"))
    assert inside.empty and "negative" in inside.message
    with pytest.raises(ValueError, match="NaN"):
        extract_mesh(lambda p: np.full(len(p), np.nan, np.float32), MeshingConfig(resolution=32))


def test_config_validation():
    with pytest.raises(ValueError, match="power of two"):
        MeshingConfig(resolution=96, coarse_resolution=32)
    with pytest.raises(ValueError, match="mode"):
        MeshingConfig(mode="fast")
    with pytest.raises(ValueError, match="margin"):
        MeshingConfig(margin=0.5)


def test_transform_vertices():
    v = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    pose = np.eye(4)
    pose[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # 90 degrees about z
    pose[:3, 3] = [0.5, 0.0, 0.1]
    out = transform_vertices(v, pose, 0.2)
    np.testing.assert_allclose(out, [[0.5, 0.2, 0.1], [0.3, 0.0, 0.1]], atol=1e-12)
    with pytest.raises(ValueError, match="4x4"):
        transform_vertices(v, np.eye(3), 1.0)
    with pytest.raises(ValueError, match="scale"):
        transform_vertices(v, np.eye(4), 0.0)


def test_obj_and_ply_writers_roundtrip(tmp_path):
    m = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(m.vertices), np.asarray(m.faces)
    write_obj(tmp_path / "a.obj", v, f)
    write_ply(tmp_path / "a.ply", v, f)
    write_mesh(tmp_path / "b.PLY", v, f)
    for name in ("a.obj", "a.ply", "b.PLY"):
        back = trimesh.load(tmp_path / name, process=False, force="mesh")
        np.testing.assert_allclose(back.vertices, v, atol=1e-6, err_msg=name)
        np.testing.assert_array_equal(back.faces, f, err_msg=name)
    assert (tmp_path / "a.ply").read_bytes().startswith(b"ply\nformat binary_little_endian")
    assert not list(tmp_path.glob(".*")), "no temp files left"
    with pytest.raises(ValueError, match="format"):
        write_mesh(tmp_path / "a.stl", v, f)
    with pytest.raises(ValueError, match="outside"):
        write_obj(tmp_path / "bad.obj", v, f + len(v))


def test_keep_largest_component_drops_floating_blobs():
    def two_spheres(p):
        a = np.linalg.norm(p - [0.3, 0.0, 0.0], axis=1) - 0.2
        b = np.linalg.norm(p + [0.5, 0.0, 0.0], axis=1) - 0.1
        return np.minimum(a, b).astype(np.float32)

    both = extract_mesh(two_spheres, MeshingConfig(resolution=64, coarse_resolution=16))
    big = extract_mesh(two_spheres, MeshingConfig(resolution=64, coarse_resolution=16,
                                                  keep_largest_component=True))
    assert len(big.faces) < len(both.faces)
    np.testing.assert_allclose(big.vertices.mean(0), [0.3, 0.0, 0.0], atol=5e-3)
    assert big.faces.max() == len(big.vertices) - 1, "vertices re-indexed"
    assert mesh_volume(big.vertices, big.faces) == pytest.approx(4 / 3 * np.pi * 0.2**3, rel=0.03)


def test_a_piece_next_to_the_largest_stays_a_floating_one_goes():
    """A handle that marching cubes cut off at a thin neck lies a cell or less from the body
    and belongs to the shape; a blob half the box away does not (MeshingConfig.attached_gap)."""
    def body_handle_blob(p):
        body = np.linalg.norm(p - [0.1, 0.0, 0.0], axis=1) - 0.3
        handle = np.linalg.norm(p - [0.5, 0.0, 0.0], axis=1) - 0.08  # 0.02 beyond the body
        blob = np.linalg.norm(p + [0.7, 0.0, 0.0], axis=1) - 0.1
        return np.minimum(np.minimum(body, handle), blob).astype(np.float32)

    def pieces(gap):
        mesh = extract_mesh(body_handle_blob, MeshingConfig(
            resolution=128, coarse_resolution=16, keep_largest_component=True,
            attached_gap=gap))
        return np.round(mesh.vertices[:, 0].min(), 2), np.round(mesh.vertices[:, 0].max(), 2)

    everything = extract_mesh(body_handle_blob, MeshingConfig(resolution=128,
                                                              coarse_resolution=16))
    assert everything.vertices[:, 0].min() < -0.75, "the blob is meshed when nothing is dropped"
    assert pieces(0.0) == (-0.2, 0.4), f"largest piece alone: the body, got x in {pieces(0.0)}"
    assert pieces(0.05) == (-0.2, 0.58), f"body and handle, no blob: got x in {pieces(0.05)}"
    with pytest.raises(ValueError, match="attached_gap"):
        MeshingConfig(attached_gap=-0.01)
