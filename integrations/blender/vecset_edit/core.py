"""The add-on's work in functions (bpy): capture a view, prepare the inputs, run the edit, import.

Scripts and tests can call these without the panel:

    from vecset_edit import core
    core.set_server("http://127.0.0.1:8080", token=None)    # the add-on's preferences
    info = core.capture_view(bpy.context, obj, direction=Vector((0, 1, 0)))   # world direction
    # the camera object 'vecset view' now sees what the model gets: info["camera"]
    core.use_mask_file(bpy.context, "mask.png"); core.use_edited_file(bpy.context, "edited.png")
    new_obj = core.run_edit(bpy.context)                                       # waits

The panel's operators do the same in the background (core.start_capture, core.start_edit): the
HTTP requests run on a thread that touches no bpy data, and a bpy.app.timers poll applies what
they bring on the main thread, then records an undo step. core.wait() runs that poll in a
script (background Blender runs no timers).
"""

import json
import os
import tempfile
import threading
import time
import urllib.parse
from array import array

import bpy
from mathutils import Matrix, Vector

from . import client as vclient
from . import convention, glb, png

VIEW_IMAGE = "vecset view"
MASK_IMAGE = "vecset mask"
REPORT_TEXT = "vecset report.json"
VIEW_CAMERA = "vecset view"  # the camera object (and its data) of the captured view


# The add-on's module: "vecset_edit" as a legacy add-on, "bl_ext.<repository>.vecset_edit" as an
# extension (Blender 4.2+); its preferences are found under that name.
PACKAGE = __package__


def settings(context=None):
    """The scene's add-on settings (Scene.vecset): the view, the edit's parameters, the state."""
    return (context or bpy.context).scene.vecset


def preferences(context=None):
    """The add-on's preferences: the server URL and token, kept in Blender's preferences (never
    in a .blend file)."""
    context = context if hasattr(context, "preferences") else bpy.context
    addon = context.preferences.addons.get(PACKAGE) if context.preferences else None
    if addon is None or addon.preferences is None:
        raise RuntimeError("the VecSet-Edit add-on is not enabled (Preferences > Add-ons)")
    return addon.preferences


def set_server(url=None, token=None, context=None):
    """Sets the server URL and/or token in the add-on's preferences (None: left as it is)."""
    prefs = preferences(context)
    if url is not None:
        prefs.server_url = url
    if token is not None:
        prefs.token = token
    return prefs


def is_loopback(url):
    """Whether a server URL names this machine (127.x, localhost, ::1)."""
    url = url.strip()
    if "://" not in url:
        url = "http://" + url
    try:
        host = (urllib.parse.urlsplit(url).hostname or "").lower()
    except ValueError:
        return False
    return host == "localhost" or host == "::1" or host.startswith("127.")


def make_client(context=None, timeout=60.0):
    """A Client for the server URL and token of the add-on's preferences.

    With Blender's online access turned off (4.2+: Preferences > System > Network), only a
    server on this machine is reached.
    """
    prefs = preferences(context)
    url = prefs.server_url
    if not getattr(bpy.app, "online_access", True) and not is_loopback(url):
        raise RuntimeError("Blender's online access is off (Preferences > System > Network): "
                           "only a server on this machine (127.0.0.1, localhost) is reached, "
                           "not %s" % url)
    return vclient.Client(url, prefs.token or None, timeout=timeout)


def work_dir():
    """A folder for exported meshes, renders and results (the session's temporary folder)."""
    base = bpy.app.tempdir or tempfile.gettempdir()
    d = os.path.join(base, "vecset-%d" % os.getpid())
    os.makedirs(d, exist_ok=True)
    return d


def _op_kwargs(op, **kwargs):
    """The keyword arguments that this Blender's operator knows (names change across versions)."""
    known = set(op.get_rna_type().properties.keys())
    return {k: v for k, v in kwargs.items() if k in known}


def gltf_available():
    """Whether the glTF add-on's operators are registered (enabling it when it is installed)."""
    if hasattr(bpy.types, "EXPORT_SCENE_OT_gltf") and hasattr(bpy.types, "IMPORT_SCENE_OT_gltf"):
        return True
    try:
        import addon_utils
        addon_utils.enable("io_scene_gltf2", default_set=False)
    except Exception:  # noqa: BLE001 - not installed: the OBJ / own-reader paths are used
        return False
    return hasattr(bpy.types, "EXPORT_SCENE_OT_gltf") and hasattr(bpy.types, "IMPORT_SCENE_OT_gltf")


def _matrix_list(m):
    return [list(row) for row in m]


# -- the model -----------------------------------------------------------------------------------

def describe_camera(camera):
    """A short line on a camera of the schema or of a render: 'orthographic, 64 px', ..."""
    if not camera:
        return ""
    if camera.get("projection") == "orthographic":
        text = "orthographic"
        if camera.get("ortho_half") and "image_size" not in camera:
            text += ", half height %.3g" % camera["ortho_half"]
    else:
        text = "perspective %.4g\u00b0" % float(camera.get("fov_deg") or convention.FOV_DEG)
    if camera.get("image_size"):
        text += ", %d px" % camera["image_size"]
    return text


def apply_schema(s, schema):
    """Copies a schema's model camera and domain notice into the settings."""
    domain = schema.get("domain") or {}
    s.domain = domain.get("domain", "") or ""
    s.domain_notice = (domain.get("notice", "") or "") if s.domain != "general" else ""
    s.model_camera = describe_camera(schema.get("camera"))


def refresh_model_info(s, c=None):
    """Reads the server's schema into the settings: the model's camera and domain notice."""
    schema = (c or make_client()).schema()
    apply_schema(s, schema)
    return schema


# -- view directions ----------------------------------------------------------------------------

def viewport_direction(context):
    """World view direction of the active 3D viewport (or its camera when it looks through it)."""
    rv3d = None
    space = getattr(context, "space_data", None)
    if space is not None and getattr(space, "type", "") == "VIEW_3D":
        rv3d = space.region_3d
    if rv3d is None:
        screen = getattr(context, "screen", None) or (
            context.window.screen if getattr(context, "window", None) else None)
        for area in (screen.areas if screen else []):
            if area.type == "VIEW_3D":
                rv3d = area.spaces.active.region_3d
                break
    if rv3d is None:
        raise RuntimeError("no 3D viewport: pass a direction or use the scene camera")
    if rv3d.view_perspective == "CAMERA" and context.scene.camera is not None:
        return camera_view_direction(context.scene)
    return (rv3d.view_rotation @ Vector((0.0, 0.0, -1.0))).normalized()


def camera_view_direction(scene):
    """World view direction of the scene camera."""
    cam = scene.camera
    if cam is None:
        raise RuntimeError("the scene has no camera")
    return (cam.matrix_world.to_3x3().normalized() @ Vector((0.0, 0.0, -1.0))).normalized()


# -- export -------------------------------------------------------------------------------------

def _evaluated_mesh(context, obj):
    depsgraph = context.evaluated_depsgraph_get()
    return bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph),
                                           preserve_all_data_layers=True, depsgraph=depsgraph)


def _colours_to_points(mesh):
    """Makes the render colour attribute per vertex (the average of its corners), in place.

    Blender 3.4's glTF exporter reads a per-corner colour attribute by vertex index, which
    scrambles the colours; per-vertex colours are written right by every version.
    """
    attrs = getattr(mesh, "color_attributes", None)
    if attrs is None or len(attrs) == 0:
        return
    index = attrs.render_color_index if attrs.render_color_index >= 0 else attrs.active_color_index
    if index < 0 or attrs[index].domain == "POINT":
        return
    src = attrs[index]
    name, n, loops = src.name, len(mesh.vertices), len(mesh.loops)
    cols = array("f", bytes(16 * loops))
    src.data.foreach_get("color", cols)
    vidx = array("i", bytes(4 * loops))
    mesh.loops.foreach_get("vertex_index", vidx)
    acc = [0.0] * (4 * n)
    count = [0] * n
    for li, v in enumerate(vidx):
        count[v] += 1
        for k in range(4):
            acc[4 * v + k] += cols[4 * li + k]
    avg = array("f", (acc[i] / count[i // 4] if count[i // 4] else 1.0 for i in range(4 * n)))
    attrs.remove(src)
    new = attrs.new(name, "FLOAT_COLOR", "POINT")
    new.data.foreach_set("color", avg)
    attrs.active_color = new
    for i, a in enumerate(attrs):
        if a.name == new.name:
            attrs.render_color_index = i
            attrs.active_color_index = i


def _write_obj(mesh, path):
    """The mesh in the glTF frame as OBJ text (positions, vertex colours where there are)."""
    colors = None
    attr = getattr(mesh, "color_attributes", None)
    attr = attr.active_color if attr is not None and len(attr) else None
    if attr is not None:
        n = len(mesh.vertices)
        acc = [[0.0, 0.0, 0.0, 0] for _ in range(n)]
        if attr.domain == "POINT":
            for i, d in enumerate(attr.data):
                acc[i] = [d.color[0], d.color[1], d.color[2], 1]
        elif attr.domain == "CORNER":
            for loop, d in zip(mesh.loops, attr.data):
                a = acc[loop.vertex_index]
                a[0] += d.color[0]
                a[1] += d.color[1]
                a[2] += d.color[2]
                a[3] += 1
        colors = [(a[0] / a[3], a[1] / a[3], a[2] / a[3]) if a[3] else (1.0, 1.0, 1.0)
                  for a in acc]
    lines = ["# vecset: Blender object frame exported +Y up"]
    for i, v in enumerate(mesh.vertices):
        x, y, z = convention.blender_to_gltf(v.co)
        if colors:
            lines.append("v %.7g %.7g %.7g %.5g %.5g %.5g" % ((x, y, z) + tuple(colors[i])))
        else:
            lines.append("v %.7g %.7g %.7g" % (x, y, z))
    for p in mesh.polygons:
        lines.append("f " + " ".join(str(i + 1) for i in p.vertices))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def export_object(context, obj, path_base):
    """Writes obj alone in its own frame (no transform) as .glb (or .obj); returns the path.

    A copy of the evaluated mesh (modifiers applied) goes on a temporary object at the identity
    transform, which alone is selected for the glTF exporter (+Y up); without the glTF add-on an
    OBJ is written in the same +Y-up frame. The user's object and selection are left as they were.
    """
    mesh = _evaluated_mesh(context, obj)
    if len(mesh.polygons) == 0:
        bpy.data.meshes.remove(mesh)
        raise RuntimeError("%s: no faces to export" % obj.name)
    try:
        if not gltf_available():
            path = path_base + ".obj"
            _write_obj(mesh, path)
            return path
        path = path_base + ".glb"
        _colours_to_points(mesh)
        view_layer = context.view_layer
        tmp = bpy.data.objects.new("vecset export", mesh)
        for i, slot in enumerate(obj.material_slots):
            if slot.material is not None and i < len(tmp.material_slots):
                tmp.material_slots[i].material = slot.material
        context.scene.collection.objects.link(tmp)
        selected = [o for o in view_layer.objects if o.select_get()]
        active = view_layer.objects.active
        try:
            for o in selected:
                o.select_set(False)
            tmp.select_set(True)
            view_layer.objects.active = tmp
            op = bpy.ops.export_scene.gltf
            op(**_op_kwargs(op, filepath=path, check_existing=False, export_format="GLB",
                            use_selection=True, use_visible=False, use_active_collection=False,
                            export_apply=True, export_yup=True, export_animations=False,
                            export_skins=False, export_morph=False, export_cameras=False,
                            export_lights=False, export_extras=False, export_colors=True,
                            export_vertex_color="ACTIVE", export_normals=False,
                            export_materials="EXPORT", export_draco_mesh_compression_enable=False,
                            will_save_settings=False))
        finally:
            bpy.data.objects.remove(tmp)
            for o in selected:
                if o.name in view_layer.objects:
                    o.select_set(True)
            view_layer.objects.active = active
        return path
    finally:
        if mesh.users == 0:
            bpy.data.meshes.remove(mesh)


# -- images -------------------------------------------------------------------------------------

def _remove_image(name):
    img = bpy.data.images.get(name)
    if img is not None:
        bpy.data.images.remove(img)


def load_view_image(path):
    """Loads a PNG as the 'vecset view' image (packed into the .blend)."""
    _remove_image(VIEW_IMAGE)
    img = bpy.data.images.load(path, check_existing=False)
    img.name = VIEW_IMAGE
    try:
        img.pack()
    except RuntimeError:
        pass
    return img


def new_mask_image(width, height):
    """A black 'vecset mask' image of the given size (paint white where the mesh should change)."""
    _remove_image(MASK_IMAGE)
    img = bpy.data.images.new(MASK_IMAGE, width, height, alpha=False, float_buffer=False)
    img.generated_color = (0.0, 0.0, 0.0, 1.0)
    return img


def show_images(context, view, mask):
    """Shows the view and the mask in the screen's Image Editors (paint mode), when there are."""
    screen = getattr(context, "screen", None)
    if screen is None:
        return 0
    editors = [a for a in screen.areas if a.type == "IMAGE_EDITOR"]
    images = [view, mask] if len(editors) >= 2 else [mask]
    for area, img in zip(editors, images):
        space = area.spaces.active
        space.image = img
        try:
            space.ui_mode = "PAINT"
        except (AttributeError, TypeError):
            pass
    return len(editors)


def image_pixels(img):
    """(width, height, channels, bottom-up float pixels) of a Blender image (bpy: main thread)."""
    w, h = img.size
    c = img.channels
    if w == 0 or h == 0:
        raise RuntimeError("%s: the image has no pixels" % img.name)
    buf = array("f", bytes(4 * w * h * c))
    img.pixels.foreach_get(buf)
    return w, h, c, buf


def pixels_max(pixels):
    """The largest colour value (of R, G, B) of image_pixels' answer."""
    _, _, c, buf = pixels
    return max(max(buf[k::c]) for k in range(min(3, c)))


def image_bytes(img, channels):
    """(width, height, top-down 8-bit pixels) of a Blender image: 1 = grey (max of RGB), 3 = RGB."""
    return pixels_bytes(image_pixels(img), channels)


def pixels_bytes(pixels, channels):
    """image_bytes of image_pixels' answer (no bpy: any thread)."""
    w, h, c, buf = pixels
    vals = bytes(min(255, max(0, int(v * 255.0 + 0.5))) for v in buf)
    rgb = bytearray(3 * w * h)
    for k in range(3):
        rgb[k::3] = vals[min(k, c - 1)::c]
    stride = 3 * w
    top = b"".join(rgb[y * stride:(y + 1) * stride] for y in range(h - 1, -1, -1))
    if channels == 3:
        return w, h, top
    grey = bytes(max(r, g, b) for r, g, b in zip(top[0::3], top[1::3], top[2::3]))
    return w, h, grey


def use_mask_file(context, path):
    """Loads a mask picture (white = edit) into the 'vecset mask' image."""
    _remove_image(MASK_IMAGE)
    img = bpy.data.images.load(path, check_existing=False)
    img.name = MASK_IMAGE
    settings(context).mask_image = img
    return img


def use_edited_file(context, path):
    """Takes the edited view from a file instead of the painted render."""
    s = settings(context)
    s.edited_source = "FILE"
    s.edited_path = path


# -- capture ------------------------------------------------------------------------------------

def capture_view(context, obj=None, direction=None, angles=None, use_camera=None):
    """Exports obj, uploads it and renders the edit's view of it; returns a summary dict.

    The view: angles=(azimuth, elevation) as given, or a world-space view direction (a 3-vector
    from the eye into the scene), or the scene camera's (use_camera) or the viewport's direction,
    turned into obj's frame and snapped by the settings. The render becomes the 'vecset view'
    image and a black 'vecset mask' of the same size is made to paint on. This waits for the
    server; start_capture does the same in the background.
    """
    task = _capture_task(context, obj, direction, angles, use_camera)
    task.run_here()
    return _finish(task)


def start_capture(context, obj=None, direction=None, angles=None, use_camera=None,
                  undo_step=False):
    """capture_view in the background: the export here, the upload and the render on a thread,
    the images and the view camera by the timer's poll (then an undo step when undo_step);
    returns the Task."""
    return _start(_capture_task(context, obj, direction, angles, use_camera,
                                "VecSet-Edit: capture view" if undo_step else None))


def _capture_task(context, obj, direction, angles, use_camera, undo=None):
    """The capture as a Task: what needs bpy (the view's angles, the export) is done here."""
    if _TASK is not None:
        raise RuntimeError("%s is still running" % _TASK.describe())
    s = settings(context)
    obj = obj or context.active_object
    if obj is None:
        raise RuntimeError("select the object to edit")
    matrix = obj.matrix_world.copy()
    if angles is not None:
        azimuth, elevation = convention.snap_angles(angles[0], angles[1], 0.0)
    else:
        if direction is None:
            use_camera = s.use_camera if use_camera is None else use_camera
            direction = (camera_view_direction(context.scene) if use_camera
                         else viewport_direction(context))
        azimuth, elevation = convention.angles_from_world_view(
            _matrix_list(matrix), tuple(direction), s.snap if s.use_snap else 0.0)
    c = make_client(context)
    folder = work_dir()
    mesh_path = export_object(context, obj, os.path.join(folder, "source"))
    size = s.render_size

    def work(task):
        task.status = "reading the server's schema"
        schema = None
        try:
            schema = c.schema()
        except vclient.VecsetError as e:
            if e.status == 0:
                raise
        task.status = "uploading %s" % os.path.basename(mesh_path)
        asset = c.upload(mesh_path)
        task.status = "rendering the view"
        png_bytes, camera = c.render_with_camera(asset["id"], azimuth, elevation, size, "color")
        view_path = os.path.join(folder, "view-%s.png" % asset["id"][:12])
        with open(view_path, "wb") as f:
            f.write(png_bytes)
        return {"schema": schema, "asset": asset, "camera": camera, "view": view_path}

    obj_name = obj.name

    def apply(ctx, got):
        return _capture_apply(ctx, obj_name, matrix, azimuth, elevation, mesh_path, got)

    return Task("capture", context.scene.name, work, apply, undo,
                "capture of %s" % obj_name)


def _capture_apply(context, obj_name, matrix, azimuth, elevation, mesh_path, got):
    """Puts a capture's render in the scene: the images, the settings, the view camera."""
    s = settings(context)
    obj = bpy.data.objects.get(obj_name)
    if obj is None:
        raise RuntimeError("the object %r is gone" % obj_name)
    if got["schema"] is not None:
        apply_schema(s, got["schema"])
    asset, camera = got["asset"], got["camera"]
    view = load_view_image(got["view"])
    mask = new_mask_image(view.size[0], view.size[1])
    s.source_object = obj
    s.source_matrix = [matrix[r][c_] for c_ in range(4) for r in range(4)]
    s.mesh_id = asset["id"]
    s.azimuth = azimuth
    s.elevation = elevation
    s.view_image = view
    s.mask_image = mask
    s.view_camera = json.dumps(camera) if camera else ""
    s.job_id = ""
    s.job_state = ""
    s.job_text = ""
    s.report_text = ""
    s.report_warnings = ""
    # Match view camera: a Blender camera where the server's camera sat, around the object.
    cam = match_view_camera(context, camera, matrix, view) if camera else None
    show_images(context, view, mask)
    warning = framing_warning(obj) if camera is None else ""
    say("INFO", "view at azimuth %.1f, elevation %.1f: paint 'vecset mask' white where the mesh "
                "should change" % (azimuth, elevation))
    if warning:
        say("WARNING", warning)
    return {"mesh": asset, "azimuth": azimuth, "elevation": elevation, "export": mesh_path,
            "view": got["view"], "size": tuple(view.size), "camera": camera,
            "camera_object": cam, "warning": warning}


def view_camera(s):
    """The captured view's camera (the render's X-Vecset-Camera, glTF frame), or None."""
    try:
        return json.loads(s.view_camera) if s.view_camera else None
    except ValueError:
        return None


def camera_world_matrix(matrix, camera):
    """matrix_world of a Blender camera where a render's camera sat, for an object at matrix.

    The camera's placement in the object's frame (convention.placed_camera_matrix) carried by
    the object's matrix_world, with the scale taken out (exact for a uniform scale).
    """
    world = matrix @ Matrix(convention.placed_camera_matrix(camera))
    loc, rot, _ = world.decompose()
    return Matrix.Translation(loc) @ rot.to_matrix().to_4x4()


def match_view_camera(context, camera, matrix, view_image=None):
    """Creates or updates the camera object 'vecset view' to see what the model gets.

    camera: a render's camera (client.parse_camera), matrix: the object's matrix_world at the
    capture. The camera gets the render's projection (orthographic with ortho_scale = 2
    ortho_half times the object's scale, or perspective with its vertical angle) and, with
    view_image, that picture as its background (in front, half transparent: looking through
    the camera shows whether the picture lines up). Returns the camera object.
    """
    cam = bpy.data.objects.get(VIEW_CAMERA)
    if cam is None or cam.type != "CAMERA":
        data = bpy.data.cameras.get(VIEW_CAMERA) or bpy.data.cameras.new(VIEW_CAMERA)
        cam = bpy.data.objects.new(VIEW_CAMERA, data)
    if cam.name not in context.scene.objects:
        context.scene.collection.objects.link(cam)
    scale = abs(matrix.to_3x3().determinant()) ** (1.0 / 3.0)
    data = cam.data
    for name, value in convention.placed_camera_data(camera, scale).items():
        setattr(data, name, value)
    data.shift_x = data.shift_y = 0.0
    cam.matrix_world = camera_world_matrix(matrix, camera)
    if view_image is not None:
        data.show_background_images = True
        bg = data.background_images[0] if len(data.background_images) else (
            data.background_images.new())
        bg.source = "IMAGE"
        bg.image = view_image
        bg.alpha = 0.5
        bg.frame_method = "FIT"
        bg.display_depth = "FRONT"
    return cam


def look_through_view_camera(context):
    """Shows the 3D viewport through 'vecset view' (its local camera; the scene's is kept)."""
    cam = bpy.data.objects.get(VIEW_CAMERA)
    if cam is None or cam.type != "CAMERA":
        raise RuntimeError("no '%s' camera: capture a view first" % VIEW_CAMERA)
    space = getattr(context, "space_data", None)
    if space is None or getattr(space, "type", "") != "VIEW_3D":
        screen = getattr(context, "screen", None)
        space = next((a.spaces.active for a in (screen.areas if screen else [])
                      if a.type == "VIEW_3D"), None)
    if space is None:
        raise RuntimeError("no 3D viewport to look through the camera")
    space.use_local_camera = True
    space.camera = cam
    space.region_3d.view_perspective = "CAMERA"
    return cam


def framing_warning(obj):
    """A hint when the object's own frame does not suit the explicit camera, else ''.

    Only for a server that does not place the model's camera about the object (no
    X-Vecset-Camera): its camera looks at the object's origin from 1.8 units with a 49 degree
    field of view, so geometry about one unit across around the origin fills the view (the
    demos span [-0.5, 0.5]).
    """
    corners = [tuple(c) for c in obj.bound_box]
    reach = max(abs(x) for c in corners for x in c)
    extent = max(max(c[i] for c in corners) - min(c[i] for c in corners) for i in range(3))
    if reach > 0.8:
        return ("%s reaches %.2f from its origin in its own frame: parts fall outside the "
                "view (about 0.8); scale the mesh data to about 1 across around the origin "
                "(Apply Scale, Origin to Geometry)" % (obj.name, reach))
    if extent < 0.25:
        return ("%s is %.2f across in its own frame: small in the view; scale the mesh data "
                "to about 1 across (Apply Scale)" % (obj.name, extent))
    return ""


def source_matrix(s):
    """The captured object's matrix_world (stored column by column)."""
    m = list(s.source_matrix)
    return Matrix([[m[c * 4 + r] for c in range(4)] for r in range(4)])


# -- the edit -----------------------------------------------------------------------------------

def _edit_plan(context):
    """What the edit needs from bpy, read here: the pixels of the mask and of the painted view
    (or the edited view's file), the capture and the parameters; checks them."""
    s = settings(context)
    if not s.mesh_id or s.source_object is None:
        raise RuntimeError("capture a view first")
    if s.mask_image is None:
        raise RuntimeError("no mask image: capture a view or load a mask")
    mask = image_pixels(s.mask_image)
    if pixels_max(mask) < 127.5 / 255.0:
        raise RuntimeError("the mask is empty: paint it white where the mesh should change")
    plan = {"folder": work_dir(), "mask": mask, "edited_path": None, "edited": None,
            "mesh": s.mesh_id, "azimuth": s.azimuth, "elevation": s.elevation,
            "params": {"preset": s.preset, "schedule": s.schedule, "seed": s.seed,
                       "texture": s.texture, "diagnostics": False}}
    if s.steps > 0:
        plan["params"]["edit"] = {"steps": s.steps}
    if s.edited_source == "FILE":
        edited_path = bpy.path.abspath(s.edited_path)
        if not edited_path or not os.path.isfile(edited_path):
            raise RuntimeError("edited view: no file at %r" % (s.edited_path,))
        plan["edited_path"] = edited_path
    else:
        if s.view_image is None:
            raise RuntimeError("no view image: capture a view first")
        plan["edited"] = image_pixels(s.view_image)
    return plan


def _write_inputs(plan):
    """Writes the plan's mask and painted view as PNG files (no bpy); returns (edited, mask)."""
    w, h, grey = pixels_bytes(plan["mask"], 1)
    mask_path = os.path.join(plan["folder"], "mask.png")
    png.write(mask_path, w, h, 1, grey)
    edited_path = plan["edited_path"]
    if edited_path is None:
        w, h, rgb = pixels_bytes(plan["edited"], 3)
        edited_path = os.path.join(plan["folder"], "edited.png")
        png.write(edited_path, w, h, 3, rgb)
    return edited_path, mask_path


def prepare_inputs(context):
    """Writes the mask and the edited view as PNG files; returns (edited path, mask path)."""
    return _write_inputs(_edit_plan(context))


def _upload_and_submit(c, plan, task=None):
    """Writes and uploads the inputs and submits the edit job (no bpy); returns the job."""
    if task:
        task.status = "writing the inputs"
    edited_path, mask_path = _write_inputs(plan)
    if task:
        task.status = "uploading the edited view"
    edited = c.upload(edited_path)["id"]
    if task:
        task.status = "uploading the mask"
    mask = c.upload(mask_path)["id"]
    if task:
        task.status = "submitting the edit"
    return c.submit_edit(plan["mesh"], edited, mask, plan["azimuth"], plan["elevation"],
                         **plan["params"])


def submit_edit(context):
    """Uploads the mask and the edited view and submits the edit job; returns the job object."""
    s = settings(context)
    plan = _edit_plan(context)
    s.report_warnings = ""
    job = _upload_and_submit(make_client(context), plan)
    s.job_id = job["id"]
    update_job(s, job)
    return job


def update_job(s, job):
    """Copies a job object's progress into the settings shown by the panel."""
    state = job.get("state", "")
    s.job_state = state
    s.job_text = vclient.describe_progress(job)
    steps = job.get("steps") or 0
    s.job_fraction = (float(job.get("step") or 0) / steps) if steps else 0.0
    s.job_stage = job.get("stage") or ""
    if state == "queued":
        pos = job.get("queue_position")
        s.job_detail = "queued" + ("" if pos is None else ", position %d" % pos)
    elif state == "running":
        s.job_detail = s.job_stage + (" %s/%s" % (job.get("step", 0), steps) if steps else "")
    else:
        s.job_detail = state
    eta = job.get("eta_s")
    s.job_eta = "" if eta is None or state != "running" else "%.0f s" % eta


def summarize_report(report):
    """The report's main figures as short (label, value) pairs."""
    rows = []
    tok = report.get("edit", {}).get("tokens", {})
    if tok:
        rows.append(("Tokens", "%s \u2192 %s" % (tok.get("source"), tok.get("output"))))
        rows.append(("Edited", "%s, kept %s" % (tok.get("editable"), tok.get("preserved"))))
        rows.append(("Seeds", "%s, pruned %s" % (tok.get("seeds"), tok.get("pruned"))))
    sec = report.get("seconds", {})
    if "total" in sec:
        rows.append(("Seconds", "%.1f" % sec["total"]))
        if "repaint" in sec:
            rows.append(("Repaint", "%.1f s" % sec["repaint"]))
    out = report.get("output", {})
    if out:
        rows.append(("Mesh", "%s v %s f" % (out.get("vertices"), out.get("faces"))))
    keep = report.get("keep_source", {})
    if "source_faces_kept" in keep:
        rows.append(("Kept", "%s/%s f" % (keep.get("source_faces_kept"),
                                          keep.get("source_faces"))))
    return rows


def report_warnings(report):
    """The report's warnings (sentences: a toy model given a mesh, a camera mismatch)."""
    warnings = report.get("warnings") if isinstance(report, dict) else None
    return [w.replace("\n", " ") for w in (warnings or []) if isinstance(w, str) and w]


def _vertex_colour_material(name):
    """A material whose base colour is the mesh's 'Col' colour attribute."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    bsdf = next((n for n in nodes if n.type == "BSDF_PRINCIPLED"), None)
    kind = "ShaderNodeVertexColor" if hasattr(bpy.types, "ShaderNodeVertexColor") else None
    if bsdf is not None and kind:
        col = nodes.new(kind)
        col.layer_name = "Col"
        mat.node_tree.links.new(col.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def _import_glb_own(context, path, name):
    """Builds objects from a .glb with the add-on's own reader (no glTF add-on)."""
    objs = []
    for part in glb.read(path):
        mesh = bpy.data.meshes.new(name)
        verts = [convention.gltf_to_blender(v) for v in part.vertices]
        mesh.from_pydata(verts, [], part.triangles)
        if part.colors and hasattr(mesh, "color_attributes"):
            attr = mesh.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
            for d, col in zip(attr.data, part.colors):
                d.color = (col[0], col[1], col[2], 1.0)
            mesh.materials.append(_vertex_colour_material(name))
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
        context.scene.collection.objects.link(obj)
        objs.append(obj)
    return objs


def _import_glb(context, path, name):
    """The objects a .glb file makes: the glTF importer's, or the own reader's without it."""
    if gltf_available():
        before = set(bpy.data.objects)
        try:
            op = bpy.ops.import_scene.gltf
            # SMOOTH: Debian 12's importer fails in its NORMALS path with numpy >= 1.24.
            op(**_op_kwargs(op, filepath=path, merge_vertices=False, import_shading="SMOOTH"))
            new = [o for o in bpy.data.objects if o not in before]
            if new:
                return new
        except Exception as e:  # noqa: BLE001 - fall back to the own reader
            print("vecset: the glTF importer failed (%s); using the add-on's reader" % (e,))
            for o in [o for o in bpy.data.objects if o not in before]:
                bpy.data.objects.remove(o)
    return _import_glb_own(context, path, name)


def import_result(context, path, source, matrix, name=None):
    """Imports result.glb at the original's matrix_world, hides the original; returns the object."""
    name = name or (source.name + " edit")
    new = _import_glb(context, path, name)
    if not new:
        raise RuntimeError("%s: the import made no object" % path)
    roots = [o for o in new if o.parent is None or o.parent not in new]
    collections = list(source.users_collection) or [context.scene.collection]
    for o in new:
        for col in list(o.users_collection):
            col.objects.unlink(o)
        for col in collections:
            col.objects.link(o)
    for o in roots:
        o.matrix_world = matrix @ o.matrix_world
    meshes = [o for o in new if o.type == "MESH"]
    result = meshes[0] if meshes else roots[0]
    result.name = name
    if result.type == "MESH" and source.type == "MESH":
        if not any(m is not None for m in result.data.materials):
            for m in source.data.materials:
                result.data.materials.append(m)
        polys = source.data.polygons
        if len(polys) and 2 * sum(1 for p in polys if p.use_smooth) > len(polys):
            result.data.polygons.foreach_set("use_smooth", [True] * len(result.data.polygons))
            result.data.update()
    source.hide_set(True)
    source.hide_render = True
    for o in context.view_layer.objects:
        o.select_set(False)
    for o in new:
        o.select_set(True)
    context.view_layer.objects.active = result
    return result


def finish_edit(context, job, glb_path, report):
    """Imports the result of a finished job and fills in the panel's figures."""
    s = settings(context)
    update_job(s, job)
    if report is not None:
        text = bpy.data.texts.get(REPORT_TEXT) or bpy.data.texts.new(REPORT_TEXT)
        text.clear()
        text.write(json.dumps(report, indent=2))
        s.report_text = "\n".join("%s\t%s" % row for row in summarize_report(report))
        s.report_warnings = "\n".join(report_warnings(report))
    result = import_result(context, glb_path, s.source_object, source_matrix(s))
    s.result_object = result
    return result


def _download(c, job, folder):
    path = os.path.join(folder, "result-%s.glb" % job["id"])
    c.download(job["id"], "result.glb", path)
    report = None
    if "report.json" in (job.get("files") or []):
        report = json.loads(c.download(job["id"], "report.json").decode("utf-8"))
    return path, report


def run_edit(context, timeout=None, on_progress=None):
    """Submits the edit and waits for it (blocking); returns the new object.

    on_progress(job) is called on every update of the job; timeout: seconds (None: no limit).
    start_edit does the same in the background.
    """
    task = _edit_task(context, timeout=timeout, on_progress=on_progress)
    task.run_here()
    new = _finish(task)
    if new is None:
        job = task.job or {}
        err = job.get("error") or {}
        raise vclient.VecsetError(0, err.get("code"), "job %s %s: %s" % (
            job.get("id"), job.get("state"), err.get("message", "")))
    return new


def start_edit(context, undo_step=False):
    """Submits the edit and follows it in the background; returns the Task.

    Here: the mask's and the painted view's pixels are read. On a thread: the PNG files are
    written, uploaded and the job submitted and followed (its object in Task.job as it comes,
    the panel showing it), the result downloaded. The timer's poll then imports the result (and
    records an undo step when undo_step).
    """
    return _start(_edit_task(context, undo="VecSet-Edit: edit result" if undo_step else None))


def _edit_task(context, timeout=None, on_progress=None, undo=None):
    if _TASK is not None:
        raise RuntimeError("%s is still running" % _TASK.describe())
    s = settings(context)
    plan = _edit_plan(context)
    c = make_client(context)
    s.report_text = ""
    s.report_warnings = ""
    s.job_id = ""
    s.job_state = ""
    s.job_text = "starting"

    def work(task):
        job = _upload_and_submit(c, plan, task)
        task.status = "following job %s" % job["id"]
        with task.lock:
            task.job, task.job_id = job, job["id"]
            cancel = task.cancel_requested
        task.updates.append(job)
        if on_progress:
            on_progress(job)
        if cancel:
            try:
                task.job = c.cancel(job["id"])
            except vclient.VecsetError as e:
                if e.status != 409:  # 409: it has ended already
                    raise

        def progress(j):
            task.job = j
            task.updates.append(j)
            if on_progress:
                on_progress(j)

        job = c.follow(job["id"], on_progress=progress, should_stop=lambda: task.stop,
                       timeout=timeout)
        task.job = job
        if job.get("state") == "done" and not task.stop:
            task.status = "downloading the result of job %s" % job["id"]
            return job, _download(c, job, plan["folder"])
        return job, None

    def apply(ctx, got):
        job, files = got
        s = settings(ctx)
        s.job_id = job.get("id", "")
        if files is not None:
            result = finish_edit(ctx, job, files[0], files[1])
            say("INFO", "job %s done: %s" % (job.get("id"), result.name))
            return result
        update_job(s, job)
        if job.get("state") == "failed":
            s.job_text = "failed: %s" % ((job.get("error") or {}).get("message", ""),)
            say("ERROR", "job %s %s" % (job.get("id"), s.job_text))
        return None

    return Task("edit", context.scene.name, work, apply, undo, "the edit of %s" % (
        s.source_object.name,))


# -- work in the background ---------------------------------------------------------------------

_TASK = None
_MESSAGE = None


class Task:
    """Work on a thread (HTTP and files, never bpy data) whose result is applied on the main
    thread, by the bpy.app.timers poll (or at once by run_here, for the blocking functions).

    work(task) -> result runs on the thread; apply(context, result) -> value in the scene, on
    the main thread, then an undo step named `undo` is recorded (None: none). The thread writes
    status (a sentence) and, for an edit, job (the job object as it comes) and updates.
    """

    def __init__(self, kind, scene, work, apply, undo, title):
        self.kind = kind  # "capture" or "edit"
        self.scene = scene  # the scene's name
        self.work = work
        self.apply = apply
        self.undo = undo
        self.title = title
        self.status = "starting"
        self.job = {}
        self.job_id = None
        self.updates = []
        self.lock = threading.Lock()
        self.cancel_requested = False  # an edit cancelled before its job was submitted
        self.stop = False  # abandoned: the thread stops following, nothing is applied
        self.finished = False
        self.result = None
        self.error = None  # the thread's exception
        self.value = None  # what apply gave
        self.failure = None  # the thread's or apply's exception, once applied
        self.started = time.monotonic()
        self.thread = None
        self.thread_id = None  # the thread the work ran on

    def describe(self):
        """A line for the status bar and the panel."""
        if self.kind == "edit" and self.job:
            return "job %s %s" % (self.job.get("id"), vclient.describe_progress(self.job))
        return "%s: %s" % (self.title, self.status)

    def _run(self):
        self.thread_id = threading.get_ident()
        try:
            self.result = self.work(self)
        except Exception as e:  # noqa: BLE001 - applied as the task's failure
            self.error = e
        finally:
            self.finished = True

    def start(self):
        self.thread = threading.Thread(target=self._run, name="vecset-" + self.kind,
                                       daemon=True)
        self.thread.start()

    def run_here(self):
        """Runs the work on this thread (the blocking functions)."""
        self._run()


def running():
    """The Task in progress in the background (capture or edit), or None."""
    return _TASK


def message():
    """(level, text) of the last background task's message: "INFO", "WARNING" or "ERROR"."""
    return _MESSAGE


def error_text(e):
    """An exception as a sentence (an API error's message and exit code)."""
    if isinstance(e, vclient.VecsetError):
        return e.message if e.code is None else "%s (code %s)" % (e.message, e.code)
    return str(e) or type(e).__name__


def say(level, text):
    """Keeps a message for the panel (and prints it)."""
    global _MESSAGE
    _MESSAGE = (level, text)
    print("vecset: %s: %s" % (level.lower(), text))


def _start(task):
    global _TASK, _MESSAGE
    _MESSAGE = None
    _TASK = task
    task.start()
    if not bpy.app.timers.is_registered(_poll):
        bpy.app.timers.register(_poll, first_interval=0.25)
    return task


def _finish(task, scene=None):
    """Applies a finished task in its scene and records its undo step; returns apply's value
    (raises the thread's or apply's exception)."""
    scene = scene or bpy.data.scenes.get(task.scene)
    if scene is None:
        raise RuntimeError("the scene %r is gone" % task.scene)
    if task.error is not None:
        raise task.error
    with _scene_context(scene) as ctx:
        task.value = task.apply(ctx, task.result)
        if task.undo and task.value is not None:
            _undo_push(task.undo)
    return task.value


def _undo_push(name):
    try:
        bpy.ops.ed.undo_push(message=name)
    except RuntimeError as e:  # no window to record it in
        print("vecset: no undo step for %s: %s" % (name, e))


def _status(text):
    wm = bpy.context.window_manager
    for win in (wm.windows if wm else []):
        try:
            if hasattr(bpy.context, "temp_override"):
                with bpy.context.temp_override(window=win):
                    win.workspace.status_text_set(text)
            else:
                win.workspace.status_text_set(text)
        except Exception:  # noqa: BLE001 - no status bar in this context
            pass


def _redraw():
    wm = bpy.context.window_manager
    for win in (wm.windows if wm else []):
        for area in win.screen.areas:
            if area.type in ("VIEW_3D", "IMAGE_EDITOR"):
                area.tag_redraw()


def _poll():
    """The timer: shows the task's progress; once it has finished, applies it."""
    global _TASK
    t = _TASK
    if t is None:
        return None
    scene = bpy.data.scenes.get(t.scene)
    if scene is None:
        t.stop = True
        _TASK = None
        _status(None)
        return None
    s = scene.vecset
    job = t.job
    if job and job is not getattr(t, "shown", None):
        t.shown = job
        s.job_id = job.get("id", "")
        update_job(s, job)
    if not t.finished:
        if t.kind == "edit" and not job and s.job_detail != t.status:
            s.job_text = s.job_detail = t.status
        _status("vecset: " + t.describe())
        _redraw()
        return 0.25
    _TASK = None
    _status(None)
    try:
        _finish(t, scene)
    except Exception as e:  # noqa: BLE001 - shown in the panel
        t.failure = e
        text = error_text(e)
        say("ERROR", "%s: %s" % (t.title, text))
        if t.kind == "edit":
            s = scene.vecset
            s.job_text = ("import failed: %s" if t.error is None else "error: %s") % (text,)
    _redraw()
    return None


def wait(timeout=None, interval=0.1):
    """Runs the timer's poll here until the background task has been applied, for scripts and
    background Blender (which runs no timers); returns the Task (its value and failure), or
    None when there was none."""
    t = _TASK
    start = time.monotonic()
    while _TASK is t and t is not None:
        if _poll() is None:
            break
        if timeout is not None and time.monotonic() - start > timeout:
            raise TimeoutError("%s: not done within %g s" % (t.describe(), timeout))
        time.sleep(interval)
    if _TASK is None and bpy.app.timers.is_registered(_poll):
        bpy.app.timers.unregister(_poll)
    return t


class _scene_context:
    """bpy.context with a window showing `scene`, for operators called from a timer."""

    def __init__(self, scene):
        self.scene = scene
        self.override = None

    def __enter__(self):
        wm = bpy.context.window_manager
        win = next((w for w in (wm.windows if wm else []) if w.scene == self.scene), None)
        if win is not None and hasattr(bpy.context, "temp_override"):
            self.override = bpy.context.temp_override(window=win, scene=self.scene)
            self.override.__enter__()
        return bpy.context

    def __exit__(self, *exc):
        if self.override is not None:
            self.override.__exit__(*exc)
        return False


def cancel_edit(context):
    """Cancels the background task: an edit's job on the server (the panel's last job when none
    runs here), or abandons a capture. Returns the job object (None for a capture or a job not
    submitted yet, which is cancelled once it is)."""
    global _TASK
    s = settings(context)
    t = _TASK
    if t is not None and t.kind == "capture":
        t.stop = True
        _TASK = None
        _status(None)
        say("WARNING", "%s cancelled" % t.title)
        return None
    if t is not None:
        with t.lock:
            job_id = t.job_id
            if job_id is None:
                t.cancel_requested = True
        if job_id is None:
            s.job_text = "cancelling (once submitted)"
            return None
    else:
        job_id = s.job_id
    if not job_id:
        raise RuntimeError("no job to cancel")
    job = make_client(context).cancel(job_id)
    update_job(s, job)
    return job


def stop_polling():
    """Stops following the background task (unregister); the server's job goes on."""
    global _TASK
    if _TASK is not None:
        _TASK.stop = True
        _TASK = None
    if bpy.app.timers.is_registered(_poll):
        bpy.app.timers.unregister(_poll)


@bpy.app.handlers.persistent
def abandon_on_load(*_args):
    """Stops following the background task when another file is opened (load_pre): its result
    belongs to the scene it was started in. The server's job goes on."""
    t = _TASK
    if t is not None:
        stop_polling()
        _status(None)
        say("WARNING", "%s is no longer followed: another file was opened (the server's job "
                       "goes on)" % t.title)


# -- settings that older versions kept in the scene ---------------------------------------------

STALE_KEYS = ("server_url", "token")


@bpy.app.handlers.persistent
def forget_stale_settings(*_args):
    """Removes the server URL and token that older versions of the add-on saved in the scene
    (load_post): they now live in the add-on's preferences, and a file's are not taken over,
    so that opening a .blend never changes which server the add-on talks to."""
    for scene in bpy.data.scenes:
        group = scene.get("vecset")
        if group is None:
            continue
        for key in STALE_KEYS:
            if key in group:
                del group[key]
