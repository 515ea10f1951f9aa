"""One worker thread behind a node's callbacks: callbacks queue and notify, the worker does the work.

perception_node (inference batches) and recon_node (latent fits) both keep their subscription
callbacks short: a callback validates a message, changes some queued state under the worker's
condition and notifies. The worker wakes when its ``ready`` test holds, takes what is due under
the condition (``take``) and processes it outside the condition, so callbacks never wait for a
fit or an inference. An exception in ``process`` is reported to ``on_error`` and the worker goes
on: one bad input must not end the node's service.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class QueueWorker(Generic[T]):
    """A daemon thread that runs ``process(take())`` whenever ``ready()`` holds.

    ``ready`` and ``take`` run with ``condition`` held (they read and change the queued state);
    ``process`` runs without it. Callbacks change the queued state inside ``with
    worker.condition:`` and call ``worker.notify()`` there (or use :meth:`submit`).
    """

    def __init__(self, name: str, ready: Callable[[], bool], take: Callable[[], T],
                 process: Callable[[T], None], on_error: Callable[[Exception], None]) -> None:
        self.condition = threading.Condition()
        self._ready, self._take, self._process, self._on_error = ready, take, process, on_error
        self._stop = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def notify(self) -> None:
        """Wake the worker (call with ``condition`` held, after changing the queued state)."""
        self.condition.notify()

    def submit(self, change: Callable[[], None]) -> None:
        """Apply ``change`` to the queued state under the condition and wake the worker."""
        with self.condition:
            change()
            self.condition.notify()

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def stop(self, timeout_s: float = 30.0) -> bool:
        """Ask the worker to end after its current item; True when it ended within the timeout."""
        with self.condition:
            self._stop = True
            self.condition.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout_s)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            with self.condition:
                self.condition.wait_for(lambda: self._stop or self._ready())
                if self._stop:
                    return
                item = self._take()
            try:
                self._process(item)
            except Exception as err:  # noqa: BLE001 - keep serving; the owner counts it
                self._on_error(err)
