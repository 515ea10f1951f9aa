"""Bring your own objects: an object-list YAML -> make_sdf_dataset -> train_deepsdf ->
reconstruct_object on the new model, end to end on a tiny set (the README's commands).

Real parts: real mesh files (pybullet's Z-up mug and a Y-up cup written here), real SDF sampling,
a real (tiny) torch training run and a real touch session in PyBullet.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pybullet_data
import pytest
import torch
import trimesh
import yaml
from touchsdf_objects.objects import load_object

from touchsdf_bringup import reconstruct_object
from touchsdf_recon import sdf_data, train_deepsdf

TINY_SPEC = {
    "decoder": {"latent_size": 16, "hidden_width": 64, "num_layers": 4, "skip_layers": [2],
                "num_frequencies": 4, "weight_norm": False},
    "training": {"epochs": 20, "batch_points": 4096, "samples_per_shape": 4096,
                 "lr_network": 3e-3, "lr_latent": 1e-2, "checkpoint_every": 10,
                 "code_reg_warmup_epochs": 10, "bf16": False, "num_threads": 1},
    "latent_fit": {"max_iterations": 60, "min_iterations": 20, "bf16": False},
    "meshing": {"resolution": 64, "coarse_resolution": 16, "bf16": False},
}


@pytest.fixture()
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _cup_y_up() -> trimesh.Trimesh:
    """A handle-less open cup, +Y up (as ShapeNet and glTF files are)."""
    profile = np.array([[0.0, 0.0], [0.04, 0.0], [0.042, 0.09], [0.037, 0.09], [0.035, 0.008],
                        [0.0, 0.008]])  # (radius, height) in metres, revolved about z
    cup = trimesh.creation.revolve(profile, sections=48)
    cup.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    return cup


def test_a_folder_of_meshes_becomes_a_prior_the_tools_use(tmp_path, one_thread, capsys) -> None:
    meshes = tmp_path / "my_objects"
    meshes.mkdir()
    shutil.copy(f"{pybullet_data.getDataPath()}/objects/mug_col.obj", meshes / "mug.obj")
    _cup_y_up().export(meshes / "cup.stl")
    objects_yaml = tmp_path / "objects.yaml"
    objects_yaml.write_text(yaml.safe_dump({
        "seed": 0,
        "objects": {"specs": [
            {"path": "my_objects/mug.obj", "category": "mug"},  # Z up: the default
            {"path": "my_objects/cup.stl", "up_axis": "y", "category": "jar"},
        ]},
        "sampling": {"num_uniform": 1000, "num_near_surface": 4000, "num_tight_box": 2000,
                     "max_faces": 3000},
    }))
    data = tmp_path / "sdf"
    assert sdf_data.main(["--objects", str(objects_yaml), "--output", str(data)]) == 0
    manifest = json.loads((data / "dataset.json").read_text())
    specs = [o["spec"] for o in manifest["objects"]]
    assert len(specs) == 2 and specs[0].endswith("mug.obj@up=z,category=mug,align=yes"), specs
    assert specs[1].endswith("cup.stl@up=y,category=jar,align=yes"), specs
    for spec in specs:  # both stand upright: height along +Y
        extent = np.ptp(load_object(spec, max_faces=3000).vertices, axis=0)
        assert extent[1] > extent[2], f"{spec} lies on its side: extents {extent}"

    spec_yaml = tmp_path / "spec.yaml"
    spec_yaml.write_text(yaml.safe_dump({**TINY_SPEC, "data": {"dir": str(data)}}))
    experiment = tmp_path / "my_prior"
    assert train_deepsdf.main(["--experiment", str(experiment), "--spec", str(spec_yaml),
                               "--no-progress"]) == 0
    card = json.loads((experiment / "card.json").read_text())
    assert card["objects"] == specs and card["final_loss"] < card["history"][0]["loss"]

    out = tmp_path / "recon"
    code = reconstruct_object.main(["--object", f"{meshes / 'mug.obj'}@category=mug",
                                    "--up-axis", "z", "--touches", "4", "--whole-surface",
                                    "--deepsdf-dir", str(experiment), "--resolution", "64",
                                    "--output", str(out)])
    assert code == 0, capsys.readouterr().err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["deepsdf_model"] == str(experiment), "the new prior was not used"
    assert metrics["fit_precision"] == "float32", "the model card's latent_fit bf16: false"
    assert metrics["touches_used"] == 4 and np.isfinite(metrics["chamfer_distance_30k"])
    assert metrics["chamfer_floor_30k"] < metrics["chamfer_distance_30k"]
    assert metrics["object"] == f"file:{meshes / 'mug.obj'}@up=z,category=mug"
    # mesh.obj is the normalised mesh taken back to the file's own frame (Z up, its size, place)
    loaded = load_object(metrics["object"])  # as reconstruct_object loads it
    to_source = loaded.to_source
    normalised = trimesh.load(out / "mesh_normalised.obj", force="mesh", process=False)
    in_file = trimesh.load(out / "mesh.obj", force="mesh", process=False)
    np.testing.assert_allclose(in_file.vertices, normalised.vertices @ to_source[:3, :3].T
                               + to_source[:3, 3], atol=1e-6)
    # to_source itself: the normalised ground truth taken back lands on the file's mug (5 mm: the
    # loader's watertight rebuild grows this mug 3 mm). Not the reconstruction's bounds: what a
    # 20-epoch prior of two objects makes of 4 touches depends on the CPU's float rounding in
    # training (CI once: a floater to y = 0.19 m, CD30k 0.0086; here 0.0006)
    truth = trimesh.load(meshes / "mug.obj", force="mesh")
    truth_back = loaded.vertices @ to_source[:3, :3].T + to_source[:3, 3]
    np.testing.assert_allclose(np.stack([truth_back.min(0), truth_back.max(0)]), truth.bounds,
                               atol=5e-3, err_msg="to_source does not take the mug back")
