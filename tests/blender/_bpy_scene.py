"""Helpers shared by the scripts that run inside Blender's Python (``drive_addon.py``, ``drive_readers.py``)."""

from pathlib import Path

import bpy
import numpy as np


def read_obj(path):
    """``(V, polygons)`` of an OBJ's ``v`` and ``f`` records (0-based), without Blender's axis conversion."""
    V, F = [], []
    for line in Path(path).read_text().splitlines():
        if line.startswith("v "):
            V.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            F.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return np.array(V), F


def evaluated_local(obj, frame) -> np.ndarray:
    """``(n, 3)`` positions Blender evaluates for ``obj`` at ``frame``, in object space."""
    bpy.context.scene.frame_set(frame)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    me = ev.to_mesh()
    co = np.empty(3 * len(me.vertices), np.float32)
    me.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    return co.reshape(-1, 3).astype(np.float64)
