"""Spin a tool's own node on a background thread, and stop it in the order rclpy needs.

A spin thread that is still inside rcl's wait when the interpreter exits aborts the process
("terminate called without an active exception", exit -6): shutting the executor down is not
enough, the thread must be joined before the node and the context go away.
"""

from __future__ import annotations

import threading


class BackgroundSpinner:
    """A SingleThreadedExecutor for ``node`` on a daemon thread; close() joins it."""

    def __init__(self, node) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self.node = node
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(node)
        self.thread = threading.Thread(target=self._spin, name=f"spin-{node.get_name()}",
                                       daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - the context ended while spinning
            pass

    def close(self, timeout_s: float = 5.0) -> bool:
        """Stop spinning, join the thread, destroy the node, end the context; True if joined."""
        import rclpy

        self.executor.shutdown(timeout_sec=timeout_s / 2)
        self.thread.join(timeout=timeout_s)
        joined = not self.thread.is_alive()
        self.node.destroy_node()
        rclpy.try_shutdown()
        return joined
