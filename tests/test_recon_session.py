"""The recon session core (recon_session.py), driven directly: no node, no DDS.

A real Reconstructor with the shipped model (a short fit recipe, so each fit takes well under a
second) and a real SessionStore on disk; only the node's health reporting is a recording stand-in.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import Counter

import numpy as np
import pytest
from touchsdf_recon.recon_session import (
    IncomingPatch,
    ObjectAnnouncement,
    ReconSession,
    Update,
)
from touchsdf_recon.reconstructor import ReconConfig, Reconstructor
from touchsdf_recon.session_store import SessionStore

SCALE_M = 0.2
CENTRE = np.array([0.4, 0.0, 0.1])


class Recorder:
    """What NodeHealth would publish: counts, gauges, rejections and problems by cause."""

    def __init__(self) -> None:
        self.counts: Counter = Counter()
        self.gauges: dict[str, float] = {}
        self.rejected: Counter = Counter()
        self.problems: Counter = Counter()
        self.details: list[str] = []

    def count(self, key: str, n: int = 1) -> None:
        self.counts[key] += n

    def gauge(self, key: str, value: float) -> None:
        self.gauges[key] = value

    def reject(self, cause: str, detail: str) -> None:
        self.rejected[cause] += 1
        self.details.append(f"{cause}: {detail}")

    def problem(self, cause: str, detail: str, n: int = 1) -> None:
        self.problems[cause] += n
        self.details.append(f"{cause}: {detail}")


@pytest.fixture(scope="module")
def config() -> ReconConfig:
    base = ReconConfig.from_yaml()
    return dataclasses.replace(base, num_threads=1,
                               fit_overrides={"max_iterations": 60, "max_iterations_warm": 20})


def announcement(object_id: str = "mug:1003", stamp_ns: int = 1, uri: str = "",
                 centre: np.ndarray = CENTRE) -> ObjectAnnouncement:
    pose = np.eye(4)
    pose[:3, 3] = centre
    return ObjectAnnouncement(object_id, pose, SCALE_M, stamp_ns, uri)


def sphere_patch(touch_id: int, object_id: str = "mug:1003", radius_m: float = 0.05,
                 offset_m: np.ndarray | None = None) -> IncomingPatch:
    """Points of a sphere cap around the object centre (world metres), one cap per touch id."""
    rng = np.random.default_rng(touch_id)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    directions = axis + 0.2 * rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    centre = CENTRE if offset_m is None else CENTRE + offset_m
    return IncomingPatch(object_id, touch_id, centre + radius_m * directions, directions)


def session_of(config: ReconConfig, store=None, on_update=None) -> tuple[ReconSession, Recorder]:
    events = Recorder()
    return ReconSession(Reconstructor(config), events, store, on_update=on_update), events


def test_patches_wait_for_the_object_then_a_burst_is_one_fit(config) -> None:
    updates: list[Update] = []
    session, events = session_of(config, on_update=updates.append)
    for touch_id in range(3):
        session.queue_patch(sphere_patch(touch_id))
    assert session.absorb() == 0 and session.queued() == 3, \
        "patches that arrive before the ObjectInfo must wait for it, not be dropped"
    assert session.update() is None, "nothing is fitted before there is an object"
    change = session.announce(announcement(), None)
    assert (change.kind, change.recovered) == ("new", 0)
    update = session.update()
    assert update is not None and update.absorbed == 3 and update.fit.num_touches == 3
    won = events.counts.get("restarts_won", 0)
    assert updates[-1] is update and len(updates) == 1 + won, \
        "on_update runs once per fit, and once more when a restart of it wins, the last returned"
    assert events.counts["coalesced"] == 2 and events.counts["fits"] == 1
    assert events.counts["restarts"] == 1, "the first fit's training-code starts run as a restart"
    assert events.gauges["fitting"] == 0, "the worker says it is idle after the update"
    assert not update.mesh.empty and session.queued() == 0
    assert session.update() is None, "no new patch and no refit due: no fit"


def test_each_bad_patch_is_rejected_by_cause_and_the_rest_are_kept(config) -> None:
    session, events = session_of(config)
    session.announce(announcement(), None)
    session.queue_patch(sphere_patch(0))
    session.queue_patch(sphere_patch(0))  # the same touch id again
    session.queue_patch(sphere_patch(1, object_id="bowl:1"))  # another object's touch
    session.queue_patch(sphere_patch(2, offset_m=np.array([1.0, 0.0, 0.0])))  # 1 m away
    session.queue_patch(sphere_patch(3))
    assert session.absorb() == 2
    assert sorted(session.recon.patches) == [0, 3]
    assert events.rejected == Counter({"duplicate_touch_id": 1, "unknown_object": 1,
                                       "implausible_points": 1}), events.details


def test_the_same_placement_again_keeps_the_touches_and_a_new_one_starts_afresh(config) -> None:
    session, events = session_of(config)
    session.announce(announcement(), None)
    session.queue_patch(sphere_patch(0))
    session.update()
    assert session.announce(announcement(stamp_ns=2), None).kind == "repeated"
    assert list(session.recon.patches) == [0], "a repeated placement must keep the touches"
    truth = (np.zeros((3, 3)), np.array([[0, 1, 2]]))
    assert session.announce(announcement(uri="file:///m.obj"), truth).kind == "new_ground_truth"
    assert session.ground_truth is truth and list(session.recon.patches) == [0]
    moved = announcement(stamp_ns=3, centre=CENTRE + 0.05)
    assert session.announce(moved, None).kind == "new"
    assert not session.recon.patches and session.recon.last_fit is None
    assert session.suggestion is None
    assert events.counts["objects"] == 2 and events.counts["objects_repeated"] == 2


def test_a_restarted_session_recovers_its_touches_from_the_store_and_refits(config,
                                                                              tmp_path) -> None:
    first, _ = session_of(config, SessionStore(tmp_path / "store"))
    first.announce(announcement(stamp_ns=7), None)
    for touch_id in (4, 5):
        first.queue_patch(sphere_patch(touch_id))
    first.update()
    stored = {t: p.points.copy() for t, p in first.recon.patches.items()}

    fitted = threading.Event()
    second, events = session_of(config, SessionStore(tmp_path / "store"),
                                on_update=lambda update: fitted.set())
    second.worker.start()
    try:
        change = second.announce(announcement(stamp_ns=7), None)
        assert (change.kind, change.recovered) == ("new", 2)
        assert fitted.wait(60), "a recovered session must be refitted without a new touch"
    finally:
        assert second.worker.stop(30), "the fit worker did not end"
    assert {t: p.points for t, p in second.recon.patches.items()}.keys() == stored.keys()
    for touch_id, points in stored.items():
        np.testing.assert_array_equal(second.recon.patches[touch_id].points, points)
    assert events.counts["touches_recovered"] == 2

    third, _ = session_of(config, SessionStore(tmp_path / "store"))
    assert third.announce(announcement(stamp_ns=8), None).recovered == 0, \
        "another announcement (a new run) must not inherit the stored touches"


def test_reset_forgets_stored_queued_and_persisted_touches(config, tmp_path) -> None:
    session, _ = session_of(config, SessionStore(tmp_path / "store"))
    session.announce(announcement(), None)
    session.queue_patch(sphere_patch(0))
    session.absorb()
    session.queue_patch(sphere_patch(1))
    assert session.reset() == (1, 1, 1)
    assert not session.recon.patches and session.queued() == 0
    again, _ = session_of(config, SessionStore(tmp_path / "store"))
    assert again.announce(announcement(), None).recovered == 0
    plain, _ = session_of(config)
    assert plain.reset() == (0, 0, None)


def test_a_failing_update_is_counted_and_the_worker_keeps_serving(config) -> None:
    calls: list[int] = []
    served = threading.Event()

    def publish(update: Update) -> None:
        calls.append(update.fit.num_touches)
        if len(calls) == 1:
            raise RuntimeError("publisher gone")
        served.set()

    session, events = session_of(config, on_update=publish)
    session.worker.start()
    try:
        session.announce(announcement(), None)
        session.queue_patch(sphere_patch(0))
        deadline = threading.Event()
        for _ in range(600):  # until the first update has failed (at most 60 s)
            if events.rejected["fit_error"]:
                break
            deadline.wait(0.1)
        assert events.rejected["fit_error"] == 1, events.details
        session.queue_patch(sphere_patch(1))
        assert served.wait(60), "after a failed update the worker must still fit new touches"
    finally:
        assert session.worker.stop(30)
    assert calls[:2] == [1, 2] and set(calls[2:]) <= {2}, \
        f"one failed publication, then the fit of 2 touches (and its restart if it won): {calls}"


def test_stop_ends_a_long_fit_at_once_and_keeps_the_touches(config, tmp_path) -> None:
    """A node asked to exit must not wait for a fit that can take a minute: stop() ends the
    running fit at its next iteration, counts no fit error, and the touches stay stored."""
    long_fit = dataclasses.replace(config, fit_overrides={
        "max_iterations": 100000, "max_iterations_warm": 100000, "tol": 0.0})
    fitting = threading.Event()
    session, events = session_of(long_fit, SessionStore(tmp_path / "store"))
    session.events.gauge = lambda key, value: (fitting.set() if key == "fitting" and value
                                                else None)
    session.worker.start()
    session.announce(announcement(), None)
    session.queue_patch(sphere_patch(0))
    session.worker.submit(lambda: None)
    assert fitting.wait(60), "the fit did not start"
    time.sleep(1.0)  # well inside a fit of 100000 iterations
    started = time.monotonic()
    assert session.stop(timeout_s=30), "the worker did not end within 30 s of stop()"
    took = time.monotonic() - started
    assert took < 5.0, f"stop() took {took:.1f} s: the fit did not end at its next iteration"
    assert not events.rejected, f"a cancelled fit is not an error: {events.details}"
    assert session.recon.last_fit is None, "a cancelled fit must not be kept"
    assert session.recon.cold_at == 0, "a cancelled fit leaves the fit state as it found it"
    again, _ = session_of(config, SessionStore(tmp_path / "store"))
    assert again.announce(announcement(), None).recovered == 1, "the touch must stay stored"
