"""The whole graph as processes over DDS, and replay of the committed bag.

sim_node -> perception_node -> recon_node on an unseen procedural object: reconstructions arrive,
the final one is accurate and better than after the first touch; the committed bag played into
perception + recon reconstructs as well as the live run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / "bags" / "mug_1003_20touches"
CD_LIMIT_10_TOUCHES = 0.02  # normalised CD (2048 samples) after 10 touches, live 128^3 mesh


def start_consumers(ros_graph, mode: str = "cnn", ground_truth_roots: tuple[str, ...] = ()
                    ) -> None:
    config = ROOT / "src" / "touchsdf_bringup" / "config"
    ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                    params_file=config / "recon.yaml",
                    params={"ground_truth_roots": list(ground_truth_roots)}
                    if ground_truth_roots else {})
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params_file=config / "perception.yaml", params={"mode": mode})


def test_live_graph_reconstructs_an_unseen_object(ros_graph):
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import Reconstruction

    recons = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    start_consumers(ros_graph)
    ros_graph.wait_for_publishers("/touchsdf/reconstruction")
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    ros_graph.start("touchsdf_sim", "sim_node", namespace="/touchsdf",
                    params={"object": "mug:1003", "num_touches": 10, "rate_hz": 2.0,
                            "wait_for_subscribers": 1})
    from ros_harness import final_reconstruction

    last = final_reconstruction(ros_graph, recons, 10, timeout_s=600)
    first = recons.messages[0]
    assert list(last.touch_ids) == list(range(10)), f"every touch used once: {last.touch_ids}"
    assert math.isfinite(last.chamfer_distance) and len(last.mesh.triangles) > 100
    assert last.chamfer_distance < CD_LIMIT_10_TOUCHES, (
        f"CD after 10 touches {last.chamfer_distance:.5f} >= {CD_LIMIT_10_TOUCHES}")
    assert last.chamfer_distance < first.chamfer_distance, (
        f"10 touches ({last.chamfer_distance:.5f}) must beat {first.num_touches} "
        f"({first.chamfer_distance:.5f})")


@pytest.mark.skipif(not BAG.is_dir(), reason="bags/mug_1003_20touches not recorded yet")
def test_replayed_bag_reconstructs_as_well_as_the_live_run(ros_graph):
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import Reconstruction

    live = json.loads((BAG.parent / "mug_1003_20touches.metrics.json").read_text())
    recons = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    from ros_harness import ensure_bag_ground_truth

    # the bag's ObjectInfo names the ground truth in the recording machine's default cache
    start_consumers(ros_graph, mode=live["settings"]["mode"],
                    ground_truth_roots=(str(ensure_bag_ground_truth(BAG)),))
    ros_graph.wait_for_publishers("/touchsdf/reconstruction")
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    ros_graph.wait_for_subscribers("/touchsdf/object")
    ros_graph.start("touchsdf_bringup", "bag_play", str(BAG), "--fast", "--topics",
                    "/touchsdf/tactile", "/touchsdf/object", "--wait-for-subscribers", "1",
                    expect_exit=True)
    from ros_harness import assert_replay_matches_live

    assert_replay_matches_live(ros_graph, recons, live)
