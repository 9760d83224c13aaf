"""Run inside Blender's Python: import files meshseq wrote with Blender's own readers, dump what Blender sees.

``ARGS.json`` lists ``files`` (``{"name", "path", "kind", "frames": [scene frames], "obj", "fps"}``);
for each, a fresh scene imports the file (USD and Alembic importers; PC2 and MDD through a Mesh
Cache modifier on a mesh built from ``obj``) and ``<out>/<name>.npz`` receives the world and local
positions at each frame, the object's world matrix, the UVs per triangle corner and the scene fps.
"""

import json
import sys
from pathlib import Path

import bpy
import numpy as np
from _bpy_scene import evaluated_local, read_obj

ARGS = json.loads(Path(sys.argv[-1]).read_text())
OUT = Path(ARGS["out"])


def import_file(f):
    kind = f["kind"]
    if kind == "usd":
        bpy.ops.wm.usd_import(filepath=f["path"])
    elif kind == "glb":
        bpy.ops.import_scene.gltf(filepath=f["path"])
    elif kind == "abc":
        bpy.ops.wm.alembic_import(filepath=f["path"], as_background_job=False)
    else:
        V, F = read_obj(f["obj"])
        me = bpy.data.meshes.new("cache")
        me.from_pydata(V.tolist(), [], F)
        obj = bpy.data.objects.new("cache", me)
        bpy.context.scene.collection.objects.link(obj)
        mod = obj.modifiers.new("cache", "MESH_CACHE")
        mod.cache_format, mod.filepath = kind.upper(), f["path"]
        mod.time_mode, mod.play_mode, mod.frame_start = "FRAME", "SCENE", 0.0
    return next(o for o in bpy.context.scene.objects if o.type == "MESH")


def corner_uvs(me):
    me.calc_loop_triangles()
    if me.uv_layers.active is None:
        return np.zeros((0, 3, 2)), np.zeros((0, 3), np.int64)
    m = len(me.loop_triangles)
    loops = np.empty(3 * m, np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    uv = np.empty(2 * len(me.loops), np.float32)
    me.uv_layers.active.data.foreach_get("uv", uv)
    tri = np.empty(3 * m, np.int32)
    me.loop_triangles.foreach_get("vertices", tri)
    return uv.reshape(-1, 2)[loops].reshape(m, 3, 2), tri.reshape(m, 3)


for f in ARGS["files"]:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = int(f["fps"]), 1.0
    obj = import_file(f)
    world, local, mats = [], [], []
    for fr in f["frames"]:
        P = evaluated_local(obj, fr)
        M = np.array(obj.matrix_world)
        local.append(P)
        world.append(P @ M[:3, :3].T + M[:3, 3])
        mats.append(M)
    uv = corner_uvs(obj.data)
    np.savez(OUT / f"{f['name']}.npz", world=np.stack(world), local=np.stack(local), matrix=np.stack(mats),
             uvs=uv[0], tris=uv[1], scene_fps=np.float64(sc.render.fps / sc.render.fps_base),
             scene_range=np.array([sc.frame_start, sc.frame_end]))
print("drive_readers: done")
