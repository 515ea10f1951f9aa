"""Counting, logging-once and /diagnostics for the touchsdf nodes.

A node that meets a bad message must keep serving, say why once (not per message, which floods a log
at 50 Hz), and let an operator see the counts. NodeHealth holds the counters; the node calls
`reject(cause, detail)` and `publish_diagnostics()` from a timer.
"""

from __future__ import annotations

import threading
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from touchsdf_msgs_py.topics import DIAGNOSTICS, DIAGNOSTICS_QOS


class NodeHealth:
    """Counters of received/processed/rejected/dropped messages and a DiagnosticStatus of them."""

    def __init__(self, node, hardware_id: str = "touchsdf") -> None:
        self._node = node
        self._hardware_id = hardware_id
        self._lock = threading.Lock()
        self.counts: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self.gauges: dict[str, float] = {}
        self.last_error = ""
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAGNOSTICS_QOS)

    def count(self, key: str, n: int = 1) -> None:
        with self._lock:
            self.counts[key] += n

    def gauge(self, key: str, value: float) -> None:
        with self._lock:
            self.gauges[key] = float(value)

    def reject(self, cause: str, detail: str) -> None:
        """Count a dropped message under cause; log the first of each cause as a warning."""
        with self._lock:
            self.rejected[cause] += 1
            first = self.rejected[cause] == 1
            self.last_error = f"{cause}: {detail}"
        if first:
            self._node.get_logger().warning(
                f"rejected a message ({cause}): {detail} - further '{cause}' rejections are only "
                "counted (see /diagnostics)")

    def frame_ok(self, header, expected: str, cause: str = "unknown_frame",
                 what: str = "frame") -> bool:
        """Whether a message's header names the one frame the node accepts; if not, it is
        rejected under ``cause`` (the contract has one world frame; there is no TF here)."""
        if header.frame_id == expected:
            return True
        self.reject(cause, f"{what} '{header.frame_id}', expected '{expected}'")
        return False

    def problem(self, cause: str, detail: str, n: int = 1) -> None:
        """Count n faults that are not rejected messages (a failed disk write, messages lost in
        transport); log the first of each cause."""
        with self._lock:
            first = self.counts[cause] == 0
            self.counts[cause] += n
            self.last_error = f"{cause}: {detail}"
        if first:
            self._node.get_logger().error(f"{cause}: {detail} - further ones are only counted")

    def subscription_events(self, topic: str, parameter: str):
        """SubscriptionEventCallbacks counting (and logging once) publishers whose QoS cannot match
        ours, e.g. a volatile driver on a transient-local topic, with the parameter that fixes it,
        and messages the middleware reports lost (so even a DDS-level loss is never silent)."""
        from rclpy.event_handler import SubscriptionEventCallbacks
        from rclpy.qos import QoSPolicyKind

        def lost(info) -> None:
            self.problem("messages_lost_in_transport", f"{info.total_count_change} message(s) "
                         f"on '{topic}' lost by the middleware ({info.total_count} in all)",
                         n=max(1, int(info.total_count_change)))

        def incompatible(info) -> None:
            try:
                policy = QoSPolicyKind(info.last_policy_kind).name.lower()
            except ValueError:
                policy = str(info.last_policy_kind)
            self.reject("incompatible_qos", f"a publisher of '{topic}' offers a QoS that cannot "
                        f"match this subscription ({policy}); publish with the contract's QoS "
                        f"(touchsdf_msgs_py.topics) or set {parameter}")

        return SubscriptionEventCallbacks(incompatible_qos=incompatible, message_lost=lost)

    def status(self) -> DiagnosticStatus:
        with self._lock:
            values = {**{k: str(v) for k, v in sorted(self.counts.items())},
                      **{f"rejected.{k}": str(v) for k, v in sorted(self.rejected.items())},
                      **{k: f"{v:.6g}" for k, v in sorted(self.gauges.items())},
                      "rejected.total": str(sum(self.rejected.values())),
                      "last_error": self.last_error}
            level = DiagnosticStatus.WARN if self.rejected else DiagnosticStatus.OK
        return DiagnosticStatus(
            level=level, name=self._node.get_fully_qualified_name(),
            message="rejected some input" if level else "ok", hardware_id=self._hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def publish_diagnostics(self) -> None:
        msg = DiagnosticArray(status=[self.status()])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._publisher.publish(msg)
