"""A rosbags typestore that knows Jazzy's standard types plus touchsdf_msgs.

rosbags writes and reads rosbag2 bags in pure Python; it needs the message definitions to compute
the type hashes `ros2 bag` checks. They come from the installed .msg files, so the bag types can never
drift from the generated Python classes.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path


def interface_dir() -> Path:
    """share/touchsdf_msgs of the active install (where rosidl installed the .msg files)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        share = Path(get_package_share_directory("touchsdf_msgs"))
    except PackageNotFoundError as err:
        raise ValueError("touchsdf_msgs is not installed in AMENT_PREFIX_PATH (source env.sh)") from err
    return share


@lru_cache(maxsize=1)
def touchsdf_typestore():
    """Typestore for ROS 2 Jazzy with every touchsdf_msgs message registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for path in sorted((interface_dir() / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"touchsdf_msgs/msg/{path.stem}"))
    store.register(types)
    return store
