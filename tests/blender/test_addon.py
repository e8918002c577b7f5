"""The add-on inside Blender, end to end, against a real `vecset serve`.

    blender -b --factory-startup --python-exit-code 1 --python tests/blender/test_addon.py -- \\
        <vecset-binary> <model-dir> <artefact-dir>

tests/blender/run_blender_test.sh starts the server and passes its URL in $VECSET_URL; without it
this script starts one itself. With $BLENDER_USER_SCRIPTS set (the wrapper points it at a
temporary folder) the add-on is installed from a zip of integrations/blender/vecset_edit through
Preferences' installer (on Blender 4.2+ as an extension, into $BLENDER_USER_EXTENSIONS), else it
is enabled from the repository folder.

Checks: blender_manifest.toml validates (`blender --command extension validate` on 4.2+, and
the schema check of tests/blender/manifest_check.py everywhere); the server URL and token are
the add-on's preferences, and a server started with --token answers Check server with the
token and refuses a wrong one; Check server reads the model's camera and, for a toy model, its
notice; the capture (the operator with the scene camera, its upload and render on a worker
thread and applied by the poll; the function with a direction) gives the expected azimuth/elevation
for a transformed object, exports it in its own frame and makes the camera 'vecset view' where
the server's camera sat (the render's X-Vecset-Camera: the model's projection and size, carried
by the object's matrix_world); the server's silhouette of a view and Blender's render of the
same view through that camera (core.match_view_camera) agree (IoU >= 0.98 on the demo and on an
asymmetric object, four views each with the model's camera and one with the explicit
perspective camera, while a mirrored azimuth does not; <artefact-dir>/iou.json and both
silhouettes as PNG); a background job can be cancelled; a whole edit (mask over the top fifth,
the view painted white there) comes back as a new object at the original's matrix_world, the
original hidden, changed inside the masked region and the same outside, with the report's
warnings in the panel, run by the Run operator (the uploads, the job and the download on a
worker thread, the import by the poll); bpy.ops.ed.undo() takes the result away and shows the
original again, bpy.ops.ed.redo() brings it back; the saved .blend does not hold the token, and
a server URL and token that an older version saved in a file are dropped when it is opened.
<artefact-dir>/addon_test.json has every figure.
"""

import importlib
import json
import math
import os
import subprocess
import sys
import threading
import time
import uuid
import zipfile

import addon_utils
import bpy
from mathutils import Matrix, Vector
from mathutils.kdtree import KDTree

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
ADDON_DIR = os.path.join(REPO, "integrations", "blender", "vecset_edit")
DEMO = os.path.join(REPO, "web", "demos", "snowman.glb")
IOU_MIN = 0.98
OFFSET_VIEWS = [(30.0, 15.0), (-120.0, 35.0)]  # the mesh data off its origin and larger
IOU_VIEWS = [(30.0, 15.0), (0.0, 0.0), (-120.0, 35.0), (90.0, -20.0)]
EXPLICIT_VIEW = (30.0, 15.0)  # also with the explicit perspective camera (projection perspective)
EDIT_VIEW = (30.0, 15.0)
SIZE = 256
# A token in the preferences the whole run (the main server ignores it; a second one needs it).
TOKEN = "vecset-test-token-" + uuid.uuid4().hex

FAILURES = []
FIGURES = {}


def check(ok, what):
    """Records a failed check (the script fails at the end) and prints every check."""
    print("[addon-test] %s: %s" % ("ok" if ok else "FAIL", what), flush=True)
    if not ok:
        FAILURES.append(what)
    return ok


def script_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(argv) != 3:
        raise SystemExit("usage: blender -b --factory-startup --python-exit-code 1 --python "
                         "tests/blender/test_addon.py -- <vecset-binary> <model-dir> "
                         "<artefact-dir>")
    return os.path.abspath(argv[0]), os.path.abspath(argv[1]), os.path.abspath(argv[2])


def addon_zip(art):
    """integrations/blender/vecset_edit as a zip (the .py files and the manifest in a folder)."""
    zip_path = os.path.join(art, "vecset_edit.zip")
    with zipfile.ZipFile(zip_path, "w", zipfile.ZIP_DEFLATED) as z:
        for name in sorted(os.listdir(ADDON_DIR)):
            if name.endswith(".py") or name == "blender_manifest.toml":
                z.write(os.path.join(ADDON_DIR, name), "vecset_edit/" + name)
    return zip_path


def validate_manifest():
    """The manifest: Blender's own validator where it has one (4.2+), the schema check always."""
    sys.path.insert(0, HERE)
    import manifest_check
    problems = manifest_check.check_manifest(ADDON_DIR)
    FIGURES["manifest"] = {"schema_check": problems}
    check(not problems, "blender_manifest.toml passes the schema check%s" % (
        (": %s" % problems) if problems else ""))
    if bpy.app.version >= (4, 2, 0):
        r = subprocess.run([bpy.app.binary_path, "--factory-startup", "--command", "extension",
                            "validate", ADDON_DIR], capture_output=True, text=True, timeout=300)
        FIGURES["manifest"]["blender_validate"] = {"exit": r.returncode,
                                                   "output": (r.stdout + r.stderr)[-2000:]}
        check(r.returncode == 0, "blender --command extension validate: exit %d %s" % (
            r.returncode, (r.stdout + r.stderr).strip()[-400:]))
    else:
        print("[addon-test] Blender %s has no `--command extension validate` (4.2+): the schema "
              "check stands for it" % bpy.app.version_string, flush=True)


def install_addon(art):
    """Installs the add-on from a zip (as an extension on 4.2+, else with Preferences' add-on
    installer) or enables it from the repo; returns its package."""
    if os.environ.get("BLENDER_USER_SCRIPTS"):
        zip_path = addon_zip(art)
        if bpy.app.version >= (4, 2, 0):
            bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                     enable_on_install=True)
            name = "bl_ext.user_default.vecset_edit"
            expected = os.environ.get("BLENDER_USER_EXTENSIONS") or os.environ[
                "BLENDER_USER_SCRIPTS"]
            how = "installed as an extension from " + zip_path
        else:
            bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
            bpy.ops.preferences.addon_enable(module="vecset_edit")
            name = "vecset_edit"
            expected = os.environ["BLENDER_USER_SCRIPTS"]
            how = "installed from " + zip_path
    else:
        sys.path.insert(0, os.path.dirname(ADDON_DIR))
        addon_utils.enable("vecset_edit", default_set=True, handle_error=None)
        name, expected = "vecset_edit", ADDON_DIR
        how = "enabled from " + ADDON_DIR
    package = importlib.import_module(name)
    where = os.path.dirname(os.path.abspath(package.__file__))
    check(hasattr(bpy.types.Scene, "vecset") and where.startswith(os.path.abspath(expected)),
          "add-on registered (%s; loaded from %s)" % (how, where))
    check(hasattr(bpy.types, "VECSET_PT_panel"), "the panel is registered")
    prefs = bpy.context.preferences.addons.get(name)
    check(prefs is not None and hasattr(prefs.preferences, "server_url") and
          hasattr(prefs.preferences, "token"), "the server URL and token are add-on preferences")
    for key in ("server_url", "token"):
        check(key not in bpy.types.Scene.bl_rna.properties["vecset"].fixed_type.properties,
              "%s is not a scene setting" % key)
    return package


def check_token(core, test_client):
    """A server started with --token: Check server passes with the preferences' token and is
    refused with a wrong one."""
    server = test_client.Server(token=TOKEN)
    try:
        s = bpy.context.scene.vecset
        core.set_server(server.url, TOKEN)
        check(bpy.ops.vecset.check_server() == {"FINISHED"} and
              not s.server_info.startswith("unreachable"),
              "a --token server: Check server with the preferences' token: " + s.server_info)
        core.set_server(token="wrong-" + TOKEN)
        try:
            r = bpy.ops.vecset.check_server()
        except RuntimeError:  # its ERROR report, raised when called from Python
            r = {"CANCELLED"}
        check(r == {"CANCELLED"} and "token" in s.server_info,
              "a --token server refuses a wrong token: " + s.server_info)
    finally:
        server.stop()
        s = bpy.context.scene.vecset
        s.server_info = ""


def check_undo(source_name, result_name):
    """bpy.ops.ed.undo() takes the result away and shows the original; redo brings it back."""
    check(bpy.ops.ed.undo() == {"FINISHED"}, "bpy.ops.ed.undo()")
    # Undo reads the scene anew: every Python reference to its data is looked up again.
    s = bpy.context.scene.vecset
    source = bpy.data.objects.get(source_name)
    check(result_name not in bpy.data.objects and source is not None and
          not source.hide_get() and not source.hide_render and s.result_object is None,
          "undo: no %r, %r shown again (hidden %s, render hidden %s), no result in the panel" % (
              result_name, source_name, source.hide_get() if source else None,
              source.hide_render if source else None))
    check(bpy.ops.ed.redo() == {"FINISHED"}, "bpy.ops.ed.redo()")
    s = bpy.context.scene.vecset
    source = bpy.data.objects.get(source_name)
    result = bpy.data.objects.get(result_name)
    check(result is not None and source is not None and source.hide_get() and
          s.result_object == result, "redo: %r is back, %r hidden" % (result_name, source_name))
    FIGURES["undo"] = {"source": source_name, "result": result_name}


def check_stale_settings(core, art, url):
    """A file whose scene holds a server URL and token (as older versions saved them) loses
    them when it is opened, and the preferences stay as they were."""
    old_token = "old-file-token-" + uuid.uuid4().hex
    s = bpy.context.scene.vecset
    s["server_url"] = "http://203.0.113.9:8080"
    s["token"] = old_token
    path = os.path.join(art, "stale.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False, compress=False, copy=True)
    with open(path, "rb") as f:
        check(old_token.encode() in f.read(), "a file with a token in its scene (as before)")
    bpy.ops.wm.open_mainfile(filepath=path)
    group = bpy.context.scene.get("vecset")
    check(group is not None and "token" not in group and "server_url" not in group,
          "opening it drops the scene's server URL and token (left: %s)" % (
              list(group.keys()) if group is not None else None,))
    resaved = os.path.join(art, "stale-resaved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=resaved, check_existing=False, compress=False, copy=True)
    with open(resaved, "rb") as f:
        check(old_token.encode() not in f.read(), "saved again, the file holds no token")
    prefs = core.preferences()
    check(prefs.server_url == url and prefs.token == TOKEN,
          "the preferences are not taken from the file (%s)" % prefs.server_url)


def matrix_rows(m):
    return [list(row) for row in m]


def place_camera(cam, obj_matrix, convention, azimuth, elevation):
    """A camera looking along the view (az, el) of an object at obj_matrix (uniform scale)."""
    world = obj_matrix @ Matrix(convention.camera_matrix(azimuth, elevation))
    loc, rot, _ = world.decompose()
    cam.matrix_world = Matrix.Translation(loc) @ rot.to_matrix().to_4x4()


def setup_render(scene, cam):
    scene.camera = cam
    cam.data.sensor_fit = "VERTICAL"
    cam.data.lens_unit = "FOV"
    cam.data.angle_y = math.radians(49.13)
    cam.data.clip_start = 0.01
    cam.data.clip_end = 100.0
    setup_film(scene)


def setup_film(scene):
    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x = r.resolution_y = SIZE
    r.resolution_percentage = 100
    r.film_transparent = True
    r.threads_mode = "FIXED"
    r.threads = 1
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    r.image_settings.color_depth = "8"
    cy = scene.cycles
    cy.device = "CPU"
    cy.samples = 4
    for name, value in (("use_denoising", False), ("max_bounces", 0), ("filter_width", 0.01),
                        ("use_adaptive_sampling", False)):
        if hasattr(cy, name):
            setattr(cy, name, value)
    if hasattr(r, "filter_size"):
        r.filter_size = 0.01


def blender_silhouette(scene, path, png):
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    w, h, ch, px = png.read(path)
    return w, h, bytes(255 if px[i * ch + ch - 1] >= 128 else 0 for i in range(w * h))


def make_asymmetric_object(context):
    """Suzanne with a box on one side and a cone above the other, turned, moved and scaled."""
    import bmesh
    bm = bmesh.new()
    bmesh.ops.create_monkey(bm, matrix=Matrix.Scale(0.3, 4))
    bmesh.ops.create_cube(bm, size=0.16, matrix=Matrix.Translation((0.32, 0.05, 0.12)))
    bmesh.ops.create_cone(bm, cap_ends=True, segments=12, radius1=0.08, radius2=0.0, depth=0.2,
                          matrix=Matrix.Translation((-0.15, 0.1, 0.33)))
    mesh = bpy.data.meshes.new("asymmetric")
    bm.to_mesh(mesh)
    bm.free()
    o = bpy.data.objects.new("asymmetric", mesh)
    context.scene.collection.objects.link(o)
    o.location = (-0.4, 0.8, -0.3)
    o.rotation_euler = (math.radians(-35), math.radians(20), math.radians(-70))
    o.scale = (0.9, 0.9, 0.9)
    context.view_layer.update()
    return o


def make_offset_object(context, source):
    """A copy of source whose mesh data lies off its origin and is 2.5 times larger (the server
    frames it: the model's camera then looks at a point off the origin), at source's transform."""
    mesh = source.data.copy()
    mesh.transform(Matrix.Translation((0.7, -0.4, 0.3)) @ Matrix.Scale(2.5, 4))
    o = bpy.data.objects.new("offset", mesh)
    context.scene.collection.objects.link(o)
    o.matrix_world = source.matrix_world.copy()
    context.view_layer.update()
    return o


def silhouette_iou(context, core, target, target_id, az, el, name, art, c, png,
                   blender_view=None, projection=None):
    """IoU of the server's mask pass at (az, el) and Blender's render through the camera that
    core.match_view_camera places from the server's camera (at blender_view: that view's)."""
    tag = "%s_az%+04d_el%+03d%s" % (name, az, el, "_" + projection if projection else "")
    server_png, camera = c.render_with_camera(target_id, az, el, SIZE, "mask",
                                              projection=projection)
    with open(os.path.join(art, "server_silhouette_%s.png" % tag), "wb") as f:
        f.write(server_png)
    w, h, _, sv = png.decode(server_png)
    sv = bytes(255 if v >= 128 else 0 for v in sv)
    if blender_view:
        camera = c.render_with_camera(target_id, blender_view[0], blender_view[1], 16, "mask",
                                      projection=projection)[1]
    cam = core.match_view_camera(context, camera, target.matrix_world)
    context.scene.camera = cam
    context.view_layer.update()
    bw, bh, bv = blender_silhouette(context.scene,
                                    os.path.join(art, "blender_render_%s.png" % tag), png)
    png.write(os.path.join(art, "blender_silhouette_%s.png" % tag), bw, bh, 1, bv)
    value = iou(sv, bv) if (w, h) == (bw, bh) else 0.0
    return {"object": name, "azimuth": az, "elevation": el, "iou": round(value, 5),
            "projection": camera["projection"], "camera": camera,
            "blender_camera": {"type": cam.data.type, "ortho_scale": cam.data.ortho_scale,
                               "angle_y_deg": math.degrees(cam.data.angle_y)},
            "server_pixels": sum(1 for v in sv if v), "blender_pixels": sum(1 for v in bv if v)}


def iou(a, b):
    inter = sum(1 for x, y in zip(a, b) if x and y)
    union = sum(1 for x, y in zip(a, b) if x or y)
    return inter / union if union else 0.0


def nearest(tree_points, queries):
    tree = KDTree(len(tree_points))
    for i, p in enumerate(tree_points):
        tree.insert(p, i)
    tree.balance()
    return [tree.find(q)[2] for q in queries]


def percentile(values, q):
    if not values:
        return 0.0
    v = sorted(values)
    return v[min(len(v) - 1, int(q * (len(v) - 1) + 0.5))]


def main():
    binary, model, art = script_args()
    os.makedirs(art, exist_ok=True)
    t0 = time.monotonic()
    validate_manifest()
    addon = install_addon(art)  # before test_client, which imports the repository's copy
    sys.path.insert(0, HERE)
    import test_client  # the server helper and the top-fifth inputs
    test_client.BINARY, test_client.MODEL = binary, model
    server = None
    url = os.environ.get("VECSET_URL")
    if not url:
        server = test_client.Server()
        url = server.url
    try:
        run(url, art, test_client, addon)
    finally:
        if server is not None:
            server.stop()
    FIGURES["seconds_total"] = round(time.monotonic() - t0, 1)
    FIGURES["failures"] = FAILURES
    with open(os.path.join(art, "addon_test.json"), "w") as f:
        json.dump(FIGURES, f, indent=2)
    print("[addon-test] %d failure(s); figures in %s" % (
        len(FAILURES), os.path.join(art, "addon_test.json")), flush=True)
    if FAILURES:
        raise RuntimeError("test_addon: %d check(s) failed: %s" % (len(FAILURES), FAILURES))


def run(url, art, test_client, addon):
    convention, core, glb, png = (importlib.import_module(addon.__name__ + "." + name)
                                  for name in ("convention", "core", "glb", "png"))

    context = bpy.context
    scene = context.scene
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    bpy.ops.import_scene.gltf(filepath=DEMO, import_shading="SMOOTH")
    obj = next(o for o in bpy.data.objects if o.type == "MESH")
    obj.name = "snowman"
    obj.location = (0.6, -0.35, 0.2)
    obj.rotation_mode = "XYZ"  # the glTF importer leaves quaternions
    obj.rotation_euler = (math.radians(25), math.radians(-10), math.radians(40))
    obj.scale = (1.3, 1.3, 1.3)
    context.view_layer.update()
    context.view_layer.objects.active = obj
    obj.select_set(True)
    M = obj.matrix_world.copy()
    off_diagonal = max(abs(M[r][k]) for r in range(3) for k in range(3) if r != k)
    check(off_diagonal > 0.3 and abs(M.to_scale()[0] - 1.3) < 1e-6 and M.translation.length > 0.5,
          "the demo is moved, turned and scaled: %s" % [list(map(lambda x: round(x, 3), row))
                                                        for row in M])
    src_vertices = [v.co.copy() for v in obj.data.vertices]

    s = scene.vecset
    s.render_size = SIZE
    s.seed = 7
    check_token(core, test_client)
    prefs = core.set_server(url, TOKEN)
    c = core.make_client()
    check((c.url, c.token) == (url, TOKEN), "the client takes the preferences' URL and token")
    check(bpy.ops.vecset.check_server() == {"FINISHED"}, "Check server: " + s.server_info)
    schema = c.schema()
    model_camera = schema["camera"]
    toy = schema["domain"]["domain"] != "general"
    FIGURES["model"] = {"camera": model_camera, "domain": schema["domain"],
                        "panel": {"model_camera": s.model_camera, "notice": s.domain_notice}}
    check(s.model_camera.startswith(model_camera["projection"]) and
          ("%d px" % model_camera["image_size"]) in s.model_camera,
          "the panel's model camera %r (schema: %s)" % (s.model_camera, model_camera))
    check(s.domain == schema["domain"]["domain"] and
          s.domain_notice == (schema["domain"]["notice"] if toy else ""),
          "the panel's notice before a run: %r (domain %s)" % (s.domain_notice, s.domain))
    if toy:
        check(bool(s.domain_notice), "a toy model shows its notice")

    # The Capture view operator with the scene camera (no viewport under -b).
    cam = bpy.data.objects.new("check camera", bpy.data.cameras.new("check camera"))
    scene.collection.objects.link(cam)
    setup_render(scene, cam)
    place_camera(cam, M, convention, -60.0, 20.0)
    context.view_layer.update()
    s.use_camera = True
    before = s.mesh_id
    # 'EXEC_DEFAULT', True: with the undo step that the operator makes when called from the UI.
    check(bpy.ops.vecset.capture_view("EXEC_DEFAULT", True) == {"FINISHED"},
          "Capture view operator (scene camera)")
    task = core.running()
    check(task is not None and task.kind == "capture" and s.mesh_id == before,
          "the operator returns at once and leaves the upload and the render to a task (%s)" % (
              task.describe() if task else None,))
    core.wait(timeout=300)
    check(task.failure is None and task.thread_id not in (None, threading.main_thread().ident),
          "the capture ran on a worker thread and the poll applied it (%s)" % (task.failure,))
    check(core.running() is None and bool(s.mesh_id) and s.view_image is not None,
          "the capture is in the scene: mesh %s, view %s" % (
              s.mesh_id, s.view_image.name if s.view_image else None))
    check(abs(s.azimuth + 60.0) < 1e-3 and abs(s.elevation - 20.0) < 1e-3,
          "camera view -> azimuth %.4f, elevation %.4f (expected -60, 20)" % (
              s.azimuth, s.elevation))
    s.use_camera = False

    # The capture function with a world direction: the edit's view (30, 15) of the object.
    direction = Vector(convention.world_view_from_angles(matrix_rows(M), *EDIT_VIEW))
    info = core.capture_view(context, obj, direction=direction)
    FIGURES["capture"] = {"direction_world": list(direction), "azimuth": info["azimuth"],
                          "elevation": info["elevation"]}
    check(abs(info["azimuth"] - EDIT_VIEW[0]) < 1e-3 and
          abs(info["elevation"] - EDIT_VIEW[1]) < 1e-3,
          "world direction %s -> azimuth %.4f, elevation %.4f (expected %s)" % (
              tuple(round(x, 4) for x in direction), info["azimuth"], info["elevation"],
              EDIT_VIEW))
    check(info["warning"] == "", "no framing warning for the demo (%r)" % info["warning"])
    # Match view camera: 'vecset view' is where the server's camera sat, carried by M.
    camera = info["camera"]
    check(camera is not None and camera["projection"] == model_camera["projection"],
          "the capture's render says where its camera sat: %s" % (camera,))
    vcam = bpy.data.objects.get(core.VIEW_CAMERA)
    check(vcam is not None and vcam.type == "CAMERA" and info["camera_object"] == vcam and
          vcam.name in scene.objects, "the capture made the camera %r" % core.VIEW_CAMERA)
    eye_world = M @ Vector(convention.gltf_to_blender(camera["eye"]))
    target_world = M @ Vector(convention.gltf_to_blender(camera["target"]))
    up_world = (M.to_3x3() @ Vector(convention.gltf_to_blender(camera["up"]))).normalized()
    cam_dir = (vcam.matrix_world.to_3x3().normalized() @ Vector((0.0, 0.0, -1.0))).normalized()
    cam_up = (vcam.matrix_world.to_3x3().normalized() @ Vector((0.0, 1.0, 0.0))).normalized()
    err_eye = (vcam.matrix_world.translation - eye_world).length
    err_dir = (cam_dir - (target_world - eye_world).normalized()).length
    err_up = (cam_up - up_world).length
    cam_angles = convention.angles_from_world_view(matrix_rows(M), tuple(cam_dir))
    FIGURES["view_camera"] = {"camera": camera, "eye_error": err_eye, "direction_error": err_dir,
                              "up_error": err_up, "type": vcam.data.type,
                              "ortho_scale": vcam.data.ortho_scale,
                              "angle_y_deg": math.degrees(vcam.data.angle_y),
                              "angles": cam_angles}
    check(err_eye < 1e-4 and err_dir < 1e-5 and err_up < 1e-5,
          "'vecset view' sits at the server's eye in the world and looks at its target (errors "
          "%.2g, %.2g, up %.2g)" % (err_eye, err_dir, err_up))
    check(abs(cam_angles[0] - EDIT_VIEW[0]) < 1e-3 and abs(cam_angles[1] - EDIT_VIEW[1]) < 1e-3,
          "'vecset view' looks along azimuth %.4f, elevation %.4f" % cam_angles)
    if camera["projection"] == "orthographic":
        check(vcam.data.type == "ORTHO" and vcam.data.sensor_fit == "VERTICAL" and
              abs(vcam.data.ortho_scale - 2 * camera["ortho_half"] * 1.3) < 1e-5,
              "'vecset view' is orthographic with ortho_scale %.5f (2 x %.4f x the scale 1.3)" % (
                  vcam.data.ortho_scale, camera["ortho_half"]))
    else:
        check(vcam.data.type == "PERSP" and
              abs(math.degrees(vcam.data.angle_y) - camera["fov_deg"]) < 1e-3,
              "'vecset view' is perspective with %.3f degrees" % math.degrees(vcam.data.angle_y))
    check(len(vcam.data.background_images) == 1 and
          vcam.data.background_images[0].image == s.view_image,
          "'vecset view' shows the captured view as its background")
    check(s.view_image is not None and tuple(s.view_image.size) == (SIZE, SIZE),
          "the view image %s" % (tuple(s.view_image.size) if s.view_image else None,))
    mw, mh, mgrey = core.image_bytes(s.mask_image, 1)
    check((mw, mh) == (SIZE, SIZE) and max(mgrey) == 0, "a black mask of the view's size")
    check(info["export"].endswith(".glb"), "exported as glTF binary: " + info["export"])
    exported = glb.read(info["export"])[0].vertices
    demo = glb.read(DEMO)[0].vertices
    lo_e, hi_e = glb.bounds(exported)
    lo_d, hi_d = glb.bounds(demo)
    err = max(abs(a - b) for a, b in zip(lo_e + hi_e, lo_d + hi_d))
    check(len(exported) == len(demo) and err < 1e-5,
          "the export is in the object's own glTF frame (%d vertices, bounds error %.2g)" % (
              len(exported), err))
    colour_of = {tuple(round(x, 5) for x in v): c
                 for v, c in zip(demo, glb.read(DEMO)[0].colors)}
    exported_mesh = glb.read(info["export"])[0]
    colour_err = max(max(abs(a - b) for a, b in zip(c, colour_of[tuple(round(x, 5) for x in v)]))
                     for v, c in zip(exported_mesh.vertices, exported_mesh.colors))
    check(colour_err < 0.01, "the export keeps the vertex colours (max error %.3g)" % colour_err)
    moved = max(abs(obj.matrix_world[r][k] - M[r][k]) for r in range(4) for k in range(4))
    check(moved == 0.0 and obj.select_get(),
          "the object is untouched and still selected")
    mesh_id = s.mesh_id

    # The view convention: the server's silhouette against Blender's render of the same view,
    # for the demo (round about its axis: elevation, roll and framing) and for an asymmetric
    # object (azimuth too), with a mirrored azimuth as a control that must not match.
    asym = make_asymmetric_object(context)
    asym_path = core.export_object(context, asym, os.path.join(art, "asymmetric"))
    asym_id = c.upload(asym_path)["id"]
    views = []
    for target, target_id, name in ((obj, mesh_id, "demo"), (asym, asym_id, "asymmetric")):
        for o in (obj, asym):
            o.hide_render = o is not target
        runs = [(az, el, None) for az, el in IOU_VIEWS] + [EXPLICIT_VIEW + ("perspective",)]
        for az, el, projection in runs:
            v = silhouette_iou(context, core, target, target_id, az, el, name, art, c, png,
                               projection=projection)
            views.append(v)
            check(v["iou"] >= IOU_MIN, "%s: silhouette IoU %.4f at azimuth %g, elevation %g "
                                       "(%s camera)" % (name, v["iou"], az, el, v["projection"]))
            if projection is None:
                check(v["projection"] == model_camera["projection"],
                      "%s: the default render is the model's %s camera" % (name, v["projection"]))
    offset = make_offset_object(context, asym)
    offset_id = c.upload(core.export_object(context, offset, os.path.join(art, "offset")))["id"]
    for o in (obj, asym, offset):
        o.hide_render = o is not offset
    for az, el in OFFSET_VIEWS:
        v = silhouette_iou(context, core, offset, offset_id, az, el, "offset", art, c, png)
        views.append(v)
        reach = math.sqrt(sum(x * x for x in v["camera"]["target"]))
        check(v["iou"] >= IOU_MIN and reach > 0.1,
              "offset: silhouette IoU %.4f at azimuth %g, elevation %g, the camera looking at "
              "%s (%.2f from the origin)" % (v["iou"], az, el,
                                             [round(x, 3) for x in v["camera"]["target"]], reach))
    bpy.data.objects.remove(offset)
    asym.hide_render = False
    control = silhouette_iou(context, core, asym, asym_id, 30.0, 15.0, "control", art, c, png,
                             blender_view=(-30.0, 15.0))
    check(control["iou"] < 0.9, "control: the asymmetric object at azimuth -30 against the "
                                "server's +30 gives IoU %.4f (< 0.9)" % control["iou"])
    obj.hide_render = False
    bpy.data.objects.remove(asym)
    iou_doc = {"views": views, "min_iou": min(v["iou"] for v in views), "threshold": IOU_MIN,
               "control_mirrored_azimuth": control, "engine": scene.render.engine,
               "samples": scene.cycles.samples, "demo_matrix_world": matrix_rows(M),
               "model_camera": model_camera, "size": SIZE, "blender": bpy.app.version_string}
    with open(os.path.join(art, "iou.json"), "w") as f:
        json.dump(iou_doc, f, indent=2)
    FIGURES["iou"] = iou_doc
    bpy.data.objects.remove(cam)

    # Inputs: the mask over the top fifth of the view's silhouette, the view painted white there.
    mask_png, edited_png = test_client.top_fifth_inputs(c, mesh_id, *EDIT_VIEW, size=SIZE)
    mask_path = os.path.join(art, "mask.png")
    edited_path = os.path.join(art, "edited_view.png")
    for path, data in ((mask_path, mask_png), (edited_path, edited_png)):
        with open(path, "wb") as f:
            f.write(data)
    core.use_mask_file(context, mask_path)
    core.use_edited_file(context, edited_path)

    # The background path: the uploads, the job and the download on a thread; the poll (timers
    # do not fire under -b: core.wait runs it here) shows the job. Cancelled at once, before or
    # just after its submission, then once it runs.
    main_thread = threading.main_thread().ident
    task = core.start_edit(context)
    check(bpy.ops.vecset.cancel() == {"FINISHED"}, "Cancel operator at once (%s)" % (
        task.describe(),))
    core.wait(timeout=300)
    check(s.job_state == "cancelled" and task.failure is None,
          "a job cancelled before it ran: %s (%s)" % (s.job_state, s.job_text))
    task = core.start_edit(context)
    start = time.monotonic()
    while core.running() is task and task.job.get("state") != "running":
        core._poll()
        time.sleep(0.1)
        if time.monotonic() - start > 120:
            break
    check(core.running() is task and task.job.get("state") == "running" and
          task.thread_id not in (None, main_thread),
          "Run in the background: job %s %s on a worker thread" % (
              task.job.get("id"), task.job.get("state")))
    check(bpy.ops.vecset.cancel() == {"FINISHED"}, "Cancel operator")
    core.wait(timeout=300)
    check(core.running() is None and s.job_state in ("cancelled", "done"),
          "the background job ended: %s (%s)" % (s.job_state, s.job_text))
    check(obj.name in bpy.data.objects and not obj.hide_get(),
          "a cancelled job leaves the original as it was")

    # The whole edit: the Run operator ('EXEC_DEFAULT', True: with its undo step, as from the
    # UI), its task applied by the poll, which records the result's undo step.
    start = time.monotonic()
    check(bpy.ops.vecset.run("EXEC_DEFAULT", True) == {"FINISHED"}, "Run operator")
    task = core.running()
    check(task is not None and task.kind == "edit", "the edit runs in the background")
    core.wait(timeout=1200)
    seconds = time.monotonic() - start
    progress = task.updates
    check(task.failure is None and task.thread_id not in (None, main_thread),
          "the edit's uploads, job and download ran on a worker thread (%s)" % (task.failure,))
    new = s.result_object
    FIGURES["edit"] = {"seconds": round(seconds, 1), "progress_updates": len(progress),
                       "job": s.job_id, "report": s.report_text.split("\n")}
    print("[addon-test] edit in %.1f s, %d progress updates; %s" % (
        seconds, len(progress), s.report_text.replace("\n", "; ")), flush=True)
    check(new is not None and new.name in bpy.data.objects and new is not obj,
          "a new object: %s" % (new.name if new else None))
    check(len([j for j in progress if j.get("state") == "running"]) > 3,
          "progress seen (%d updates)" % len(progress))
    diff = max(abs(new.matrix_world[r][k] - M[r][k]) for r in range(4) for k in range(4))
    check(diff < 1e-5, "the new object is at the original's matrix_world (max diff %.2g)" % diff)
    check(obj.name in bpy.data.objects and obj.hide_get() and obj.hide_render,
          "the original is hidden, not deleted")
    check(not new.hide_get(), "the result is visible")
    has_colour = (len(getattr(new.data, "color_attributes", [])) > 0 or
                  len(getattr(new.data, "vertex_colors", [])) > 0)
    check(has_colour and any(m is not None for m in new.data.materials),
          "the result has vertex colours and a material (%s)" % [
              m.name for m in new.data.materials if m])
    check("Tokens" in s.report_text and "Seconds" in s.report_text, "report figures in the panel")
    report = json.loads(bpy.data.texts[core.REPORT_TEXT].as_string())
    warnings = report.get("warnings")
    FIGURES["edit"]["warnings"] = warnings
    shown = s.report_warnings.split("\n") if s.report_warnings else []
    check(isinstance(warnings, list) and shown == warnings,
          "the report's warnings in the panel: %r" % (s.report_warnings,))
    if toy:
        check(schema["domain"]["notice"] in (warnings or []),
              "the report warns that the model is a toy model")
    check(core.REPORT_TEXT in bpy.data.texts, "the report is kept as a text block")

    # Geometry in the object frame (Blender +Z is glTF's +Y, the height).
    out_vertices = [v.co.copy() for v in new.data.vertices]
    zs = [v.z for v in src_vertices]
    zmin, zmax = min(zs), max(zs)
    height = zmax - zmin
    cut = zmax - height / 5.0
    margin = 0.1 * height
    top_src = [v for v in src_vertices if v.z > cut]
    low_src = [v for v in src_vertices if v.z < cut - margin]
    low_out = [v for v in out_vertices if v.z < cut - margin]
    d_top = nearest(out_vertices, top_src)  # source's top -> result
    d_low_out = nearest(src_vertices, low_out)  # result's lower part -> source
    d_low_src = nearest(out_vertices, low_src)  # source's lower part -> result
    changed = sum(1 for d in d_top if d > 0.01) / max(1, len(d_top))
    geo = {"height": height, "cut_z": cut, "margin": margin,
           "top_source_vertices": len(top_src),
           "top_changed_fraction_over_0.01": round(changed, 4),
           "top_mean_distance": round(sum(d_top) / max(1, len(d_top)), 5),
           "low_result_to_source_p99": round(percentile(d_low_out, 0.99), 6),
           "low_result_to_source_max": round(max(d_low_out or [0.0]), 6),
           "low_source_to_result_p99": round(percentile(d_low_src, 0.99), 6),
           "low_source_to_result_max": round(max(d_low_src or [0.0]), 6),
           "result_vertices": len(out_vertices), "source_vertices": len(src_vertices),
           "result_top_z": max(v.z for v in out_vertices), "source_top_z": zmax}
    FIGURES["geometry"] = geo
    print("[addon-test] geometry: %s" % json.dumps(geo), flush=True)
    check(changed > 0.3, "inside the masked region the mesh changed (%.0f%% of the source's top "
                         "vertices are over 0.01 from the result)" % (100 * changed))
    check(geo["low_result_to_source_p99"] < 1e-4 and geo["low_result_to_source_max"] < 0.02,
          "outside, the result's vertices lie on the source's (p99 %.2g, max %.2g)" % (
              geo["low_result_to_source_p99"], geo["low_result_to_source_max"]))
    check(geo["low_source_to_result_p99"] < 1e-4 and geo["low_source_to_result_max"] < 0.02,
          "outside, the source's vertices are all kept (p99 %.2g, max %.2g)" % (
              geo["low_source_to_result_p99"], geo["low_source_to_result_max"]))
    out_path = os.path.join(art, "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=out_path, check_existing=False, compress=False)
    print("[addon-test] scene saved to " + out_path, flush=True)
    with open(out_path, "rb") as f:
        saved = f.read()
    check(core.preferences().token == TOKEN and TOKEN.encode() not in saved,
          "the saved .blend (%d bytes) does not hold the token of the preferences" % len(saved))

    check_undo(obj.name, new.name)
    check_stale_settings(core, art, url)


if __name__ == "__main__":
    main()
