"""A second process for the interface round-trip test.

Republishes every touchsdf_msgs message it receives on echo/<Type> from in/<Type>, and serves every
touchsdf_msgs service on srv/<Type>: a request equal to the seeded fill gets the seeded response fill
back, anything else an empty response (so the test sees corruption in either direction).
"""

from __future__ import annotations

import sys
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile

sys.path.insert(0, str(Path(__file__).parent))
from fill_messages import fill  # noqa: E402

MESSAGES = ("TactileContact", "LocalSurface", "ObjectInfo", "Reconstruction")
SERVICES = ("Touch", "LoadObject", "Reconstruct")
REQUEST_SEED, RESPONSE_SEED = 11, 12


def main() -> int:
    import touchsdf_msgs.msg as msgs
    import touchsdf_msgs.srv as srvs

    rclpy.init()
    node = rclpy.create_node("interface_echo")
    qos = QoSProfile(depth=10)
    keep = []
    for name in MESSAGES:
        msg_type = getattr(msgs, name)
        pub = node.create_publisher(msg_type, f"echo/{name}", qos)
        keep.append(node.create_subscription(msg_type, f"in/{name}", pub.publish, qos))
    for name in SERVICES:
        srv_type = getattr(srvs, name)

        def handle(request, response, srv_type=srv_type, name=name):
            if request == fill(srv_type.Request(), REQUEST_SEED):
                return fill(srv_type.Response(), RESPONSE_SEED)
            node.get_logger().error(f"{name}: request differs from the expected fill")
            return response

        keep.append(node.create_service(srv_type, f"srv/{name}", handle))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
