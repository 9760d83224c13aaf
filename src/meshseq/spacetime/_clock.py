"""Wall-clock seconds per step of a propagation (the report's ``timings``)."""

from __future__ import annotations

import time
from contextlib import contextmanager

__all__ = ["Clock"]


class Clock:
    """Wall-clock seconds per step (``with clock("step"):``).  ``with clock.aside("x"):`` inside a step takes
    that part out of the step and books it under step ``x`` when ``x`` is timed, else apart in
    :attr:`asides` (the quality measured while reconstructing belongs to the report)."""

    def __init__(self):
        self._steps: dict[str, float] = {}
        self.asides: dict[str, float] = {}
        self._parts: dict[str, float] = {}

    @contextmanager
    def __call__(self, name: str):
        t0, aside0 = time.perf_counter(), sum(self.asides.values())
        try:
            yield
        finally:
            spent = time.perf_counter() - t0 - (sum(self.asides.values()) - aside0)
            self._steps[name] = self._steps.get(name, 0.0) + spent

    @contextmanager
    def aside(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.asides[name] = self.asides.get(name, 0.0) + time.perf_counter() - t0

    def part(self, name: str, seconds: float) -> None:
        """Book ``seconds`` spent inside a step under ``name`` as well (a part, not taken out of the step)."""
        self._parts[name] = self._parts.get(name, 0.0) + float(seconds)

    @property
    def timings(self) -> dict[str, float]:
        """Seconds per step, with the asides of timed steps booked to them, then the parts."""
        return {**{k: v + self.asides.get(k, 0.0) for k, v in self._steps.items()}, **self._parts}
