"""The live graph with strategy: active, over DDS: sim_node touches where recon_node suggests.

After every fit recon_node ranks the next touches (suggest_touch); sim_node asks for a
suggestion from the fit of every touch so far, tries the candidates best first and falls back
to a random target only when none of them works. The test counts, from sim_node's diagnostics,
how many touches were made at suggested targets, checks a suggestion it asks for itself, and
scores the final reconstruction against the ground truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.integration, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
TOUCHES = 10


def test_the_graph_touches_where_recon_suggests(ros_graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_harness import final_reconstruction, node_status
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import Reconstruction
    from touchsdf_msgs.srv import SuggestTouch

    recons = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    diagnostics = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)
    config = ROOT / "src" / "touchsdf_bringup" / "config"
    ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                    params_file=config / "recon.yaml")
    ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                    params_file=config / "perception.yaml")
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    ros_graph.start("touchsdf_sim", "sim_node", namespace="/touchsdf",
                    params={"object": "mug:1003", "num_touches": TOUCHES, "rate_hz": 4.0,
                            "wait_for_subscribers": 1, "strategy": "active",
                            # a fit of all touches, its mesh and ranking take 15-50 s on a CPU
                            # without bf16 units (a restart longer): wait, do not fall back
                            "suggest_timeout_s": 300.0})
    ros_graph.wait_until(lambda: any(r.num_touches == TOUCHES for r in recons.messages), 900,
                         f"a reconstruction from all {TOUCHES} touches")

    ros_graph.wait_until(lambda: int(node_status(diagnostics, "sim_node").get("published", 0))
                         >= TOUCHES,
                         30, "sim_node's diagnostics after the last touch")
    counts = node_status(diagnostics, "sim_node")
    active = int(counts.get("active_touches", 0))
    fallback = int(counts.get("active_fallback_random", 0))
    planned = int(counts.get("active_planned_random", 0))
    # the first touch is random (nothing fitted), and every Nth (touch.active_random_every); of
    # the others most must be suggested ones
    from touchsdf_sim.touch import TouchConfig

    every = TouchConfig.from_yaml().active_random_every
    assert planned == sum(1 for i in range(1, TOUCHES) if every and (i + 1) % every == 0), counts
    assert active + fallback + planned == TOUCHES - 1, counts
    assert active >= (TOUCHES - 1 - planned) // 2, f"only {active} of {TOUCHES - 1 - planned} " \
        f"touches were suggested ones: {counts}\n{ros_graph.logs(tail_lines=40)}"

    # a suggestion asked for by anyone: from the last fit, ranked, in the world frame
    # (computed after the mesh is published: until then the last one answers, and says so)
    answers = []

    def suggested() -> bool:
        answers.append(ros_graph.call(SuggestTouch, "/touchsdf/suggest_touch",
                                      SuggestTouch.Request(max_candidates=4,
                                                           min_touches=TOUCHES)))
        return answers[-1].success

    ros_graph.wait_until(suggested, 30, "a suggestion from the fit of all touches")
    response = answers[-1]
    assert response.num_touches == TOUCHES and response.header.frame_id == "world"
    assert 1 <= len(response.points) <= 4
    assert len(response.normals) == len(response.scores) == len(response.points)
    assert list(response.scores) == sorted(response.scores, reverse=True)
    points = np.array([[p.x, p.y, p.z] for p in response.points])
    assert (np.abs(points[:, :2] - [0.40, 0.0]).max() < 0.2) and (points[:, 2] > 0).all(), points
    later = ros_graph.call(SuggestTouch, "/touchsdf/suggest_touch",
                           SuggestTouch.Request(min_touches=TOUCHES + 1))
    assert not later.success and "ask again" in later.message, later.message

    last = final_reconstruction(ros_graph, recons, TOUCHES)
    assert last.fscore_1pct > 0.8, f"F@1% {last.fscore_1pct:.3f} after {TOUCHES} active touches"
