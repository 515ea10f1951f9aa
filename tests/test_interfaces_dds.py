"""Every touchsdf_msgs message and service crosses between two processes over DDS intact."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "helpers"))
from fill_messages import fill  # noqa: E402
from interface_echo import MESSAGES, REQUEST_SEED, RESPONSE_SEED, SERVICES  # noqa: E402

pytestmark = pytest.mark.integration


def test_messages_round_trip_between_processes(ros_graph):
    import touchsdf_msgs.msg as msgs

    ros_graph.start_script(Path(__file__).parent / "helpers" / "interface_echo.py")
    for seed, name in enumerate(MESSAGES):
        msg_type = getattr(msgs, name)
        sent = fill(msg_type(), seed)
        collector = ros_graph.collector(f"echo/{name}", msg_type)
        pub = ros_graph.node.create_publisher(msg_type, f"in/{name}", 10)
        ros_graph.wait_for_subscribers(f"in/{name}")
        ros_graph.wait_for_publishers(f"echo/{name}")
        ros_graph.wait_until(lambda p=pub: p.get_subscription_count() >= 1, 10, "matching")
        pub.publish(sent)
        received = collector.wait_for(1, timeout_s=30)[0]
        assert received == sent, f"{name} changed on the way through another process:\n" \
            f"sent     {sent}\nreceived {received}"


def test_services_round_trip_between_processes(ros_graph):
    import touchsdf_msgs.srv as srvs

    ros_graph.start_script(Path(__file__).parent / "helpers" / "interface_echo.py")
    for name in SERVICES:
        srv_type = getattr(srvs, name)
        response = ros_graph.call(srv_type, f"srv/{name}", fill(srv_type.Request(), REQUEST_SEED))
        assert response == fill(srv_type.Response(), RESPONSE_SEED), (
            f"service {name}: the response (or the request) changed between processes: {response}")
