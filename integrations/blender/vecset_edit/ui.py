"""The add-on's preferences and settings, its operators and the 3D view side panel (tab 'vecset').

The server URL and token are the add-on's preferences (Blender's user preferences), so a token
never goes into a .blend file; the rest (the view, the edit's parameters, the last capture and
job) is the scene's (Scene.vecset). Capture view and Run record undo steps: the one of the
operator, then the one of the capture or the result once the timer has brought it in.
"""

import textwrap

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty,
                       IntProperty, PointerProperty, StringProperty)

from . import core


class VecsetPreferences(bpy.types.AddonPreferences):
    """The server: kept in Blender's preferences, not in the .blend file."""

    bl_idname = core.PACKAGE

    server_url: StringProperty(name="Server", default="http://127.0.0.1:8080",
                               description="URL of vecset serve")
    token: StringProperty(name="Token", default="", subtype="PASSWORD",
                          description="Bearer token of a server started with --token (kept in "
                                      "Blender's preferences, never in the .blend file)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "server_url")
        layout.prop(self, "token")
        col = layout.column(align=True)
        col.label(text="Both are Blender preferences (saved with them), not part of .blend "
                       "files.", icon="INFO")
        if not getattr(bpy.app, "online_access", True):
            col.label(text="Online access is off: only a server on this machine is reached.",
                      icon="ERROR")


class VecsetSettings(bpy.types.PropertyGroup):
    """View, edit parameters and the state of the last capture and job."""

    server_info: StringProperty(name="Server info", default="")
    # The model (GET /schema): its camera in one line, its domain and the notice of a toy model.
    model_camera: StringProperty(name="Model camera", default="")
    domain: StringProperty(name="Domain", default="")
    domain_notice: StringProperty(name="Notice", default="")
    use_camera: BoolProperty(name="Use scene camera", default=False,
                             description="Take the scene camera's view direction instead of "
                                         "the viewport's")
    use_snap: BoolProperty(name="Snap angles", default=False,
                           description="Round azimuth and elevation to multiples of Snap")
    snap: FloatProperty(name="Snap", default=15.0, min=0.1, max=90.0,
                        description="Snap step in degrees")
    render_size: IntProperty(name="Size", default=512, min=64, max=2048,
                             description="Size of the rendered view (pixels, square)")
    edited_source: EnumProperty(
        name="Edited view",
        items=[("PAINTED", "Painted view", "The 'vecset view' image as painted over"),
               ("FILE", "Image file", "An edited view from a file")],
        default="PAINTED")
    edited_path: StringProperty(name="File", default="", subtype="FILE_PATH",
                                description="The edited view (PNG or JPEG, the view's framing)")
    preset: EnumProperty(name="Preset", items=[("official", "official", ""),
                                               ("paper", "paper", "")], default="official")
    schedule: EnumProperty(
        name="Schedule",
        items=[("preset", "preset", "The preset's own steps (official: 50 / 50 / 50)"),
               ("fast", "fast", "20 / 20 / 25 seeding / gating / edit steps: about half the time"),
               ("faster", "faster", "10 / 10 / 15 steps: about a quarter of the time")],
        default="preset",
        description="Shorter diffusion schedules for CPUs (their cost: docs/benchmarks.md)")
    seed: IntProperty(name="Seed", default=42, min=0)
    steps: IntProperty(name="Steps", default=0, min=0, max=10000,
                       description="Diffusion steps (0: the preset's)")
    texture: BoolProperty(name="Bake colours", default=False,
                          description="Colour the result from the source and the edited view")
    # The capture.
    source_object: PointerProperty(name="Source", type=bpy.types.Object)
    source_matrix: FloatVectorProperty(name="Source matrix", size=16)
    mesh_id: StringProperty(name="Mesh asset", default="")
    azimuth: FloatProperty(name="Azimuth", default=0.0)
    elevation: FloatProperty(name="Elevation", default=0.0)
    view_image: PointerProperty(name="View", type=bpy.types.Image)
    mask_image: PointerProperty(name="Mask", type=bpy.types.Image)
    view_camera: StringProperty(name="View camera", default="",
                                description="Where the server's camera sat for the captured view "
                                            "(X-Vecset-Camera, JSON in the mesh's glTF frame)")
    # The job.
    job_id: StringProperty(name="Job", default="")
    job_state: StringProperty(name="State", default="")
    job_stage: StringProperty(name="Stage", default="")
    job_text: StringProperty(name="Progress", default="")
    job_detail: StringProperty(name="Stage", default="")
    job_eta: StringProperty(name="ETA", default="")
    job_fraction: FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0,
                                subtype="FACTOR")
    report_text: StringProperty(name="Report", default="")
    report_warnings: StringProperty(name="Warnings", default="")
    result_object: PointerProperty(name="Result", type=bpy.types.Object)


_error_text = core.error_text


class VECSET_OT_check_server(bpy.types.Operator):
    """Ask the server for its health"""

    bl_idname = "vecset.check_server"
    bl_label = "Check server"
    bl_options = {"REGISTER"}

    def execute(self, context):
        s = core.settings(context)
        try:
            c = core.make_client(context, timeout=10.0)
            h = c.health()
        except Exception as e:  # noqa: BLE001 - reported
            status = getattr(e, "status", 0)
            s.server_info = ("refused (HTTP %d): " % status if status else "unreachable: ") + (
                _error_text(e))
            self.report({"ERROR"}, s.server_info)
            return {"CANCELLED"}
        q = h.get("queue", {})
        s.server_info = "%s, %s, queue %s/%s" % (h.get("version", "?").split(" (")[0],
                                                 h.get("device", "?"), q.get("length"),
                                                 q.get("capacity"))
        try:
            core.refresh_model_info(s, c)
        except Exception as e:  # noqa: BLE001 - reported
            self.report({"WARNING"}, "schema: " + _error_text(e))
        self.report({"INFO"}, s.server_info)
        if s.domain_notice:
            self.report({"WARNING"}, s.domain_notice)
        return {"FINISHED"}


class VECSET_OT_capture_view(bpy.types.Operator):
    """Export the active object, render the edit's view of it and make a mask to paint on"""

    bl_idname = "vecset.capture_view"
    bl_label = "Capture view"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.active_object is not None and core.running() is None

    def execute(self, context):
        try:
            task = core.start_capture(context, context.active_object, undo_step=True)
        except Exception as e:  # noqa: BLE001 - reported
            self.report({"ERROR"}, "Capture view: " + _error_text(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "%s: uploading and rendering in the background" % task.title)
        return {"FINISHED"}


class VECSET_OT_look_through(bpy.types.Operator):
    """Look through the 'vecset view' camera: the captured view as the model gets it"""

    bl_idname = "vecset.look_through"
    bl_label = "Look through view camera"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        cam = bpy.data.objects.get(core.VIEW_CAMERA)
        space = getattr(context, "space_data", None)
        return (cam is not None and cam.type == "CAMERA" and space is not None and
                space.type == "VIEW_3D")

    def execute(self, context):
        try:
            core.look_through_view_camera(context)
        except Exception as e:  # noqa: BLE001 - reported
            self.report({"ERROR"}, "Look through: " + _error_text(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class VECSET_OT_run(bpy.types.Operator):
    """Upload the mask and the edited view and run the edit on the server"""

    bl_idname = "vecset.run"
    bl_label = "Run"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        s = core.settings(context)
        return bool(s.mesh_id) and core.running() is None

    def execute(self, context):
        try:
            task = core.start_edit(context, undo_step=True)
        except Exception as e:  # noqa: BLE001 - reported
            self.report({"ERROR"}, "Run: " + _error_text(e))
            return {"CANCELLED"}
        self.report({"INFO"}, "%s: uploading and submitting in the background" % task.title)
        return {"FINISHED"}


class VECSET_OT_cancel(bpy.types.Operator):
    """Cancel the running edit"""

    bl_idname = "vecset.cancel"
    bl_label = "Cancel"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        return core.running() is not None

    def execute(self, context):
        try:
            core.cancel_edit(context)
        except Exception as e:  # noqa: BLE001 - reported
            self.report({"ERROR"}, "Cancel: " + _error_text(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class VECSET_OT_show_images(bpy.types.Operator):
    """Show the view and the mask in this screen's Image Editors"""

    bl_idname = "vecset.show_images"
    bl_label = "Show in Image Editor"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        s = core.settings(context)
        return s.mask_image is not None

    def execute(self, context):
        s = core.settings(context)
        if core.show_images(context, s.view_image, s.mask_image) == 0:
            self.report({"WARNING"}, "open an Image Editor (e.g. split the view) to paint the mask")
        return {"FINISHED"}


class VECSET_PT_panel(bpy.types.Panel):
    """VecSet-Edit in the 3D view's sidebar."""

    bl_label = "VecSet-Edit"
    bl_idname = "VECSET_PT_panel"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "vecset"

    def draw(self, context):
        s = core.settings(context)
        layout = self.layout
        task = core.running()
        running = task is not None and task.kind == "edit"

        box = layout.box()
        try:
            prefs = core.preferences(context)
        except RuntimeError:
            prefs = None
        row = box.row(align=True)
        if prefs is not None:
            row.prop(prefs, "server_url", text="", icon="WORLD")
        row.operator("vecset.check_server", text="", icon="FILE_REFRESH")
        if prefs is not None:
            box.prop(prefs, "token")
        if s.server_info:
            box.label(text=s.server_info)
        if s.model_camera:
            _wrapped(box.column(align=True), context, "Model camera: " + s.model_camera)
        if s.domain_notice:
            _notice(layout, context, "Note: " + s.domain_notice, "ERROR")

        box = layout.box()
        row = box.row()
        row.scale_y = 1.2
        row.operator("vecset.capture_view", icon="RESTRICT_RENDER_OFF")
        if task is not None and task.kind == "capture":
            _wrapped(box.column(align=True), context, task.describe(), "TIME")
        box.prop(s, "use_camera")
        row = box.row(align=True)
        row.prop(s, "use_snap", text="Snap")
        sub = row.row(align=True)
        sub.active = s.use_snap
        sub.prop(s, "snap", text="")
        box.prop(s, "render_size")
        if s.mesh_id:
            _pair(box, "Azimuth", "%.1f\u00b0" % s.azimuth)
            _pair(box, "Elevation", "%.1f\u00b0" % s.elevation)
            camera = core.view_camera(s)
            if camera:
                _wrapped(box.column(align=True), context,
                         "View camera: " + core.describe_camera(camera))
                box.operator("vecset.look_through", text="Look through", icon="CAMERA_DATA")

        box = layout.box()
        box.prop(s, "mask_image", text="Mask")
        box.row().prop(s, "edited_source", expand=True)
        if s.edited_source == "FILE":
            box.prop(s, "edited_path", text="")
        else:
            box.prop(s, "view_image", text="View")
        box.operator("vecset.show_images", icon="IMAGE")

        box = layout.box()
        row = box.row(align=True)
        row.prop(s, "preset", text="")
        row.prop(s, "schedule", text="")
        row.prop(s, "seed")
        row = box.row(align=True)
        row.prop(s, "steps")
        row.prop(s, "texture", toggle=True)
        row = box.row(align=True)
        row.scale_y = 1.3
        row.operator("vecset.run", icon="PLAY")
        row.operator("vecset.cancel", icon="CANCEL")
        if s.job_id:
            _pair(box, "Job", s.job_id)
        if running:
            _pair(box, "Stage", s.job_detail)
            if s.job_eta:
                _pair(box, "ETA", s.job_eta)
            if hasattr(box, "progress"):  # Blender 4.0+
                box.progress(factor=s.job_fraction, text="%d%%" % (100 * s.job_fraction))
            else:
                box.prop(s, "job_fraction", text="Stage progress", slider=True)
        elif s.job_text:
            _pair(box, "State", s.job_text)
        if s.report_text:
            col = box.column(align=True)
            for line in s.report_text.split("\n"):
                label, _, value = line.partition("\t")
                _pair(col, label, value)
        if s.report_warnings and not running:
            for warning in s.report_warnings.split("\n"):
                _notice(box, context, warning, "ERROR")
        if s.result_object is not None:
            _pair(box, "Result", s.result_object.name)
        said = core.message()
        if said is not None and said[0] != "INFO" and task is None:
            _notice(layout, context, said[1], "ERROR" if said[0] == "ERROR" else "INFO")


def _pair(layout, label, value):
    split = layout.split(factor=0.4)
    split.label(text=label)
    split.label(text=value)


def _wrapped(col, context, text, icon="NONE"):
    """Labels of a text wrapped to the sidebar's width (labels do not wrap); the icon on the
    first line, the others indented to match."""
    region = getattr(context, "region", None)
    scale = context.preferences.system.ui_scale if context.preferences else 1.0
    indent = 90 if icon != "NONE" else 70
    width = max(16, int(((region.width if region else 240) - indent * scale) / (6.0 * scale)))
    for i, line in enumerate(textwrap.wrap(text, width) or [""]):
        col.label(text=line, icon=icon if i == 0 or icon == "NONE" else "BLANK1")


def _notice(layout, context, text, icon):
    """A sentence in a box, wrapped to the sidebar's width."""
    _wrapped(layout.box().column(align=True), context, text, icon)


CLASSES = (VecsetPreferences, VecsetSettings, VECSET_OT_check_server, VECSET_OT_capture_view,
           VECSET_OT_look_through, VECSET_OT_run, VECSET_OT_cancel, VECSET_OT_show_images,
           VECSET_PT_panel)


def register():
    """Registers the classes, Scene.vecset and the handlers: one drops the server settings
    older versions kept in the scene, one stops following a task when another file opens."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.vecset = PointerProperty(type=VecsetSettings)
    if core.forget_stale_settings not in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.append(core.forget_stale_settings)
    if core.abandon_on_load not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(core.abandon_on_load)


def unregister():
    """Stops the poll, removes the handlers, Scene.vecset and the classes."""
    core.stop_polling()
    if core.forget_stale_settings in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(core.forget_stale_settings)
    if core.abandon_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(core.abandon_on_load)
    if hasattr(bpy.types.Scene, "vecset"):
        del bpy.types.Scene.vecset
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
