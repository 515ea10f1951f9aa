"""Each training shape's body axis relative to its box centre (shape_axes.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh
from touchsdf_recon.placement import (
    Hypothesis,
    StartSamples,
    axis_matched_starts,
    standing_on_axis,
)
from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
from touchsdf_recon.shape_axes import cached_code_axes, code_axes, shape_axis


def _mug(body_centre_x: float = 0.0) -> trimesh.Trimesh:
    """A +Y-up cylinder (radius 0.25, the body) with a box (the handle) on its +x side."""
    body = trimesh.creation.cylinder(radius=0.25, height=0.6, sections=64)
    body.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))
    handle = trimesh.creation.box([0.12, 0.3, 0.06])
    handle.apply_translation([0.34, 0.0, 0.0])  # reaches x = 0.4: the box centre at 0.075
    mug = trimesh.util.concatenate([body, handle])
    mug.apply_translation([body_centre_x, 0.0, 0.0])
    return mug


def test_a_mugs_axis_is_its_bodys_not_its_boxs_centre() -> None:
    mug = _mug(body_centre_x=0.1)
    box_centre = mug.bounds.mean(axis=0)
    axis = shape_axis(mug.vertices, mug.faces)
    assert abs(axis[1]) < 1e-9, f"the axis {axis} has a component along up"
    assert np.abs(axis - [0.1, 0.0, 0.0]).max() < 0.02, f"axis {axis}, body centre x 0.1"
    assert box_centre[0] - axis[0] > 0.05, (
        f"the box centre {box_centre} should lie towards the handle, beyond the axis {axis}")


def test_a_start_stands_with_its_own_turned_and_scaled_axis_on_the_touched_one() -> None:
    up = np.array([0.0, 1.0, 0.0])
    axis = np.array([-0.06, 0.0, 0.0])  # a mug's: the body on -x, the handle on +x
    centre = np.array([0.03, 0.0, -0.05])
    h = Hypothesis(torch.zeros(4), delta=np.array([0.0, -0.04, 0.0]), yaw=math.pi / 2,
                   log_scale=math.log(1.2))
    moved, = standing_on_axis([h], [axis], centre, up)
    m = moved.matrix(up)
    at = m[:3, :3] @ axis + m[:3, 3]
    assert np.abs((at - at @ up * up) - centre).max() < 1e-9, (
        f"the start's own axis stands at {at}, the touched axis at {centre}")
    assert moved.delta[1] == pytest.approx(-0.04), "the height along up changed"
    assert np.abs(moved.delta - [0.03, -0.04, -0.05]).max() > 0.05, (
        "a 90 deg turn of a 0.072 axis offset must move the start off the touched axis")


@pytest.fixture(scope="module")
def shipped():
    """The shipped model as recon loads it: decoder, training codes and names, fit config."""
    torch.set_num_threads(1)
    recon = Reconstructor(ReconConfig.from_yaml())
    return (recon.decoder, recon.training_latents, recon.training_object_ids,
            recon.fit_config)


def test_each_start_is_matched_standing_on_the_touched_axis_by_its_own_code(shipped) -> None:
    """A training mug's own decoded surface, turned 120 deg and with its body on a touched
    axis 3 cm (0.15) off the told centre: of a mug, a bottle and a bowl, the mug's code is
    matched, with its own axis (which code_axes finds 8-24 mm off its box centre)."""
    decoder, latents, names, fit = shipped
    pick = [names.index(n) for n in ("mug:0", "bottle:0", "bowl:0")]
    codes = latents[pick]
    axes = code_axes(decoder, codes, resolution=32)
    assert 0.04 < np.linalg.norm(axes[0]) < 0.12, f"mug:0's axis {axes[0]} (normalised)"
    assert np.linalg.norm(axes[1]) < 0.01, f"bottle:0's axis {axes[1]} is off its centre"
    from touchsdf_recon.meshing import MeshingConfig, mesh_decoder

    mesh = mesh_decoder(decoder, codes[0], MeshingConfig(resolution=64, coarse_resolution=16,
                                                         bf16=False))
    surface = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    points, faces = trimesh.sample.sample_surface(surface, 300, seed=0)
    normals = surface.face_normals[faces]
    up = np.array([0.0, 1.0, 0.0])
    centre = np.array([0.15, 0.0, 0.0])
    truth, = standing_on_axis([Hypothesis(codes[0], yaw=math.radians(120))], [axes[0]],
                              centre, up)
    m = truth.matrix(up)
    offsets = np.repeat([0.0, 0.02, -0.02], len(points))
    p_obj = np.tile(points, (3, 1)) + offsets[:, None] * np.tile(normals, (3, 1))
    told = p_obj @ m[:3, :3].T + m[:3, 3]
    samples = StartSamples.pick(told, offsets, up, subset=256)
    start, = axis_matched_starts(decoder, codes, axes, samples,
                                 [Hypothesis(codes[2], yaw=math.radians(120))], centre,
                                 table_level=-0.5, fit_config=fit)
    assert torch.equal(start.latent, codes[0]), "another code than the mug's was matched"
    assert np.allclose(start.delta, truth.delta), (
        f"the mug's start at {start.delta}, where its own axis puts it: {truth.delta}")


def test_the_axes_are_computed_once_per_model_and_cached(shipped, tmp_path, monkeypatch) -> None:
    import touchsdf_recon.shape_axes as shape_axes_module

    decoder, latents, _, _ = shipped
    calls = []
    real = shape_axes_module.code_axes

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(shape_axes_module, "code_axes", counted)
    first = cached_code_axes(decoder, latents[:2], resolution=16, cache_dir=tmp_path)
    again = cached_code_axes(decoder, latents[:2], resolution=16, cache_dir=tmp_path)
    other = cached_code_axes(decoder, latents[2:4], resolution=16, cache_dir=tmp_path)
    assert len(calls) == 2, f"{len(calls)} computations for two distinct code sets"
    assert np.array_equal(first, again) and first.shape == (2, 3) and other.shape == (2, 3)
    assert len(list(tmp_path.glob("*.npy"))) == 2, "one cache file per code set expected"
