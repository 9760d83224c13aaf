"""Coalescing worker: UI events post work, one thread runs only the latest.

A transform gizmo fires many pose updates per second; solving each would
queue seconds of work behind the mouse.  :class:`LatestOnly` keeps at most
one pending job: a new :meth:`~LatestOnly.submit` replaces the pending one
(it is *dropped*, not queued), and a single worker thread runs whatever is
pending when it becomes free.  A job carries a ``key``: a keyed job replaces
only a pending job with the same key queued after the last barrier, so a
scrub does not drop a drag's latest pose.  Jobs without a key (a drag's
release, a propagate, creating a handle) are barriers: never dropped, run in
order.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Any

__all__ = ["LatestOnly"]

log = logging.getLogger(__name__)


class LatestOnly:
    """Run ``fn(payload)`` on a worker thread, coalescing bursts to the latest payload.

    Parameters
    ----------
    fn : callable
        ``fn(payload)``; exceptions are passed to ``on_error`` and do not stop the worker.
    on_error : callable, optional
        ``on_error(exc)``; default logs.
    name : str
        Thread name.

    Attributes
    ----------
    submitted, run, dropped : int
        Counters: every submit, every job run, every job replaced before it ran.
    """

    def __init__(self, fn: Callable[[Any], Any], on_error: Callable[[BaseException], Any] | None = None,
                 name: str = "meshseq-studio-worker"):
        self._fn = fn
        self._on_error = on_error or (lambda e: log.exception("studio job failed", exc_info=e))
        self._cv = threading.Condition()
        self._queue: deque = deque()  # (payload, key); key None = barrier
        self._busy = False
        self._closed = False
        self.submitted = 0
        self.run = 0
        self.dropped = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def submit(self, payload: Any, key: Any = None) -> None:
        """Post a job.

        Parameters
        ----------
        payload : object
            Passed to ``fn``.
        key : hashable, optional
            ``None`` makes a barrier: it always runs, in order.  Otherwise the job
            replaces a pending job with the same key queued after the last barrier.
        """
        with self._cv:
            if self._closed:
                return
            self.submitted += 1
            if key is not None:
                for i in range(len(self._queue) - 1, -1, -1):
                    k = self._queue[i][1]
                    if k is None:
                        break
                    if k == key:
                        del self._queue[i]
                        self.dropped += 1
                        break
            self._queue.append((payload, key))
            self._cv.notify_all()

    def pending(self) -> int:
        """Number of jobs waiting (at most one per key after the last barrier)."""
        with self._cv:
            return len(self._queue)

    def idle(self) -> bool:
        with self._cv:
            return not self._queue and not self._busy

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until nothing is pending or running; returns False on timeout."""
        with self._cv:
            return self._cv.wait_for(lambda: not self._queue and not self._busy, timeout)

    def take(self, pred: Callable[[Any], bool] | None = None) -> list:
        """Remove and return the pending payloads for which ``pred`` is true (all without it)."""
        with self._cv:
            keep, out = deque(), []
            for payload, key in self._queue:
                (out.append(payload) if pred is None or pred(payload) else keep.append((payload, key)))
            self._queue = keep
            self._cv.notify_all()
            return out

    def close(self, timeout: float | None = 5.0) -> None:
        """Stop after the running job; pending jobs are discarded."""
        with self._cv:
            self._closed = True
            self._queue.clear()
            self._cv.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _loop(self) -> None:
        while True:
            with self._cv:
                self._cv.wait_for(lambda: self._queue or self._closed)
                if self._closed:
                    self._cv.notify_all()
                    return
                payload, _ = self._queue.popleft()
                self._busy = True
            try:
                self._fn(payload)
            except Exception as e:  # noqa: BLE001 -- a failed job must not kill the worker; on_error reports it
                try:
                    self._on_error(e)
                except Exception:  # the error reporter itself failed: log and go on
                    log.exception("studio error handler failed")
            finally:
                with self._cv:
                    self._busy = False
                    self.run += 1
                    self._cv.notify_all()
