"""perception_node as a process over DDS: patches land on the touched surface, bad contacts are
counted and dropped while the node keeps serving."""

from __future__ import annotations

import array
import math

import numpy as np
import pytest

pytestmark = pytest.mark.integration

R = 0.020  # skin radius, m (config/tactip.yaml)


def plate_contact(touch_id: int, depth_m: float, pose: np.ndarray, n: int = 256):
    """A flat plate pressed depth_m into the skin, facing the sensor (analytic penetration map)."""
    from touchsdf_msgs_py import array_to_image, matrix_to_pose

    from touchsdf_msgs.msg import TactileContact

    c = (2 * (np.arange(n) + 0.5) / n - 1) * R
    x, y = np.meshgrid(c, c)
    z_skin = np.sqrt(np.clip(R**2 - x**2 - y**2, 0, None))
    pen = np.where(x**2 + y**2 <= R**2, np.clip(z_skin - (R - depth_m), 0, None), 0)
    msg = TactileContact(touch_id=touch_id, object_id="plate", in_contact=True,
                         mean_intensity=2.0)
    msg.header.frame_id = "world"
    msg.image = array_to_image(pen.astype(np.float32))
    msg.sensor_pose = matrix_to_pose(pose)
    return msg


def tilted_pose() -> np.ndarray:
    a = math.radians(30)
    pose = np.eye(4)
    pose[:3, :3] = [[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]]
    pose[:3, 3] = [0.4, 0.1, 0.3]
    return pose


def diagnostics_value(ros_graph, collector, key: str) -> int:
    for diagnostics in reversed(collector.messages):
        for status in diagnostics.status:
            if status.name.endswith("perception_node"):
                values = {kv.key: kv.value for kv in status.values}
                if key in values:
                    return int(values[key])
    return 0


@pytest.fixture
def perception(ros_graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface, TactileContact

    out = ros_graph.collector("/touchsdf/local_surface", LocalSurface, t.LOCAL_SURFACE_QOS)
    diag = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params={"mode": "analytic", "points_per_patch": 300})
    pub = ros_graph.node.create_publisher(TactileContact, "/touchsdf/tactile", t.TACTILE_QOS)
    ros_graph.wait_until(lambda: pub.get_subscription_count() >= 1, 60, "perception to subscribe")
    return pub, out, diag


def test_plate_patch_is_flat_and_at_the_contact_in_world(ros_graph, perception):
    from touchsdf_msgs_py import pointcloud2_to_array

    pub, out, _ = perception
    pose, depth = tilted_pose(), 0.002
    pub.publish(plate_contact(0, depth, pose))
    msg = out.wait_for(1, timeout_s=60)[0]
    cloud = pointcloud2_to_array(msg.points, ("x", "y", "z", "normal_x", "normal_y", "normal_z"))
    assert len(cloud) == 300 and msg.header.frame_id == "world" and msg.method == "analytic"
    local = (cloud[:, :3] - pose[:3, 3]) @ pose[:3, :3]  # back to the sensor frame
    assert np.abs(local[:, 2] - (R - depth)).max() < 1e-4, "plate points must lie on z = R - d"
    assert np.hypot(local[:, 0], local[:, 1]).max() < math.sqrt(2 * R * depth) + 2e-4
    normals_local = cloud[:, 3:] @ pose[:3, :3]
    assert (normals_local[:, 2] < -0.99).all(), "normals point out of the plate, at the sensor"


def test_bad_contacts_are_counted_and_dropped_and_the_node_keeps_serving(ros_graph, perception):
    from touchsdf_msgs_py import array_to_image

    pub, out, diag = perception
    good = plate_contact(0, 0.002, tilted_pose())
    bad = []
    small = plate_contact(1, 0.002, tilted_pose(), n=128)
    bad.append(("bad_image", small))
    mono = plate_contact(2, 0.002, tilted_pose())
    mono.image = array_to_image(np.zeros((256, 256), np.uint8))
    bad.append(("bad_image", mono))
    nan = plate_contact(3, 0.002, tilted_pose())
    arr = np.ones((256, 256), np.float32)
    arr[5, 5] = np.nan
    nan.image.data = array.array("B", arr.tobytes())  # array_to_image itself refuses NaN
    bad.append(("bad_image", nan))
    quat = plate_contact(4, 0.002, tilted_pose())
    quat.sensor_pose.orientation.w = 3.0
    bad.append(("bad_pose", quat))
    frame = plate_contact(5, 0.002, tilted_pose())
    frame.header.frame_id = "camera"
    bad.append(("unknown_frame", frame))
    for _cause, msg in bad:
        pub.publish(msg)
    pub.publish(good)
    pub.publish(good)  # the same touch id again: a duplicate
    out.wait_for(1, timeout_s=60)
    ros_graph.wait_until(
        lambda: diagnostics_value(ros_graph, diag, "rejected.total") >= len(bad) + 1, 30,
        "the rejections to show in /diagnostics")
    for cause in ("bad_image", "bad_pose", "unknown_frame", "duplicate_touch_id"):
        expected = sum(c == cause for c, _ in bad) or 1
        assert diagnostics_value(ros_graph, diag, f"rejected.{cause}") == expected, cause
    later = plate_contact(7, 0.003, tilted_pose())
    pub.publish(later)
    got = out.wait_for(2, timeout_s=60)
    assert [m.touch_id for m in got] == [0, 7], "only the good contacts come out"


# Tolerances on the distance of patch points to the true surface, metres: the analytic
# back-projection is exact up to pixel size; the shipped CNN (test-split CD 0.22 mm^2) is held to
# a median and a 95th percentile.
TOLERANCES = {"analytic": {"max": 5e-4}, "cnn": {"median": 5e-4, "p95": 2e-3}}


@pytest.mark.parametrize("mode", sorted(TOLERANCES))
def test_sim_to_perception_patches_lie_on_the_touched_object(ros_graph, mode):
    """sim_node -> perception_node over DDS: patch points on the ground-truth surface."""
    import igl
    import trimesh
    from touchsdf_msgs_py import pointcloud2_to_array, pose_to_matrix
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface, ObjectInfo

    out = ros_graph.collector("/touchsdf/local_surface", LocalSurface, t.LOCAL_SURFACE_QOS)
    objects = ros_graph.collector("/touchsdf/object", ObjectInfo, t.OBJECT_QOS)
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params={"mode": mode})
    ros_graph.wait_for_publishers("/touchsdf/local_surface")  # our reader matched before touches
    ros_graph.start("touchsdf_sim", "sim_node", namespace="/touchsdf",
                    params={"object": "jar:1000", "num_touches": 3, "rate_hz": 10.0,
                            "wait_for_subscribers": 1})
    info = objects.wait_for(1, timeout_s=60)[0]
    patches = out.wait_for(3, timeout_s=120)
    mesh = trimesh.load(info.mesh_uri.removeprefix("file://"), process=False)
    pose = pose_to_matrix(info.pose)
    world_vertices = info.scale * np.asarray(mesh.vertices) @ pose[:3, :3].T + pose[:3, 3]
    for patch in patches:
        pts = pointcloud2_to_array(patch.points, ("x", "y", "z")).astype(np.float64)
        d2, _, _ = igl.point_mesh_squared_distance(pts, world_vertices,
                                                   np.asarray(mesh.faces, np.int64))
        d = np.sqrt(d2)
        measured = {"max": d.max(), "median": np.median(d), "p95": np.percentile(d, 95)}
        for stat, limit in TOLERANCES[mode].items():
            assert measured[stat] < limit, (
                f"{mode} touch {patch.touch_id}: {stat} distance to the surface "
                f"{measured[stat] * 1e3:.2f} mm >= {limit * 1e3:.2f} mm")
