"""Run inside Blender's Python (``.venv-blender/bin/python drive_addon.py ARGS.json``): drive the add-on headless.

Installs the extension zip into a private user folder, builds each scene the arguments ask for (an
armature-driven bar, the elastic cow as Mesh Cache, the Dem Bones tube as an Alembic cache), adds keyframe empties and moves them, runs the
*Edit with meshseq* operator, and writes what Blender evaluates (original and edited copy, per
frame) to ``<out>/<scene>.npz`` for the pytest side to compare with ``meshseq edit`` run directly.
"""

import json
import math
import sys
from pathlib import Path

import bpy
import numpy as np
from _bpy_scene import evaluated_local, read_obj
from mathutils import Euler, Vector

ARGS = json.loads(Path(sys.argv[-1]).read_text())
OUT = Path(ARGS["out"])


def install_addon():
    r = bpy.ops.extensions.package_install_files(filepath=ARGS["zip"], repo="user_default", enable_on_install=True)
    assert r == {"FINISHED"}, r
    prefs = bpy.context.preferences.addons["bl_ext.user_default.meshseq_blender"].preferences
    prefs.executable = ARGS["meshseq"]
    return sys.modules["bl_ext.user_default.meshseq_blender"]


def clear_scene():
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)


def mesh_object(name, V, polys, uv=None):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(map(float, v)) for v in V], [], [tuple(map(int, p)) for p in polys])
    if uv is not None:
        layer = me.uv_layers.new(name="UVMap")
        layer.data.foreach_set("uv", np.asarray(uv, np.float32).ravel())
    me.update()
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_group(obj, name, ids, weights=None):
    g = obj.vertex_groups.new(name=name)
    for i, w in zip(ids, weights if weights is not None else [1.0] * len(ids)):
        g.add([int(i)], float(w), "REPLACE")


def local_frames(obj, start, end):
    return np.stack([evaluated_local(obj, f) for f in range(start, end + 1)])


def world_matrices(obj, start, end):
    sc, out = bpy.context.scene, []
    for f in range(start, end + 1):
        sc.frame_set(f)
        out.append(np.array(obj.matrix_world))
    return np.stack(out)


# -- the armature-driven bar -----------------------------------------------------------------------
def build_bar():
    rings, side = 21, 0.1
    sq = np.array([[-side, -side], [side, -side], [side, side], [-side, side]])
    V = np.array([[x, y, 2.0 * k / (rings - 1)] for k in range(rings) for x, y in sq])
    polys = [[4 * k + j, 4 * k + (j + 1) % 4, 4 * (k + 1) + (j + 1) % 4, 4 * (k + 1) + j]
             for k in range(rings - 1) for j in range(4)]
    polys += [[3, 2, 1, 0], [4 * (rings - 1) + j for j in range(4)]]
    uv = [[V[i, 2] / 2.0, (c % 4) / 4.0] for p in polys for c, i in enumerate(p)]
    obj = mesh_object("Bar", V, polys, uv)
    obj.location = (1.0, 2.0, 0.5)
    obj.rotation_euler = Euler((0.0, 0.0, math.radians(30)))
    obj.scale = (1.5, 1.5, 1.5)
    z = V[:, 2]
    w_upper = np.clip((z - 0.8) / 0.4, 0, 1)
    add_group(obj, "Bone0", range(len(V)), 1 - w_upper)
    add_group(obj, "Bone1", range(len(V)), w_upper)
    add_group(obj, "bottom", np.flatnonzero(z < 0.15))
    add_group(obj, "top", np.flatnonzero(z > 1.85))
    add_group(obj, "unused", np.flatnonzero(np.abs(z - 1.0) < 0.05))
    arm_data = bpy.data.armatures.new("Rig")
    arm = bpy.data.objects.new("Rig", arm_data)
    bpy.context.scene.collection.objects.link(arm)
    arm.matrix_world = obj.matrix_world.copy()
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    b0 = arm_data.edit_bones.new("Bone0")
    b0.head, b0.tail = (0, 0, 0), (0, 0, 1)
    b1 = arm_data.edit_bones.new("Bone1")
    b1.head, b1.tail, b1.parent = (0, 0, 1), (0, 0, 2), b0
    bpy.ops.object.mode_set(mode="OBJECT")
    pb = arm.pose.bones["Bone1"]
    pb.rotation_mode = "XYZ"
    for f, deg in ((1, 0.0), (10, 50.0), (20, -20.0)):
        pb.rotation_euler = (math.radians(deg), 0.0, math.radians(deg / 3))
        pb.keyframe_insert("rotation_euler", frame=f)
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    return obj, {"handles": ["bottom", "top"], "key": ("top", 12, (0.3, -0.2, 0.1)), "range": (1, 20)}


# -- the elastic cow through a Mesh Cache modifier -------------------------------------------------
def build_cow():
    V, F = read_obj(ARGS["cow_obj"])
    obj = mesh_object("Cow", V, F)
    mod = obj.modifiers.new("Cache", "MESH_CACHE")
    mod.cache_format, mod.filepath = "MDD", ARGS["cow_mdd"]
    mod.time_mode, mod.play_mode = "FRAME", "SCENE"
    mod.frame_start = 0.0
    x = V[:, 0]
    span = x.max() - x.min()
    add_group(obj, "front", np.flatnonzero(x > x.max() - 0.12 * span))
    add_group(obj, "back", np.flatnonzero(x < x.min() + 0.12 * span))
    return obj, {"handles": ["front", "back"], "key": ("front", 15, (0.0, 0.0, 0.08 * span)), "range": (0, 29)}


# -- an Alembic cache (the Dem Bones tube), as Blender's importer sets it up -------------------------
def build_abc():
    bpy.ops.wm.alembic_import(filepath=ARGS["abc"], as_background_job=False)
    obj = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    V = np.array([v.co[:] for v in obj.data.vertices])
    y = V[:, 1]  # the tube runs along its local y
    span = y.max() - y.min()
    add_group(obj, "root", np.flatnonzero(y < y.min() + 0.1 * span))
    add_group(obj, "tip", np.flatnonzero(y > y.max() - 0.1 * span))
    return obj, {"handles": ["root", "tip"], "key": ("tip", 20, (0.05 * span, 0.0, 0.0)), "range": (1, 40)}


# -- a grid animated by a shape key -----------------------------------------------------------------
def build_keys():
    n = 9
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    V = np.c_[x.ravel(), y.ravel(), np.zeros(n * n)]
    polys = [[j * n + i, j * n + i + 1, (j + 1) * n + i + 1, (j + 1) * n + i] for j in range(n - 1) for i in range(n - 1)]
    obj = mesh_object("Sheet", V, polys)
    obj.shape_key_add(name="Basis")
    bump = obj.shape_key_add(name="Bump")
    for k, p in enumerate(bump.data):
        p.co.z = 0.3 * np.sin(np.pi * V[k, 0]) * np.sin(np.pi * V[k, 1])
    for f, val in ((1, 0.0), (16, 1.0)):
        bump.value = val
        bump.keyframe_insert("value", frame=f)
    add_group(obj, "left", np.flatnonzero(V[:, 0] < 0.01))
    add_group(obj, "right", np.flatnonzero(V[:, 0] > 0.99))
    return obj, {"handles": ["left", "right"], "key": ("right", 8, (0.0, 0.0, 0.2)), "range": (1, 16)}


def refusals():
    """What the operators refuse, with the message they report."""
    out = {}
    obj, _ = build_keys()
    bpy.context.view_layer.objects.active = obj
    bpy.ops.meshseq.refresh_handles()
    for it in bpy.context.scene.meshseq.handles:
        it.use = True
    try:
        out["no_keyframe"] = sorted(bpy.ops.meshseq.edit())
    except RuntimeError as e:  # an operator's ERROR report raises in background mode
        out["no_keyframe"] = str(e)
    obj.modifiers.new("Subdivide", "SUBSURF")
    try:
        out["subdivided"] = sorted(bpy.ops.meshseq.export())
    except RuntimeError as e:
        out["subdivided"] = str(e)
    (OUT / "refusals.json").write_text(json.dumps(out))


def run_scene(name, build, fps):
    obj, plan = build()
    a, b = plan["range"]
    sc = bpy.context.scene
    sc.render.fps, sc.render.fps_base = fps, 1.0
    sc.frame_start, sc.frame_end = a, b
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    sc.meshseq.work_dir = str(OUT / name)
    before = local_frames(obj, a, b)
    mods_before = [(m.name, m.type) for m in obj.modifiers]
    bpy.ops.meshseq.refresh_handles()
    handle, frame, move = plan["key"]
    sc.frame_set(frame)
    assert bpy.ops.meshseq.add_keyframe(handle=handle) == {"FINISHED"}
    empty = next(o for o in bpy.data.objects if o.get("meshseq_object") == obj.name)
    empty.location = empty.location + Vector(move)
    target_world = np.array(empty.location)
    for it in sc.meshseq.handles:
        it.use = it.name in plan["handles"]
    assert bpy.ops.meshseq.edit() == {"FINISHED"}
    copy = bpy.data.objects[obj.name + ".meshseq"]
    np.savez(
        OUT / f"{name}.npz",
        before=before,
        after=local_frames(obj, a, b),
        edited=local_frames(copy, a, b),
        world_obj=world_matrices(obj, a, b),
        world_copy=world_matrices(copy, a, b),
        target_world=target_world,
        key=np.array([frame - a]),
        copy_modifiers=np.array([m.type for m in copy.modifiers]),
    )
    info = {"mods_before": mods_before, "mods_after": [(m.name, m.type) for m in obj.modifiers],
            "handle": handle, "input": str(OUT / name / obj.name / "input.npz"),
            "spec": str(OUT / name / obj.name / "edited.spec.json"), "pc2": str(OUT / name / obj.name / "edited.pc2")}
    (OUT / f"{name}.json").write_text(json.dumps(info))
    return obj, copy


def screenshot(obj, copy, path):
    """Workbench render of the original (grey) beside the edited copy (orange), at the keyframe."""
    sc = bpy.context.scene
    copy.location = copy.location + Vector((1.2, 0.0, 0.0))
    obj.color, copy.color = (0.6, 0.6, 0.6, 1), (0.95, 0.45, 0.1, 1)
    sc.render.engine = "BLENDER_WORKBENCH"
    sc.display.shading.color_type = "OBJECT"
    sc.display.shading.light = "STUDIO"
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 800, 500, 100
    cam_data = bpy.data.cameras.new("Cam")
    cam = bpy.data.objects.new("Cam", cam_data)
    sc.collection.objects.link(cam)
    cam.location = (9.0, -9.0, 4.5)
    cam_data.lens = 40
    direction = Vector((1.8, 2.4, 1.7)) - cam.location
    cam.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    sc.camera = cam
    for o in bpy.data.objects:
        if o.type == "EMPTY" or o.type == "ARMATURE":
            o.hide_render = True
    sc.frame_set(12)
    sc.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


install_addon()
clear_scene()
bar, bar_copy = run_scene("bar", build_bar, 24)
if ARGS.get("screenshot"):
    screenshot(bar, bar_copy, ARGS["screenshot"])
if ARGS.get("cow_obj"):
    clear_scene()
    run_scene("cow", build_cow, 25)
if ARGS.get("abc"):
    clear_scene()
    run_scene("abc", build_abc, 24)
clear_scene()
run_scene("keys", build_keys, 24)
clear_scene()
refusals()
print("drive_addon: done")
