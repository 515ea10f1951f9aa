"""Crashes mid-session lose no touch: SIGKILL perception, then recon, restart them, compare.

The sim is driven touch by touch over its `touch` service, so the faulted run and the
uninterrupted run see the same touches (same seed) and the test knows exactly which touches
happened while which node was down. Recovery rests on the topic contract (tactile and
local_surface are transient local with a bounded history, touch ids remove duplicates) and on
recon_node's session store on disk. recon runs a short fit (tests/helpers/recon_quick.yaml):
what is tested is which touches survive, and both runs fit alike.
"""

from __future__ import annotations

import math

import pytest
import ros_harness
from ros_harness import touch_until
from test_recon_node import session_messages

pytestmark = pytest.mark.integration

OBJECT, SEED, TOUCHES = "mug:1003", 0, 20
QUICK_RECON = {**ros_harness.QUICK_RECON, "suggest_touches": False}


def _touch_until(graph, ns: str, count: int, done: list[int]) -> None:
    touch_until(graph, ns, count, done, max_attempts=10 * TOUCHES - 1)


def _wait_for_touches(graph, collector, count: int, timeout_s: float = 180) -> None:
    graph.wait_until(lambda: any(m.num_touches >= count for m in collector.messages), timeout_s,
                     f"a reconstruction of {count} touches on {collector.topic}")


def _start(graph, ns: str, exe: str):
    package = {"sim_node": "touchsdf_sim", "perception_node": "touchsdf_perception",
               "recon_node": "touchsdf_recon"}[exe]
    params = {"sim_node": {"object": OBJECT, "seed": SEED, "num_touches": 0},
              "recon_node": QUICK_RECON}.get(exe, {})
    return graph.start(package, exe, namespace=ns, params=params, label=f"{ns[1:]}_{exe}")


def _final(graph, ns: str):
    from touchsdf_msgs.srv import Reconstruct

    response = graph.call(Reconstruct, f"{ns}/reconstruct", Reconstruct.Request(resolution=128),
                          timeout_s=120)
    assert response.success, response.message
    return response.reconstruction


def _recon_diagnostics(graph, diagnostics, ns: str) -> dict[str, str]:
    name = f"{ns}/recon_node"
    graph.wait_until(lambda: any(s.name == name for m in diagnostics.messages for s in m.status),
                     30, f"diagnostics of {name}")
    last = [s for m in diagnostics.messages for s in m.status if s.name == name][-1]
    return {kv.key: kv.value for kv in last.values}


def test_killing_perception_then_recon_mid_session_loses_no_touch(ros_graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import Reconstruction

    diagnostics = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)

    # The uninterrupted run.
    ref = "/ref"
    ref_out = ros_graph.collector(f"{ref}/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    ref_nodes = [_start(ros_graph, ref, exe) for exe in ("sim_node", "perception_node",
                                                          "recon_node")]
    ros_graph.wait_for_subscribers(f"{ref}/local_surface", timeout_s=120)
    ros_graph.wait_for_subscribers(f"{ref}/tactile", timeout_s=120)
    ref_ids: list[int] = []
    _touch_until(ros_graph, ref, TOUCHES, ref_ids)
    _wait_for_touches(ros_graph, ref_out, TOUCHES)
    reference = _final(ros_graph, ref)
    for proc in ref_nodes:
        assert proc.stop() == 0, proc.log_text()

    # The same session with perception, then recon, SIGKILLed and restarted.
    ns = "/fault"
    out = ros_graph.collector(f"{ns}/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    _start(ros_graph, ns, "sim_node")
    perception = _start(ros_graph, ns, "perception_node")
    recon = _start(ros_graph, ns, "recon_node")
    ros_graph.wait_for_subscribers(f"{ns}/local_surface", timeout_s=120)
    ros_graph.wait_for_subscribers(f"{ns}/tactile", timeout_s=120)
    ids: list[int] = []
    _touch_until(ros_graph, ns, 7, ids)
    _wait_for_touches(ros_graph, out, 7)

    perception.kill()
    _touch_until(ros_graph, ns, 12, ids)  # 5 touches while perception is down
    perception = _start(ros_graph, ns, "perception_node")
    _wait_for_touches(ros_graph, out, 12)

    _touch_until(ros_graph, ns, 16, ids)
    recon.kill()  # straight after the 16th touch: mid-fit or with patches still queued
    _touch_until(ros_graph, ns, TOUCHES, ids)  # 4 touches while recon is down
    recon = _start(ros_graph, ns, "recon_node")
    _wait_for_touches(ros_graph, out, TOUCHES)
    faulted = _final(ros_graph, ns)

    assert ids == ref_ids == list(range(TOUCHES)), "both runs must make the same touches"
    assert list(reference.touch_ids) == list(range(TOUCHES)), reference.touch_ids
    assert list(faulted.touch_ids) == list(range(TOUCHES)), (
        f"the faulted run's final reconstruction must use every touch: {faulted.touch_ids}")
    health = _recon_diagnostics(ros_graph, diagnostics, ns)
    assert int(health.get("touches_recovered", 0)) >= 7, (
        f"the restarted recon node should have recovered its stored touches: {health}")
    assert math.isfinite(reference.chamfer_distance) and math.isfinite(faulted.chamfer_distance)
    assert faulted.chamfer_distance == pytest.approx(reference.chamfer_distance, rel=0.5,
                                                     abs=3e-4), (
        f"CD after the faults {faulted.chamfer_distance:.5f} vs uninterrupted "
        f"{reference.chamfer_distance:.5f}")
    print(f"\nCD uninterrupted {reference.chamfer_distance:.5f}, with perception and recon "
          f"killed {faulted.chamfer_distance:.5f}; recon health {health}")


def test_recon_recovers_from_its_session_store_alone_and_reset_clears_it(ros_graph):
    """Nothing upstream keeps history here: the restarted node can only use its store."""
    from std_srvs.srv import Trigger
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface, ObjectInfo, Reconstruction
    from touchsdf_msgs.srv import Reconstruct

    info, patches = session_messages(5)
    info.header.stamp.sec = 1234  # the session's identity
    out = ros_graph.collector("/touchsdf/reconstruction", Reconstruction, t.RECONSTRUCTION_QOS)
    recon = ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                            params=QUICK_RECON)
    obj_pub = ros_graph.node.create_publisher(ObjectInfo, "/touchsdf/object", t.OBJECT_QOS)
    patch_pub = ros_graph.node.create_publisher(LocalSurface, "/touchsdf/local_surface",
                                                t.LOCAL_SURFACE_QOS)
    ros_graph.wait_until(lambda: patch_pub.get_subscription_count() >= 1, 120, "recon to start")
    obj_pub.publish(info)
    for msg in patches:
        patch_pub.publish(msg)
    _wait_for_touches(ros_graph, out, 5)
    ros_graph.node.destroy_publisher(patch_pub)  # no history left upstream
    recon.kill()

    recon = ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                            params=QUICK_RECON)
    ros_graph.wait_until(lambda: "recovered 5 touches from the session store" in recon.log_text(),
                         120, "the restarted node to recover 5 touches")
    first = len(out.messages)
    ros_graph.wait_until(lambda: any(m.num_touches == 5 for m in out.messages[first:]), 120,
                         "a reconstruction of the recovered touches")

    reply = ros_graph.call(Trigger, "/touchsdf/reset", Trigger.Request())
    assert reply.success and "5 in the session store" in reply.message, reply.message
    recon.kill()
    recon = ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf",
                            params=QUICK_RECON)
    ros_graph.wait_until(lambda: "object bottle:1002" in recon.log_text(), 120,
                         "the restarted node to see the object")
    assert "recovered" not in recon.log_text(), "reset must clear the stored session"
    response = ros_graph.call(Reconstruct, "/touchsdf/reconstruct", Reconstruct.Request())
    assert not response.success and "no touches" in response.message, response.message
