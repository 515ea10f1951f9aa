"""touchsdf messages written to an mcap rosbag2 bag with rosbags read back through rclpy intact."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent / "helpers"))
from fill_messages import fill  # noqa: E402

MESSAGES = ("TactileContact", "LocalSurface", "ObjectInfo", "Reconstruction")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_custom_messages_round_trip_through_a_bag(tmp_path, storage):
    from rclpy.serialization import deserialize_message, serialize_message
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from touchsdf_msgs_py.bag_types import touchsdf_typestore

    import touchsdf_msgs.msg as msgs

    store = touchsdf_typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    sent = {name: [fill(getattr(msgs, name)(), 10 * i + k) for k in range(3)]
            for i, name in enumerate(MESSAGES)}
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=plugin) as writer:
        for name, batch in sent.items():
            conn = writer.add_connection(f"/touchsdf/{name.lower()}", f"touchsdf_msgs/msg/{name}",
                                         typestore=store)
            for k, msg in enumerate(batch):
                writer.write(conn, 1_000_000_000 + k, serialize_message(msg))

    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == storage
    assert meta["message_count"] == 12

    received: dict[str, list] = {name: [] for name in MESSAGES}
    with Reader(bag) as reader:
        for conn, _stamp, raw in reader.messages():
            name = conn.msgtype.rsplit("/", 1)[1]
            received[name].append(deserialize_message(bytes(raw), getattr(msgs, name)))
    for name in MESSAGES:
        assert received[name] == sent[name], f"{name} changed through the {storage} bag"


def test_bag_type_hashes_match_rosidl():
    """The hash rosbags computes from the .msg text is the one rosidl generated (what ros2 bag checks)."""
    import json

    from touchsdf_msgs_py.bag_types import interface_dir, touchsdf_typestore

    store = touchsdf_typestore()
    for name in MESSAGES:
        generated = json.loads((interface_dir() / "msg" / f"{name}.json").read_text())
        rosidl_hash = generated["type_hashes"][0]["hash_string"]
        assert store.hash_rihs01(f"touchsdf_msgs/msg/{name}") == rosidl_hash, name
