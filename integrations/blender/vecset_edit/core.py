"""The add-on's work in functions (bpy): capture a view, prepare the inputs, run the edit, import.

Scripts and tests can call these without the panel:

    from vecset_edit import core
    info = core.capture_view(bpy.context, obj, direction=Vector((0, 1, 0)))   # world direction
    # the camera object 'vecset view' now sees what the model gets: info["camera"]
    core.use_mask_file(bpy.context, "mask.png"); core.use_edited_file(bpy.context, "edited.png")
    new_obj = core.run_edit(bpy.context)                                       # waits
"""

import json
import os
import tempfile
import threading
import time
from array import array

import bpy
from mathutils import Matrix, Vector

from . import client as vclient
from . import convention, glb, png

VIEW_IMAGE = "vecset view"
MASK_IMAGE = "vecset mask"
REPORT_TEXT = "vecset report.json"
VIEW_CAMERA = "vecset view"  # the camera object (and its data) of the captured view


def settings(context=None):
    """The scene's add-on settings (Scene.vecset)."""
    return (context or bpy.context).scene.vecset


def make_client(s):
    """A Client for the settings' server URL and token."""
    return vclient.Client(s.server_url, s.token or None)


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


def refresh_model_info(s, c=None):
    """Reads the server's schema into the settings: the model's camera and domain notice."""
    schema = (c or make_client(s)).schema()
    domain = schema.get("domain") or {}
    s.domain = domain.get("domain", "") or ""
    s.domain_notice = (domain.get("notice", "") or "") if s.domain != "general" else ""
    s.model_camera = describe_camera(schema.get("camera"))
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


def image_bytes(img, channels):
    """(width, height, top-down 8-bit pixels) of a Blender image: 1 = grey (max of RGB), 3 = RGB."""
    w, h = img.size
    c = img.channels
    if w == 0 or h == 0:
        raise RuntimeError("%s: the image has no pixels" % img.name)
    buf = array("f", bytes(4 * w * h * c))
    img.pixels.foreach_get(buf)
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
    image and a black 'vecset mask' of the same size is made to paint on.
    """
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
    c = make_client(s)
    try:
        refresh_model_info(s, c)
    except vclient.VecsetError as e:
        if e.status == 0:
            raise
    folder = work_dir()
    mesh_path = export_object(context, obj, os.path.join(folder, "source"))
    asset = c.upload(mesh_path)
    png_bytes, camera = c.render_with_camera(asset["id"], azimuth, elevation, s.render_size,
                                             "color")
    view_path = os.path.join(folder, "view-%s.png" % asset["id"][:12])
    with open(view_path, "wb") as f:
        f.write(png_bytes)
    view = load_view_image(view_path)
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
    return {"mesh": asset, "azimuth": azimuth, "elevation": elevation, "export": mesh_path,
            "view": view_path, "size": tuple(view.size), "camera": camera,
            "camera_object": cam,
            "warning": framing_warning(obj) if camera is None else ""}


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

def prepare_inputs(context):
    """Writes the mask and the edited view as PNG files; returns (edited path, mask path)."""
    s = settings(context)
    if not s.mesh_id or s.source_object is None:
        raise RuntimeError("capture a view first")
    if s.mask_image is None:
        raise RuntimeError("no mask image: capture a view or load a mask")
    folder = work_dir()
    w, h, grey = image_bytes(s.mask_image, 1)
    if max(grey) < 128:
        raise RuntimeError("the mask is empty: paint it white where the mesh should change")
    mask_path = os.path.join(folder, "mask.png")
    png.write(mask_path, w, h, 1, grey)
    if s.edited_source == "FILE":
        edited_path = bpy.path.abspath(s.edited_path)
        if not edited_path or not os.path.isfile(edited_path):
            raise RuntimeError("edited view: no file at %r" % (s.edited_path,))
    else:
        if s.view_image is None:
            raise RuntimeError("no view image: capture a view first")
        w, h, rgb = image_bytes(s.view_image, 3)
        edited_path = os.path.join(folder, "edited.png")
        png.write(edited_path, w, h, 3, rgb)
    return edited_path, mask_path


def submit_edit(context):
    """Uploads the mask and the edited view and submits the edit job; returns the job object."""
    s = settings(context)
    edited_path, mask_path = prepare_inputs(context)
    s.report_warnings = ""
    c = make_client(s)
    edited = c.upload(edited_path)["id"]
    mask = c.upload(mask_path)["id"]
    params = {"preset": s.preset, "seed": s.seed, "texture": s.texture, "diagnostics": False}
    if s.steps > 0:
        params["edit"] = {"steps": s.steps}
    job = c.submit_edit(s.mesh_id, edited, mask, s.azimuth, s.elevation, **params)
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
    """Submits the edit and waits for it (blocking); returns the new object."""
    s = settings(context)
    job = submit_edit(context)
    c = make_client(s)

    def progress(j):
        update_job(s, j)
        if on_progress:
            on_progress(j)

    job = c.follow(job["id"], on_progress=progress, timeout=timeout)
    if job.get("state") != "done":
        update_job(s, job)
        err = job.get("error") or {}
        raise vclient.VecsetError(0, err.get("code"), "job %s %s: %s" % (
            job["id"], job.get("state"), err.get("message", "")))
    path, report = _download(c, job, work_dir())
    return finish_edit(context, job, path, report)


# -- the edit in the background (the panel's Run) -----------------------------------------------

class Runner:
    """Follows one job in a thread; a bpy.app.timers callback shows its progress and imports."""

    def __init__(self, context, job):
        s = settings(context)
        self.scene = context.scene.name
        self.client = make_client(s)
        self.job_id = job["id"]
        self.job = job
        self.result = None  # (glb path, report) once downloaded
        self.error = None
        self.finished = False
        self.stop = False
        self.started = time.monotonic()
        self.thread = threading.Thread(target=self._run, name="vecset-job", daemon=True)

    def _progress(self, job):
        self.job = job

    def _run(self):
        try:
            job = self.client.follow(self.job_id, on_progress=self._progress,
                                     should_stop=lambda: self.stop)
            self.job = job
            if job.get("state") == "done" and not self.stop:
                self.result = _download(self.client, job, work_dir())
        except Exception as e:  # noqa: BLE001 - shown in the panel
            self.error = e
        finally:
            self.finished = True


_RUNNER = None


def running():
    """The Runner of the job in progress, or None."""
    return _RUNNER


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
    global _RUNNER
    r = _RUNNER
    if r is None:
        return None
    scene = bpy.data.scenes.get(r.scene)
    if scene is None:
        r.stop = True
        _RUNNER = None
        _status(None)
        return None
    s = scene.vecset
    if r.job:
        update_job(s, r.job)
    if not r.finished:
        _status("vecset: job %s %s" % (r.job_id, s.job_text))
        _redraw()
        return 0.25
    _RUNNER = None
    _status(None)
    try:
        if r.error is not None:
            s.job_text = "error: %s" % (r.error,)
        elif r.result is not None:
            with _scene_context(scene) as ctx:
                finish_edit(ctx, r.job, r.result[0], r.result[1])
        elif r.job and r.job.get("state") == "failed":
            s.job_text = "failed: %s" % ((r.job.get("error") or {}).get("message", ""),)
    except Exception as e:  # noqa: BLE001 - shown in the panel
        s.job_text = "import failed: %s" % (e,)
    _redraw()
    return None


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


def start_edit(context):
    """Submits the edit and follows it in the background; returns the job object."""
    global _RUNNER
    if _RUNNER is not None:
        raise RuntimeError("job %s is still running" % _RUNNER.job_id)
    s = settings(context)
    s.report_text = ""
    job = submit_edit(context)
    _RUNNER = Runner(context, job)
    _RUNNER.thread.start()
    if not bpy.app.timers.is_registered(_poll):
        bpy.app.timers.register(_poll, first_interval=0.25)
    return job


def cancel_edit(context):
    """Asks the server to cancel the job in progress (or the panel's last job)."""
    s = settings(context)
    job_id = _RUNNER.job_id if _RUNNER is not None else s.job_id
    if not job_id:
        raise RuntimeError("no job to cancel")
    job = make_client(s).cancel(job_id)
    update_job(s, job)
    return job


def stop_polling():
    """Stops following the job (unregister); the server's job goes on."""
    global _RUNNER
    if _RUNNER is not None:
        _RUNNER.stop = True
        _RUNNER = None
    if bpy.app.timers.is_registered(_poll):
        bpy.app.timers.unregister(_poll)
