"""The main() every touchsdf node shares: init, build, spin, and a clean exit on any signal."""

from __future__ import annotations

import sys
from collections.abc import Callable


def spin_node(make_node: Callable[[], object], prog: str, num_threads: int = 2,
              argv: list[str] | None = None) -> int:
    """Run the node make_node() builds until SIGINT/SIGTERM; 0 on a clean stop.

    A ValueError while building (bad parameter, missing or corrupt model file) is an expected
    error: one line on stderr and exit code 2, no traceback. The node's optional stop() (worker
    threads, simulator) runs before the executor and rclpy shut down, which avoids the
    "terminate called without an active exception" abort at exit.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    rclpy.init(args=argv)
    try:
        node = make_node()
    except ValueError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(num_threads=num_threads)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop = getattr(node, "stop", None)
        if stop is not None:
            stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
