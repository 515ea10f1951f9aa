"""recon_node as a process over DDS: patches in, reconstructions out; services; bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.integration

CD_LIMIT_12_TOUCHES = 0.02  # normalised CD (2048 samples), analytic patches, live 128^3 mesh


def session_messages(n: int, spec: str = "bottle:1002", seed: int = 1):
    """ObjectInfo and n LocalSurface messages from real simulated touches (analytic patches)."""
    from touchsdf_msgs_py import array_to_pointcloud2, matrix_to_pose
    from touchsdf_perception.predictor import PatchPredictor
    from touchsdf_sim.session import SimSession

    from touchsdf_msgs.msg import LocalSurface, ObjectInfo

    session = SimSession(spec, seed=seed)
    predictor = PatchPredictor("analytic")
    placement = session.placement
    info = ObjectInfo(object_id=placement.object_id, category=placement.category,
                      scale=placement.scale, mesh_uri=placement.mesh_path.as_uri(),
                      pose=matrix_to_pose(placement.pose))
    info.header.frame_id = "world"
    patches = []
    while len(patches) < n:
        touch = session.touch()
        if not touch.ok:
            continue
        patch = predictor.predict(touch.penetration_map[None], touch.sensor_pose[None])[0]
        msg = LocalSurface(touch_id=touch.touch_id, object_id=placement.object_id,
                           sensor_pose=matrix_to_pose(touch.sensor_pose), method="analytic")
        msg.header.frame_id = "world"
        msg.points = array_to_pointcloud2(np.concatenate(
            [patch.points_world, patch.normals_world, patch.sdf_offsets[:, None]], axis=1))
        patches.append(msg)
    session.close()
    return info, patches


@pytest.fixture
def recon(ros_graph):
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface, ObjectInfo, Reconstruction

    out = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    from ros_harness import QUICK_RECON
    from touchsdf_common.cache import cache_root

    # the ground truth comes from this test process's SimSession cache: allow it explicitly;
    # a short fit (tests/helpers/recon_quick.yaml): what is tested is the node's interface,
    # services and bad input; what the shipped fit reconstructs is test_graph_end_to_end's
    ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                    params={"ground_truth_roots": [str(cache_root())], **QUICK_RECON})
    obj_pub = ros_graph.node.create_publisher(ObjectInfo, "/touchsdf/object", t.OBJECT_QOS)
    patch_pub = ros_graph.node.create_publisher(LocalSurface, "/touchsdf/local_surface",
                                                t.LOCAL_SURFACE_QOS)
    ros_graph.wait_until(lambda: patch_pub.get_subscription_count() >= 1, 120,
                         "recon_node to subscribe")
    ros_graph.wait_for_publishers("/touchsdf/reconstruction")
    return obj_pub, patch_pub, out


def test_patches_in_reconstruction_out_and_services(ros_graph, recon, tmp_path):
    from std_srvs.srv import Trigger
    from touchsdf_msgs_py import mesh_to_arrays

    from touchsdf_msgs.srv import Reconstruct

    obj_pub, patch_pub, out = recon
    info, patches = session_messages(12)
    obj_pub.publish(info)
    for msg in patches:
        patch_pub.publish(msg)
    from ros_harness import final_reconstruction

    final = final_reconstruction(ros_graph, out, 12, timeout_s=600)
    assert list(final.touch_ids) == [p.touch_id for p in patches]
    assert final.header.frame_id == "world" and len(final.latent) > 0
    assert final.chamfer_distance < CD_LIMIT_12_TOUCHES, f"CD {final.chamfer_distance:.5f}"
    vertices, _ = mesh_to_arrays(final.mesh)
    assert np.linalg.norm(vertices.mean(axis=0)[:2] - [0.40, 0.0]) < 0.05, \
        "the mesh must be in the world frame, where the object stands"

    path = tmp_path / "final.ply"
    response = ros_graph.call(Reconstruct, "/touchsdf/reconstruct",
                              Reconstruct.Request(resolution=64, output_path=str(path)))
    assert response.success, response.message
    assert response.reconstruction.mesh_resolution == 64 and path.stat().st_size > 1000

    response = ros_graph.call(Trigger, "/touchsdf/reset", Trigger.Request())
    assert response.success and "cleared 12" in response.message, response.message
    response = ros_graph.call(Reconstruct, "/touchsdf/reconstruct", Reconstruct.Request())
    assert not response.success and "no touches" in response.message


def test_bad_patches_are_counted_and_the_node_keeps_serving(ros_graph, recon):
    from diagnostic_msgs.msg import DiagnosticArray
    from touchsdf_msgs_py import array_to_pointcloud2
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface

    diag = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)
    obj_pub, patch_pub, out = recon
    info, patches = session_messages(2)
    obj_pub.publish(info)
    wrong_frame = LocalSurface(touch_id=50, object_id=info.object_id)
    wrong_frame.header.frame_id = "map"
    wrong_frame.points = patches[0].points
    no_normals = LocalSurface(touch_id=51, object_id=info.object_id)
    no_normals.header.frame_id = "world"
    no_normals.points = array_to_pointcloud2(np.zeros((10, 3), np.float32))
    other_object = LocalSurface(touch_id=52, object_id="mug:9")
    other_object.header.frame_id = "world"
    other_object.points = patches[0].points
    far_away = LocalSurface(touch_id=53, object_id=info.object_id)
    far_away.header.frame_id = "world"
    far_away.points = array_to_pointcloud2(np.tile([[5.0, 5, 5, 0, 0, 1, 0]], (50, 1)))
    huge = LocalSurface(touch_id=54, object_id=info.object_id)
    huge.header.frame_id = "world"
    huge.points = array_to_pointcloud2(np.zeros((200_001, 7), np.float32))
    for msg in (wrong_frame, no_normals, other_object, far_away, huge, patches[0], patches[0]):
        patch_pub.publish(msg)
    patch_pub.publish(patches[1])

    def rejected(cause: str) -> int:
        for array in reversed(diag.messages):
            for status in array.status:
                if status.name.endswith("recon_node"):
                    values = {kv.key: kv.value for kv in status.values}
                    return int(values.get(f"rejected.{cause}", 0))
        return 0

    causes = ("unknown_frame", "bad_points", "unknown_object", "implausible_points",
              "too_many_points", "duplicate_touch_id")
    ros_graph.wait_until(lambda: all(rejected(c) == 1 for c in causes), 120,
                         f"one rejection of each cause {causes} in /diagnostics")
    ros_graph.wait_until(lambda: any(r.num_touches == 2 for r in out.messages), 300,
                         "the good patches to be reconstructed")
    assert math.isfinite(max(out.messages, key=lambda r: r.num_touches).chamfer_distance)
