"""The live graph with placement: estimate, over DDS: recon is never told the truth.

sim_node publishes only a prior placement 2 cm, 20 % and an unknown yaw off, and no ground truth;
the truth goes to a file this test alone reads. recon_node estimates the placement from the
touches, places its mesh in the world with it and says so on `placement`.

The test makes the touches over sim_node's touch service in batches up to 1, 2, 4 and 8 touches
and waits for the fit of each, so that recon searches at those counts (it searches when the touch
count has doubled) whatever the CPU's speed. At sim_node's own pace a slow CPU
coalesces the touches that arrive during a fit: on one without bf16 units the fits came at 1
and 20 touches only, and the one search at 20 ended 104 degrees off (14 mm, CD30k 0.0008),
where searches at 1, 2, 4, 8 and 16 found the yaw at 8 (5 degrees, 4.9 mm, CD30k 0.0003;
reconstruct_object on the same touches). Which fit sequence finds the placement is issue #13's.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(1500)]

ROOT = Path(__file__).resolve().parents[1]
# searches at 1, 2, 4 and 8 touches (each 1-2 min on a CPU without bf16 units); the placement
# table's 20 touches would add two more (at sim_node's own pace, with 10 touches, one clean-clone
# run ended at 0.61x the told error)
TOUCHES = 8
BATCHES = (1, 2, 4, TOUCHES)  # touch counts whose fit the test waits for


def test_the_graph_estimates_the_placement_it_was_not_told(ros_graph, tmp_path):
    from ros_harness import touch_until
    from touchsdf_msgs_py import mesh_to_arrays, pose_to_matrix
    from touchsdf_msgs_py import topics as t
    from touchsdf_recon.ground_truth import load_ground_truth
    from touchsdf_recon.metrics import mesh_metrics
    from touchsdf_sim.placement_prior import placement_error_of

    from touchsdf_msgs.msg import ObjectInfo, PlacementEstimate, Reconstruction

    recons = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    placements = ros_graph.collector("/touchsdf/placement", PlacementEstimate, t.PLACEMENT_QOS)
    objects = ros_graph.collector("/touchsdf/object", ObjectInfo, t.OBJECT_QOS)
    config = ROOT / "src" / "touchsdf_bringup" / "config"
    ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                    params_file=config / "recon.yaml", params={"placement": "estimate"})
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params_file=config / "perception.yaml")
    ros_graph.wait_for_publishers("/touchsdf/placement")
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    truth_file = tmp_path / "truth.json"
    ros_graph.start("touchsdf_sim", "sim_node", namespace="/touchsdf",
                    params={"object": "mug:1003", "num_touches": 0, "placement": "estimate",
                            "placement_error": "0.02,0.2,any,0",
                            "truth_file": str(truth_file)})
    touched: list[int] = []
    for count in BATCHES:
        touch_until(ros_graph, "/touchsdf", count, touched)
        ros_graph.wait_until(lambda c=count: any(r.num_touches == c for r in recons.messages),
                             600, f"a reconstruction from {count} touches")
    ros_graph.wait_until(lambda: any(p.num_touches == TOUCHES for p in placements.messages), 60,
                         "the placement of the last fit")
    truth = json.loads(truth_file.read_text())
    true_pose, true_scale = np.asarray(truth["pose"]), float(truth["scale"])

    told = objects.messages[-1]
    assert told.mesh_uri == "", "estimate mode must not publish the ground truth"
    told_error = placement_error_of(pose_to_matrix(told.pose), told.scale, true_pose, true_scale)
    assert told_error["placement_position_error_mm"] > 15.0, told_error
    assert abs(told_error["placement_scale_error_pct"]) == pytest.approx(20.0), told_error

    last = max(recons.messages, key=lambda r: r.num_touches)
    assert math.isnan(last.chamfer_distance), "recon has no truth to score against"
    estimate = max(placements.messages, key=lambda p: p.num_touches)
    assert estimate.mode == "estimate" and len(estimate.hypothesis_loss) >= 1
    # best first by the size principle's key (loss x hull area), so the losses need not rise
    assert all(math.isfinite(x) and x > 0 for x in estimate.hypothesis_loss), \
        estimate.hypothesis_loss
    assert len(estimate.hypothesis_yaw_deg) == len(estimate.hypothesis_loss)
    after = placement_error_of(pose_to_matrix(estimate.pose), estimate.scale, true_pose,
                               true_scale)
    assert after["placement_position_error_mm"] < 0.6 * told_error["placement_position_error_mm"], \
        f"the estimate must move the centre towards the truth: told {told_error}, after {after}"
    assert abs(after["placement_scale_error_pct"]) < 10.0, after

    # the published world-frame mesh, seen from the true frame, is the mug
    vertices, faces = mesh_to_arrays(last.mesh)
    true_frame = (vertices - true_pose[:3, 3]) @ true_pose[:3, :3] / true_scale
    m = mesh_metrics(true_frame, faces, *load_ground_truth(truth["mesh_uri"], roots=None))
    assert m["fscore_1pct"] > 0.6, f"F@1% {m['fscore_1pct']:.3f} in the true frame"
