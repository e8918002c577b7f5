#!/usr/bin/env python3
"""Bad and hostile inputs against the vecset program, one command per case.

Every case builds its input in a temp folder (nothing large is committed; the 100 MB safetensors
header is a sparse file), runs `vecset` with outputs in a fresh folder, and checks the exit code,
that the error message contains the expected words, and that no file was written there (no
output, no temporary). The real bundled model (models/vecset-tiny) is used, so an input that
went unchecked would give an output.

    bad_inputs.py VECSET MODEL_DIR [--table FILE]

--table writes the Markdown table of docs/robustness.md ("The bad-input table"). Exit 0 when
every case behaves, 1 otherwise (each failure is named).
"""
import argparse
import json
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib


def png(width, height, channels, pixel):
    """An 8-bit PNG whose pixel (x, y) is pixel(x, y) (an int, or a tuple for RGB)."""
    rows = bytearray()
    for y in range(height):
        rows.append(0)
        for x in range(width):
            v = pixel(x, y)
            rows.extend(v if isinstance(v, tuple) else (v,))
    color = {1: 0, 3: 2}[channels]

    def chunk(kind, data):
        return (struct.pack(">I", len(data)) + kind + data +
                struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n" +
            chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, color, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(bytes(rows))) + chunk(b"IEND", b""))


def png_declaring(width, height):
    """A real 4 x 4 PNG whose IHDR (and its CRC) declares width x height."""
    data = bytearray(png(4, 4, 3, lambda x, y: (128, 128, 128)))
    data[16:24] = struct.pack(">II", width, height)
    data[29:33] = struct.pack(">I", zlib.crc32(bytes(data[12:29])) & 0xFFFFFFFF)
    return bytes(data)


CUBE_V = [(x, y, z) for z in (-0.3, 0.3) for y in (-0.3, 0.3) for x in (-0.3, 0.3)]
CUBE_F = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4), (2, 6, 3), (3, 6, 7),
          (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]


def obj(vertices, faces):
    return "".join("v %g %g %g\n" % v for v in vertices) + "".join(
        "f %d %d %d\n" % (a + 1, b + 1, c + 1) for a, b, c in faces)


def binary_ply(face_count, faces=CUBE_F, body_cut=None):
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 8\nproperty float x\n"
            "property float y\nproperty float z\nelement face %s\n"
            "property list uchar int vertex_indices\nend_header\n" % face_count).encode()
    body = b"".join(struct.pack("<fff", *v) for v in CUBE_V)
    body += b"".join(struct.pack("<Biii", 3, *f) for f in faces)
    return head + (body if body_cut is None else body[:body_cut])


def glb(vertices, faces):
    """A minimal binary glTF: one mesh of positions and 32-bit indices."""
    pos = b"".join(struct.pack("<fff", *v) for v in vertices)
    idx = b"".join(struct.pack("<III", *f) for f in faces)
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"mesh": 0}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(vertices),
                          "type": "VEC3", "min": [min(v[i] for v in vertices) for i in range(3)],
                          "max": [max(v[i] for v in vertices) for i in range(3)]},
                         {"bufferView": 1, "componentType": 5125, "count": 3 * len(faces),
                          "type": "SCALAR"}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                           {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)}],
           "buffers": [{"byteLength": len(pos) + len(idx)}]}
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary = pos + idx
    binary += b"\0" * (-len(binary) % 4)
    body = (struct.pack("<II", len(js), 0x4E4F534A) + js +
            struct.pack("<II", len(binary), 0x004E4942) + binary)
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def safetensors_header_only(header_len, file_size, path):
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", header_len))
        f.truncate(file_size)  # sparse: no disk space


class Runner:
    def __init__(self, vecset, model, root):
        self.vecset, self.model, self.root = vecset, model, root
        self.inputs = os.path.join(root, "in")
        os.makedirs(self.inputs)
        self.rows, self.failures, self.n = [], [], 0
        self._models = {}

    def file(self, name, data):
        p = os.path.join(self.inputs, name)
        with open(p, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
        return p

    def model_variant(self, name, change):
        """A copy of the bundled model changed by change(folder)."""
        d = os.path.join(self.root, "models", name)
        shutil.copytree(self.model, d)
        change(d)
        return d

    def case(self, what, args, code, needle, unchanged=()):
        """One refused command: exit `code`, `needle` in its stderr, no file in its output folder
        and the files `unchanged` as they were."""
        self.n += 1
        before = {u: open(u, "rb").read() for u in unchanged}
        out = os.path.join(self.root, "out%02d" % self.n)
        os.makedirs(out)
        argv = [a.replace("{out}", out) for a in args]
        p = subprocess.run([self.vecset] + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, errors="replace", timeout=300)
        written = sorted(os.listdir(out))
        lines = [l for l in p.stderr.splitlines() if needle in l]
        message = lines[-1] if lines else (p.stderr.strip().splitlines() or [""])[-1]
        problems = []
        if p.returncode != code:
            problems.append("exit code %d, expected %d" % (p.returncode, code))
        if not lines:
            problems.append("no '%s' in the error output" % needle)
        if written:
            problems.append("wrote %s" % ", ".join(written))
        for u, data in before.items():
            if open(u, "rb").read() != data:
                problems.append("changed %s" % u)
                written.append(os.path.basename(u))
        if problems:
            self.failures.append("case %d (%s): %s\n  stderr: %s" %
                                 (self.n, what, "; ".join(problems), p.stderr.strip()[-600:]))
        shown = message.replace(self.root, "$T")
        shown = re.sub(r"\$T/models/[a-z0-9_]+", "$MODEL", shown)
        if len(shown) > 230:
            shown = shown[:227] + "..."
        self.rows.append((self.n, what, shown, p.returncode, ", ".join(written) or "none"))
        print("%2d  exit %d  %-60s %s" % (self.n, p.returncode, what[:60],
                                         "ok" if not problems else "FAIL"), flush=True)

    def table(self):
        out = ["| # | case | error message (stderr) | exit code | files written |",
               "|---|---|---|---|---|"]
        for n, what, msg, code, written in self.rows:
            out.append("| %d | %s | `%s` | %d | %s |" % (n, what, msg.replace("|", "\\|"), code,
                                                      written))
        return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("vecset")
    ap.add_argument("model")
    ap.add_argument("--table")
    a = ap.parse_args()
    if not os.path.exists(a.vecset):
        print("no program at %s" % a.vecset)
        return 77
    root = tempfile.mkdtemp(prefix="vecset_bad_inputs.")
    try:
        r = Runner(os.path.abspath(a.vecset), os.path.abspath(a.model), root)
        cube = r.file("cube.obj", obj(CUBE_V, CUBE_F))
        view = r.file("view.png", png(64, 64, 3, lambda x, y: (255, 255, 255)))
        mask = r.file("mask.png", png(64, 64, 1, lambda x, y: 255 if 20 <= x < 40 and 20 <= y < 40
                                      else 0))

        def edit(mesh=cube, edited=view, m=mask, model=r.model, extra=()):
            return (["edit", "--model", model, "--mesh", mesh, "--edited-view", edited, "--mask", m,
                     "--azimuth", "0", "--elevation", "0", "-o", "{out}/edited.glb", "--report",
                     "{out}/report.json", "--resolution", "48"] + list(extra))

        def render(mesh, pass_="mask", size="32"):
            return (["render", "--mesh", mesh, "--azimuth", "0", "--elevation", "0", "--size", size,
                     "--pass", pass_, "-o", "{out}/view.png"])

        def roundtrip(mesh):
            return ["roundtrip", "--model", r.model, "--mesh", mesh, "-o", "{out}/rt.glb",
                    "--resolution", "32"]

        missing = os.path.join(r.inputs, "absent.glb")
        # Meshes.
        r.case("mesh file missing", edit(mesh=missing), 3, "absent.glb")
        r.case("mesh file of 0 bytes (.glb)", render(r.file("empty.glb", b"")), 4, "empty.glb")
        r.case("text in a .glb", render(r.file("text.glb", "hello, not a glb\n")), 4, "text.glb")
        r.case("mesh format not supported (.fbx)", render(r.file("cube.fbx", "x")), 7, "fbx")
        glb_ok = r.file("cube.glb", glb(CUBE_V, CUBE_F))
        glb_bytes = open(glb_ok, "rb").read()
        r.case("GLB cut in half", render(r.file("cut.glb", glb_bytes[:len(glb_bytes) // 2])), 4, "cut.glb")
        r.case("PLY declaring 10^8 faces that are not there",
               render(r.file("faces_1e8.ply", binary_ply(100000000))), 4,
               "declares 100000000 'face' elements")
        ascii_ply = ("ply\nformat ascii 1.0\nelement vertex 100000000\nproperty float x\n"
                     "property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
        r.case("ASCII PLY declaring 10^8 vertices", render(r.file("vertices_1e8.ply", ascii_ply)),
               4, "declares 100000000 'vertex' elements")
        r.case("PLY face count -1", render(r.file("count_minus1.ply", binary_ply("-1"))), 4,
               "count '-1' is not an integer")
        r.case("PLY body cut short", render(r.file("cut.ply", binary_ply(12, body_cut=100))), 4,
               "bytes are left")
        r.case("PLY face index past the vertices",
               render(r.file("bad_index.ply", binary_ply(1, faces=[(0, 1, 11993092)]))), 4,
               "refers to vertex 11993092 of 8")
        r.case("PLY without end_header", render(r.file("no_end.ply", b"ply\nformat ascii 1.0\n")),
               4, "not a PLY file")
        r.case("OBJ with vertices and no faces",
               roundtrip(r.file("no_faces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")), 6, "--mesh")
        r.case("OBJ with a NaN vertex",
               roundtrip(r.file("nan.obj", obj([(float("nan"), 0, 0)] + CUBE_V[1:], CUBE_F))), 6,
               "not finite")
        # Images.
        r.case("edited view missing", edit(edited=os.path.join(r.inputs, "absent.png")), 3,
               "absent.png")
        r.case("edited view is text", edit(edited=r.file("text.png", "not a png\n")), 4,
               "--edited-view")
        r.case("edited view of 0 bytes", edit(edited=r.file("empty.png", b"")), 4,
               "--edited-view")
        r.case("PNG declaring 100000 x 100000 pixels",
               edit(edited=r.file("huge.png", png_declaring(100000, 100000))), 4,
               "declares 100000 x 100000 pixels")
        mask_bytes = open(mask, "rb").read()
        r.case("mask PNG cut short", edit(m=r.file("cut_mask.png", mask_bytes[:len(mask_bytes) // 2])),
               4, "--mask")
        r.case("mask all black (empty)", edit(m=r.file("black.png", png(64, 64, 1, lambda x, y: 0))),
               6, "is empty")
        r.case("mask all white (the whole view)",
               edit(m=r.file("white.png", png(64, 64, 1, lambda x, y: 255))), 6, "whole view")
        r.case("mask of another aspect ratio",
               edit(m=r.file("wide.png", png(128, 64, 1, lambda x, y: 255 if x < 64 else 0))), 5,
               "aspect ratio")
        r.case("mask off the object",
               edit(m=r.file("corner.png", png(64, 64, 1, lambda x, y: 255 if x < 4 and y < 4
                                               else 0))), 6, "touches no part of the object")
        r.case("source view of another size than the edited view",
               edit(extra=["--source-view", r.file("small.png", png(32, 32, 3, lambda x, y:
                                                                    (255, 255, 255)))]), 5,
               "same size")
        # Model folders.
        r.case("model folder missing", edit(model=os.path.join(r.root, "no_model")), 3, "no_model")

        def set_config(component, **fields):
            def change(d):
                p = os.path.join(d, component, "config.json")
                with open(p) as f:
                    c = json.load(f)
                c.update(fields)
                with open(p, "w") as f:
                    json.dump(c, f)
            return change

        def weights(component):
            return os.path.join(component, "diffusion_pytorch_model.safetensors")

        r.case("transformer config asking for 10^6 layers",
               edit(model=r.model_variant("layers_1e6", set_config("transformer",
                                                                  num_layers=1000000))), 4,
               '"num_layers" is 1000000; expected 1 to 512')
        r.case("transformer config of 512 layers of width 4096 (in range, 8.6e9 parameters)",
               edit(model=r.model_variant("layers_512", set_config("transformer", num_layers=512,
                                                                  width=4096))), 5,
               "the config needs at least")
        r.case("VAE config with num_layers_decoder -1",
               edit(model=r.model_variant("vae_minus1", set_config("vae", num_layers_decoder=-1))),
               4, '"num_layers_decoder" is -1')

        def not_json(d):
            with open(os.path.join(d, "transformer", "config.json"), "w") as f:
                f.write("{ not json")

        r.case("transformer config.json not JSON", edit(model=r.model_variant("bad_json", not_json)),
               4, "config.json")

        def huge_header(d):
            safetensors_header_only(100000000, 100000008, os.path.join(d, weights("vae")))

        r.case("VAE weights with a 100 MB safetensors header",
               edit(model=r.model_variant("header_100mb", huge_header)), 4,
               "header length 100000000 is over the limit")

        def cut_weights(d):
            p = os.path.join(d, weights("transformer"))
            with open(p, "r+b") as f:
                f.truncate(os.path.getsize(p) // 2)

        r.case("transformer weights cut in half",
               edit(model=r.model_variant("cut_weights", cut_weights)), 4, "truncated")

        def swapped(d):
            shutil.copyfile(os.path.join(d, weights("vae")), os.path.join(d, weights("transformer")))

        r.case("transformer weights that are the VAE's",
               edit(model=r.model_variant("swapped", swapped)), 4, "does not match the model")
        # Options.
        r.case("unknown preset", edit(extra=["--preset", "fancy"]), 2, "--preset")
        r.case("strength out of range", edit(extra=["--strength", "2"]), 2,
               "strength: 2 is out of range")
        r.case("duplicate not an integer", edit(extra=["--duplicate", "1.5"]), 2,
               "duplicate: expected an integer")
        r.case("output would overwrite the input mesh",
               ["edit", "--model", r.model, "--mesh", glb_ok, "--edited-view", view, "--mask", mask,
                "-o", glb_ok, "--report", "{out}/report.json", "--resolution", "48"], 2,
               "refusing to overwrite", unchanged=[glb_ok])
        r.case("unknown option", edit(extra=["--colour", "red"]), 2, "--colour")
        r.case("render pass unknown", render(cube, pass_="albedo"), 2, "albedo")
        r.case("render size 0", render(cube, size="0"), 2, "size")
        r.case("generate from a text file as image",
               ["generate", "--model", r.model, "--image", r.file("text2.png", "text"), "-o",
                "{out}/gen.glb", "--steps", "1"], 4, "--image")
        r.case("bake with the edited mesh missing",
               ["bake", "--source", cube, "--edited", missing, "--edited-view", view, "--azimuth",
                "0", "--elevation", "0", "-o", "{out}/baked.glb"], 3, "absent.glb")
        r.case("inspect a folder that is not there",
               ["inspect", "--model", os.path.join(r.root, "nowhere"), "--json",
                "{out}/inspect.json"], 3, "nowhere")
        if a.table:
            with open(a.table, "w") as f:
                f.write(r.table())
        print("%d cases, %d failed" % (r.n, len(r.failures)))
        for f in r.failures:
            print("FAIL " + f)
        return 1 if r.failures else 0
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
