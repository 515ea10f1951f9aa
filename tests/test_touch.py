"""Touch procedure on a PyBullet scene: placement, contact, ground-truth patch, skip rules, arm
reachability and determinism."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import igl
import numpy as np
import pybullet as p
import pytest
import trimesh
from touchsdf_common.tactip import TacTipGeometry
from touchsdf_sim.arm import pose_error
from touchsdf_sim.scene import Scene, SceneConfig, placement_pose
from touchsdf_sim.touch import TouchConfig, TouchSampler, sensor_frame

ROOT = Path(__file__).resolve().parents[1]

GEO = TacTipGeometry.from_yaml()
R = GEO.skin_radius_m
FLOATING = dataclasses.replace(SceneConfig.from_yaml(), use_arm=False)
WHOLE = dataclasses.replace(TouchConfig.from_yaml(), sampling="whole_surface")
ACCESSIBLE = dataclasses.replace(TouchConfig.from_yaml(), sampling="accessible")


def cube_scene(config: SceneConfig = FLOATING) -> Scene:
    """0.5-unit cube (0.1 m once scaled by 0.2), z-up, on the table at the default spot."""
    cube = trimesh.creation.box(extents=[0.5, 0.5, 0.5])
    return Scene(cube.vertices, cube.faces, GEO, dataclasses.replace(config, object_up_axis="z"),
                 object_id="cube")


@pytest.fixture(scope="module")
def cube():
    with cube_scene() as scene:
        yield scene


@pytest.fixture(scope="module")
def ball():
    """Sphere of diameter 0.1 m (normalised radius 0.25 before the 0.2 scale), 2562 vertices."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.25)
    with Scene(mesh.vertices, mesh.faces, GEO, FLOATING, object_id="ball") as scene:
        yield scene


def surface_distance(scene: Scene, points: np.ndarray) -> np.ndarray:
    """Unsigned distance (metres) of points to the scene's object mesh."""
    d2, _, _ = igl.point_mesh_squared_distance(points, scene.vertices, scene.faces)
    return np.sqrt(d2)


def test_placement_puts_the_object_upright_on_the_table():
    mesh = trimesh.creation.box(extents=[0.2, 0.6, 0.3])  # tallest along +y (normalised up)
    cfg = SceneConfig.from_yaml()
    with Scene(mesh.vertices, mesh.faces, GEO, dataclasses.replace(cfg, use_arm=False)) as s:
        lo, hi = s.vertices.min(0), s.vertices.max(0)
        assert lo[2] == pytest.approx(0.0, abs=1e-12), "object must rest on z = 0"
        np.testing.assert_allclose(hi - lo, [0.04, 0.06, 0.12], atol=1e-12,
                                   err_msg="+Y up must become +Z up at scale 0.2")
        np.testing.assert_allclose(0.5 * (lo + hi)[:2], cfg.object_position_m, atol=1e-12)
        T = placement_pose(mesh.vertices, s.config)
        world = s.scale * mesh.vertices @ T[:3, :3].T + T[:3, 3]
        np.testing.assert_allclose(world, s.vertices, atol=1e-12,
                                   err_msg="world = object_pose * (scale * normalised)")
    from touchsdf_objects.objects import y_up_to_z_up

    np.testing.assert_allclose(T[:3, :3], y_up_to_z_up(), atol=1e-12)


def test_press_on_flat_face_gives_contact_and_surface_patch(cube):
    sampler = TouchSampler(cube, WHOLE)
    top = cube.vertices[:, 2].max()
    target = np.array([0.41, 0.005, top])
    r = sampler.touch(target_point=target, target_normal=[0, 0, 1], roll_rad=0.7, touch_id=7)
    assert r.ok, r.skip_reason
    assert r.touch_id == 7 and r.mean_intensity > GEO.contact_mean_intensity
    assert r.intensity.dtype == np.uint8 and r.penetration_map.dtype == np.float32
    # stepping in 0.5 mm steps from 2 mm clearance; flat contact needs 0.71 mm -> 1.0 mm press
    assert r.press_depth_m == pytest.approx(0.001, abs=1e-9), r.press_depth_m
    assert r.penetration_map.max() == pytest.approx(0.001, abs=2e-6)
    np.testing.assert_allclose(r.sensor_pose[:3, 2], [0, 0, -1], atol=1e-12,
                               err_msg="sensor z must be the inward normal")
    assert r.num_patch_hits >= GEO.min_patch_hits
    assert surface_distance(cube, r.patch_points_world).max() < 1e-4
    np.testing.assert_allclose(r.patch_normals_world, np.tile([0, 0, 1], (r.num_patch_hits, 1)),
                               atol=1e-6, err_msg="ray hit normals must be the outward normal")


def test_gt_patch_and_backprojection_lie_on_the_surface(ball):
    """On a curved object the ray hits and the back-projected contact pixels are surface points
    (< 0.1 mm), and every patch ray hit lies over a penetrated pixel."""
    sampler = TouchSampler(ball, WHOLE)
    rng = np.random.default_rng(11)
    results = [sampler.touch(rng, touch_id=i) for i in range(6)]
    ok = [r for r in results if r.ok]
    assert len(ok) >= 5, [r.skip_reason for r in results]
    n = GEO.image_size_px
    for r in ok:
        d = surface_distance(ball, r.patch_points_world)
        assert d.max() < 1e-4, f"patch point {d.max() * 1e3:.3f} mm off the surface"
        T = r.sensor_pose
        back = GEO.backproject(r.penetration_map) @ T[:3, :3].T + T[:3, 3]
        assert surface_distance(ball, back).max() < 1e-4, "back-projected pixel off the surface"
        pts, nrm = r.patch_in_sensor_frame()
        assert np.linalg.norm(pts, axis=1).max() <= R + 1e-9, "patch outside the skin"
        j = np.clip(((pts[:, 0] / R + 1) * n / 2).astype(int), 0, n - 1)
        i = np.clip(((pts[:, 1] / R + 1) * n / 2).astype(int), 0, n - 1)
        covered = np.mean(r.penetration_map[i, j] > 0)
        assert covered >= 0.98, f"only {covered:.1%} of patch points over penetrated pixels"
        assert np.all(nrm[:, 2] < 0), "patch normals must face the sensor (sensor z = -n)"


def test_grazing_touch_is_skipped_by_the_hit_rule(cube):
    """A cube corner approached along its diagonal reaches mean intensity > 1 with only ~80 of
    the 3600 rays inside the object: skipped as grazing; the flat face is not."""
    sampler = TouchSampler(cube, WHOLE)
    corner = cube.vertices.max(axis=0)
    r = sampler.touch(target_point=corner, target_normal=np.ones(3) / np.sqrt(3), roll_rad=0.0)
    assert not r.ok
    assert "< 250" in r.skip_reason and "grazing" in r.skip_reason, r.skip_reason
    assert 0 < r.num_patch_hits < GEO.min_patch_hits
    assert r.mean_intensity > GEO.contact_mean_intensity, "it was a contact, just grazing"


def test_no_contact_and_inside_start_are_skipped_with_reasons(cube):
    sampler = TouchSampler(cube, WHOLE)
    r = sampler.touch(target_point=[0.4, 0.3, 0.05], target_normal=[0, 0, 1])  # empty space
    assert not r.ok and "no contact" in r.skip_reason, r.skip_reason
    assert not r.penetration_map.any()
    top = cube.vertices[:, 2].max()
    r = sampler.touch(target_point=[0.4, 0.0, top], target_normal=[0, 0, -1])  # from inside
    assert not r.ok and "overlaps the object" in r.skip_reason, r.skip_reason
    # the floor of a 30 mm slot between two 20 mm walls: a 40 mm skin touches the walls first
    parts = [trimesh.creation.box(extents=[0.5, 0.5, 0.05])]
    for side in (-1, 1):
        parts.append(trimesh.creation.box(extents=[0.05, 0.5, 0.1],
                     transform=trimesh.transformations.translation_matrix([0.1 * side, 0, 0.075])))
    slot = trimesh.util.concatenate(parts)
    with Scene(slot.vertices, slot.faces, GEO, dataclasses.replace(FLOATING, object_up_axis="z")
               ) as s2:
        r = TouchSampler(s2, WHOLE).touch(target_point=[0.4, 0.0, 0.01], target_normal=[0, 0, 1])
    assert not r.ok and "already in contact" in r.skip_reason, r.skip_reason
    with pytest.raises(ValueError, match="normal"):
        sampler.touch(target_point=[0.4, 0.0, top], target_normal=[0, 0, 0])
    with pytest.raises(ValueError, match="rng"):
        sampler.touch()


@pytest.fixture(scope="module")
def armed_cube():
    with cube_scene(SceneConfig.from_yaml()) as scene:
        yield scene


def test_reachable_touches_match_the_commanded_pose(armed_cube):
    sampler = TouchSampler(armed_cube, ACCESSIBLE)
    rng = np.random.default_rng(2)
    results = [sampler.touch(rng, touch_id=i) for i in range(8)]
    ok = [r for r in results if r.ok]
    assert len(ok) >= 4, [r.skip_reason for r in results]
    arm = armed_cube.arm
    for r in ok:
        dp, dr = pose_error(r.sensor_pose, r.commanded_pose)
        assert dp <= 1e-3 and dr <= np.radians(0.5), (dp, np.degrees(dr))
        arm.set_joints(r.joint_positions)
        np.testing.assert_allclose(arm.sensor_pose(), r.sensor_pose, atol=1e-9,
                                   err_msg="reported pose must be the forward kinematics")
        assert np.all(r.joint_positions >= arm.lower - 1e-12)
        assert np.all(r.joint_positions <= arm.upper + 1e-12), "joint limits violated"
        assert sampler.lowest_sensor_z(r.sensor_pose) >= ACCESSIBLE.table_clearance_m
        assert surface_distance(armed_cube, r.patch_points_world).max() < 1e-4


def test_unreachable_and_below_table_targets_are_skipped(armed_cube):
    sampler = TouchSampler(armed_cube, ACCESSIBLE)
    r = sampler.touch(target_point=[1.5, 0.0, 0.05], target_normal=[0, 0, 1])
    assert not r.ok and "unreachable" in r.skip_reason, r.skip_reason
    r = sampler.touch(target_point=[0.4, 0.0, 0.0], target_normal=[0, 0, -1])
    assert not r.ok and "below the support plane" in r.skip_reason, r.skip_reason
    # a finite but absurd target is refused before the IK's arithmetic on it overflows
    # (numpy's "overflow encountered in dot" at 1e300 m, found by the node fuzz test)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ValueError, match="beyond 1000 m"):
            sampler.touch(target_point=[0.4, 0.0, 1e300], target_normal=[1e300, 0, 1])


def test_patch_rays_see_only_the_object(armed_cube):
    """Rays from inside an arm link: the unmasked ray test hits the arm, the patch rays not."""
    arm = armed_cube.arm
    arm.set_joints(arm.home)
    link = p.getLinkState(arm.body, 2, computeForwardKinematics=True,
                          physicsClientId=armed_cube.client)
    T = np.eye(4)
    T[:3, 3] = np.array(link[4]) + np.array([0.0, 0.0, 0.3])
    T[:3, :3] = sensor_frame(np.array([0.0, 0.0, 1.0]), 0.0)  # looking down at the arm
    start = [T[:3, 3].tolist()]
    end = [(T[:3, 3] + np.array([0.0, 0.0, -0.6])).tolist()]
    plain = p.rayTestBatch(start, end, physicsClientId=armed_cube.client)
    assert plain[0][0] == arm.body, "test setup: an unfiltered ray must hit the arm"
    T[:3, 3] = np.array(link[4])
    pts, _ = armed_cube.cast_patch_rays(T)
    assert len(pts) == 0, f"patch rays hit something other than the object: {len(pts)}"


def test_same_seed_same_touches():
    def run(seed: int) -> list:
        with cube_scene(SceneConfig.from_yaml()) as scene:
            sampler = TouchSampler(scene, ACCESSIBLE)
            rng = np.random.default_rng(seed)
            return [sampler.touch(rng, touch_id=i) for i in range(4)]

    a, b, c = run(5), run(5), run(6)
    for x, y in zip(a, b, strict=True):
        assert (x.ok, x.skip_reason) == (y.ok, y.skip_reason)
        np.testing.assert_array_equal(x.penetration_map, y.penetration_map)
        np.testing.assert_array_equal(x.target_point, y.target_point)
        np.testing.assert_array_equal(x.patch_points_world, y.patch_points_world)
        np.testing.assert_array_equal(np.nan_to_num(x.sensor_pose), np.nan_to_num(y.sensor_pose))
    assert not np.array_equal(a[0].target_point, c[0].target_point), "seed must matter"


def test_touch_config_validation(tmp_path):
    with pytest.raises(ValueError, match="sampling"):
        TouchConfig(sampling="everywhere")
    with pytest.raises(ValueError, match="step_m"):
        TouchConfig(step_m=0.0)
    bad = tmp_path / "touch.yaml"
    bad.write_text("touch:\n  stepsize: 0.001\n")
    with pytest.raises(ValueError, match="unknown key"):
        TouchConfig.from_yaml(bad)
    with cube_scene() as floating, pytest.raises(ValueError, match="arm"):
        TouchSampler(floating, ACCESSIBLE)
    assert TouchConfig.from_yaml().num_steps == 16  # (2 mm + 6 mm) / 0.5 mm


def test_a_partial_touch_yaml_changes_only_what_it_names(tmp_path):
    """--touch-config files (config/ablations/) name a few keys; the rest stay shipped."""
    shipped = TouchConfig.from_yaml()
    partial = tmp_path / "touch.yaml"
    partial.write_text("touch:\n  active_random_every: 0\n  max_press_m: 0.004\n")
    changed = TouchConfig.from_yaml(partial)
    assert (changed.active_random_every, changed.max_press_m) == (0, 0.004), changed
    assert dataclasses.replace(changed, active_random_every=shipped.active_random_every,
                               max_press_m=shipped.max_press_m) == shipped, \
        "keys the file does not name must keep the shipped touch.yaml's values"
    ablation = ROOT / "src/touchsdf_sim/config/ablations/touch_active_no_random.yaml"
    assert TouchConfig.from_yaml(ablation).active_random_every == 0


def test_code_defaults_equal_the_shipped_yaml():
    """Dataclass defaults and config/*.yaml must not drift apart."""
    from touchsdf_sim.arm import ArmConfig

    assert SceneConfig.from_yaml() == SceneConfig()
    assert SceneConfig.from_yaml().arm == ArmConfig()
    assert TouchConfig.from_yaml() == TouchConfig()
    assert TacTipGeometry.from_yaml() == TacTipGeometry()
