"""Waiting for recon's next-touch suggestion without blocking the exploration timer (no rclpy).

In the active strategy sim_node asks recon's ``suggest_touch`` service before each touch. The
timer must not block, so each tick takes one :meth:`SuggestionWait.step`: send the request when
the service is there, poll the future, ask again while recon has not fitted the latest touch
("ask again"), and after ``timeout_s`` give up with a reason so the node touches at random.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class WaitStep:
    """``wait`` (nothing to do this tick), ``answer`` (``response`` holds recon's candidates)
    or ``fallback`` (touch at random; ``why`` says why)."""

    kind: str
    response: Any = None
    why: str = ""


class SuggestionWait:
    """The state of one wait for a suggestion, across timer ticks."""

    def __init__(self) -> None:
        self.since: float | None = None  # when this touch began waiting
        self.future: Any = None  # the request in flight (an rclpy Future or alike)
        self.refusal = ""  # recon's last reason for not suggesting yet

    def step(self, now_s: float, timeout_s: float, service_ready: bool,
             ask: Callable[[], Any]) -> WaitStep:
        """One tick: ``ask()`` sends a request and returns its future (done(), result(),
        cancel()); a successful response is an answer, anything else waits until the timeout."""
        if self.since is None:
            self.since = now_s
        timed_out = now_s - self.since > timeout_s
        if self.future is None and not timed_out:
            if service_ready:
                self.future = ask()
            return WaitStep("wait")
        if self.future is not None:
            if not self.future.done():
                if not timed_out:
                    return WaitStep("wait")
                self.future.cancel()
                why = "recon did not answer in time"
            else:
                response = self.future.result()
                if response is not None and response.success:
                    self.future, self.since, self.refusal = None, None, ""
                    return WaitStep("answer", response)
                self.refusal = response.message if response is not None else "no answer"
                if not timed_out:
                    self.future = None
                    return WaitStep("wait")  # recon has not fitted the latest touch: ask again
                why = self.refusal
            self.future = None
        else:
            why = self.refusal or "recon's suggest_touch is not available"
        self.refusal, self.since = "", None
        return WaitStep("fallback", why=why)


def suggested_targets(points: list, normals: list, surface_std: list
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(points, normals, std) of a SuggestTouch answer's candidates (geometry_msgs Point and
    Vector3 lists), or None when they are empty, mismatched or non-finite, or a normal is 0."""
    p = np.array([[v.x, v.y, v.z] for v in points], dtype=np.float64).reshape(-1, 3)
    n = np.array([[v.x, v.y, v.z] for v in normals], dtype=np.float64).reshape(-1, 3)
    std = np.asarray(surface_std, dtype=np.float64)
    good = (len(p) == len(n) == len(std) and len(p) > 0 and np.isfinite(p).all()
            and np.isfinite(n).all() and (np.abs(n).max(axis=1) > 1e-9).all())
    return (p, n, std) if good else None
