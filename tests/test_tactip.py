"""TacTip sensor model: pixel contract, penetration maps of known contacts, and the rasteriser
cross-checked against PyBullet's own TinyRenderer camera."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p
import pytest
import trimesh
from touchsdf_common.tactip import TacTipGeometry
from touchsdf_sim.penetration import PenetrationRenderer
from touchsdf_sim.pybullet_camera import pybullet_penetration_map

GEO = TacTipGeometry()
R = GEO.skin_radius_m
PLATE_TOP = 0.01  # metres: top face of the plate box below


@pytest.fixture(scope="module")
def plate() -> PenetrationRenderer:
    box = trimesh.creation.box(extents=[0.2, 0.2, 2 * PLATE_TOP])  # top face at z = 0.01
    return PenetrationRenderer(GEO, box.vertices, box.faces)


def pressed_pose(depth_m: float, xy=(0.0, 0.0)) -> np.ndarray:
    """Sensor pointing down (-z world) with its tip ``depth_m`` below the plate's top face."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [xy[0], xy[1], PLATE_TOP + R - depth_m]
    return T


def test_pixel_grid_follows_the_contract():
    x, y = GEO.pixel_grid()
    n = GEO.image_size_px
    j = np.arange(n)
    expected = (2 * (j + 0.5) / n - 1) * R
    np.testing.assert_allclose(x[0], expected, atol=1e-15, err_msg="x must depend on column j")
    np.testing.assert_allclose(y[:, 0], expected, atol=1e-15, err_msg="y must depend on row i")
    assert y[1, 0] > y[0, 0], "row index must grow with +y"
    assert x[0, 1] > x[0, 0], "column index must grow with +x"
    z = GEO.skin_height(x, y)
    inside = GEO.disc_mask()
    np.testing.assert_allclose(z[inside] ** 2 + x[inside] ** 2 + y[inside] ** 2, R * R,
                               rtol=1e-12, err_msg="skin must be the hemisphere of radius R")
    assert np.all(z[~inside] == 0), "skin height must be 0 outside the disc"


def test_intensity_conversion_and_contact_rule():
    n = GEO.image_size_px
    P = np.zeros((n, n), np.float32)
    P[0, 0] = GEO.max_penetration_m  # -> 255
    P[0, 1] = 2 * GEO.max_penetration_m  # clipped -> 255
    P[0, 2] = 0.4 * GEO.max_penetration_m  # 102
    P[0, 3] = 0.2 * GEO.max_penetration_m  # 51
    img = GEO.penetration_to_intensity(P)
    assert img.dtype == np.uint8
    assert list(img[0, :4]) == [255, 255, 102, 51] and img[1, 1] == 0, img[0, :4]
    assert GEO.mean_intensity(P) == pytest.approx((255 + 255 + 102 + 51) / n**2)
    full = np.full((n, n), GEO.max_penetration_m * 1.5 / 255, np.float32)  # every pixel -> 2
    assert GEO.in_contact(full) and GEO.mean_intensity(full) == 2.0
    assert not GEO.in_contact(np.full((n, n), GEO.max_penetration_m * 1.0 / 255, np.float32))
    with pytest.raises(ValueError, match="shape"):
        GEO.penetration_to_intensity(np.zeros((10, 10)))


def test_geometry_yaml_and_validation(tmp_path):
    shipped = TacTipGeometry.from_yaml()
    assert shipped.skin_radius_m == pytest.approx(0.020), "paper: 20 mm skin radius"
    assert (shipped.num_patch_rays, shipped.min_patch_hits, shipped.image_size_px) == \
        (3600, 250, 256)
    bad = tmp_path / "bad.yaml"
    bad.write_text("tactip:\n  skin_radius: 0.02\n")
    with pytest.raises(ValueError, match="unknown key"):
        TacTipGeometry.from_yaml(bad)
    with pytest.raises(ValueError, match="skin_radius_m"):
        TacTipGeometry(skin_radius_m=-1.0)
    with pytest.raises(ValueError, match="min_patch_hits"):
        TacTipGeometry(num_patch_rays=100, min_patch_hits=250)


@pytest.mark.parametrize("depth_mm", [0.5, 1.5, 3.0])
def test_flat_plate_pressed_to_known_depth(plate, depth_mm):
    d = depth_mm * 1e-3
    P = plate.render(pressed_pose(d))
    assert P.dtype == np.float32 and P.shape == (256, 256)
    x, y = GEO.pixel_grid()
    r = np.hypot(x, y)
    centre = P[127:129, 127:129]
    # the four centre pixels sit 0.11 mm off-axis: z_skin there is R - 3e-7 m
    np.testing.assert_allclose(centre, d, atol=1e-6, err_msg="centre pixels must read depth d")
    np.testing.assert_allclose(P, P[::-1], atol=1e-9, err_msg="map must be symmetric in y")
    np.testing.assert_allclose(P, P[:, ::-1], atol=1e-9, err_msg="map must be symmetric in x")
    np.testing.assert_allclose(P, P.T, atol=1e-9, err_msg="map must be symmetric under x<->y")
    a = np.sqrt(2 * R * d - d * d)  # contact circle radius
    px = GEO.pixel_size_m
    assert P[r > a + px].max() == 0.0, "penetration outside the contact circle"
    assert P[r < a - px].min() > 0.0, "no penetration inside the contact circle"
    expected = np.where(GEO.disc_mask(), np.clip(GEO.skin_height(x, y) - (R - d), 0, None), 0)
    np.testing.assert_allclose(P, expected, atol=1e-8, err_msg="map differs from sphere-plane")
    # back-projection returns points on the plate: z_skin - P = R - d in the sensor frame
    pts = GEO.backproject(P)
    assert len(pts) == int((P > 0).sum())
    np.testing.assert_allclose(pts[:, 2], R - d, atol=1e-8)


def test_no_contact_gives_zeros(plate):
    P = plate.render(pressed_pose(-0.001))  # tip 1 mm above the plate
    assert not P.any(), "no contact must give an all-zero map"
    assert GEO.mean_intensity(P) == 0.0 and not GEO.in_contact(P)
    far = np.eye(4)
    far[:3, 3] = [5.0, 5.0, 5.0]
    assert not plate.render(far).any()


def test_deeper_press_gives_larger_mean_intensity(plate):
    depths = [0.25e-3, 0.5e-3, 1e-3, 2e-3, 3e-3]
    means = [GEO.mean_intensity(plate.render(pressed_pose(d))) for d in depths]
    assert all(b > a for a, b in zip(means, means[1:], strict=False)), means
    # paraboloid estimate for the flat plate: mean ~ 255 / Pmax * pi d^2 / (4 R)
    estimate = 255 / GEO.max_penetration_m * np.pi * 1e-3**2 / (4 * R)
    assert means[2] == pytest.approx(estimate, rel=0.05), (means[2], estimate)


def test_shifted_depth_map_equals_render_after_advancing():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.04)
    r = PenetrationRenderer(GEO, sphere.vertices, sphere.faces)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.003, -0.002, 0.04 + R + 0.002]  # tip 2 mm above the sphere
    depth = r.depth_map(T, reach_m=R + 0.01)
    for advance in (0.0025, 0.004):
        T2 = T.copy()
        T2[:3, 3] += advance * T[:3, 2]
        direct = r.render(T2)
        shifted = r.penetration_from_depth(depth, advance)
        assert direct.any(), "test setup: the sphere must be penetrated"
        np.testing.assert_allclose(shifted, direct, atol=1e-9)
    with pytest.raises(ValueError, match="reach_m"):
        r.depth_map(T, reach_m=0.5 * R)


def test_patch_ray_directions():
    d = GEO.patch_ray_directions()
    assert d.shape == (3600, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    assert d[:, 2].min() >= 0, "rays must go through the skin (z >= 0)"
    rho = np.hypot(d[:, 0], d[:, 1])
    assert np.mean(rho < 0.5) == pytest.approx(0.25, abs=0.01), "disc-uniform skin points"


def _sphere_pose(rng: np.random.Generator, radius: float, depth: float) -> np.ndarray:
    """Sensor pressed ``depth`` into a sphere of ``radius`` at the origin, random direction."""
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    return _pose_along(rng, n, n * (radius + R - depth))


def _edge_pose(rng: np.random.Generator, tilt: float, depth: float) -> np.ndarray:
    """Sensor tilted by ``tilt`` towards +x, pressed into the top face of the 0.1 m cube near
    its +x edge, so the contact includes the edge and the side face."""
    n = np.array([tilt, 0.0, 1.0])
    n /= np.linalg.norm(n)
    return _pose_along(rng, n, np.array([0.045, rng.uniform(-0.02, 0.02), 0.05]) + n * (R - depth))


def _pose_along(rng: np.random.Generator, n: np.ndarray, origin: np.ndarray) -> np.ndarray:
    z = -n
    x = np.cross(z, rng.normal(size=3))  # random roll
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = origin
    return T


def test_depth_map_matches_exact_ray_box_intersection():
    """Every pixel of a tilted edge contact against the analytic slab intersection (metres)."""
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    r = PenetrationRenderer(GEO, box.vertices, box.faces)
    rng = np.random.default_rng(5)
    x, y = GEO.pixel_grid()
    inside = GEO.disc_mask()
    for tilt in (0.1, 0.5):
        T = _edge_pose(rng, tilt, 0.002)
        z = r.depth_map(T)
        o = np.stack([x, y, np.zeros_like(x)], -1) @ T[:3, :3].T + T[:3, 3]
        d = T[:3, 2]
        with np.errstate(divide="ignore"):
            t1, t2 = (-0.05 - o) / d, (0.05 - o) / d
        near = np.minimum(t1, t2).max(-1)
        far = np.maximum(t1, t2).min(-1)
        z_skin = GEO.skin_height(x, y)  # depth_map reports hits that can touch the skin
        exact = np.where((near <= far) & (near >= 0) & (near <= z_skin) & inside, near, np.inf)
        assert np.array_equal(np.isfinite(z), np.isfinite(exact)), "hit pixels differ"
        hit = np.isfinite(exact)
        np.testing.assert_allclose(z[hit], exact[hit], atol=1e-12)


def test_rasteriser_agrees_with_pybullet_camera():
    """Same maps as getCameraImage (TinyRenderer) with an equivalent camera: measured max
    difference 6e-8 m and identical contact pixels; tolerance 1e-6 m on common pixels and at
    most 0.5 % differing contact pixels. Pixels on faces seen at > 76 deg incidence are left out
    of the pixel-set comparison: TinyRenderer drops some of them (measured: a cube side at
    84 deg), where the rasteriser matches the exact ray-box intersection (test above)."""
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    rng = np.random.default_rng(3)
    client = p.connect(p.DIRECT)
    try:
        for mesh in (sphere, box):
            vis = p.createVisualShape(p.GEOM_MESH, vertices=mesh.vertices.tolist(),
                                      indices=mesh.faces.reshape(-1).tolist(),
                                      physicsClientId=client)
            body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=vis,
                                     basePosition=[0, 0, 0], physicsClientId=client)
            ours = PenetrationRenderer(GEO, mesh.vertices, mesh.faces)
            for k in range(3):
                T = _sphere_pose(rng, 0.05, 0.002) if mesh is sphere else \
                    _edge_pose(rng, (0.1, 0.3, 0.6)[k], 0.002)  # 0.1: side face at 84 deg
                mine = ours.render(T)
                theirs = pybullet_penetration_map(client, GEO, T, body)
                # surface slope |grad z| per pixel: > 4 means seen at > 76 deg incidence
                depth = ours.depth_map(T, reach_m=R + 0.01)  # beyond the skin, for gradients
                gy, gx = np.gradient(np.where(np.isfinite(depth), depth, np.nan),
                                     GEO.pixel_size_m)
                steep = np.hypot(gx, gy) > 4.0
                contact = ((mine > 0) | (theirs > 0)) & ~steep
                assert contact.sum() > 1000, "test setup: expected a real contact"
                both = (mine > 0) & (theirs > 0)
                diff = np.abs(mine - theirs)[both].max()
                assert diff < 1e-6, f"rasteriser vs TinyRenderer differ by {diff:.2e} m"
                mismatch = (contact & ~both).sum() / contact.sum()
                assert mismatch <= 0.005, f"{mismatch:.2%} of contact pixels differ"
            p.removeBody(body, physicsClientId=client)
    finally:
        p.disconnect(client)


def test_renderer_rejects_bad_input():
    with pytest.raises(ValueError, match="vertices"):
        PenetrationRenderer(GEO, np.zeros((2, 3)), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match="index"):
        PenetrationRenderer(GEO, np.zeros((3, 3)), np.array([[0, 1, 5]]))
    box = trimesh.creation.box()
    r = PenetrationRenderer(GEO, box.vertices, box.faces)
    with pytest.raises(ValueError, match="4x4"):
        r.render(np.eye(3))


def test_smaller_image_size_keeps_the_contract(plate):
    small = dataclasses.replace(GEO, image_size_px=64)
    box = trimesh.creation.box(extents=[0.2, 0.2, 2 * PLATE_TOP])
    P = PenetrationRenderer(small, box.vertices, box.faces).render(pressed_pose(0.002))
    assert P.shape == (64, 64)
    np.testing.assert_allclose(P[31:33, 31:33], 0.002, atol=1e-5)


def _sensor_surface_points(g: TacTipGeometry, origin: np.ndarray, axis: np.ndarray,
                           count: int = 20000) -> np.ndarray:
    """Dense samples of the skin dome and the body cylinder's surface (world frame)."""
    rng = np.random.default_rng(0)
    z = axis / np.linalg.norm(axis)
    x = np.cross(z, [0.3, 0.5, 0.8])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2])  # the dome bulges along +z
    phi = rng.uniform(0, 2 * np.pi, count)
    t = rng.uniform(0, 1, count)
    rim = np.stack([g.body_radius_m * np.cos(phi), g.body_radius_m * np.sin(phi),
                    -g.body_length_m * t], axis=1)
    local = np.concatenate([g.skin_radius_m * d, rim])
    return origin + local @ np.stack([x, y, z])


@pytest.mark.parametrize("axis", [(0, 0, -1), (1, 0, 0), (0.6, 0, -0.8), (0.6, 0, 0.8),
                                  (0, -0.2, 0.98), (0, 0, 1)])
def test_lowest_z_is_the_lowest_point_of_skin_and_body(axis):
    g = TacTipGeometry()
    origin = np.array([0.4, 0.1, 0.3])
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    sampled = _sensor_surface_points(g, origin, axis)[:, 2].min()
    lowest = float(g.lowest_z(origin, axis))
    assert lowest <= sampled + 1e-9, f"lowest_z {lowest} above a point of the sensor {sampled}"
    assert sampled - lowest < 1e-3, f"lowest_z {lowest} far below the sensor's lowest {sampled}"


def test_lowest_z_at_contact_tells_a_floor_from_a_low_side():
    """A cup's floor 12 mm up, pressed from above, leaves the sensor clear of the table; a
    side wall at the same height puts the skin 8 mm into it (the skin radius is 20 mm)."""
    g = TacTipGeometry()
    points = np.array([[0.4, 0.0, 0.012], [0.4, 0.0, 0.012]])
    normals = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    np.testing.assert_allclose(g.lowest_z_at_contact(points, normals),
                               [0.012, 0.012 - g.skin_radius_m], atol=1e-12)
