"""A screenshot of the add-on's panel in a real Blender window (docs/images/blender-panel.png).

    xvfb-run -a -s "-screen 0 1400x900x24" blender --factory-startup --enable-event-simulate \\
        --window-geometry 0 0 1400 900 --python tests/blender/screenshot.py -- \\
        <vecset-binary> <model-dir> <output.png>

Starts `vecset serve` (stopped at the end), enables the add-on from the repository, imports the
demo object, opens the 3D view's sidebar on the 'vecset' tab (Ctrl+Wheel over the sidebar, as a
user would, through simulated events), splits off an Image Editor, captures the viewport's view,
loads a mask over the hat and an edited view with the hat painted white, runs the edit in the
background (the panel's Run) and saves a screenshot once the result is in. Then it undoes the
edit (Ctrl+Z's operator in the window) and checks that the result is gone and the original
shown. Blender quits when done; a failure quits with status 1.
"""

import math
import os
import sys
import time
import traceback

import addon_utils
import bpy
from mathutils import Quaternion

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
DEMO = os.path.join(REPO, "web", "demos", "snowman.glb")

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
if len(argv) != 3:
    print("usage: blender ... --python tests/blender/screenshot.py -- <vecset-binary> "
          "<model-dir> <output.png>")
    sys.exit(2)
BINARY, MODEL, OUTPUT = (os.path.abspath(a) for a in argv)

sys.path.insert(0, os.path.join(REPO, "integrations", "blender"))
addon_utils.enable("vecset_edit", default_set=True, handle_error=None)
sys.path.insert(0, HERE)
import test_client  # noqa: E402
from vecset_edit import core  # noqa: E402

test_client.BINARY, test_client.MODEL = BINARY, MODEL
STATE = {"server": None, "drawn": 0, "t0": time.monotonic(), "step": 0}


def log(msg):
    print("[screenshot] %.1f s: %s" % (time.monotonic() - STATE["t0"], msg), flush=True)


def quit_blender(code):
    if STATE["server"] is not None:
        STATE["server"].stop()
        STATE["server"] = None
    log("quit (%d)" % code)
    if code:
        os._exit(code)
    bpy.ops.wm.quit_blender()


def guarded(fn):
    def wrapper():
        try:
            return fn()
        except Exception:  # noqa: BLE001 - any failure ends the run
            traceback.print_exc()
            quit_blender(1)
            return None
    return wrapper


def areas(kind):
    win = bpy.context.window_manager.windows[0]
    return win, [a for a in win.screen.areas if a.type == kind]


def region(area, kind):
    return next(r for r in area.regions if r.type == kind)


def on_draw(self, context):
    STATE["drawn"] += 1


@guarded
def setup():
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        if o.type != "CAMERA" and o.type != "LIGHT":
            bpy.data.objects.remove(o)
    bpy.ops.import_scene.gltf(filepath=DEMO, import_shading="SMOOTH")
    obj = next(o for o in bpy.data.objects if o.type == "MESH")
    obj.name = "snowman"
    obj.location = (0.0, 0.0, 0.45)
    obj.rotation_mode = "XYZ"  # the glTF importer leaves quaternions
    obj.rotation_euler = (0.0, 0.0, math.radians(15))
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    STATE["server"] = test_client.Server()
    core.set_server(STATE["server"].url)
    scene.vecset.render_size = 384
    scene.vecset.seed = 7
    log("server at %s" % STATE["server"].url)

    win, views = areas("VIEW_3D")
    view = views[0]
    space = view.spaces.active
    space.show_region_ui = True
    space.shading.type = "SOLID"
    space.shading.color_type = "VERTEX"
    space.overlay.show_floor = True
    rv3d = space.region_3d
    # Looking from the front-right and a little above: azimuth about 30, elevation about 12.
    rv3d.view_perspective = "PERSP"
    rv3d.view_rotation = (Quaternion((0, 0, 1), math.radians(30 + 15)) @
                          Quaternion((1, 0, 0), math.radians(90 - 12)))
    rv3d.view_location = (0.0, 0.0, 0.45)
    rv3d.view_distance = 2.6
    # The splash screen of a first start takes the events: Escape closes it.
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=win.width // 2, y=win.height // 2)
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")
    with bpy.context.temp_override(window=win, area=view, region=region(view, "WINDOW")):
        bpy.ops.screen.area_split(direction="VERTICAL", factor=0.6)
    bpy.types.VECSET_PT_panel.append(on_draw)
    bpy.app.timers.register(image_editor, first_interval=0.5)


@guarded
def image_editor():
    """The right half of the split 3D view becomes an Image Editor."""
    win, views = areas("VIEW_3D")
    if len(views) < 2:
        raise RuntimeError("the 3D view was not split")
    right = max(views, key=lambda a: a.x)
    right.type = "IMAGE_EDITOR"
    # Two Image Editors (the view above, the mask below) and no timeline.
    with bpy.context.temp_override(window=win, area=right, region=region(right, "WINDOW")):
        bpy.ops.screen.area_split(direction="HORIZONTAL", factor=0.5)
    timeline = next((a for a in win.screen.areas if a.type == "DOPESHEET_EDITOR"), None)
    if timeline is not None:
        with bpy.context.temp_override(window=win, area=timeline):
            bpy.ops.screen.area_close()
    bpy.app.timers.register(open_tab, first_interval=0.5)


@guarded
def open_tab():
    """Ctrl+Wheel over the sidebar's tab strip until the vecset panel draws."""
    win, views = areas("VIEW_3D")
    ui = region(views[0], "UI")
    if STATE["drawn"]:
        log("the vecset tab is open")
        bpy.app.timers.register(capture, first_interval=0.5)
        return None
    STATE["step"] += 1
    if STATE["step"] > 12:
        raise RuntimeError("the vecset tab did not open")
    x, y = ui.x + ui.width - 8, ui.y + ui.height // 3  # the tabs, not a button
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    win.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", x=x, y=y, ctrl=True)
    win.event_simulate(type="WHEELDOWNMOUSE", value="RELEASE", x=x, y=y, ctrl=True)
    return 0.5


@guarded
def capture():
    win, views = areas("VIEW_3D")
    view = views[0]
    with bpy.context.temp_override(window=win, area=view, region=region(view, "UI")):
        r = bpy.ops.vecset.capture_view("INVOKE_DEFAULT", True)
    log("capture %s: %s" % (r, core.running().describe() if core.running() else None))
    bpy.app.timers.register(captured, first_interval=0.5)


@guarded
def captured():
    """Once the capture's task has been applied: the inputs, then Run."""
    if core.running() is not None:
        if time.monotonic() - STATE["t0"] > 300:
            raise RuntimeError("the capture did not end within 300 s")
        return 0.25
    win, views = areas("VIEW_3D")
    view = views[0]
    s = bpy.context.scene.vecset
    if not s.mesh_id:
        raise RuntimeError("the capture failed: %s" % (core.message(),))
    log("captured: azimuth %.1f, elevation %.1f" % (s.azimuth, s.elevation))
    c = core.make_client()
    mask_png, edited_png = test_client.top_fifth_inputs(c, s.mesh_id, s.azimuth, s.elevation,
                                                        s.render_size)
    folder = core.work_dir()
    mask_path = os.path.join(folder, "mask-file.png")
    edited_path = os.path.join(folder, "edited-file.png")
    for path, data in ((mask_path, mask_png), (edited_path, edited_png)):
        with open(path, "wb") as f:
            f.write(data)
    core.use_mask_file(bpy.context, mask_path)
    core.use_edited_file(bpy.context, edited_path)
    with bpy.context.temp_override(window=win, screen=win.screen):
        core.show_images(bpy.context, s.view_image, s.mask_image)
    _, editors = areas("IMAGE_EDITOR")
    editors.sort(key=lambda a: -a.y)
    for a, img in zip(editors, (s.view_image, s.mask_image)):
        a.spaces.active.image = img
    with bpy.context.temp_override(window=win, area=view, region=region(view, "UI")):
        r = bpy.ops.vecset.run("INVOKE_DEFAULT", True)
    log("run %s: %s" % (r, core.running().describe() if core.running() else None))
    bpy.app.timers.register(wait_result, first_interval=1.0)
    return None


@guarded
def wait_result():
    s = bpy.context.scene.vecset
    progress = os.environ.get("VECSET_PROGRESS_SHOT")
    if core.running() is not None and progress and not STATE.get("progress") and \
            s.job_stage in ("edit", "repaint") and s.job_fraction > 0.2:
        win = bpy.context.window_manager.windows[0]
        with bpy.context.temp_override(window=win, screen=win.screen, area=win.screen.areas[0]):
            bpy.ops.screen.screenshot(filepath=progress)
        STATE["progress"] = True
        log("progress screenshot %s (%s)" % (progress, s.job_text))
    if core.running() is not None:
        if time.monotonic() - STATE["t0"] > 900:
            raise RuntimeError("the edit did not end within 900 s")
        return 0.5
    log("job %s %s: %s" % (s.job_id, s.job_state, s.job_text))
    if s.result_object is None:
        raise RuntimeError("no result object: " + s.job_text)
    win, views = areas("VIEW_3D")
    views[0].spaces.active.region_3d.view_location = (0.0, 0.0, 0.4)
    bpy.app.timers.register(shoot, first_interval=1.5)
    return None


@guarded
def shoot():
    win = bpy.context.window_manager.windows[0]
    os.makedirs(os.path.dirname(OUTPUT), exist_ok=True)
    with bpy.context.temp_override(window=win, screen=win.screen, area=win.screen.areas[0]):
        bpy.ops.screen.screenshot(filepath=OUTPUT)
    log("saved %s" % OUTPUT)
    s = bpy.context.scene.vecset
    STATE["names"] = (s.source_object.name, s.result_object.name)
    with bpy.context.temp_override(window=win, screen=win.screen, area=win.screen.areas[0]):
        r = bpy.ops.ed.undo()
    log("undo %s" % r)
    bpy.app.timers.register(undone, first_interval=0.5)


@guarded
def undone():
    source_name, result_name = STATE["names"]
    source = bpy.data.objects.get(source_name)
    if result_name in bpy.data.objects or source is None or source.hide_get():
        raise RuntimeError("the undo left %r (or hid %r)" % (result_name, source_name))
    log("undone: no %r, %r shown" % (result_name, source_name))
    quit_blender(0)


bpy.app.timers.register(setup, first_interval=1.0)
