"""bag_play: publish a rosbag2 bag onto its topics, like `ros2 bag play`.

    bag_play BAG [--rate 2.0 | --fast] [--topics /touchsdf/tactile ...] [--loop]
             [--wait-for-subscribers 1]

At recorded timing (scaled by --rate), or with --fast as fast as the subscribers take it: each
message is published and acknowledged by every matched reliable reader before the next. QoS is the
contract's for known topics, else the one recorded in the bag. At the end reliable readers
acknowledge the last samples; best-effort ones (a driver's tactile/raw and tactile/pose) cannot,
so the player stays --linger seconds before its publishers go: a reader still busy taking the
last samples when they went lost them (seen once: the last touch of a driver bag replayed
beside two busy evaluate workers never reached the bridge).
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from touchsdf_msgs_py import topics as contract

from touchsdf_bringup.bags import BagError, bag_topics, message_class, read_bag

LINGER_S = 2.0  # best-effort publishers stay this long after the last message (no acks to wait on)


def contract_qos(topic: str) -> QoSProfile | None:
    for relative, (_type, qos) in contract.CONTRACT.items():
        if topic == f"{contract.NAMESPACE}/{relative}":
            return qos
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bag_play", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="bag directory (metadata.yaml inside)")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (2 = twice as fast)")
    parser.add_argument("--fast", action="store_true",
                        help="ignore timing: as fast as the subscribers acknowledge")
    parser.add_argument("--topics", nargs="+", default=None, help="only these (absolute) topics")
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before playing, wait until every played topic has N subscribers")
    parser.add_argument("--wait-timeout", type=float, default=60.0, help="seconds for that wait")
    parser.add_argument("--ack-timeout", type=float, default=30.0,
                        help="--fast: seconds to wait for readers to acknowledge one message")
    parser.add_argument("--linger", type=float, default=LINGER_S,
                        help="seconds to keep best-effort publishers after the last message "
                        f"(default {LINGER_S})")
    args, ros_args = parser.parse_known_args(argv)
    if args.rate <= 0:
        print("bag_play: error: --rate must be > 0", file=sys.stderr)
        return 2
    if args.linger < 0:
        print("bag_play: error: --linger must be >= 0", file=sys.stderr)
        return 2
    try:
        recorded = bag_topics(args.bag)
        if args.topics is not None:
            missing = sorted(set(args.topics) - {t.name for t in recorded})
            if missing:
                raise BagError(f"{args.bag}: has no topic(s) {missing}")
        # Topics recorded without messages get no publisher (nobody waits on them).
        topics = [t for t in recorded if t.count and (args.topics is None or t.name in args.topics)]
        classes = {}
        for t in topics:
            try:
                classes[t.name] = message_class(t.type_name)
            except BagError as err:
                raise BagError(f"{args.bag}: topic {t.name}: {err} (play the others with "
                               "--topics)") from err
    except BagError as err:
        print(f"bag_play: error: {err}", file=sys.stderr)
        return 2

    rclpy.init(args=ros_args)
    node = rclpy.create_node("bag_play")
    log = node.get_logger()
    publishers = {}
    for t in topics:
        qos = contract_qos(t.name) or t.qos or QoSProfile(depth=100)
        publishers[t.name] = node.create_publisher(classes[t.name], t.name, qos)
    code, sent = 0, 0
    try:
        if args.wait_for_subscribers:
            deadline = time.monotonic() + args.wait_timeout
            while any(p.get_subscription_count() < args.wait_for_subscribers
                      for p in publishers.values()):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no {args.wait_for_subscribers} subscriber(s) on every "
                                       f"topic within {args.wait_timeout:.0f} s")
                rclpy.spin_once(node, timeout_sec=0.05)
        log.info(f"playing {args.bag}: " + ", ".join(f"{t.name} ({t.count})" for t in topics))
        while True:
            first_stamp, started = None, time.monotonic()
            for msg in read_bag(args.bag, [t.name for t in topics]):
                if not rclpy.ok():
                    break
                if not args.fast:
                    first_stamp = msg.stamp_ns if first_stamp is None else first_stamp
                    due = started + (msg.stamp_ns - first_stamp) * 1e-9 / args.rate
                    while rclpy.ok() and (wait := due - time.monotonic()) > 0:
                        time.sleep(min(wait, 0.05))
                    if not rclpy.ok():  # SIGINT/SIGTERM while waiting: the context is gone
                        break
                publisher = publishers[msg.topic]
                publisher.publish(msg.raw)
                sent += 1
                if args.fast and not publisher.wait_for_all_acked(
                        rclpy.duration.Duration(seconds=args.ack_timeout)):
                    log.warning(f"{msg.topic}: readers did not acknowledge within "
                                f"{args.ack_timeout:.0f} s; going on")
            if not args.loop or not rclpy.ok():
                break
        # Let reliable readers take the last samples before the publishers disappear, and give
        # best-effort ones (which acknowledge nothing) --linger seconds to do the same.
        best_effort = False
        for publisher in publishers.values():
            if publisher.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT:
                best_effort = True
            elif rclpy.ok():
                publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=args.ack_timeout))
        if rclpy.ok():
            log.info(f"played {sent} message(s)")
            if best_effort and args.linger > 0:  # a signal ends the wait (the context goes)
                log.info(f"staying {args.linger:.1f} s for the best-effort readers")
                linger_until = time.monotonic() + args.linger
                while rclpy.ok() and time.monotonic() < linger_until:
                    time.sleep(0.05)
        else:  # the node's logger would publish to /rosout on a context that is gone
            print(f"bag_play: interrupted after {sent} message(s)", file=sys.stderr, flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        print(f"bag_play: interrupted after {sent} message(s)", file=sys.stderr, flush=True)
    except (BagError, TimeoutError) as err:
        print(f"bag_play: error: {err}", file=sys.stderr)
        code = 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
