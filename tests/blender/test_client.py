"""Tests of the Blender add-on's Blender-free modules against a real `vecset serve`.

    python3 tests/blender/test_client.py [<vecset-binary> <model-dir>] [unittest options]

The binary and model default to $VECSET_BINARY / $VECSET_MODEL, then build/vecset and
models/vecset-tiny of this checkout. The server runs on a free port with a fresh data folder and
is stopped at the end. The convention and PNG tests need no server.
"""

import hashlib
import http.server
import json
import math
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.parse

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(REPO, "integrations", "blender"))

from vecset_edit import client, convention, glb, png  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import manifest_check  # noqa: E402

ADDON_DIR = os.path.join(REPO, "integrations", "blender", "vecset_edit")

DEMO = os.path.join(REPO, "web", "demos", "snowman.glb")
BINARY = os.environ.get("VECSET_BINARY") or os.path.join(REPO, "build", "vecset")
MODEL = os.environ.get("VECSET_MODEL") or os.path.join(REPO, "models", "vecset-tiny")


def free_port():
    """A TCP port that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """`vecset serve` in a child process on a free port with a fresh data folder."""

    def __init__(self, token=None):
        self.data = tempfile.mkdtemp(prefix="vecset-blender-client-")
        self.port = free_port()
        self.url = "http://127.0.0.1:%d" % self.port
        args = [BINARY, "--threads", "1", "serve", "--model", MODEL, "--port", str(self.port),
                "--data", self.data]
        if token:
            args += ["--token", token]
        self.log = open(os.path.join(self.data, "server.log"), "wb")
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT)
        c = client.Client(self.url, token)
        start = time.monotonic()
        while True:
            if self.proc.poll() is not None:
                self.stop()
                raise RuntimeError("vecset serve exited with %s" % self.proc.returncode)
            try:
                c.health()
                break
            except client.VecsetError as e:
                if e.status != 0:
                    break  # it answers (401 with a token)
            if time.monotonic() - start > 120:
                self.stop()
                raise RuntimeError("vecset serve: no answer within 120 s")
            time.sleep(0.5)

    def stop(self):
        """Stops the server by its PID and removes the data folder."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.kill(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.log.close()
        shutil.rmtree(self.data, ignore_errors=True)


def top_fifth_inputs(c, mesh, azimuth=0.0, elevation=0.0, size=256):
    """(mask PNG, edited view PNG): the top fifth of the silhouette's rows, painted white."""
    w, h, _, sil = png.decode(c.render(mesh, azimuth, elevation, size, "mask"))
    rows = [y for y in range(h) if max(sil[y * w:(y + 1) * w]) > 127]
    top, bottom = rows[0], rows[-1]
    cut = top + (bottom - top + 1) / 5.0
    mask = bytes(255 if y < cut else 0 for y in range(h) for _ in range(w))
    w2, h2, ch, col = png.decode(c.render(mesh, azimuth, elevation, size, "color"))
    edited = bytearray(col)
    for y in range(h2):
        if y < cut:
            edited[y * w2 * ch:(y + 1) * w2 * ch] = b"\xff" * (w2 * ch)
    return png.encode(w, h, 1, mask), png.encode(w2, h2, ch, bytes(edited))


class ConventionTest(unittest.TestCase):
    """convention.py: Blender view directions <-> the edit's azimuth/elevation."""

    def assertVec(self, a, b, places=9):
        self.assertEqual(len(a), len(b))
        for x, y in zip(a, b):
            self.assertAlmostEqual(x, y, places=places)

    def assertAngles(self, got, az, el, places=9):
        self.assertAlmostEqual(got[0], az, places=places)
        self.assertAlmostEqual(got[1], el, places=places)

    def test_axes_swap_is_the_gltf_exporters(self):
        # export_yup: Blender (x, y, z) -> glTF (x, z, -y); Blender's -Y (front) is glTF's +Z.
        self.assertVec(convention.blender_to_gltf((1, 2, 3)), (1, 3, -2))
        self.assertVec(convention.gltf_to_blender((1, 3, -2)), (1, 2, 3))
        self.assertVec(convention.blender_to_gltf((0, -1, 0)), (0, 0, 1))

    def test_known_views(self):
        s = math.sqrt(0.5)
        cases = [
            ((0, 1, 0), 0, 0),  # Front (numpad 1): from -Y looking along +Y
            ((-1, 0, 0), 90, 0),  # Right (numpad 3): from +X looking along -X
            ((0, -1, 0), 180, 0),  # Back (ctrl numpad 1)
            ((1, 0, 0), -90, 0),  # Left (ctrl numpad 3)
            ((0, math.cos(math.radians(30)), -0.5), 0, 30),  # front, from above
            ((0, math.cos(math.radians(30)), 0.5), 0, -30),  # front, from below
            ((-s, s, 0), 45, 0),  # between front and right
        ]
        for direction, az, el in cases:
            with self.subTest(direction=direction):
                self.assertAngles(convention.angles_from_view(direction), az, el)
                self.assertVec(convention.view_direction(az, el), direction)

    def test_camera_positions_match_the_servers_orbit(self):
        # glTF eye = 1.8 (cos e sin a, sin e, cos e cos a), mapped to Blender.
        for az, el in [(0, 0), (90, 0), (180, 0), (-90, 0), (0, 30), (30, 15), (-120, -40)]:
            a, e = math.radians(az), math.radians(el)
            eye_g = (1.8 * math.cos(e) * math.sin(a), 1.8 * math.sin(e),
                     1.8 * math.cos(e) * math.cos(a))
            m = convention.camera_matrix(az, el)
            eye_b = (m[0][3], m[1][3], m[2][3])
            self.assertVec(convention.blender_to_gltf(eye_b), eye_g)

    def test_elevation_30_from_above(self):
        az, el = convention.angles_from_view((0.0, math.sqrt(3) / 2, -0.5))
        self.assertAngles((az, el), 0.0, 30.0)
        m = convention.camera_matrix(0, 30)
        self.assertAlmostEqual(m[2][3], 1.8 * 0.5)  # the eye is above (Blender +Z)
        self.assertAlmostEqual(m[1][3], -1.8 * math.sqrt(3) / 2)  # in front (-Y)

    def test_round_trips(self):
        rng = random.Random(3)
        for _ in range(500):
            az = rng.uniform(-179.9, 180.0)
            el = rng.uniform(-89.0, 89.0)
            self.assertAngles(convention.angles_from_view(convention.view_direction(az, el)),
                              az, el, places=6)
            d = [rng.uniform(-1, 1) for _ in range(3)]
            if math.hypot(d[0], d[1]) < 0.05:
                continue
            n = math.sqrt(sum(c * c for c in d))
            d = [c / n for c in d]
            a, e = convention.angles_from_view(d)
            if abs(e) < 89.8:
                self.assertVec(convention.view_direction(a, e), d, places=6)

    def test_camera_matrix_is_a_look_at(self):
        for az, el in [(0, 0), (37, 12), (-150, 60), (90, -45)]:
            m = convention.camera_matrix(az, el)
            cols = [tuple(m[r][c] for r in range(3)) for c in range(3)]
            for i in range(3):
                for j in range(3):
                    dot = sum(cols[i][k] * cols[j][k] for k in range(3))
                    self.assertAlmostEqual(dot, 1.0 if i == j else 0.0)
            # Blender cameras look along local -Z; the up column leans to +Z.
            self.assertVec(tuple(-c for c in cols[2]), convention.view_direction(az, el))
            self.assertGreater(cols[1][2], 0.0)
            self.assertAlmostEqual(cols[0][2], 0.0)  # no roll: right stays horizontal
        m = convention.camera_matrix(0, 0)
        self.assertVec([m[r][0] for r in range(3)], (1, 0, 0))  # front view: right is +X

    def test_world_to_object(self):
        c, s = math.cos(math.radians(90)), math.sin(math.radians(90))
        rz90 = [[c, -s, 0, 5], [s, c, 0, -2], [0, 0, 1, 1], [0, 0, 0, 1]]
        # Turned 90 degrees about Z, the object's front (-Y) faces world +X: looking along -X
        # sees its front.
        self.assertAngles(convention.angles_from_world_view(rz90, (-1, 0, 0)), 0, 0)
        self.assertAngles(convention.angles_from_world_view(rz90, (0, 1, 0)), -90, 0)
        # A non-uniform scale: directions follow the inverse map.
        sx = [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        d = convention.world_to_object_direction(sx, (1, -1, 0))
        n = math.hypot(0.5, 1.0)
        self.assertVec(d, (0.5 / n, -1.0 / n, 0.0))
        for az, el in [(10, 20), (-100, -5)]:
            w = convention.world_view_from_angles(sx, az, el)
            self.assertAngles(convention.angles_from_world_view(sx, w), az, el, places=7)

    def test_placed_camera(self):
        # A render's camera (glTF frame) about a target off the origin, as the server places the
        # model's camera: a Blender look-at camera at the eye, and the same view's angles.
        for az, el, target, distance in [(30, 15, (0.1, -0.2, 0.05), 1.5), (0, 0, (0, 0, 0), 3.6),
                                         (-120, 35, (0.3, 0.0, -0.1), 0.8),
                                         (90, -20, (0, 0.1, 0), 2.0)]:
            with self.subTest(azimuth=az, elevation=el):
                d = convention.camera_direction_gltf(az, el)
                eye = tuple(t + distance * c for t, c in zip(target, d))
                a, e = math.radians(az), math.radians(el)
                up = (-math.sin(e) * math.sin(a), math.cos(e), -math.sin(e) * math.cos(a))
                camera = {"eye": list(eye), "target": list(target), "up": list(up),
                          "projection": "orthographic", "fov_deg": 45.0, "ortho_half": 0.5}
                m = convention.placed_camera_matrix(camera)
                cols = [tuple(m[r][c] for r in range(3)) for c in range(3)]
                for i in range(3):
                    for j in range(3):
                        dot = sum(cols[i][k] * cols[j][k] for k in range(3))
                        self.assertAlmostEqual(dot, 1.0 if i == j else 0.0)
                self.assertVec(tuple(-c for c in cols[2]), convention.view_direction(az, el))
                self.assertVec(cols[1], convention.gltf_to_blender(up))  # no roll
                self.assertVec(convention.blender_to_gltf(tuple(m[r][3] for r in range(3))), eye)
                self.assertAngles(convention.angles_from_camera(camera), az, el, places=7)
                if target == (0, 0, 0):  # the explicit camera's look-at, at the same distance
                    ref = convention.camera_matrix(az, el, distance)
                    for r in range(4):
                        self.assertVec(m[r], ref[r])

    def test_placed_camera_data(self):
        ortho = {"eye": [0, 0, 1.5], "target": [0, 0, 0], "up": [0, 1, 0],
                 "projection": "orthographic", "fov_deg": 45.0, "ortho_half": 0.5}
        d = convention.placed_camera_data(ortho, scale=1.3)
        self.assertEqual((d["type"], d["sensor_fit"]), ("ORTHO", "VERTICAL"))
        self.assertAlmostEqual(d["ortho_scale"], 2 * 0.5 * 1.3)  # full height, object scaled
        self.assertNotIn("angle_y", d)
        self.assertLess(d["clip_start"], 1.5 * 1.3 - 0.5 * 1.3)
        self.assertGreater(d["clip_end"], 1.5 * 1.3 + 1.3)
        persp = dict(ortho, projection="perspective", fov_deg=49.13, eye=[0, 0, 1.8])
        d = convention.placed_camera_data(persp)
        self.assertEqual((d["type"], d["lens_unit"]), ("PERSP", "FOV"))
        self.assertAlmostEqual(d["angle_y"], math.radians(49.13))
        self.assertNotIn("ortho_scale", d)

    def test_parse_camera_header(self):
        text = ('{"eye":[0.0,0.0,1.5],"fov_deg":45.0,"ortho_half":0.5,'
                '"projection":"orthographic","target":[-0.0,-0.0,-0.0],"up":[0.0,1.0,0.0]}')
        c = client.parse_camera(text)
        self.assertEqual(c["projection"], "orthographic")
        self.assertEqual((c["eye"], c["up"], c["ortho_half"]), ([0.0, 0.0, 1.5], [0, 1, 0], 0.5))
        for bad in (None, "", "not json", '{"eye": [1, 2]}', '{"eye": 1, "target": 2, "up": 3}'):
            self.assertIsNone(client.parse_camera(bad))

    def test_snapping_and_wrapping(self):
        d = convention.view_direction(37.0, 8.0)
        self.assertAngles(convention.angles_from_view(d, snap=15), 30.0, 15.0)
        self.assertAngles(convention.angles_from_view(d, snap=0), 37.0, 8.0)
        self.assertAlmostEqual(convention.wrap_azimuth(190), -170)
        self.assertAlmostEqual(convention.wrap_azimuth(-180), 180)
        self.assertAlmostEqual(convention.wrap_azimuth(540), 180)
        # Straight down: azimuth 0, elevation clamped to the API's limit.
        self.assertAngles(convention.angles_from_view((0, 0, -1)), 0.0, 89.9)
        self.assertAngles(convention.angles_from_view((0, 0, 1)), 0.0, -89.9)


class PngTest(unittest.TestCase):
    """png.py and glb.py on known data."""

    def test_round_trip(self):
        rng = random.Random(1)
        for ch in (1, 2, 3, 4):
            data = bytes(rng.randrange(256) for _ in range(17 * 9 * ch))
            self.assertEqual(png.decode(png.encode(17, 9, ch, data)), (17, 9, ch, data))

    def test_demo_glb(self):
        meshes = glb.read(DEMO)
        self.assertEqual(len(meshes), 1)
        self.assertEqual(len(meshes[0].vertices), 6476)
        self.assertEqual(len(meshes[0].triangles), 12948)
        lo, hi = glb.bounds(meshes[0].vertices)
        self.assertAlmostEqual(hi[1], 0.45, places=5)


class ManifestTest(unittest.TestCase):
    """blender_manifest.toml: the schema check (tests/blender/manifest_check.py) passes, and
    catches what Blender's validator refuses."""

    def test_manifest_is_valid(self):
        self.assertEqual(manifest_check.check_manifest(ADDON_DIR), [])

    def test_the_check_refuses_bad_manifests(self):
        with open(os.path.join(ADDON_DIR, "blender_manifest.toml"), encoding="utf-8") as f:
            good = f.read()
        bad = {
            "missing id": re_sub(r'(?m)^id = .*$', "", good),
            "long tagline": re_sub(r'(?m)^tagline = .*$', 'tagline = "%s"' % ("x" * 65), good),
            "tagline ending in a full stop": re_sub(r'(?m)^tagline = "(.*)"$', r'tagline = "\1."',
                                                    good),
            "old Blender": good.replace('blender_version_min = "4.2.0"',
                                        'blender_version_min = "4.1.0"'),
            "unknown permission": good.replace("[permissions]", '[permissions]\nweb = "Web"'),
            "license not a list": re_sub(r'(?m)^license = .*$', 'license = "GPL"', good),
            "not bl_info's version": good.replace('version = "0.1.0"', 'version = "0.2.0"'),
        }
        with tempfile.TemporaryDirectory() as tmp:
            folder = os.path.join(tmp, "vecset_edit")
            os.mkdir(folder)
            shutil.copy(os.path.join(ADDON_DIR, "__init__.py"), folder)
            for what, text in bad.items():
                with open(os.path.join(folder, "blender_manifest.toml"), "w") as f:
                    f.write(text)
                self.assertNotEqual(manifest_check.check_manifest(folder), [], what)


def re_sub(pattern, repl, text):
    import re
    out = re.sub(pattern, repl, text)
    assert out != text, pattern
    return out


class FakeJobsServer:
    """A server of GET /api/v1/jobs pages (limit, after, next) over n jobs, newest first."""

    def __init__(self, n):
        ids = ["%012d" % i for i in range(n, 0, -1)]
        self.requests = []
        outer = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 - the http.server name
                url = urllib.parse.urlsplit(self.path)
                q = dict(urllib.parse.parse_qsl(url.query))
                outer.requests.append((url.path, q))
                limit = int(q.get("limit", 50))
                start = ids.index(q["after"]) + 1 if "after" in q else 0
                page = ids[start:start + limit]
                nxt = page[-1] if start + limit < len(ids) else None
                body = json.dumps({"jobs": [{"id": i, "state": "done"} for i in page],
                                   "next": nxt}).encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = "http://127.0.0.1:%d" % self.httpd.server_address[1]
        self.ids = ids
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def stop(self):
        self.httpd.shutdown()
        self.httpd.server_close()


class JobPagesTest(unittest.TestCase):
    """Client.jobs follows the pages of GET /jobs (limit, after -> next)."""

    def test_every_page_is_followed(self):
        server = FakeJobsServer(7)
        try:
            c = client.Client(server.url)
            jobs = c.jobs(page_size=3)
            self.assertEqual([j["id"] for j in jobs], server.ids)
            self.assertEqual(server.requests, [
                ("/api/v1/jobs", {"limit": "3"}),
                ("/api/v1/jobs", {"limit": "3", "after": server.ids[2]}),
                ("/api/v1/jobs", {"limit": "3", "after": server.ids[5]})])
            del server.requests[:]
            self.assertEqual([j["id"] for j in c.jobs()], server.ids)  # the server's 50
            self.assertEqual(server.requests, [("/api/v1/jobs", {})])
            self.assertEqual([j["id"] for j in c.jobs(page_size=2, max_jobs=3)],
                             server.ids[:3])
            page, nxt = c.jobs_page(limit=4)
            self.assertEqual(([j["id"] for j in page], nxt), (server.ids[:4], server.ids[3]))
        finally:
            server.stop()


class ClientTest(unittest.TestCase):
    """client.py against a running server."""

    @classmethod
    def setUpClass(cls):
        cls.server = Server()
        cls.c = client.Client(cls.server.url)
        cls.mesh = cls.c.upload(DEMO)["id"]

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def test_health_and_schema(self):
        h = self.c.health()
        self.assertEqual(h["status"], "ok")
        self.assertIn("capacity", h["queue"])
        self.assertIn(h["camera"]["projection"], ("perspective", "orthographic"))
        self.assertIn(h["domain"], ("general", "toy-world"))
        s = self.c.schema()
        self.assertEqual(s["camera"], h["camera"])
        self.assertEqual(s["camera"]["frame"], "model")
        self.assertGreaterEqual(s["camera"]["image_size"], 16)
        self.assertEqual(s["domain"]["domain"], h["domain"])
        # A toy model says so in a sentence; a general model has nothing to say.
        self.assertEqual(bool(s["domain"]["notice"]), s["domain"]["domain"] != "general")
        self.assertIn("projection", s["kinds"]["edit"]["params"])
        self.assertEqual(s["kinds"]["edit"]["params"]["projection"]["default"], "model")
        self.assertIn("edit", s["kinds"])
        self.assertIn("azimuth", s["kinds"]["edit"]["params"])
        self.assertIn("official", s["presets"])
        self.assertTrue(any(p["name"] == "steps" for p in s["edit_parameters"]))
        # The URL may carry the API prefix and a trailing slash.
        self.assertEqual(client.Client(self.server.url + "/api/v1/").health()["status"], "ok")

    def test_upload_same_id_twice(self):
        with open(DEMO, "rb") as f:
            blob = f.read()
        a = self.c.upload(DEMO)
        b = self.c.upload(blob, "other-name.glb")
        self.assertEqual(a["id"], b["id"])
        self.assertEqual(a["id"], hashlib.sha256(blob).hexdigest())
        self.assertEqual(a["kind"], "mesh")
        self.assertEqual(a["vertices"], 6476)
        self.assertTrue(a["toy_world"])
        self.assertEqual(self.c.asset_info(a["id"])["format"], "glb")
        self.assertEqual(self.c.asset(a["id"]), blob)

    def test_render_returns_png(self):
        data = self.c.render(self.mesh, 30, 15, 128)
        self.assertEqual(data[:8], b"\x89PNG\r\n\x1a\n")
        w, h, ch, _ = png.decode(data)
        self.assertEqual((w, h), (128, 128))
        w, h, ch, sil = png.decode(self.c.render(self.mesh, 0, 0, 64, "mask"))
        self.assertEqual(ch, 1)
        self.assertGreater(sum(1 for v in sil if v > 127), 100)

    def test_render_with_camera(self):
        model = self.c.schema()["camera"]
        for az, el in [(30, 15), (0, 0), (-120, 35)]:
            with self.subTest(azimuth=az, elevation=el):
                data, camera = self.c.render_with_camera(self.mesh, az, el, 64)
                self.assertEqual(data, self.c.render(self.mesh, az, el, 64))  # the same view
                self.assertEqual(png.decode(data)[:2], (64, 64))
                self.assertEqual(camera["projection"], model["projection"])
                a, e = convention.angles_from_camera(camera)
                self.assertAlmostEqual(a, az, places=3)
                self.assertAlmostEqual(e, el, places=3)
                if camera["projection"] == "orthographic":
                    self.assertGreater(camera["ortho_half"], 0.0)
                else:
                    self.assertAlmostEqual(camera["fov_deg"], model["fov_deg"], places=3)
        # The explicit perspective camera: the origin from 1.8 with 49.13 degrees, which is
        # convention.camera_matrix's eye.
        _, camera = self.c.render_with_camera(self.mesh, 30, 15, 32, projection="perspective")
        self.assertEqual(camera["projection"], "perspective")
        self.assertAlmostEqual(camera["fov_deg"], 49.13, places=3)
        m = convention.camera_matrix(30, 15)
        eye = convention.blender_to_gltf(tuple(m[r][3] for r in range(3)))
        for got, want in zip(camera["eye"] + camera["target"], list(eye) + [0, 0, 0]):
            self.assertAlmostEqual(got, want, places=5)
        _, camera = self.c.render_with_camera(self.mesh, 0, 0, 32, projection="orthographic",
                                              ortho_half=0.6)
        self.assertEqual(camera["projection"], "orthographic")
        self.assertAlmostEqual(camera["ortho_half"], 0.6, places=5)
        with self.assertRaises(client.VecsetError) as e:
            self.c.render(self.mesh, projection="fisheye")
        self.assertEqual(e.exception.code, 2)
        self.assertIn("projection", e.exception.message)

    def test_errors_name_the_field(self):
        with self.assertRaises(client.VecsetError) as e:
            self.c.submit("edit", {"mesh": self.mesh})
        self.assertEqual(e.exception.status, 400)
        self.assertEqual(e.exception.code, 2)
        self.assertIn("inputs.edited_view", e.exception.message)
        with self.assertRaises(client.VecsetError) as e:
            self.c.submit_edit(self.mesh, self.mesh, self.mesh)
        self.assertEqual(e.exception.code, 2)
        self.assertIn("inputs.edited_view", e.exception.message)
        image = self.c.upload(png.encode(8, 8, 1, b"\xff" * 64), "white.png")
        self.assertEqual((image["kind"], image["width"]), ("image", 8))
        with self.assertRaises(client.VecsetError) as e:
            self.c.submit_edit(self.mesh, image["id"], image["id"], azimuth=500)
        self.assertEqual(e.exception.code, 2)
        self.assertIn("azimuth", e.exception.message)
        with self.assertRaises(client.VecsetError) as e:
            self.c.submit_edit(self.mesh, image["id"], image["id"], edit={"stepz": 3})
        self.assertEqual(e.exception.code, 2)
        self.assertIn("stepz", e.exception.message)
        with self.assertRaises(client.VecsetError) as e:
            self.c.job("999999999999")
        self.assertEqual((e.exception.status, e.exception.code), (404, 3))
        with self.assertRaises(client.VecsetError) as e:
            self.c.render(self.mesh, elevation=0, size=5)
        self.assertEqual(e.exception.code, 2)
        self.assertIn("size", e.exception.message)
        with self.assertRaises(client.VecsetError) as e:
            client.Client("http://127.0.0.1:%d" % free_port(), timeout=5).health()
        self.assertEqual(e.exception.status, 0)

    def test_edit_runs_to_done(self):
        mask, edited = top_fifth_inputs(self.c, self.mesh)
        mask_id = self.c.upload(mask, "mask.png")["id"]
        edited_id = self.c.upload(edited, "edited.png")["id"]
        job = self.c.submit_edit(self.mesh, edited_id, mask_id, 0, 0, seed=7)
        self.assertIn(job["state"], ("queued", "running"))
        seen, logs = [], []
        start = time.monotonic()
        job = self.c.follow(job["id"], on_progress=seen.append, on_log=logs.append, timeout=900)
        seconds = time.monotonic() - start
        self.assertEqual(job["state"], "done", job.get("error"))
        running = [j for j in seen if j["state"] == "running"]
        self.assertGreater(len(running), 3)
        self.assertGreater(len({(j["stage"], j["step"]) for j in running}), 3)
        self.assertTrue(any(j.get("steps", 0) > 1 for j in running))
        self.assertTrue(logs, "no log events: server-sent events were not used")
        self.assertIn("result.glb", job["files"])
        out = os.path.join(self.server.data, "result-copy.glb")
        blob = self.c.download(job["id"], "result.glb", out)
        self.assertEqual(blob[:4], b"glTF")
        with open(out, "rb") as f:
            self.assertEqual(f.read(), blob)
        report = json.loads(self.c.download(job["id"], "report.json"))
        self.assertIn("tokens", report["edit"])
        self.assertIsInstance(report["warnings"], list)
        # The demo is a toy-world object (its glTF mark): a toy model has nothing to warn of.
        domain = self.c.schema()["domain"]
        if domain["domain"] != "general":
            self.assertNotIn(domain["notice"], report["warnings"])
        # The hat (the top fifth) is gone or changed; the bottom is the source's own mesh.
        src = glb.read(DEMO)[0].vertices
        res = [v for m in glb.parse(blob) for v in m.vertices]
        self.assertLess(glb.bounds(res)[1][1], glb.bounds(src)[1][1] - 0.02)
        # Polling (no SSE) on an ended job answers at once; events of an ended job end.
        again = self.c.follow(job["id"], use_sse=False)
        self.assertEqual(again["state"], "done")
        events = list(self.c.events(job["id"]))
        self.assertEqual(events[-1][0], "done")
        print("\n  edit: %.1f s, %d progress updates, %d log lines, %s" % (
            seconds, len(seen), len(logs), client.describe_progress(job)), file=sys.stderr)
        with self.assertRaises(client.VecsetError) as e:
            self.c.cancel(job["id"])
        self.assertEqual(e.exception.status, 409)

    def test_jobs_follow_the_pages(self):
        # At least three jobs, whichever tests ran before.
        mask, edited = top_fifth_inputs(self.c, self.mesh, 0, 0, 64)
        mask_id = self.c.upload(mask, "mask.png")["id"]
        edited_id = self.c.upload(edited, "edited.png")["id"]
        while len(self.c.jobs_page(limit=3)[0]) < 3:
            job = self.c.submit_edit(self.mesh, edited_id, mask_id, 0, 0, seed=3)
            try:
                self.c.cancel(job["id"])
            except client.VecsetError as e:
                if e.status != 409:
                    raise
        every = [j["id"] for j in self.c.jobs()]
        by_one = [j["id"] for j in self.c.jobs(page_size=1)]
        self.assertEqual(by_one, every)
        self.assertGreaterEqual(len(every), 3)
        self.assertEqual(every, sorted(every, reverse=True))  # newest first
        page, nxt = self.c.jobs_page(limit=1)
        self.assertEqual(([j["id"] for j in page], nxt), (every[:1], every[0]))
        with self.assertRaises(client.VecsetError) as e:
            self.c.jobs_page(limit=0)
        self.assertEqual(e.exception.status, 400)
        self.assertIn("limit", e.exception.message)

    def test_cancel_queued_and_running(self):
        mask, edited = top_fifth_inputs(self.c, self.mesh, 90, 10, 128)
        mask_id = self.c.upload(mask, "mask.png")["id"]
        edited_id = self.c.upload(edited, "edited.png")["id"]
        first = self.c.submit_edit(self.mesh, edited_id, mask_id, 90, 10, seed=1)
        second = self.c.submit_edit(self.mesh, edited_id, mask_id, 90, 10, seed=2)
        self.assertEqual(second["state"], "queued")
        cancelled = self.c.cancel(second["id"])
        self.assertEqual(cancelled["state"], "cancelled")
        self.assertEqual(self.c.job(second["id"])["state"], "cancelled")
        # The first one: wait (polling) until it runs, then cancel it too.
        updates = []
        self.c.follow(first["id"], on_progress=updates.append, use_sse=False, poll_interval=0.2,
                      should_stop=lambda: bool(updates) and updates[-1]["state"] == "running")
        self.c.cancel(first["id"])
        end = self.c.follow(first["id"], use_sse=False, poll_interval=0.2, timeout=600)
        self.assertIn(end["state"], ("cancelled", "done"))
        if end["state"] == "cancelled":
            self.assertEqual(end["error"]["code"], 8)
        print("\n  cancel: queued job %s, running job %s (at %s)" % (
            cancelled["state"], end["state"], client.describe_progress(updates[-1])),
            file=sys.stderr)


class TokenTest(unittest.TestCase):
    """A server started with --token: the client sends Authorization: Bearer."""

    def test_token(self):
        server = Server(token="s3cret")
        try:
            with self.assertRaises(client.VecsetError) as e:
                client.Client(server.url).health()
            self.assertEqual(e.exception.status, 401)
            with self.assertRaises(client.VecsetError) as e:
                client.Client(server.url, token="wrong").health()
            self.assertEqual(e.exception.status, 401)
            self.assertEqual(client.Client(server.url, token="s3cret").health()["status"], "ok")
        finally:
            server.stop()


if __name__ == "__main__":
    args = sys.argv[1:]
    if len(args) >= 2 and not args[0].startswith("-") and not args[1].startswith("-"):
        BINARY, MODEL = os.path.abspath(args[0]), os.path.abspath(args[1])
        args = args[2:]
    if not os.access(BINARY, os.X_OK):
        sys.exit("test_client: %s is not an executable (pass <vecset-binary> <model-dir>)" % BINARY)
    if not os.path.isdir(MODEL):
        sys.exit("test_client: %s is not a folder" % MODEL)
    unittest.main(argv=[sys.argv[0]] + args, verbosity=2)
