"""``meshseq pick`` and ``meshseq groups``: find handles for an edit spec without Python.

``pick SEQ --near X,Y,Z --radius R`` lists the vertices inside a sphere (the ``sphere`` selector of
an edit spec, computed the same way: distance ``<= R`` at ``--frame``), with their count, centroid
and bounding box, and prints the ``[handles]`` lines to paste.  ``groups SEQ`` does the same for
the named vertex groups a sequence carries.  Coordinates are world coordinates of the chosen frame
(``meshseq info`` gives the bounding box).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from ..core._fileutil import dumps_json, write_json
from ..core.errors import UsageError
from ..core.sequence import point_stats
from ..io import files_read
from .common import ForceOption, done, load_input, output_path, seq_path

__all__ = ["register", "parse_point", "pick_report", "groups_report"]

#: a handle of at most this many vertices is also offered as an explicit ``vertices = [...]`` list
MAX_LISTED = 32


def parse_point(text: str, option: str = "--near") -> list[float]:
    """``"x,y,z"`` as three finite floats.

    >>> parse_point("0.5, -1, 2e-1")
    [0.5, -1.0, 0.2]
    """
    parts = [p for p in text.replace(" ", "").split(",")]
    try:
        xyz = [float(p) for p in parts]
    except ValueError:
        xyz = []
    if len(xyz) != 3 or not all(math.isfinite(x) for x in xyz):
        raise UsageError(f"{option}: expected three finite numbers X,Y,Z (e.g. 0.1,0.5,-0.2), got {text!r}")
    return xyz


def _frame(seq, frame: int) -> int:
    if not 0 <= frame < seq.n_frames:
        raise UsageError(f"--frame: expected a frame in 0..{seq.n_frames - 1}, got {frame}")
    return frame


def _num(x: float) -> str:
    return repr(float(x))  # shortest text that reads back as the same float: the snippet selects the same set


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def pick_report(seq, near, radius: Optional[float], frame: int = 0, name: str = "handle") -> dict:
    """The vertices of ``seq`` within ``radius`` of ``near`` at ``frame`` (or the nearest one without a radius).

    Returns
    -------
    dict
        ``frame``, ``near``, ``radius``, ``ids`` (sorted), ``nearest`` (``{vertex, distance}``),
        ``vertices``, ``centroid``, ``bbox`` and ``snippet`` (TOML lines for ``[handles]``).

    Raises
    ------
    UsageError
        No vertex inside the sphere (the message gives the nearest distance).
    """
    V = seq.frame(_frame(seq, frame))
    p = np.asarray(near, dtype=np.float64)
    d = np.linalg.norm(V - p, axis=1)
    k = int(np.argmin(d))
    if radius is None:
        ids = np.array([k], np.int64)
    else:
        ids = np.flatnonzero(d <= radius)
        if ids.size == 0:
            raise UsageError(f"--radius: no vertex within {radius:g} of {list(near)} at frame {frame}; the nearest, "
                             f"vertex {k}, is {d[k]:.6g} away at {_vec(V[k])}")
    out = {"frame": frame, "near": [float(x) for x in p], "radius": radius,
           "nearest": {"vertex": k, "distance": float(d[k]), "position": [float(x) for x in V[k]]},
           "ids": [int(i) for i in ids], **point_stats(V[ids])}
    lines = []
    if radius is not None:
        lines.append(f"{name} = {{ sphere = {{ frame = {frame}, center = {_vec(p)}, radius = {_num(radius)} }} }}")
    if ids.size <= MAX_LISTED:
        lines.append(("# or " if lines else "") + f"{name} = {{ vertices = {[int(i) for i in ids]} }}")
    out["snippet"] = lines
    return out


def groups_report(seq, frame: int = 0) -> dict:
    """Every named group of ``seq`` at ``frame``: count, centroid, bbox, radius, and the spec lines."""
    groups = seq.group_summary(_frame(seq, frame))
    return {"frame": frame, "groups": groups,
            "snippet": [f"{n} = {{ group = {_toml_string(n)} }}" for n in groups]}


def _toml_string(s: str) -> str:
    import json

    return json.dumps(s)


def _print_stats(title: str, st: dict, radius: Optional[float] = None) -> None:
    lo, hi = st["bbox"]["min"], st["bbox"]["max"]
    print(title)
    print(f"  vertices  {st['vertices']}")
    print(f"  centroid  {_fmt(st['centroid'])}")
    print(f"  bbox      {_fmt(lo)} .. {_fmt(hi)}")
    if radius is not None:
        print(f"  radius    {radius:.6g}  (largest distance from the centroid)")


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in v) + ")"


def _load(input: Path, faces: Optional[Path], output: Optional[Path], force: bool):
    """The sequence, and the checked ``-o`` target (None without one), checked before the sequence is read."""
    faces_s = None if faces is None else str(faces)
    target = None if output is None else output_path(output, force, inputs=files_read(input, faces_s))
    return load_input(input, faces_s), target


def _emit(rep: dict, target: Optional[Path], as_json: bool) -> bool:
    """JSON to ``-o`` or stdout (returns True), else the caller prints text."""
    if target is not None:
        write_json(rep, target)
        done(str(target))
        return True
    if as_json:
        print(dumps_json(rep))
        return True
    return False


def pick_command(
    input: Path = typer.Argument(..., metavar="SEQ", parser=seq_path, help="Sequence or mesh (any format meshseq reads)."),
    near: str = typer.Option(..., "--near", metavar="X,Y,Z", help="A point, in world coordinates of --frame."),
    radius: Optional[float] = typer.Option(None, "--radius", "-r",
                                           help="Sphere radius; without it, the nearest vertex alone."),
    frame: int = typer.Option(0, "--frame", help="Frame whose positions are searched (the sphere's frame)."),
    name: str = typer.Option("handle", "--name", help="Handle name used in the printed spec lines."),
    faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh giving the faces of a .pc2/.mdd cache."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON (ids included) instead of text."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Write the JSON to this file."),
    force: bool = ForceOption,
):
    """Vertices near a point: count, centroid, bounding box and the [handles] line of an edit spec."""
    p = parse_point(near)
    if radius is not None and not (math.isfinite(radius) and radius > 0):
        raise UsageError(f"--radius: expected a positive number, got {radius:g}")
    if not name.replace("_", "").replace("-", "").isalnum():
        raise UsageError(f"--name: expected a handle name of letters, digits, _ or -, got {name!r}")
    seq, target = _load(input, faces, output, force)
    rep = pick_report(seq, p, radius, frame, name)
    if _emit(rep, target, as_json):
        return
    where = f"within {radius:g} of {_fmt(p)}" if radius is not None else f"nearest to {_fmt(p)}"
    count = f"{rep['vertices']} vertex" if rep["vertices"] == 1 else f"{rep['vertices']} vertices"
    _print_stats(f"{count} {where} at frame {frame}", rep)
    nb = rep["nearest"]
    print(f"  nearest   vertex {nb['vertex']} at {_fmt(nb['position'])}, {nb['distance']:.6g} away")
    print(f"  mesh      bbox {_fmt(seq.bbox[0])} .. {_fmt(seq.bbox[1])}, diagonal {seq.diagonal:.6g}")
    print("\n# paste into the [handles] table of an edit spec (docs/edit-spec.md):")
    print("[handles]")
    for line in rep["snippet"]:
        print(line)


def groups_command(
    input: Path = typer.Argument(..., metavar="SEQ", parser=seq_path, help="Sequence (any format meshseq reads)."),
    frame: int = typer.Option(0, "--frame", help="Frame of the centroids and boxes."),
    faces: Optional[Path] = typer.Option(None, "--faces", help="Mesh giving the faces of a .pc2/.mdd cache."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="Write the JSON to this file."),
    force: bool = ForceOption,
):
    """The named vertex groups of a sequence: counts, centroids, boxes and the [handles] lines."""
    seq, target = _load(input, faces, output, force)
    rep = groups_report(seq, frame)
    if _emit(rep, target, as_json):
        return
    if not rep["groups"]:
        print(f"{input}: no named vertex groups (NPZ files and the built-in sequences carry them); "
              f"find handles with: meshseq pick {input} --near X,Y,Z --radius R", file=sys.stderr)
        print(f"  mesh      bbox {_fmt(seq.bbox[0])} .. {_fmt(seq.bbox[1])}, diagonal {seq.diagonal:.6g}")
        return
    for n, st in rep["groups"].items():
        _print_stats(f"{n}  (frame {frame})", st, st["radius"])
    print("\n# paste into the [handles] table of an edit spec (docs/edit-spec.md):")
    print("[handles]")
    for line in rep["snippet"]:
        print(line)


def register(app) -> None:
    """Add ``pick`` and ``groups`` to the typer app."""
    app.command("pick", help="Vertices near a point (count, centroid, box) and the spec line for a sphere handle.")(
        pick_command)
    app.command("groups", help="The named vertex groups: counts, centroids, boxes and the spec lines.")(groups_command)
