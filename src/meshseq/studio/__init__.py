"""``meshseq studio``: a browser editor for deforming mesh sequences, on viser.

The pieces, each testable on its own:

- :mod:`.state` — handles, selection, keyframes, frame, view and playback (plain Python);
- :mod:`.regions` — picking a vertex under a click and growing a handle region;
- :mod:`.throttle` — the coalescing worker that keeps drags from flooding the solver;
- :mod:`.session` — the one place that calls the library (solve, propagate, spec, export);
- :mod:`.app` — the viser scene and panel (:class:`Studio`).
"""

from .session import EditSession
from .state import Handle, HandleEdit, StudioState

__all__ = ["EditSession", "Handle", "HandleEdit", "Studio", "StudioState"]


def __getattr__(name):
    if name == "Studio":  # viser is imported only when the app is used
        from .app import Studio

        return Studio
    raise AttributeError(name)
