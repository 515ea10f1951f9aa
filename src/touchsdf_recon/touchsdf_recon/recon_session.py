"""The recon session core (no rclpy): queue, absorb, coalesce, fit, store, suggest.

recon_node is a thin adapter around this: its callbacks turn messages into an
:class:`ObjectAnnouncement` or an :class:`IncomingPatch` and hand them over; a
:class:`~touchsdf_common.worker.QueueWorker` takes every patch that arrived since the last fit
(a burst of touches becomes one fit: "coalesced"), fits, meshes, ranks the next touches and hands
the :class:`Update` back to the node to publish. Every accepted patch also goes to the session
store, so a restarted node recovers the session when the same ObjectInfo arrives again.

Outcomes are reported through ``events`` (NodeHealth in the node: counts, gauges, rejects by
cause, problems), so the core is tested directly with a recording stand-in.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from touchsdf_common.worker import QueueWorker

from touchsdf_recon.latent_fit import FitCancelledError
from touchsdf_recon.meshing import MeshResult
from touchsdf_recon.reconstructor import Fit, Reconstructor
from touchsdf_recon.touch_suggestions import TouchSuggestion


class Events(Protocol):
    """Where the session reports what happened (touchsdf_msgs_py.node_health.NodeHealth)."""

    def count(self, key: str, n: int = 1) -> None: ...
    def gauge(self, key: str, value: float) -> None: ...
    def reject(self, cause: str, detail: str) -> None: ...
    def problem(self, cause: str, detail: str, n: int = 1) -> None: ...


@dataclass(frozen=True)
class ObjectAnnouncement:
    """What an ObjectInfo says, checked: the object and its placement (normalised -> world)."""

    object_id: str
    pose: np.ndarray  # 4x4 normalised object frame -> world
    scale: float  # metres per normalised unit
    stamp_ns: int  # header stamp: a new announcement of the same object is a new session
    mesh_uri: str = ""


@dataclass(frozen=True)
class IncomingPatch:
    """One touch's local surface in the world frame (metres), as it arrived."""

    object_id: str
    touch_id: int
    points: np.ndarray  # (N, 3)
    normals: np.ndarray  # (N, 3)
    sdf: np.ndarray | None = None  # (N,) target SDF of each point; None: all on the surface
    sensor_pose: np.ndarray | None = None  # (4, 4) the sensor frame at the touch (free space)


@dataclass(frozen=True)
class ObjectChange:
    """What an announcement did: ``new`` session (``recovered`` touches from the store),
    ``repeated`` (same placement again: touches kept) or ``new_ground_truth`` (repeated, with
    another ground-truth mesh)."""

    kind: str
    recovered: int = 0


@dataclass(frozen=True)
class Update:
    """One fit and its mesh (normalised frame), for the adapter to publish."""

    fit: Fit
    mesh: MeshResult
    absorbed: int  # patches that came in with this fit (> 1: a coalesced burst)


class ReconSession:
    """The reconstructor of one graph and everything around it (module docstring)."""

    def __init__(self, recon: Reconstructor, events: Events, store=None,
                 on_update: Callable[[Update], None] | None = None,
                 suggestions: Callable[[], int] = lambda: 0) -> None:
        """``store``: a session_store.SessionStore or None; ``on_update`` runs in the worker
        after each fit with the lock held; ``suggestions()``: how many next touches to rank
        after each fit (0: none)."""
        self.recon, self.events, self.store = recon, events, store
        self.on_update = on_update or (lambda update: None)
        self.suggestions = suggestions
        self.lock = threading.Lock()  # the reconstructor: the worker and the services
        self.object: ObjectAnnouncement | None = None
        self.ground_truth: tuple[np.ndarray, np.ndarray] | None = None
        self.suggestion: TouchSuggestion | None = None  # the ranked touches of the last fit
        self._incoming: deque[IncomingPatch] = deque()  # accepted, not yet in the reconstructor
        self._refit = False  # a fit is due without new patches (a recovered session)
        self.worker = QueueWorker("fit", ready=self._ready, take=self._take,
                                  process=self._process,
                                  on_error=lambda err: events.reject("fit_error", repr(err)))

    # ------------------------------------------------------------------------------ inputs
    def announce(self, info: ObjectAnnouncement,
                 truth: tuple[np.ndarray, np.ndarray] | None) -> ObjectChange:
        """Start (or resume from the store) the session of ``info``; the same placement again
        keeps the touches."""
        with self.lock:
            current = self.object
            if (current is not None and current.object_id == info.object_id
                    and self.recon.scale == info.scale and np.allclose(self.recon.pose, info.pose)):
                self.events.count("objects_repeated")
                if info.mesh_uri != current.mesh_uri:
                    self.object, self.ground_truth = info, truth
                    return ObjectChange("new_ground_truth")
                return ObjectChange("repeated")
            self.object, self.ground_truth = info, truth
            self.recon.set_object(info.pose, info.scale)
            self.suggestion = None
            recovered = self._open_store(info)
        self.events.count("objects")
        # wake the worker: patches queued before the object can be fitted now, and recovered
        # touches are fitted without waiting for a new one
        self.worker.submit(lambda: self._due_refit(recovered > 0))
        return ObjectChange("new", recovered)

    def _due_refit(self, due: bool) -> None:  # holds the worker's condition
        self._refit = self._refit or due

    def queue_patch(self, patch: IncomingPatch) -> None:
        """Queue a patch for the next fit (the worker absorbs it)."""
        self.worker.submit(lambda: self._incoming.append(patch))

    def queued(self) -> int:
        with self.worker.condition:
            return len(self._incoming)

    def reset(self) -> tuple[int, int, int | None]:
        """Forget every touch, stored and queued: (stored, queued, in the session store or
        None without one)."""
        with self.lock:
            dropped = len(self.recon.patches)
            self.recon.reset()
            self.suggestion = None
            on_disk = self.store.clear() if self.store is not None else None
            if self.store is not None and self.object is not None:
                self._open_store(self.object)  # new and empty: later touches persist
        with self.worker.condition:
            queued = len(self._incoming)
            self._incoming.clear()
        return dropped, queued, on_disk

    def _open_store(self, info: ObjectAnnouncement) -> int:
        """Resume the stored session of this very announcement, else start a new one (holds
        the lock); returns the touches recovered."""
        if self.store is None:
            return 0
        from touchsdf_recon.session_store import SessionKey

        try:
            patches, problems = self.store.open(
                SessionKey.of(info.object_id, info.pose, info.scale, info.stamp_ns))
        except OSError as err:
            self.events.problem("session_store_error", f"{self.store.directory}: {err}")
            self.store = None
            return 0
        for problem in problems:
            self.events.problem("session_store_unreadable_patch", problem)
        for patch in patches:
            self.recon.restore_patch(patch)
        self.events.count("touches_recovered", len(patches))
        return len(patches)

    # ------------------------------------------------------------------------------ work
    def absorb(self) -> int:
        """Move the queued patches of the current object into the reconstructor (each one
        accepted or rejected by cause); returns how many were accepted."""
        with self.lock:
            return self._absorb()

    def _absorb(self) -> int:  # holds the lock
        with self.worker.condition:
            waiting, self._incoming = list(self._incoming), deque()
        added, keep_waiting = 0, []
        for patch in waiting:
            if self.object is None:
                keep_waiting.append(patch)  # the ObjectInfo (transient local) is on its way
                continue
            if patch.object_id != self.object.object_id:
                self.events.reject("unknown_object", f"patch for '{patch.object_id}', the "
                                   f"session is '{self.object.object_id}'")
                continue
            if patch.touch_id in self.recon.patches:
                self.events.reject("duplicate_touch_id", f"touch {patch.touch_id} again")
                continue
            try:
                self.recon.add_patch(patch.touch_id, patch.points, patch.normals, patch.sdf,
                                     patch.sensor_pose)
            except ValueError as err:
                self.events.reject("implausible_points", str(err))
                continue
            except Exception as err:  # noqa: BLE001 - an unforeseen input must not end the worker
                self.events.reject("absorb_error", repr(err))
                continue
            added += 1
            if self.store is not None:
                try:
                    self.store.append(self.recon.patches[patch.touch_id])
                except OSError as err:  # keep the touch in memory; say the store fell behind
                    self.events.problem("session_store_error", f"{self.store.directory}: {err}")
        if keep_waiting:
            with self.worker.condition:
                self._incoming.extendleft(reversed(keep_waiting))
        return added

    def update(self, refit: bool = False) -> Update | None:
        """Absorb what is queued and, if anything came in (or ``refit``), fit, mesh and rank the
        next touches; None when there was nothing to fit. Holds the lock.

        The fit's first start (warm from the last fit) is published at once; the restarts that
        are due (cold restarts, training codes: Reconstructor.fit_first / fit_pending) run next
        and are published too when one of them wins, so a slow restart does not hold back the
        live mesh. Returns the last update published. Events: ``fits`` once per update,
        ``restarts_won`` per second publication (so fits + restarts_won meshes went out), the
        gauge ``fitting`` 1 from the absorb to the last publication (0 = every absorbed touch
        is in a published fit)."""
        with self.lock:
            self.events.gauge("fitting", 1)
            try:
                return self._update(refit)
            finally:
                self.events.gauge("fitting", 0)

    def _update(self, refit: bool) -> Update | None:  # holds the lock
        added = self._absorb()
        if not added and not (refit and self.recon.patches):
            return None
        if added > 1:
            self.events.count("coalesced", added - 1)
        self.events.count("fits")
        update = self._publish(self.recon.fit_first(), added)
        if self.recon.restarts_pending():
            started = time.perf_counter()
            restart = self.recon.fit_pending()
            self.events.count("restarts")
            self.events.gauge("restart_time_s", time.perf_counter() - started)
            if restart is not None:
                self.events.count("restarts_won")
                update = self._publish(restart, 0)
        return update

    def _publish(self, fit, added: int) -> Update:  # holds the lock
        """Mesh a fit, hand it to on_update and rank the next touches from it."""
        mesh = self.recon.mesh()
        update = Update(fit, mesh, added)
        self.events.gauge("fit_time_s", fit.result.time_s)
        self.events.gauge("meshing_time_s", mesh.time_s)
        self.on_update(update)
        count = self.suggestions()
        if count:  # the last suggestion serves until this one is ready
            try:
                self.suggestion = self.recon.suggest_touches(count)
                self.events.gauge("decision_time_s", self.suggestion.time_s)
            except Exception as err:  # noqa: BLE001 - the mesh is out; say why no suggestion
                self.suggestion = None
                self.events.reject("suggest_error", repr(err))
        return update

    def _ready(self) -> bool:  # holds the worker's condition
        return self.object is not None and (bool(self._incoming) or self._refit)

    def _take(self) -> bool:  # holds the worker's condition
        refit, self._refit = self._refit, False
        return refit

    def _process(self, refit: bool) -> None:
        try:
            self.update(refit)
        except FitCancelledError:
            pass  # stop() asked for it: the absorbed touches are in the reconstructor and store

    def stop(self, timeout_s: float = 30.0) -> bool:
        """End the worker: the running fit stops at its next iteration (Reconstructor.
        request_stop) instead of running to its end; True when the worker ended in time."""
        self.recon.request_stop()
        return self.worker.stop(timeout_s=timeout_s)
