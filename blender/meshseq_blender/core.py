"""What the add-on does, as functions over ``bpy`` objects (no UI), usable with ``bpy`` as a module.

Blender's Python never imports meshseq: the sequence is written as meshseq's native ``.npz``
with numpy (``vertices``, ``faces``, ``fps``, ``name``, ``group/<name>``, ``up``, ``start_frame``,
``meters_per_unit``, ``uvs``), the spec as JSON, and ``meshseq edit`` runs in its own venv as a
subprocess.  Positions are in the object's local space (what the Mesh Cache modifier reads back);
the up axis is Blender's ``+Z``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np

__all__ = [
    "MeshseqAddonError",
    "evaluated_frames",
    "mesh_arrays",
    "vertex_groups",
    "export_sequence",
    "keyframe_empties",
    "add_keyframe_empty",
    "build_spec",
    "edit_command",
    "EditJob",
    "import_result",
    "KEY_HANDLE",
    "KEY_FRAME",
    "KEY_OBJECT",
]

#: custom properties of a keyframe empty
KEY_HANDLE, KEY_FRAME, KEY_OBJECT = "meshseq_handle", "meshseq_frame", "meshseq_object"
#: name of the collection holding the keyframe empties
KEY_COLLECTION = "meshseq keyframes"
#: modifier name on the edited copy
CACHE_MODIFIER = "meshseq edit"


class MeshseqAddonError(Exception):
    """A user-facing problem (reported in Blender's status bar / info area)."""


def evaluated_frames(obj, depsgraph_of, frame_start: int, frame_end: int, scene) -> np.ndarray:
    """Local positions of every vertex at scene frames ``frame_start .. frame_end``: ``(T, n, 3)`` float64.

    Whatever Blender evaluates (armature, shape keys, modifiers, Mesh Cache, Alembic) counts, as
    long as it keeps the mesh's vertex count.  ``depsgraph_of()`` returns the current depsgraph.
    """
    n = len(obj.data.vertices)
    if frame_end < frame_start:
        raise MeshseqAddonError(f"frame range {frame_start}..{frame_end}: expected end >= start")
    out = np.empty((frame_end - frame_start + 1, n, 3))
    now = scene.frame_current
    try:
        for k, f in enumerate(range(frame_start, frame_end + 1)):
            scene.frame_set(f)
            ev = obj.evaluated_get(depsgraph_of())
            me = ev.to_mesh()
            try:
                if len(me.vertices) != n:
                    raise MeshseqAddonError(
                        f"{obj.name}: frame {f} evaluates to {len(me.vertices)} vertices, the mesh has {n}; "
                        "disable modifiers that change the topology (subdivision, remesh ...)"
                    )
                co = np.empty(3 * n, np.float32)
                me.vertices.foreach_get("co", co)
                out[k] = co.reshape(n, 3)
            finally:
                ev.to_mesh_clear()
    finally:
        scene.frame_set(now)
    return out


def mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray | None]:
    """Triangles ``(m, 3)`` of the base mesh and the active UV layer per triangle corner ``(m, 3, 2)`` (or None)."""
    mesh.calc_loop_triangles()
    m = len(mesh.loop_triangles)
    if m == 0:
        raise MeshseqAddonError(f"{mesh.name}: the mesh has no faces")
    F = np.empty(3 * m, np.int32)
    mesh.loop_triangles.foreach_get("vertices", F)
    uvs = None
    if mesh.uv_layers.active is not None:
        loops = np.empty(3 * m, np.int32)
        mesh.loop_triangles.foreach_get("loops", loops)
        uv = np.empty(2 * len(mesh.loops), np.float32)
        mesh.uv_layers.active.data.foreach_get("uv", uv)
        uvs = uv.reshape(-1, 2)[loops].reshape(m, 3, 2).astype(np.float64)
    return F.reshape(m, 3).astype(np.int64), uvs


def vertex_groups(obj, names=None) -> dict:
    """``{name: vertex ids}`` of the object's vertex groups (vertices assigned with a weight > 0)."""
    index_of = {g.index: g.name for g in obj.vertex_groups}
    wanted = set(index_of.values()) if names is None else set(names)
    out = {n: [] for n in index_of.values() if n in wanted}
    for v in obj.data.vertices:
        for ge in v.groups:
            name = index_of.get(ge.group)
            if name in out and ge.weight > 0:
                out[name].append(v.index)
    return {n: np.asarray(ids, np.int64) for n, ids in out.items() if ids}


def export_sequence(path, obj, scene, depsgraph_of, frame_start: int, frame_end: int) -> dict:
    """Write the evaluated frames, faces, UVs and vertex groups of ``obj`` as a meshseq ``.npz``.

    Returns the facts the rest needs: ``path``, ``frame_start``, ``n_frames``, ``groups`` (names).
    """
    Vs = evaluated_frames(obj, depsgraph_of, frame_start, frame_end, scene)
    F, uvs = mesh_arrays(obj.data)
    groups = vertex_groups(obj)
    fps = scene.render.fps / scene.render.fps_base
    arrays = {
        "vertices": Vs,
        "faces": F,
        "fps": np.float64(fps),
        "name": np.str_(obj.name),
        "up": np.str_("+Z"),
        "start_frame": np.float64(frame_start),
        "meters_per_unit": np.float64(scene.unit_settings.scale_length or 1.0),
    }
    if uvs is not None:
        arrays["uvs"] = uvs
    for g, ids in groups.items():
        arrays["group/" + g] = ids
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".partial.npz")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)
    return {"path": str(path), "frame_start": frame_start, "n_frames": int(Vs.shape[0]), "groups": sorted(groups)}


# -- keyframes: an empty per (handle, frame) that the user moves ---------------------------------
def keyframe_empties(obj, data) -> list:
    """The keyframe empties of ``obj`` (``data`` is ``bpy.data``), sorted by frame then handle."""
    out = [o for o in data.objects if o.type == "EMPTY" and o.get(KEY_OBJECT) == obj.name]
    return sorted(out, key=lambda o: (int(o[KEY_FRAME]), str(o[KEY_HANDLE])))


def _handle_centroid_world(obj, depsgraph_of, scene, ids, frame: int):
    import mathutils

    V = evaluated_frames(obj, depsgraph_of, frame, frame, scene)[0]
    c = V[ids].mean(axis=0)
    scene.frame_set(frame)
    return obj.matrix_world @ mathutils.Vector(c)


def add_keyframe_empty(obj, handle: str, frame: int, scene, data, depsgraph_of):
    """An empty at the handle's centroid at ``frame`` (world space), tagged with handle and frame; move it to edit."""
    ids = vertex_groups(obj, [handle]).get(handle)
    if ids is None:
        raise MeshseqAddonError(f"{obj.name}: no vertex group {handle!r} with assigned vertices")
    for o in keyframe_empties(obj, data):
        if o[KEY_HANDLE] == handle and int(o[KEY_FRAME]) == frame:
            return o
    now = scene.frame_current
    where = _handle_centroid_world(obj, depsgraph_of, scene, ids, frame)
    scene.frame_set(now)
    coll = data.collections.get(KEY_COLLECTION)
    if coll is None:
        coll = data.collections.new(KEY_COLLECTION)
        scene.collection.children.link(coll)
    e = data.objects.new(f"{obj.name}.{handle}@{frame}", None)
    e.empty_display_type = "SPHERE"
    e.empty_display_size = max(obj.dimensions) * 0.05 if max(obj.dimensions) > 0 else 0.1
    e.location = where
    e[KEY_OBJECT], e[KEY_HANDLE], e[KEY_FRAME] = obj.name, handle, int(frame)
    coll.objects.link(e)
    return e


def build_spec(obj, handles, scene, data, frame_start: int, n_frames: int, solver=None) -> dict:
    """The edit spec: ``handles`` (vertex-group names) and one keyframe per frame that has empties.

    An empty's world position, taken into the object's space at its frame, is the handle centroid's
    ``position`` at that keyframe; handles without an empty there stay as the animation has them.
    """
    if not handles:
        raise MeshseqAddonError("choose at least one vertex group as a handle")
    keys: dict = {}
    now = scene.frame_current
    try:
        for e in keyframe_empties(obj, data):
            h, f = str(e[KEY_HANDLE]), int(e[KEY_FRAME])
            if h not in handles:
                continue
            k = f - frame_start
            if not 0 <= k < n_frames:
                raise MeshseqAddonError(f"{e.name}: frame {f} is outside the exported range {frame_start}..{frame_start + n_frames - 1}")
            scene.frame_set(f)
            local = obj.matrix_world.inverted() @ e.matrix_world.translation
            keys.setdefault(k, {})[h] = {"position": [float(x) for x in local]}
    finally:
        scene.frame_set(now)
    if not keys:
        raise MeshseqAddonError("no keyframe: add one (a handle at the current frame) and move its empty")
    spec = {
        "version": 1,
        "handles": {h: {"group": h} for h in handles},
        "keyframes": [{"frame": k, "handles": keys[k]} for k in sorted(keys)],
    }
    if solver:
        spec["solver"] = dict(solver)
    return spec


# -- running meshseq -----------------------------------------------------------------------------
def find_meshseq(configured: str = "") -> str:
    """The ``meshseq`` executable: the preference, else ``$MESHSEQ_EXECUTABLE``, else on PATH."""
    for cand in (configured, os.environ.get("MESHSEQ_EXECUTABLE", "")):
        if cand:
            p = Path(bpy_abspath(cand))
            if p.is_dir():
                p = p / "bin" / "meshseq"  # a venv folder
            if p.is_file():
                return str(p)
            raise MeshseqAddonError(f"meshseq executable {str(p)!r} not found; set it in the add-on preferences")
    found = shutil.which("meshseq")
    if not found:
        raise MeshseqAddonError("meshseq not found: set the path of its venv's bin/meshseq in the add-on preferences")
    return found


def bpy_abspath(p: str) -> str:
    try:
        import bpy

        return bpy.path.abspath(p)
    except ImportError:  # outside Blender
        return p


def edit_command(exe: str, seq_path, spec_path, out_path) -> list[str]:
    return [exe, "edit", str(seq_path), str(spec_path), "-o", str(out_path), "--force"]


class EditJob:
    """``meshseq edit`` in a subprocess; :meth:`poll` gives its progress line, :meth:`wait` blocks."""

    def __init__(self, exe: str, seq_path, spec: dict, out_path):
        self.spec_path = Path(out_path).with_suffix(".spec.json")
        self.spec_path.write_text(json.dumps(spec, indent=1) + "\n")
        self.out_path = Path(out_path)
        self.cmd = edit_command(exe, seq_path, self.spec_path, out_path)
        env = dict(os.environ, MESHSEQ_PROGRESS="lines")
        self.started = time.monotonic()
        self.last = "starting meshseq"
        self.lines: list[str] = []
        self.proc = subprocess.Popen(self.cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env)
        os.set_blocking(self.proc.stderr.fileno(), False)

    def _read(self):
        while True:
            try:
                line = self.proc.stderr.readline()
            except (BlockingIOError, OSError, TypeError):  # nothing to read yet
                break
            if not line:
                break
            line = line.rstrip()
            self.lines.append(line)
            if line.startswith("progress: "):
                self.last = line[len("progress: "):]

    def poll(self) -> str | None:
        """The latest progress text while running, None once finished."""
        self._read()
        if self.proc.poll() is None:
            return f"meshseq: {self.last} ({time.monotonic() - self.started:.0f} s)"
        self._read()
        return None

    def result(self) -> Path:
        """The written point cache; raises with meshseq's error line when it failed."""
        if self.proc.returncode != 0:
            errs = [ln for ln in self.lines if ln.startswith("error:")]
            raise MeshseqAddonError(errs[-1] if errs else f"meshseq edit failed (exit {self.proc.returncode})")
        return self.out_path

    def wait(self, timeout: float | None = None) -> Path:
        os.set_blocking(self.proc.stderr.fileno(), True)
        rest = self.proc.stderr.read()
        self.proc.wait(timeout)
        for line in rest.splitlines():
            self.lines.append(line)
        return self.result()


# -- bringing the result back --------------------------------------------------------------------
def import_result(obj, pc2_path, frame_start: int, data, collection=None):
    """A copy of ``obj`` (its own mesh data) whose positions come from ``pc2_path`` through a Mesh Cache modifier.

    The copy keeps the object's transform, parent and materials; its modifiers are removed (the
    cache holds the final positions) and its shape keys too.  The original is not touched.
    """
    copy = obj.copy()
    copy.data = obj.data.copy()
    copy.name = obj.name + ".meshseq"
    for m in list(copy.modifiers):
        copy.modifiers.remove(m)
    if copy.data.shape_keys is not None:
        copy.shape_key_clear()
    mod = copy.modifiers.new(CACHE_MODIFIER, "MESH_CACHE")
    mod.cache_format = "PC2"
    mod.filepath = str(pc2_path)
    mod.frame_start = float(frame_start)
    mod.time_mode = "FRAME"
    mod.play_mode = "SCENE"
    mod.deform_mode = "OVERWRITE"
    mod.interpolation = "LINEAR"
    (collection or obj.users_collection[0]).objects.link(copy)
    return copy
