"""The ``mixing`` section's runner: source handles selected, then :func:`.transfer.mix`."""

from __future__ import annotations

from types import SimpleNamespace

from ...core.errors import SpecError
from ...spacetime.handles import select_handle
from .._refs import load_sequence_ref
from .transfer import mix

__all__ = ["run"]


def _selector(source) -> SimpleNamespace:
    """A source handle (a group name or a validated ``SourceHandle``) as a handle selector."""
    if isinstance(source, str):
        return SimpleNamespace(vertices=None, sphere=None, group=source)
    s = source.sphere
    sphere = None if s is None else SimpleNamespace(frame=s.get("frame", 0), center=s["center"], radius=s["radius"])
    return SimpleNamespace(vertices=source.vertices, sphere=sphere, group=source.group)


def run(seq, spec, handles, options, base_dir=None, progress=None):
    """The registered runner of the ``mixing`` section."""
    m = spec.mixing
    src = load_sequence_ref(m.source, base_dir, key="mixing.source")
    if m.source_frames:
        src = src.frames(m.source_frames)
    src_handles, pairs = {}, []
    for i, p in enumerate(m.pairs):
        if p.target not in handles:
            have = ", ".join(sorted(handles)) or "none defined"
            raise SpecError(f"unknown handle {p.target!r} (expected one of: {have})", key=f"mixing.pairs[{i}].target")
        name = f"source[{i}]"
        try:
            src_handles[name] = select_handle(name, _selector(p.source), src)
        except SpecError as e:
            raise SpecError(str(e).split(": ", 1)[-1], key=f"mixing.pairs[{i}].source") from None
        pairs.append((name, p.target))
    return mix(seq, handles, src, src_handles, pairs, m.align, m.rotations, m.hold, options, progress=progress)
