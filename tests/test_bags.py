"""bag_record and bag_play as processes over DDS: a recorded bag is a Jazzy rosbag2 bag, and plays
back into the same messages."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent / "helpers"))
from fill_messages import fill  # noqa: E402

pytestmark = pytest.mark.integration


def contacts(n: int):
    from touchsdf_msgs.msg import TactileContact

    out = []
    for k in range(n):
        msg = fill(TactileContact(), k)
        msg.touch_id = k
        out.append(msg)
    return out


def record_session(ros_graph, bag: Path, storage: str = "mcap") -> list:
    """Publish an ObjectInfo (latched) and 5 contacts while bag_record records them."""
    from touchsdf_msgs_py import topics

    from touchsdf_msgs.msg import ObjectInfo

    obj_pub = ros_graph.node.create_publisher(ObjectInfo, "/touchsdf/object", topics.OBJECT_QOS)
    obj = fill(ObjectInfo(), 99)
    obj_pub.publish(obj)  # before the recorder exists: transient local must still deliver it
    from touchsdf_msgs.msg import TactileContact

    pub = ros_graph.node.create_publisher(TactileContact, "/touchsdf/tactile", topics.TACTILE_QOS)
    rec = ros_graph.start("touchsdf_bringup", "bag_record", "--output", str(bag), "--storage",
                          storage, "--until", "tactile=5", "object=1", expect_exit=True)
    ros_graph.wait_for_subscribers("/touchsdf/tactile")
    ros_graph.wait_until(lambda: pub.get_subscription_count() >= 1, 10, "matching")
    sent = contacts(5)
    for msg in sent:
        pub.publish(msg)
    ros_graph.wait_until(lambda: not rec.alive(), 60, "bag_record to stop after 5 contacts")
    assert rec.popen.returncode == 0, rec.log_text()
    ros_graph.node.destroy_publisher(obj_pub)  # from now on only a player serves the latched sample
    ros_graph.node.destroy_publisher(pub)
    ros_graph.wait_until(lambda: ros_graph.node.count_publishers("/touchsdf/object") == 0, 30,
                         "the probe's object publisher to go")
    return [obj, *sent]


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_recorded_bag_has_jazzy_layout_and_contents(ros_graph, tmp_path, storage):
    from rclpy.serialization import deserialize_message
    from touchsdf_bringup.bags import read_bag
    from touchsdf_msgs_py.bag_types import interface_dir

    from touchsdf_msgs.msg import ObjectInfo, TactileContact

    bag = tmp_path / "session"
    obj, *sent = record_session(ros_graph, bag, storage)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == storage
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert by_topic["/touchsdf/tactile"]["message_count"] == 5
    for topic, name in (("/touchsdf/tactile", "TactileContact"), ("/touchsdf/object", "ObjectInfo")):
        info = by_topic[topic]["topic_metadata"]
        assert info["type"] == f"touchsdf_msgs/msg/{name}"
        rosidl = json.loads((interface_dir() / "msg" / f"{name}.json").read_text())
        assert info["type_description_hash"] == rosidl["type_hashes"][0]["hash_string"]
    assert "transient_local" in str(by_topic["/touchsdf/object"]["topic_metadata"]
                                    ["offered_qos_profiles"]).lower()
    got = [m for m in read_bag(bag)]
    contacts_back = [deserialize_message(m.raw, TactileContact) for m in got
                     if m.topic == "/touchsdf/tactile"]
    objects_back = [deserialize_message(m.raw, ObjectInfo) for m in got
                    if m.topic == "/touchsdf/object"]
    assert contacts_back == sent and objects_back == [obj]


def test_bag_play_republishes_the_recorded_messages(ros_graph, tmp_path):
    from touchsdf_msgs_py import topics

    from touchsdf_msgs.msg import ObjectInfo, TactileContact

    bag = tmp_path / "session"
    obj, *sent = record_session(ros_graph, bag)
    got = ros_graph.collector("/touchsdf/tactile", TactileContact, topics.TACTILE_QOS)
    got_obj = ros_graph.collector("/touchsdf/object", ObjectInfo, topics.OBJECT_QOS)
    play = ros_graph.start("touchsdf_bringup", "bag_play", str(bag), "--fast",
                           "--wait-for-subscribers", "1", expect_exit=True)
    got.wait_for(5, timeout_s=60)
    ros_graph.wait_until(lambda: not play.alive(), 60, "bag_play to finish")
    assert play.popen.returncode == 0, play.log_text()
    assert got.messages == sent
    assert got_obj.wait_for(1) == [obj]


def test_bag_play_rejects_missing_and_unfinished_bags(ros_graph, tmp_path):
    (tmp_path / "half").mkdir()
    (tmp_path / "half" / "half_0.mcap").write_bytes(b"\x89MCAP0\r\n")  # recorder killed early
    for path, needle in ((tmp_path / "nope", "no such bag"),
                         (tmp_path / "half", "recording that was interrupted"),
                         (tmp_path, "no metadata.yaml")):
        proc = ros_graph.start("touchsdf_bringup", "bag_play", str(path), expect_exit=True)
        assert proc.popen.wait(60) == 2, proc.log_text()
        assert needle in proc.log_text() and "Traceback" not in proc.log_text(), proc.log_text()


def test_bag_play_keeps_best_effort_publishers_for_their_readers(ros_graph):
    """A driver bag's tactile/pose is best effort: no acknowledgment says its last samples were
    taken, so bag_play stays --linger seconds after the last one (none with --linger 0), and the
    last pose reaches a reader. (Best effort may lose any sample, the first ones after matching
    most often; what the linger is for is the last.)"""
    import re
    import time

    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import deserialize_message
    from touchsdf_bringup.bags import read_bag
    from touchsdf_msgs_py import topics

    topic = "/touchsdf/tactile/pose"
    bag = Path(__file__).resolve().parents[1] / "bags" / "mug_1003_driver_20touches"
    last = deserialize_message(list(read_bag(bag, [topic]))[-1].raw, PoseStamped).header.stamp
    poses = ros_graph.collector(topic, PoseStamped, topics.BRIDGE_INPUT_QOS)
    for linger in ("2.0", "0"):
        play = ros_graph.start("touchsdf_bringup", "bag_play", str(bag), "--topics", topic,
                               "--rate", "10", "--linger", linger, "--wait-for-subscribers", "1",
                               expect_exit=True, label=f"bag_play_linger_{linger}")
        ros_graph.wait_until(lambda p=play: not p.alive(), 60, "bag_play to finish")
        ended = time.time()  # the log's stamps are system time too
        log = play.log_text()
        assert play.popen.returncode == 0, log
        played = re.search(r"\[(\d+\.\d+)\] \[bag_play\]: played 80 message", log)
        assert played, f"bag_play should have played the 80 poses:\n{log}"
        if linger == "0":
            assert "staying" not in log, log
            continue
        assert "staying 2.0 s for the best-effort readers" in log, log
        assert ended - float(played.group(1)) >= 1.9, (
            f"bag_play ended {ended - float(played.group(1)):.2f} s after its last message:\n{log}")
        ros_graph.wait_until(lambda: any(m.header.stamp == last for m in poses.messages), 10,
                             "the bag's last pose")
