"""Object library: procedural categories, mesh files, pybullet_data and ShapeNet-layout loading."""

from __future__ import annotations

import logging
import time
from functools import cache

import igl
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from touchsdf_objects.objects import (
    CATEGORIES,
    SHAPENET_SYNSETS,
    ObjectMesh,
    count_components,
    decimate_watertight,
    is_watertight,
    list_shapenet,
    load_object,
    normalise,
    procedural_object,
    save_obj,
    y_up_to_z_up,
)
from touchsdf_objects.procedural import ProceduralConfig, grid_spacing, shape_recipe
from touchsdf_objects.procedural_config import load_procedural_config

from touchsdf_objects import objects

INSTANCES = (0, 501, 1002)  # one training, one validation, one unseen test instance
GENERATION_TIMES: dict[str, float] = {}


@cache
def generated(category: str, instance: int) -> ObjectMesh:
    """Each procedural object is built once per test session (and timed)."""
    start = time.perf_counter()
    mesh = procedural_object(category, instance)
    GENERATION_TIMES[mesh.object_id] = time.perf_counter() - start
    return mesh


def volume(mesh: ObjectMesh) -> float:
    return float(trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).volume)


def hull_ratio(mesh: ObjectMesh) -> float:
    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    return float(tm.volume / tm.convex_hull.volume)


def euler(mesh: ObjectMesh) -> int:
    edges = np.sort(np.concatenate([mesh.faces[:, [0, 1]], mesh.faces[:, [1, 2]],
                                    mesh.faces[:, [2, 0]]]), axis=1)
    return len(mesh.vertices) - len(np.unique(edges, axis=0)) + len(mesh.faces)


def chamfer(a: ObjectMesh, b: ObjectMesh, n: int = 3000) -> float:
    """Squared-distance Chamfer between surface samples (the project's CD, fixed seed)."""
    pa = trimesh.Trimesh(a.vertices, a.faces, process=False).sample(n, seed=0)
    pb = trimesh.Trimesh(b.vertices, b.faces, process=False).sample(n, seed=0)
    return float((cKDTree(pb).query(pa)[0] ** 2).mean() + (cKDTree(pa).query(pb)[0] ** 2).mean())


def assert_clean(mesh: ObjectMesh, max_faces: int = 10000) -> None:
    """Watertight, manifold, outward, one piece, normalised, within budget."""
    v, f = mesh.vertices, mesh.faces
    name = mesh.object_id
    assert v.dtype == np.float64 and f.dtype == np.int64, f"{name}: dtypes {v.dtype}, {f.dtype}"
    assert len(f) <= max_faces, f"{name}: {len(f)} faces > budget {max_faces}"
    assert is_watertight(v, f), f"{name}: not watertight by is_watertight"
    tm = trimesh.Trimesh(v, f, process=False)
    assert tm.is_watertight and tm.is_winding_consistent, f"{name}: trimesh disagrees"
    assert igl.is_edge_manifold(f)[0] and igl.is_vertex_manifold(f).all(), f"{name}: non-manifold"
    assert count_components(f) == 1, f"{name}: {count_components(f)} pieces"
    assert tm.volume > 0.0, f"{name}: negative volume {tm.volume} (faces wound inward)"
    lower, upper = v.min(axis=0), v.max(axis=0)
    np.testing.assert_allclose(0.5 * (lower + upper), 0.0, atol=1e-6,
                               err_msg=f"{name}: bounding box not centred")
    assert abs(np.linalg.norm(upper - lower) - 1.0) < 1e-6, f"{name}: bbox diagonal != 1"


@pytest.mark.parametrize("instance", INSTANCES)
@pytest.mark.parametrize("category", CATEGORIES)
def test_procedural_objects_are_clean(category: str, instance: int) -> None:
    mesh = generated(category, instance)
    assert mesh.object_id == f"{category}:{instance}" and mesh.category == category
    assert not mesh.repaired
    assert_clean(mesh)
    expected = 0 if category == "mug" else 2  # the mug handle is the one through-hole
    assert euler(mesh) == expected, f"{mesh.object_id}: Euler characteristic {euler(mesh)}"


def test_generation_time_per_object() -> None:
    for category in CATEGORIES:  # built (and timed) by the tests above unless run alone
        generated(category, INSTANCES[0])
    for object_id, seconds in sorted(GENERATION_TIMES.items()):
        print(f"generation time {object_id}: {seconds:.3f} s")
    slowest = max(GENERATION_TIMES, key=GENERATION_TIMES.get)
    assert GENERATION_TIMES[slowest] < 5.0, f"{slowest} took {GENERATION_TIMES[slowest]:.1f} s"


def test_same_spec_gives_identical_arrays() -> None:
    first = procedural_object("mug", 3, max_faces=2000)
    via_spec = load_object("mug:3", max_faces=2000)
    assert np.array_equal(first.vertices, via_spec.vertices), "vertices differ between two runs"
    assert np.array_equal(first.faces, via_spec.faces), "faces differ between two runs"
    assert via_spec.object_id == "mug:3"
    assert load_object("Mug:003", max_faces=2000).object_id == "mug:3", "spec not canonical"


@pytest.mark.parametrize("category", CATEGORIES)
def test_instances_differ(category: str) -> None:
    a, b = generated(category, INSTANCES[0]), generated(category, INSTANCES[1])
    extent_a = a.vertices.max(axis=0) - a.vertices.min(axis=0)
    extent_b = b.vertices.max(axis=0) - b.vertices.min(axis=0)
    cd = chamfer(a, b)
    assert cd > 1e-4, f"{category}: instances {INSTANCES[:2]} nearly equal (CD {cd:.2e})"
    assert (np.abs(extent_a - extent_b).max() > 1e-3
            or abs(volume(a) - volume(b)) > 0.01 * volume(a)), f"{category}: same box and volume"


def descriptor(mesh: ObjectMesh) -> np.ndarray:
    """Box proportions and solidity: enough to tell the six categories apart."""
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    return np.append(extent, hull_ratio(mesh))


def test_categories_are_distinct() -> None:
    features = {c: [descriptor(generated(c, i)) for i in INSTANCES] for c in CATEGORIES}
    for category in CATEGORIES:
        for k in range(len(INSTANCES)):
            own = np.mean([d for j, d in enumerate(features[category]) if j != k], axis=0)
            here = features[category][k]
            for other in CATEGORIES:
                if other == category:
                    continue
                theirs = np.mean(features[other], axis=0)
                assert np.linalg.norm(here - own) < np.linalg.norm(here - theirs), (
                    f"{category}:{INSTANCES[k]} looks more like a {other} than a {category}")


def test_mug_has_handle_and_opens_up() -> None:
    mug = generated("mug", 0)
    assert euler(mug) == 0 and count_components(mug.faces) == 1, "mug should have genus 1"
    assert hull_ratio(mug) < 0.5, f"mug is not hollow (volume/hull {hull_ratio(mug):.2f})"
    # +Y up: just below the rim on the axis is air, just above the bottom is the mug's base.
    top = mug.vertices[:, 1].max()
    bottom = mug.vertices[:, 1].min()
    queries = np.array([[0.0, top - 0.05, 0.0], [0.0, bottom + 0.01, 0.0]])
    winding = igl.winding_number(mug.vertices, mug.faces, queries)
    assert winding[0] < 0.5 < winding[1], f"mug not upright (+Y up), winding numbers {winding}"
    # The handle sticks out along +X: the box is longer in X than in Z.
    extent = mug.vertices.max(axis=0) - mug.vertices.min(axis=0)
    assert extent[0] > 1.1 * extent[2], f"no handle along +X: extents {extent}"


def test_bowl_is_open_and_concave() -> None:
    for instance in INSTANCES:
        bowl = generated("bowl", instance)
        assert euler(bowl) == 2, "bowl should be genus 0"
        assert hull_ratio(bowl) < 0.5, f"bowl:{instance} volume/hull {hull_ratio(bowl):.2f}"
    bottle = generated("bottle", 0)
    assert hull_ratio(bottle) > 0.7, "a capped bottle is solid, not open"


@pytest.mark.parametrize("spec", ["bowl:1", "mug:2", "jar:1"])
def test_thin_walls_span_enough_grid_cells(spec: str) -> None:
    category, instance = spec.split(":")
    config = ProceduralConfig()
    recipe = shape_recipe(category, int(instance), config)
    spacing = grid_spacing(recipe, config.meshing, 10000)
    cells = recipe.min_wall_m / spacing
    assert cells >= config.meshing.min_cells_per_wall - 1e-9, f"{spec}: wall spans {cells:.2f}"


def test_face_budget_is_respected() -> None:
    small = procedural_object("camera", 4, max_faces=1500)
    assert_clean(small, max_faces=1500)


def test_shipped_yaml_equals_code_defaults(tmp_path) -> None:
    from pathlib import Path

    path = Path(objects.__file__).resolve().parents[1] / "config" / "objects.yaml"
    assert load_procedural_config(path) == ProceduralConfig(), "objects.yaml drifted from code"
    bad = tmp_path / "bad.yaml"
    bad.write_text("mug:\n  handle_colour: [0, 1]\n")
    with pytest.raises(ValueError, match="handle_colour"):
        load_procedural_config(bad)
    bad.write_text("mug:\n  radius_m: [0.05, 0.01]\n")
    with pytest.raises(ValueError, match="radius_m"):
        load_procedural_config(bad)


def test_normalise_round_trip() -> None:
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3)) * [3.0, 1.0, 0.2] + [5.0, -2.0, 1.0]
    normalised, centre, scale = normalise(points)
    np.testing.assert_allclose(normalised * scale + centre, points, atol=1e-12)
    lower, upper = normalised.min(axis=0), normalised.max(axis=0)
    np.testing.assert_allclose(0.5 * (lower + upper), 0.0, atol=1e-12)
    assert abs(np.linalg.norm(upper - lower) - 1.0) < 1e-12
    with pytest.raises(ValueError, match="coincide"):
        normalise(np.ones((4, 3)))
    with pytest.raises(ValueError, match="shape"):
        normalise(np.ones((4, 2)))


def test_y_up_to_z_up_is_a_rotation() -> None:
    rot = y_up_to_z_up()
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(rot), 1.0)
    np.testing.assert_allclose(rot @ [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], atol=1e-12)


def tetrahedron() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return v, f


def test_is_watertight_detects_holes_and_flips() -> None:
    v, f = tetrahedron()
    assert is_watertight(v, f)
    assert not is_watertight(v, f[:3]), "a missing face is a hole"
    flipped = f.copy()
    flipped[0] = flipped[0, ::-1]
    assert not is_watertight(v, flipped), "one flipped face breaks consistent winding"
    # Two tetrahedra sharing the edge 0-1: closed and oriented, but four faces on one edge.
    w = np.concatenate([v, [[0.3, -1.0, 0.2], [0.2, -0.5, -1.0]]])
    second = np.array([[0, 1, 4], [0, 4, 5], [0, 5, 1], [1, 5, 4]])
    assert is_watertight(w, second), "the second tetrahedron alone is closed"
    assert not is_watertight(w, np.concatenate([f, second])), "non-manifold edge accepted"
    with pytest.raises(ValueError, match="indices"):
        is_watertight(v, f + 10)


def test_decimation_keeps_a_torus_a_torus() -> None:
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3, major_sections=64,
                                   minor_sections=32)
    v, f = decimate_watertight(torus.vertices, torus.faces, 500)
    assert len(f) <= 500 and is_watertight(v, f)
    assert len(np.unique(f)) - 3 * len(f) // 2 + len(f) == 0, "decimation changed the genus"
    with pytest.raises(ValueError, match="method"):
        decimate_watertight(torus.vertices, torus.faces, 500, method="magic")


def test_saved_obj_loads_back(tmp_path) -> None:
    mug = generated("mug", 0)
    path = tmp_path / "mug.obj"
    save_obj(path, mug.vertices, mug.faces)
    loaded = load_object(f"{path}@up=y")  # saved in our +Y-up frame, not REP-103's Z up
    assert loaded.object_id == f"file:{path.resolve()}@up=y" and loaded.category == "unknown"
    assert not loaded.repaired and len(loaded.faces) == len(mug.faces)
    np.testing.assert_allclose(loaded.vertices, mug.vertices, atol=1e-8)
    again = load_object(loaded.object_id)
    assert np.array_equal(again.vertices, loaded.vertices), "object_id does not round-trip"
    z_up = load_object(str(path))  # files are Z up unless told (REP-103)
    np.testing.assert_allclose(z_up.vertices @ y_up_to_z_up().T, mug.vertices, atol=1e-8,
                               err_msg="a mesh file by path is not read as Z up (REP-103)")


@pytest.mark.parametrize("suffix", ["stl", "ply", "off", "glb"])
def test_other_mesh_formats_load(tmp_path, suffix: str) -> None:
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    path = tmp_path / f"box.{suffix}"
    box.export(path)
    mesh = load_object(str(path))
    assert_clean(mesh)
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    # a file is Z up (REP-103): its z extent (3) is our height (+Y), its y (2) our depth (z)
    np.testing.assert_allclose(extent / extent[0], [1.0, 3.0, 2.0], atol=1e-6)


def test_non_watertight_file_is_repaired_and_flagged(tmp_path, caplog) -> None:
    box = trimesh.creation.box(extents=(2.0, 1.0, 0.5))
    open_box = tmp_path / "open_box.obj"
    save_obj(open_box, box.vertices, box.faces[:-1])  # one triangle missing: a hole
    assert not is_watertight(box.vertices, box.faces[:-1])
    with caplog.at_level(logging.WARNING, logger="touchsdf_objects.objects"):
        mesh = load_object(f"file:{open_box}", max_faces=2000)
    assert mesh.repaired, "a mesh with a hole must be flagged as repaired"
    assert_clean(mesh, max_faces=2000)
    assert "not one watertight piece" in caplog.text, "repair should be logged"
    extent = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    np.testing.assert_allclose(extent / extent[0], [1.0, 0.25, 0.5], atol=0.03)  # Z up


@pytest.mark.parametrize(
    ("spec", "needle"),
    [("chair:3", "chair"), ("mug:x", "mug:x"), ("/nonexistent/thing.obj", "thing.obj"),
     ("file:/nonexistent/other.stl", "other.stl"), ("pybullet:dragon", "dragon"),
     ("shapenet:/nonexistent/03797390/abc", "model_normalized.obj"), ("", "empty")],
)
def test_bad_specs_raise_value_error(spec: str, needle: str) -> None:
    with pytest.raises(ValueError, match=needle if needle != "empty" else "non-empty"):
        load_object(spec)


def test_bad_procedural_arguments_raise() -> None:
    with pytest.raises(ValueError, match="chair"):
        procedural_object("chair", 0)
    with pytest.raises(ValueError, match="non-negative"):
        procedural_object("mug", -1)
    assert "mug:0" in repr(generated("mug", 0)), "repr should name the object"


def test_unreadable_and_empty_files_raise(tmp_path) -> None:
    garbage = tmp_path / "garbage.stl"
    garbage.write_bytes(b"\x00\x01 not a mesh at all" * 3)
    with pytest.raises(ValueError, match="garbage.stl"):
        load_object(str(garbage))
    empty = tmp_path / "empty.obj"
    empty.write_text("# no geometry\n")
    with pytest.raises(ValueError, match="empty.obj"):
        load_object(str(empty))
    with pytest.raises(ValueError, match="max_faces"):
        load_object("mug:1", max_faces=0)


def test_pybullet_duck_and_mug_load() -> None:
    duck = load_object("pybullet:duck")
    assert duck.object_id == "pybullet:duck" and duck.category == "unknown"
    assert_clean(duck)
    mug = load_object("pybullet:mug", max_faces=3000)
    assert mug.category == "mug" and mug.repaired, "mug.obj is a cup and a handle: repaired"
    assert_clean(mug, max_faces=3000)
    # A mug, not a solid: genus 1 (the handle survives as part of the object) and the cavity
    # is air (the collision proxy mug_col.obj, loaded before, rebuilt into a solid mug).
    assert euler(mug) == 0, f"pybullet:mug should have genus 1 (a handle), Euler {euler(mug)}"
    # volume / convex hull: 0.52 with the cavity (its walls are 4 % of the size thick), 0.86 for
    # the solid rebuild of mug_col.obj
    assert hull_ratio(mug) < 0.65, f"pybullet:mug is not hollow (volume/hull {hull_ratio(mug):.2f})"
    extent = mug.vertices.max(axis=0) - mug.vertices.min(axis=0)
    assert extent[1] > extent[2], f"Z-up pybullet mug not turned to +Y up: extents {extent}"
    assert extent[0] > extent[2], f"the mug's handle is not along x: extents {extent}"


def test_fake_shapenet_tree_is_listed_and_loaded(tmp_path) -> None:
    mug = generated("mug", 501)
    model_dir = tmp_path / SHAPENET_SYNSETS["mug"] / "1a2b3c"
    save_obj(model_dir / "models" / "model_normalized.obj", mug.vertices, mug.faces)
    (tmp_path / SHAPENET_SYNSETS["bowl"] / "no_model_here").mkdir(parents=True)
    spec = f"shapenet:{model_dir.resolve()}"
    assert list_shapenet(tmp_path) == [spec]
    assert list_shapenet(tmp_path, ["mug"]) == [spec]
    assert list_shapenet(tmp_path, [SHAPENET_SYNSETS["mug"]]) == [spec]
    assert list_shapenet(tmp_path, ["bowl"]) == []
    loaded = load_object(spec)
    assert loaded.category == "mug" and loaded.object_id == spec and not loaded.repaired
    assert_clean(loaded)
    assert chamfer(loaded, mug) < 1e-6, "ShapeNet-layout mesh differs from the file written"
    with pytest.raises(ValueError, match="not a directory"):
        list_shapenet(tmp_path / "missing")
