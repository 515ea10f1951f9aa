"""A real sensor's path over DDS: driver-style streams -> tactile_bridge -> perception -> recon.

1. sim_node with `output: driver` publishes only an Image stream and sensor poses, as a real
   driver and arm would; tactile_bridge makes the touches; the reconstruction of mug:1003 from
   20 touches is as good as the direct path's (the live run stored with the committed bag).
2. A plain rclpy script, no simulator process, streams mono8 320x240 images of a sphere press
   and PoseStamped best effort; LocalSurface patches come out on the sphere.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "src" / "touchsdf_bringup" / "config"
DIRECT = ROOT / "bags" / "mug_1003_20touches.metrics.json"  # the direct path, same touches


def test_driver_style_session_reconstructs_as_well_as_the_direct_path(ros_graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_harness import final_reconstruction, node_status
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import Reconstruction

    direct = json.loads(DIRECT.read_text())
    assert direct["settings"] == {"touches": 20, "rate_hz": 2.0, "seed": 0, "mode": "cnn"}
    recons = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    diagnostics = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)
    ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                    params_file=CONFIG / "recon.yaml")
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params_file=CONFIG / "perception.yaml")
    ros_graph.start("touchsdf_perception", "tactile_bridge", namespace="/touchsdf",
                    params_file=CONFIG / "bridge.yaml")
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    ros_graph.wait_for_subscribers("/touchsdf/tactile/raw")
    ros_graph.start("touchsdf_sim", "sim_node", namespace="/touchsdf",
                    params_file=CONFIG / "sim.yaml",
                    params={"object": "mug:1003", "num_touches": 20, "rate_hz": 2.0, "seed": 0,
                            "output": "driver", "wait_for_subscribers": 1})
    final = final_reconstruction(ros_graph, recons, 20)
    assert list(final.touch_ids) == list(range(20)), f"one touch per press: {final.touch_ids}"
    direct_cd = direct["curve"][-1]["chamfer_distance"]
    assert final.chamfer_distance <= 1.1 * direct_cd, (
        f"bridged CD {final.chamfer_distance:.5f} vs direct {direct_cd:.5f} (within 10 %)")
    ros_graph.wait_until(lambda: int(node_status(diagnostics, "tactile_bridge").get(
        "published", 0)) >= 20, 30, "the bridge's diagnostics after the last touch")
    counts = node_status(diagnostics, "tactile_bridge")
    assert counts["published"] == "20" and counts["rejected.total"] == "0", counts
    assert int(counts["frames_without_contact"]) >= 20, f"one release frame per touch: {counts}"


def test_a_plain_driver_script_gets_surface_patches_out(ros_graph):
    """No simulator: a plain script's best-effort mono8 stream, resized by the bridge, gives
    patches on the pressed sphere (analytic perception, so that the geometry is exact)."""
    from touchsdf_msgs_py import pointcloud2_to_array
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface

    touches = 4
    patches = ros_graph.collector("/touchsdf/local_surface", LocalSurface, t.LOCAL_SURFACE_QOS)
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params_file=CONFIG / "perception.yaml", params={"mode": "analytic"})
    ros_graph.start("touchsdf_perception", "tactile_bridge", namespace="/touchsdf",
                    params_file=CONFIG / "bridge.yaml", params={"object_id": "sphere:driver"})
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    ros_graph.start_script(ROOT / "tests" / "helpers" / "sphere_driver.py", str(touches),
                           expect_exit=True)
    got = patches.wait_for(touches, timeout_s=120)
    assert sorted(p.touch_id for p in got) == list(range(touches))
    assert {p.object_id for p in got} == {"sphere:driver"}
    for patch in got:
        cloud = pointcloud2_to_array(patch.points, ("x", "y", "z"))
        radial = np.linalg.norm(cloud - np.array([0.4, 0.0, 0.1]), axis=1)
        err = np.abs(radial - 0.03)
        assert len(cloud) >= 100 and np.median(err) < 3e-4 and err.max() < 2e-3, (
            f"touch {patch.touch_id}: points {np.median(err) * 1e3:.2f} mm (median), "
            f"{err.max() * 1e3:.2f} mm (max) off the sphere")


def test_the_driver_style_bag_replays_through_the_bridge(ros_graph):
    """bags/mug_1003_driver_20touches (the raw streams of a driver-style session) played at
    its recorded pace into bridge + perception + recon reconstructs as well as its live run."""
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import Reconstruction

    bag = ROOT / "bags" / "mug_1003_driver_20touches"
    live = json.loads((bag.parent / f"{bag.name}.metrics.json").read_text())
    assert live["settings"]["driver_style"] is True
    from ros_harness import ensure_bag_ground_truth

    truth = ensure_bag_ground_truth(bag)
    recons = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                    params_file=CONFIG / "recon.yaml", params={"ground_truth_roots": [str(truth)]})
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params_file=CONFIG / "perception.yaml")
    ros_graph.start("touchsdf_perception", "tactile_bridge", namespace="/touchsdf",
                    params_file=CONFIG / "bridge.yaml")
    for topic in ("/touchsdf/tactile", "/touchsdf/tactile/raw", "/touchsdf/tactile/pose",
                  "/touchsdf/object"):
        ros_graph.wait_for_subscribers(topic)
    ros_graph.start("touchsdf_bringup", "bag_play", str(bag), "--topics",
                    "/touchsdf/tactile/raw", "/touchsdf/tactile/pose", "/touchsdf/object",
                    "--wait-for-subscribers", "1", expect_exit=True)
    from ros_harness import assert_replay_matches_live

    assert_replay_matches_live(ros_graph, recons, live)
