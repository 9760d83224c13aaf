"""meshseq for Blender: edit the active animated mesh with ``meshseq edit`` and get the result back.

Panel *View3D > Sidebar > meshseq*: pick handles (vertex groups) and a frame range, add keyframes
(an empty per handle at the current frame; move it), press *Edit*.  The evaluated frames go to a
meshseq ``.npz``; ``meshseq edit`` runs as a subprocess from the venv set in the preferences,
reporting progress in the status bar; the result comes back as a Mesh Cache (PC2) modifier on a copy
of the object.  The original object is left untouched.  Logic: :mod:`.core`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, IntProperty, PointerProperty, StringProperty

from . import core

_JOBS: dict = {}


def _prefs(context):
    addon = context.preferences.addons.get(__package__)
    return addon.preferences if addon is not None else None


class MESHSEQ_AddonPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    executable: StringProperty(
        name="meshseq executable",
        description="bin/meshseq of the venv meshseq is installed in (or the venv folder)",
        subtype="FILE_PATH",
        default="",
    )

    def draw(self, context):
        self.layout.prop(self, "executable")
        self.layout.label(text="e.g. /path/to/meshseq/.venv/bin/meshseq (pip install 'meshseq[cli]')")


class MESHSEQ_HandleItem(bpy.types.PropertyGroup):
    name: StringProperty()
    use: BoolProperty(name="Handle", default=False, description="Use this vertex group as a meshseq handle")


def _group_items(self, context):
    obj = context.active_object
    if obj is None or obj.type != "MESH":
        return [("", "(no mesh)", "")]
    return [(g.name, g.name, "") for g in obj.vertex_groups] or [("", "(no vertex groups)", "")]


class MESHSEQ_Settings(bpy.types.PropertyGroup):
    handles: CollectionProperty(type=MESHSEQ_HandleItem)
    key_handle: EnumProperty(name="Handle", items=_group_items, description="Handle of the next keyframe")
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=60)
    use_scene_range: BoolProperty(name="Scene range", default=True)
    work_dir: StringProperty(name="Work folder", subtype="DIR_PATH", default="",
                             description="Where the sequence, spec and result go (default: beside the .blend, or a temporary folder)")
    wait: BoolProperty(name="Wait", default=False, description="Block until meshseq finishes (always in background mode)")


def settings(context) -> MESHSEQ_Settings:
    return context.scene.meshseq


def frame_range(context):
    s, sc = settings(context), context.scene
    return (sc.frame_start, sc.frame_end) if s.use_scene_range else (s.frame_start, s.frame_end)


def work_dir(context, obj) -> Path:
    s = settings(context)
    if s.work_dir:
        base = Path(bpy.path.abspath(s.work_dir))
    elif bpy.data.filepath:
        base = Path(bpy.path.abspath("//meshseq"))
    else:
        base = Path(tempfile.gettempdir()) / "meshseq_blender"
    d = base / bpy.path.clean_name(obj.name)
    d.mkdir(parents=True, exist_ok=True)
    return d


def _active_mesh(context):
    obj = context.active_object
    if obj is None or obj.type != "MESH":
        raise core.MeshseqAddonError("select an animated mesh object")
    return obj


def export_active(context):
    """Export the active mesh's frame range to ``<work folder>/input.npz``; returns ``(obj, first frame, info)``."""
    obj = _active_mesh(context)
    a, b = frame_range(context)
    info = core.export_sequence(work_dir(context, obj) / "input.npz", obj, context.scene,
                                context.evaluated_depsgraph_get, a, b)
    return obj, a, info


def meshseq_executable(context) -> str:
    prefs = _prefs(context)
    return core.find_meshseq(prefs.executable if prefs is not None else "")


def sync_handles(context, obj):
    """The settings' handle list follows the object's vertex groups (keeping the choices)."""
    s = settings(context)
    chosen = {h.name for h in s.handles if h.use}
    s.handles.clear()
    for g in obj.vertex_groups:
        it = s.handles.add()
        it.name, it.use = g.name, g.name in chosen


class MESHSEQ_OT_refresh(bpy.types.Operator):
    """List the active object's vertex groups as possible handles"""

    bl_idname = "meshseq.refresh_handles"
    bl_label = "Refresh handles"

    def execute(self, context):
        try:
            sync_handles(context, _active_mesh(context))
        except core.MeshseqAddonError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class MESHSEQ_OT_export(bpy.types.Operator):
    """Write the evaluated frames and the vertex groups of the active mesh as a meshseq sequence (.npz)"""

    bl_idname = "meshseq.export"
    bl_label = "Export sequence"

    def execute(self, context):
        try:
            info = export_active(context)[2]
        except core.MeshseqAddonError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"meshseq: wrote {info['n_frames']} frames to {info['path']}")
        return {"FINISHED"}


class MESHSEQ_OT_add_keyframe(bpy.types.Operator):
    """Add a keyframe: an empty at the chosen handle at the current frame; move it to where the handle should go"""

    bl_idname = "meshseq.add_keyframe"
    bl_label = "Add keyframe"

    handle: StringProperty(default="", description="Vertex group (default: the panel's choice)")

    def execute(self, context):
        try:
            obj = _active_mesh(context)
            h = self.handle or settings(context).key_handle
            if not h:
                raise core.MeshseqAddonError("choose the handle of the keyframe")
            e = core.add_keyframe_empty(obj, h, context.scene.frame_current, context.scene, bpy.data,
                                        context.evaluated_depsgraph_get)
            item = next((it for it in settings(context).handles if it.name == h), None)
            if item is None:
                sync_handles(context, obj)
                item = next(it for it in settings(context).handles if it.name == h)
            item.use = True
        except core.MeshseqAddonError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        self.report({"INFO"}, f"meshseq: move {e.name} to where {h} should be at frame {e[core.KEY_FRAME]}")
        return {"FINISHED"}


class MESHSEQ_OT_edit(bpy.types.Operator):
    """Export, run meshseq edit (progress in the status bar) and add the result as a Mesh Cache on a copy"""

    bl_idname = "meshseq.edit"
    bl_label = "Edit with meshseq"

    _timer = None

    def _start(self, context):
        exe = meshseq_executable(context)
        obj, a, info = export_active(context)
        handles = [h.name for h in settings(context).handles if h.use]
        spec = core.build_spec(obj, handles, context.scene, bpy.data, a, info["n_frames"])
        self.obj_name, self.frame_start = obj.name, a
        return core.EditJob(exe, info["path"], spec, Path(info["path"]).with_name("edited.pc2"))

    def _finish(self, context, job):
        obj = bpy.data.objects[self.obj_name]
        copy = core.import_result(obj, job.result(), self.frame_start, bpy.data)
        self.report({"INFO"}, f"meshseq: edited copy {copy.name} ({job.out_path})")
        return copy

    def execute(self, context):
        try:
            job = self._start(context)
            if bpy.app.background or settings(context).wait:
                job.wait()
                self._finish(context, job)
                return {"FINISHED"}
        except core.MeshseqAddonError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        _JOBS[id(self)] = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.25, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        job = _JOBS[id(self)]
        text = job.poll()
        if text is not None:
            context.workspace.status_text_set(text)
            return {"PASS_THROUGH"}
        context.window_manager.event_timer_remove(self._timer)
        context.workspace.status_text_set(None)
        del _JOBS[id(self)]
        try:
            self._finish(context, job)
        except core.MeshseqAddonError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class MESHSEQ_OT_studio(bpy.types.Operator):
    """Export the sequence and open it in meshseq studio (a browser editor); save a spec there"""

    bl_idname = "meshseq.studio"
    bl_label = "Open in meshseq studio"

    def execute(self, context):
        import subprocess

        try:
            exe = meshseq_executable(context)
            info = export_active(context)[2]
        except core.MeshseqAddonError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        subprocess.Popen([exe, "studio", info["path"], "--workdir", str(Path(info["path"]).parent)])
        self.report({"INFO"}, "meshseq studio started: open http://127.0.0.1:8080")
        return {"FINISHED"}


class MESHSEQ_PT_panel(bpy.types.Panel):
    bl_label = "meshseq"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "meshseq"

    def draw(self, context):
        layout = self.layout
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            layout.label(text="Select an animated mesh")
            return
        s = settings(context)
        col = layout.column(align=True)
        col.prop(s, "use_scene_range")
        if not s.use_scene_range:
            row = col.row(align=True)
            row.prop(s, "frame_start")
            row.prop(s, "frame_end")
        box = layout.box()
        row = box.row()
        row.label(text="Handles (vertex groups)")
        row.operator(MESHSEQ_OT_refresh.bl_idname, text="", icon="FILE_REFRESH")
        for it in s.handles:
            box.prop(it, "use", text=it.name)
        box = layout.box()
        box.label(text=f"Keyframe at frame {context.scene.frame_current}")
        box.prop(s, "key_handle")
        box.operator(MESHSEQ_OT_add_keyframe.bl_idname, icon="EMPTY_AXIS")
        for e in core.keyframe_empties(obj, bpy.data):
            box.label(text=f"{e[core.KEY_HANDLE]} @ {e[core.KEY_FRAME]}: {e.name}")
        layout.prop(s, "work_dir")
        layout.operator(MESHSEQ_OT_edit.bl_idname, icon="MOD_MESHDEFORM")
        layout.operator(MESHSEQ_OT_export.bl_idname)
        layout.operator(MESHSEQ_OT_studio.bl_idname)


CLASSES = (
    MESHSEQ_AddonPreferences,
    MESHSEQ_HandleItem,
    MESHSEQ_Settings,
    MESHSEQ_OT_refresh,
    MESHSEQ_OT_export,
    MESHSEQ_OT_add_keyframe,
    MESHSEQ_OT_edit,
    MESHSEQ_OT_studio,
    MESHSEQ_PT_panel,
)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.meshseq = PointerProperty(type=MESHSEQ_Settings)


def unregister():
    del bpy.types.Scene.meshseq
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
