"""Propagate's progress on the status line and the bar, written by one thread.

The library reports its stages and steps (:func:`meshseq.spacetime.editor.staged_progress`:
keyframes, handle paths, rotations, rotation paths, frames, refinement, fold check, fold repair, report) on the
worker that runs the propagation; between two reports the page should still see that it is not
frozen (a stage's seconds).  Two threads writing the status line — the worker at each step and a
clock between them — could write out of order (a stale "solving keyframes" over "frames 32 of
173").  Here the worker only *records* what the library said (:meth:`ProgressLine.note`) and
one thread, the :class:`ProgressLine`'s own, writes every text and bar value, in order: the
latest state at each write.  :meth:`note` returns once that step has been written, so the
status the worker reads after a step is that step's.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Callable

__all__ = ["STAGES", "ProgressLine", "stage_text"]

log = logging.getLogger(__name__)

#: the library's stages in order, with the share of the bar each one fills (start, end, percent)
STAGES = {
    "starting": (0.0, 2.0),
    "keyframes": (2.0, 20.0),
    "handle paths": (20.0, 23.0),
    "rotations": (23.0, 24.0),
    "rotation paths": (24.0, 25.0),
    "frames": (25.0, 75.0),
    "refinement": (75.0, 85.0),
    "fold check": (85.0, 88.0),
    "fold repair": (88.0, 96.0),
    "report": (96.0, 100.0),
}

#: a stage that has run this long without a new step shows its seconds (the page sees it is alive)
SHOW_SECONDS_AFTER = 1.0


def stage_text(stage: str, part: tuple[int, int | None] | None, frames: tuple[int, int], n_keyframes: int) -> str:
    """The status text of a step: ``propagate: frames 32 of 173``, ``propagate: fold repair 2 of 5 sites`` …"""
    done, total = frames
    if stage == "starting":
        return "propagate: starting"
    if stage == "keyframes":
        if part is not None and part[1]:  # the solve's steps: starts, ALS iterations, fold repair
            return f"propagate: solving {n_keyframes} keyframe(s), step {part[0]} of {part[1]}"
        return f"propagate: solving {n_keyframes} keyframe(s)"
    if stage == "frames":
        return f"propagate: frames {done} of {total}"
    unit = {"refinement": "frames", "fold check": "frames", "fold repair": "sites", "rotation paths": "frames",
            "handle paths": "steps"}.get(stage)
    if unit is not None and part is not None and part[1]:
        return f"propagate: {stage} {part[0]} of {part[1]} {unit}"
    return f"propagate: {stage}"


def bar_value(stage: str, part, frames: tuple[int, int], elapsed: float) -> float:
    """Where the bar stands: the stage's share, filled by its own count (frames, parts), creeping
    towards the next count with the seconds since the last step (``elapsed``), never past it."""
    lo, hi = STAGES.get(stage, (0.0, 100.0))
    creep = 1.0 - 2.0 ** (-elapsed / 3.0)  # half way after 3 s, never whole
    if stage == "frames":
        f = frames[0] / max(frames[1], 1)
    elif part is not None and part[1]:
        f = (min(part[0], part[1]) + (0.9 * creep if part[0] < part[1] else 0.0)) / part[1]
    else:
        f = creep
    return lo + (hi - lo) * min(max(f, 0.0), 1.0)


class ProgressLine:
    """Propagate's status text and bar, written by this object's thread only.

    Parameters
    ----------
    write : callable
        ``write(text, value)``: put the text on the status lines and the value on the bars (every
        tab's) and send them; called on this object's thread only.
    n_keyframes : int
    period : float
        Seconds between two writes while nothing new is reported (the stage's seconds).
    check : callable, optional
        Called on the worker at every step (raise there to stop the propagation).
    """

    def __init__(self, write: Callable[[str, float], None], n_keyframes: int, period: float = 0.25,
                 check: Callable[[], None] | None = None, clock: Callable[[], float] = time.perf_counter):
        self._write = write
        self._check = check
        self._clock = clock
        self.period = float(period)
        self.n_keyframes = int(n_keyframes)
        self._cond = threading.Condition()
        self._stage, self._part = "starting", None
        self._frames = [0, 0]
        self._since = self._step_at = clock()
        self._bar = 0.0  # the bar never goes back (a stage's creep may pass its first counted step)
        self._seq = 0  # steps noted
        self._written = -1  # the last step written
        self._closed = False
        self.texts: list[str] = []  # every text written, in order (for tests and the benchmark)
        self._thread = threading.Thread(target=self._run, name="meshseq-studio-progress", daemon=True)

    def start(self) -> ProgressLine:
        self._thread.start()
        self.wait_written(self._seq)
        return self

    # -- the worker side ---------------------------------------------------------
    def __call__(self, n_done_now: int = 0, total: int | None = None, stage: str | None = None, part=None) -> None:
        """The library's progress callback (``meshseq.spacetime``'s protocol, with stages)."""
        if self._check is not None:
            self._check()
        with self._cond:
            stage = stage or "frames"
            if stage == "frames":
                if total is not None:
                    self._frames = [0, max(int(total), 0)]
                self._frames[0] += int(n_done_now)
            self._step_at = self._clock()
            if stage != self._stage:
                self._since = self._step_at
            self._stage, self._part = stage, part
            self._seq += 1
            seq = self._seq
            self._cond.notify_all()
        self.wait_written(seq)

    def wait_written(self, seq: int, timeout: float = 2.0) -> bool:
        """Wait until step ``seq`` is written (bounded: a slow page never holds the solve long)."""
        t_end = time.monotonic() + timeout
        with self._cond:
            while self._written < seq and not self._closed and self._thread.is_alive():
                left = t_end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return self._written >= seq

    def close(self, timeout: float = 5.0) -> None:
        """No more writes after this returns (the worker writes the final text itself)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)

    # -- the writer ------------------------------------------------------------
    def text(self) -> tuple[str, float, int]:
        """The text and bar value for the state now, and the step they show (under the lock).

        A step that has lasted :data:`SHOW_SECONDS_AFTER` or more shows the stage's seconds."""
        now = self._clock()
        text = stage_text(self._stage, self._part, tuple(self._frames), self.n_keyframes)
        if now - self._step_at >= SHOW_SECONDS_AFTER:
            text += f" — {now - self._since:.0f} s"
        self._bar = max(self._bar, bar_value(self._stage, self._part, tuple(self._frames), now - self._step_at))
        return text, self._bar, self._seq

    def _run(self) -> None:
        last = None
        while True:
            with self._cond:
                if self._closed:
                    return
                if self._written >= self._seq:
                    self._cond.wait(self.period)
                if self._closed:
                    return
                text, value, seq = self.text()
            if (text, round(value, 1)) != last:
                last = (text, round(value, 1))
                self.texts.append(text)
                try:
                    self._write(text, value)
                except Exception:  # noqa: BLE001 -- a tab that left mid-write; the next write goes on
                    log.debug("progress write failed", exc_info=True)
            with self._cond:
                self._written = max(self._written, seq)
                self._cond.notify_all()
