"""SDF sample generation, storage, balanced drawing and the make_sdf_dataset CLI."""

import json
import sys
import types
from dataclasses import dataclass

import numpy as np
import pytest
import trimesh
from touchsdf_recon.sdf_data import (
    GROUP_NEAR_SURFACE,
    GROUP_TIGHT_BOX,
    GROUP_UNIFORM,
    SamplingConfig,
    load_data_spec,
    load_samples,
    sample_balanced,
    sample_sdf,
    save_samples,
)

from touchsdf_recon import sdf_data


def _sphere(radius=0.2886751345948129, subdivisions=5):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.fixture(scope="module")
def sphere_samples():
    v, f = _sphere()
    return v, f, sample_sdf(v, f, SamplingConfig(), seed=0)


def test_group_counts_and_dtypes(sphere_samples):
    _, _, s = sphere_samples
    counts = np.bincount(s.group, minlength=3)
    assert counts[GROUP_UNIFORM] == 5000 and counts[GROUP_NEAR_SURFACE] == 20000
    assert counts[GROUP_TIGHT_BOX] == 10000, counts
    assert s.xyz.dtype == np.float32 and s.sdf.dtype == np.float32 and s.xyz.shape == (35000, 3)


def test_sdf_of_a_sphere_matches_the_analytic_distance(sphere_samples):
    v, _, s = sphere_samples
    r_in = np.linalg.norm(v, axis=1).min()  # vertices lie on the sphere
    analytic = np.linalg.norm(s.xyz.astype(np.float64), axis=1) - r_in
    # a subdivision-5 icosphere's faces sag at most ~1e-4 inside the true sphere
    err = np.abs(s.sdf - analytic)
    assert err.max() < 2e-4, f"max |sdf - (|x| - r)| = {err.max():.2e}"
    clear = np.abs(analytic) > 1e-3
    assert np.all(np.sign(s.sdf[clear]) == np.sign(analytic[clear])), "inside/outside signs"


def test_sample_regions_and_near_surface_noise_levels(sphere_samples):
    v, _, s = sphere_samples
    uni = s.xyz[s.group == GROUP_UNIFORM]
    assert np.all(np.abs(uni) <= 1.0) and np.abs(uni).max() > 0.95, "uniform spans [-1, 1]^3"
    box = s.xyz[s.group == GROUP_TIGHT_BOX]
    assert np.all(box >= v.min(0) - 0.05 - 1e-6) and np.all(box <= v.max(0) + 0.05 + 1e-6)
    near = s.sdf[s.group == GROUP_NEAR_SURFACE]
    # for a sphere the SDF of a noisy surface point is ~ the normal noise component
    std_a, std_b = near[0::2].std(), near[1::2].std()
    assert std_a == pytest.approx(0.025, rel=0.1), std_a
    assert std_b == pytest.approx(0.0079, rel=0.1), std_b


def test_sampling_is_deterministic_by_seed():
    v, f = _sphere(subdivisions=3)
    cfg = SamplingConfig(num_uniform=100, num_near_surface=200, num_tight_box=100)
    a, b = sample_sdf(v, f, cfg, 5), sample_sdf(v, f, cfg, 5)
    np.testing.assert_array_equal(a.xyz, b.xyz)
    assert not np.array_equal(a.xyz, sample_sdf(v, f, cfg, 6).xyz)


def test_inward_wound_mesh_is_rejected():
    v, f = _sphere(subdivisions=2)
    with pytest.raises(ValueError, match="volume"):
        sample_sdf(v, f[:, ::-1], SamplingConfig(), 0)


def test_balanced_draw_has_equal_signs(sphere_samples):
    _, _, s = sphere_samples
    rng = np.random.default_rng(0)
    idx = sample_balanced(s.sdf, 8192, rng)
    assert len(idx) == 8192 and np.sum(s.sdf[idx] < 0) == 4096
    # more negatives requested than exist: drawn with replacement, still balanced
    few = np.array([-0.1, 0.2, 0.3, 0.4, 0.5], np.float32)
    idx = sample_balanced(few, 100, rng)
    assert np.sum(few[idx] < 0) == 50
    only_pos = np.ones(10, np.float32)
    assert len(sample_balanced(only_pos, 6, rng)) == 6


def test_save_load_roundtrip_and_corrupt_file(tmp_path, sphere_samples):
    _, _, s = sphere_samples
    path = tmp_path / "obj.npz"
    save_samples(path, s, {"spec": "sphere"})
    back, meta = load_samples(path)
    np.testing.assert_array_equal(back.xyz, s.xyz)
    np.testing.assert_array_equal(back.sdf, s.sdf)
    assert meta == {"spec": "sphere"}
    assert not list(tmp_path.glob(".*")), "temp files must not be left behind"
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="bad.npz"):
        load_samples(bad)


def test_data_spec_yaml_expands_categories_and_rejects_typos(tmp_path):
    p = tmp_path / "spec.yaml"
    p.write_text(
        "seed: 3\nobjects:\n  categories: [mug, bowl]\n  instances: [0, 2]\n  specs: ['jar:7']\n"
        "sampling:\n  num_uniform: 10\n"
    )
    spec = load_data_spec(p)
    assert spec.objects == ("mug:0", "mug:1", "bowl:0", "bowl:1", "jar:7") and spec.seed == 3
    assert spec.sampling.num_uniform == 10 and spec.sampling.num_near_surface == 20000
    p.write_text("objects: [mug:0]\nsampling:\n  num_uniformm: 10\n")
    with pytest.raises(ValueError, match="num_uniformm"):
        load_data_spec(p)


@dataclass(frozen=True)
class _FakeObject:
    vertices: np.ndarray
    faces: np.ndarray
    object_id: str
    category: str


@pytest.fixture
def fake_objects(monkeypatch):
    """A stand-in touchsdf_objects.objects whose 'sphere:<r in mm>' specs are icospheres."""
    calls = []

    def load_object(spec, max_faces=10000):
        calls.append(spec)
        cat, inst = spec.split(":")
        if cat != "sphere":
            raise ValueError(f"unknown category {cat!r}")
        v, f = _sphere(radius=int(inst) / 1000.0, subdivisions=2)
        return _FakeObject(v, f, spec, cat)

    pkg = types.ModuleType("touchsdf_sim")
    mod = types.ModuleType("touchsdf_objects.objects")
    mod.load_object = load_object
    pkg.objects = mod
    monkeypatch.setitem(sys.modules, "touchsdf_sim", pkg)
    monkeypatch.setitem(sys.modules, "touchsdf_objects.objects", mod)
    return calls


def test_cli_writes_resumes_and_reports_errors(tmp_path, fake_objects, capsys):
    out = tmp_path / "sdf"
    spec = tmp_path / "data.yaml"
    spec.write_text(
        "seed: 1\nobjects: ['sphere:200', 'sphere:250']\n"
        "sampling: {num_uniform: 50, num_near_surface: 100, num_tight_box: 50}\n"
    )
    assert sdf_data.main(["--objects", str(spec), "--output", str(out)]) == 0
    files = sorted(p.name for p in out.glob("*.npz"))
    assert files == ["sphere_200.npz", "sphere_250.npz"], files
    manifest = json.loads((out / "dataset.json").read_text())
    assert [o["spec"] for o in manifest["objects"]] == ["sphere:200", "sphere:250"]
    assert manifest["seed"] == 1
    first, meta = load_samples(out / "sphere_200.npz")
    assert meta["spec"] == "sphere:200" and len(first.sdf) == 200

    # resumable: a second run loads nothing, a third with one more object loads only it
    fake_objects.clear()
    assert sdf_data.main(["--objects", str(spec), "--output", str(out)]) == 0
    assert fake_objects == [], "finished objects must be skipped"
    assert "2 skipped" in capsys.readouterr().out

    # determinism: same seed -> same samples regardless of which run wrote them
    (out / "sphere_200.npz").unlink()
    assert sdf_data.main(["--objects", str(spec), "--output", str(out)]) == 0
    again, _ = load_samples(out / "sphere_200.npz")
    np.testing.assert_array_equal(again.xyz, first.xyz)

    capsys.readouterr()
    assert sdf_data.main(["--objects", "cube:1", "--output", str(out)]) == 1
    err = capsys.readouterr().err
    assert "unknown category" in err and "Traceback" not in err


@pytest.mark.parametrize("spec", ["mug:1000", "guitar:3"])
def test_points_outside_the_bounding_box_are_outside(spec):
    """The sign must not flip far from the mesh: with the pseudonormal sign, 5 of 50000 points
    around mug:1000 and 1 around guitar:3, all outside the mesh's bounding box, came out inside
    (training samples with the wrong sign)."""
    from touchsdf_objects.objects import load_object

    obj = load_object(spec)
    lo, hi = obj.vertices.min(axis=0), obj.vertices.max(axis=0)
    points = np.random.default_rng(0).uniform(lo - (hi - lo), hi + (hi - lo), size=(50000, 3))
    outside = ((points < lo) | (points > hi)).any(axis=1)
    sdf = sdf_data.signed_distance(points, obj.vertices, obj.faces)
    wrong = outside & (sdf <= 0)
    assert not wrong.any(), (
        f"{wrong.sum()} points outside {spec}'s bounding box have SDF <= 0, e.g. "
        f"{points[wrong][0]} with SDF {sdf[wrong][0]:.3f}")
    assert (sdf[~outside] < 0).any(), "no point inside the box is inside the mesh: sign lost"
