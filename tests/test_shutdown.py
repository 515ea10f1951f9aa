"""Issue #8 item 6: every long-running executable shuts down cleanly on SIGINT and on SIGTERM.

Each executable is started as `ros2 run` would, made busy (exploring, inferring, fitting,
recording, playing), then sent one signal to its own pid (not the group, so it must end its own
children). It must exit 0 within a timeout with no traceback or C++ abort in its log (an abort
or core dump shows as a negative exit code), and leave no process behind in its process group or
among the processes it started. bag_record also must leave a complete bag after SIGTERM, and one
killed with SIGKILL must not look complete: no metadata.yaml, and bag_play refuses it in one line.
bringup (which runs the whole graph as child processes) must stop every child and exit 0,
saying it was interrupted and writing no results.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from ros_harness import descendants, proc_stat, survivors

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_BAG = ROOT / "bags/mug_1003_20touches"
SIGNALS = [signal.SIGINT, signal.SIGTERM]
UNCLEAN = ("Traceback", "terminate called", "core dumped", "Segmentation fault", "Aborted",
           "Failed to publish log message")


# ------------------------------------------------------------------------------------ helpers
def wait_for(condition: Callable[[], bool], timeout_s: float, what: Callable[[], str]) -> None:
    """Poll condition until true; on timeout fail with what() (what did not happen)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"within {timeout_s:.0f} s: {what()}")
        time.sleep(0.05)


def interrupt(proc, sig: signal.Signals, timeout_s: float, expect_code: int = 0) -> None:
    """Send sig to proc's pid; it must exit with expect_code within timeout_s, cleanly, alone."""
    assert proc.alive(), f"{proc.label} died before the signal\n{proc.log_text()}"
    children = descendants(proc.pid)
    started = time.monotonic()
    os.kill(proc.pid, sig)
    try:
        code = proc.popen.wait(timeout_s)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{proc.label} still running {timeout_s:.0f} s after {sig.name}\n"
                    f"{proc.log_text()[-4000:]}")
    took = time.monotonic() - started
    log = proc.log_text()
    assert code == expect_code, (
        f"{proc.label} exited with {code} after {sig.name}"
        + (f" (killed by {signal.Signals(-code).name}: a crash or abort)" if code < 0 else "")
        + f"\n{log[-4000:]}")
    for word in UNCLEAN:
        assert word not in log, f"{proc.label} log has {word!r} after {sig.name}\n{log[-4000:]}"
    wait_for(lambda: not survivors(children, proc.pid), 5.0,
             lambda: f"{proc.label} left {survivors(children, proc.pid)} running after {sig.name}")
    print(f"{proc.label}: {sig.name} -> exit {code} in {took:.2f} s")


def in_timed_sleep(pid: int) -> bool:
    """pid's main thread sleeps in the kernel's nanosleep (Python's time.sleep); where the kernel
    hides wait channels (wchan reads 0), any sleeping state counts."""
    try:
        wchan = Path(f"/proc/{pid}/wchan").read_text().strip()
    except OSError:
        return False
    if wchan in ("", "0"):
        fields = proc_stat(pid)
        return bool(fields) and fields[0] == "S"
    return "nanosleep" in wchan


def maps(pid: int, library: str) -> bool:
    """pid has library loaded (a file of that name among its memory mappings)."""
    try:
        return library in Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return False


def running_a_job(pid: int) -> bool:
    """pid is an evaluate worker that has begun its run: it has loaded torch, what _one_run
    imports first (evaluate itself does not, and its workers fork without it)."""
    return maps(pid, "libtorch_cpu")


def dent_image(size: int = 256) -> np.ndarray:
    yy, xx = np.mgrid[0:size, 0:size]
    r2 = ((xx + 0.5 - size / 2) / (size / 2)) ** 2 + ((yy + 0.5 - size / 2) / (size / 2)) ** 2
    return np.clip(0.002 - 0.006 * r2, 0.0, None).astype(np.float32)


def contact(touch_id: int):
    from touchsdf_msgs_py import array_to_image

    from touchsdf_msgs.msg import TactileContact

    msg = TactileContact(touch_id=touch_id, object_id="shutdown:object", in_contact=True,
                         mean_intensity=20.0)
    msg.header.frame_id = "world"
    msg.image = array_to_image(dent_image())
    msg.sensor_pose.position.x, msg.sensor_pose.position.z = 0.4, 0.2
    msg.sensor_pose.orientation.x, msg.sensor_pose.orientation.w = 1.0, 0.0  # pointing down
    return msg


def object_info():
    from touchsdf_msgs.msg import ObjectInfo

    msg = ObjectInfo(object_id="shutdown:object", category="bottle", scale=0.2)
    msg.header.frame_id = "world"
    msg.pose.position.x, msg.pose.position.z = 0.4, 0.1
    msg.pose.orientation.x = msg.pose.orientation.w = math.sqrt(0.5)
    return msg


def patch(touch_id: int):
    from touchsdf_msgs_py import array_to_pointcloud2

    from touchsdf_msgs.msg import LocalSurface

    rng = np.random.default_rng(touch_id)
    normals = rng.normal(size=(300, 3)) * [0.3, 0.3, 1.0] + [0, 0, 2]
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = np.array([0.4, 0.0, 0.1]) + 0.05 * normals
    msg = LocalSurface(touch_id=touch_id, object_id="shutdown:object", method="analytic")
    msg.header.frame_id = "world"
    msg.points = array_to_pointcloud2(np.concatenate([points, normals, np.zeros((300, 1))], 1))
    return msg


# ------------------------------------------------------------------------------------ nodes
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_sim_node_exits_0_while_exploring(ros_graph, sig):
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import TactileContact

    contacts = ros_graph.collector("/touchsdf/tactile", TactileContact, t.TACTILE_QOS)
    sim = ros_graph.start("touchsdf_sim", "sim_node", namespace="/touchsdf",
                          params={"object": "bottle:1001", "num_touches": 1000, "rate_hz": 10.0})
    contacts.wait_for(1, timeout_s=90)
    interrupt(sim, sig, timeout_s=15)


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_perception_node_exits_0_with_contacts_queued(ros_graph, sig):
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface, TactileContact

    patches = ros_graph.collector("/touchsdf/local_surface", LocalSurface, t.LOCAL_SURFACE_QOS)
    perception = ros_graph.start("touchsdf_perception", "perception_node", namespace="/touchsdf",
                                 params={"max_batch": 1})
    pub = ros_graph.node.create_publisher(TactileContact, "/touchsdf/tactile", t.TACTILE_QOS)
    ros_graph.wait_until(lambda: pub.get_subscription_count() >= 1, 90, "perception to subscribe")
    for k in range(30):
        pub.publish(contact(k))
    patches.wait_for(1, timeout_s=60)  # the inference thread is working through the queue
    interrupt(perception, sig, timeout_s=15)


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_recon_node_exits_0_while_fitting(ros_graph, sig):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.duration import Duration
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface, ObjectInfo

    diagnostics = ros_graph.collector("/diagnostics", DiagnosticArray, t.DIAGNOSTICS_QOS)
    recon = ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf")
    obj_pub = ros_graph.node.create_publisher(ObjectInfo, "/touchsdf/object", t.OBJECT_QOS)
    pub = ros_graph.node.create_publisher(LocalSurface, "/touchsdf/local_surface",
                                          t.LOCAL_SURFACE_QOS)
    ros_graph.wait_until(lambda: pub.get_subscription_count() >= 1, 90, "recon to subscribe")
    obj_pub.publish(object_info())
    for k in range(5):
        pub.publish(patch(k))
    assert pub.wait_for_all_acked(Duration(seconds=30))

    def received() -> int:
        for array in reversed(diagnostics.messages):
            for status in array.status:
                if status.name.endswith("recon_node"):
                    return int({kv.key: kv.value for kv in status.values}.get("received", 0))
        return 0

    ros_graph.wait_until(lambda: received() >= 5, 30, "recon to count the patches")
    interrupt(recon, sig, timeout_s=45)  # a fit may be running: stop() waits for it


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_recon_node_exits_0_while_still_importing(ros_graph, sig):
    """A stop while the node still imports torch (bringup stops a graph whenever asked: CI once
    found a KeyboardInterrupt traceback from inside that import in bringup's recon.log) ends it
    with exit code 0 and one line (touchsdf_common.cli.entry_point)."""
    recon = ros_graph.start("touchsdf_recon", "recon_node", namespace="/touchsdf")
    deadline = time.monotonic() + 60
    # torch is loading: the import has some way to go (polled every 5 ms, not wait_for's 50 ms,
    # so that the signal surely comes before the import ends)
    while not maps(recon.pid, "libtorch_cpu"):
        assert recon.alive() and time.monotonic() < deadline, (
            f"recon_node never loaded torch\n{recon.log_text()[-3000:]}")
        time.sleep(0.005)
    interrupt(recon, sig, timeout_s=30)
    assert f"{sig.name} while starting" in recon.log_text(), (
        f"the signal did not come while recon_node was importing\n{recon.log_text()[-3000:]}")


# ------------------------------------------------------------------------------------ bags
def _recording(ros_graph, bag: Path, n: int):
    """A bag_record recording n contacts (each acknowledged by the recorder)."""
    from rclpy.duration import Duration
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import TactileContact

    rec = ros_graph.start("touchsdf_bringup", "bag_record", "--output", str(bag),
                          label=f"bag_record_{bag.name}")
    pub = ros_graph.node.create_publisher(TactileContact, "/touchsdf/tactile", t.TACTILE_QOS)
    ros_graph.wait_until(lambda: pub.get_subscription_count() >= 1, 60, "bag_record to subscribe")
    for k in range(n):
        pub.publish(contact(k))
    assert pub.wait_for_all_acked(Duration(seconds=30)), "the recorder did not take the contacts"
    return rec, pub


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_bag_record_exits_0_and_leaves_a_complete_bag(ros_graph, tmp_path, sig):
    from touchsdf_bringup.bags import bag_topics, read_bag

    bag = tmp_path / "bag"
    rec, pub = _recording(ros_graph, bag, 4)
    assert not (bag / "metadata.yaml").exists(), "metadata.yaml must appear only when complete"
    interrupt(rec, sig, timeout_s=15)
    assert (bag / "metadata.yaml").is_file(), f"no metadata.yaml after {sig.name}"
    counts = {t.name: t.count for t in bag_topics(bag)}
    assert counts.get("/touchsdf/tactile") == 4, counts
    assert sum(1 for m in read_bag(bag) if m.topic == "/touchsdf/tactile") == 4


def test_bag_record_killed_leaves_a_bag_that_does_not_look_complete(ros_graph, tmp_path):
    from touchsdf_bringup.bags import BagError, bag_topics

    bag = tmp_path / "killed"
    rec, pub = _recording(ros_graph, bag, 4)
    os.kill(rec.pid, signal.SIGKILL)
    assert rec.popen.wait(10) == -signal.SIGKILL
    assert bag.is_dir() and not (bag / "metadata.yaml").exists(), sorted(os.listdir(bag))
    with pytest.raises(BagError, match="recording that was interrupted"):
        bag_topics(bag)
    play = ros_graph.start("touchsdf_bringup", "bag_play", str(bag), expect_exit=True)
    assert play.popen.wait(60) == 2, play.log_text()
    lines = [ln for ln in play.log_text().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("bag_play: error: ") and str(bag) in lines[0] \
        and "interrupted" in lines[0], lines


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_bag_play_exits_0_promptly_while_waiting_for_the_next_message(ros_graph, sig):
    """At 1/20 speed the bag's second message is ~50 s after its first: the player, asleep in
    between, must end at once and publish nothing more."""
    from touchsdf_bringup.bags import read_bag
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import ObjectInfo, TactileContact

    rate, prompt_s = 0.05, 5.0
    first, second = [m.stamp_ns for m in itertools.islice(read_bag(SHIPPED_BAG), 2)]
    gap_s = (second - first) * 1e-9 / rate
    assert gap_s > 4 * prompt_s, f"the bag's second message is due {gap_s:.1f} s after its first"
    contacts = ros_graph.collector("/touchsdf/tactile", TactileContact, t.TACTILE_QOS)
    objects = ros_graph.collector("/touchsdf/object", ObjectInfo, t.OBJECT_QOS)
    play = ros_graph.start("touchsdf_bringup", "bag_play", str(SHIPPED_BAG), "--rate", str(rate),
                           "--wait-for-subscribers", "1")
    objects.wait_for(1, timeout_s=60)  # the bag's first message
    wait_for(lambda: in_timed_sleep(play.pid) or not play.alive(), 30,
             lambda: f"bag_play to sleep until its next message\n{play.log_text()}")
    interrupt(play, sig, timeout_s=prompt_s)
    assert "interrupted after 1 message(s)" in play.log_text(), play.log_text()
    assert not contacts.messages, "bag_play published the next message instead of stopping"


# ------------------------------------------------------------------------------------ bringup
@pytest.mark.slow
@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_bringup_stops_every_node_it_started(ros_graph, tmp_path, sig):
    """bringup's nodes run in sessions of their own: only bringup can end them."""
    from touchsdf_msgs_py import topics as t

    from touchsdf_msgs.msg import LocalSurface

    patches = ros_graph.collector("/touchsdf/local_surface", LocalSurface, t.LOCAL_SURFACE_QOS)
    out = tmp_path / "session"
    bringup = ros_graph.start("touchsdf_bringup", "bringup", "--touches", "200", "--rate", "4",
                              "--mode", "analytic", "--quiet", "--output", str(out))
    patches.wait_for(1, timeout_s=120)
    assert len(descendants(bringup.pid)) >= 4, "bringup should be running the graph"
    interrupt(bringup, sig, timeout_s=60, expect_code=0)
    assert "interrupted" in bringup.log_text()
    for log in sorted((out / "logs").glob("*.log")):  # each node's own output
        text = log.read_text(errors="replace")
        for word in UNCLEAN:
            assert word not in text, f"{log.name} has {word!r} after {sig.name}\n{text[-3000:]}"
    assert (out / "bag" / "metadata.yaml").is_file(), "the session bag was not closed cleanly"
    assert not (out / "metrics.json").exists(), "an interrupted session must not look complete"


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_reconstruct_object_exits_0_mid_run_and_writes_nothing(ros_graph, tmp_path, sig):
    """A batch tool: SIGINT or SIGTERM mid-run ends it with one line, exit 0, no metrics.json
    (the file whose presence means a complete run)."""
    out = tmp_path / "run"
    tool = ros_graph.start("touchsdf_bringup", "reconstruct_object", "--object", "mug:1003",
                           "--touches", "40", "--output", str(out), expect_exit=True)
    ros_graph.wait_until(lambda: "touch/s" in tool.log_text() or "touch]" in tool.log_text()
                         or not tool.alive(), 120, "reconstruct_object to be touching")
    interrupt(tool, sig, timeout_s=60)
    assert "reconstruct_object: interrupted" in tool.log_text(), tool.log_text()[-2000:]
    assert "Traceback" not in tool.log_text(), tool.log_text()[-4000:]
    assert not (out / "metrics.json").exists(), "an interrupted run must not look complete"


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
def test_evaluate_ends_its_workers_at_once_and_keeps_finished_runs(ros_graph, tmp_path, sig):
    """evaluate runs objects in worker processes: a signal must end them too (no orphans, no
    wait for the running reconstructions), keep finished runs, and write no tables."""
    out = tmp_path / "eval"
    tool = ros_graph.start("touchsdf_bringup", "evaluate", "--categories", "mug", "bowl",
                           "--instances", "1000", "--touches", "40", "--workers", "2",
                           "--output", str(out), expect_exit=True)
    ros_graph.wait_until(
        lambda: sum(map(running_a_job, descendants(tool.pid))) >= 2 or not tool.alive(), 180,
        "both evaluate workers to begin a run (torch loaded)")
    assert not maps(tool.pid, "libtorch_cpu"), "evaluate loads torch itself: the wait proves nothing"
    assert not list(out.glob("runs/*.json")), "a run finished already: nothing was interrupted"
    interrupt(tool, sig, timeout_s=30)
    assert "evaluate: interrupted" in tool.log_text(), tool.log_text()[-2000:]
    assert not (out / "results.csv").exists(), "an interrupted evaluation must not look complete"
