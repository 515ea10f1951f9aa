"""touchsdf_common.worker.QueueWorker: the worker scaffold of perception_node and recon_node."""

from __future__ import annotations

import threading
from collections import deque

from touchsdf_common.worker import QueueWorker


def test_items_queued_under_the_condition_are_processed_in_batches_in_order() -> None:
    queue: deque[int] = deque()
    seen: list[list[int]] = []
    done = threading.Event()
    release = threading.Event()

    def process(batch: list[int]) -> None:
        release.wait(10)  # hold the first batch so the rest pile up into one
        seen.append(batch)
        if sum(len(b) for b in seen) == 5:
            done.set()

    worker = QueueWorker("test", ready=lambda: bool(queue),
                         take=lambda: [queue.popleft() for _ in range(len(queue))],
                         process=process, on_error=lambda err: None)
    worker.start()
    try:
        worker.submit(lambda: queue.append(0))
        for i in range(1, 5):
            worker.submit(lambda i=i: queue.append(i))
        release.set()
        assert done.wait(10), f"processed only {seen}"
    finally:
        assert worker.stop(5)
    assert [i for batch in seen for i in batch] == [0, 1, 2, 3, 4]
    assert len(seen) <= 2, f"the backlog must come as one batch, got {seen}"


def test_an_error_is_reported_and_the_worker_goes_on() -> None:
    queue: deque[int] = deque()
    errors: list[Exception] = []
    ok = threading.Event()

    def process(item: int) -> None:
        if item == 0:
            raise ValueError("bad item")
        ok.set()

    worker = QueueWorker("test", ready=lambda: bool(queue), take=queue.popleft,
                         process=process, on_error=errors.append)
    worker.start()
    try:
        worker.submit(lambda: queue.append(0))
        worker.submit(lambda: queue.append(1))
        assert ok.wait(10), "the worker stopped after an error"
    finally:
        assert worker.stop(5)
    assert [str(e) for e in errors] == ["bad item"]


def test_stop_ends_an_idle_worker_and_nothing_runs_after_it() -> None:
    ran: list[int] = []
    worker = QueueWorker("test", ready=lambda: True, take=lambda: 1,
                         process=lambda item: ran.append(item), on_error=lambda err: None)
    assert worker.stop(1), "stopping a worker that never started must not hang"
    idle = QueueWorker("idle", ready=lambda: False, take=lambda: 0, process=ran.append,
                       on_error=lambda err: None)
    idle.start()
    assert idle.is_alive()
    assert idle.stop(5) and not idle.is_alive()
    assert ran == []
