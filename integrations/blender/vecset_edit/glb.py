"""A small reader of glTF binary (.glb) triangle meshes: positions, triangles, vertex colours.

Node transforms are applied, so the result is in the file's scene frame (glTF: +Y up).
"""

import json
import math
import struct

_COMPONENT = {5120: ("b", 1), 5121: ("B", 1), 5122: ("h", 2), 5123: ("H", 2), 5125: ("I", 4),
              5126: ("f", 4)}
_COUNT = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_NORM = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}


class Mesh:
    """One primitive's data: vertices [(x, y, z)], triangles [(i, j, k)], colours or None."""

    def __init__(self, vertices, triangles, colors=None, name=""):
        self.vertices = vertices
        self.triangles = triangles
        self.colors = colors
        self.name = name


def _accessor(doc, binary, index):
    acc = doc["accessors"][index]
    fmt, size = _COMPONENT[acc["componentType"]]
    n = _COUNT[acc["type"]]
    count = acc["count"]
    if "bufferView" not in acc:
        return [tuple([0] * n) for _ in range(count)]
    view = doc["bufferViews"][acc["bufferView"]]
    if view.get("buffer", 0) != 0:
        raise ValueError("glb: only the binary chunk buffer is read")
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride") or n * size
    item = struct.Struct("<" + fmt * n)
    out = [item.unpack_from(binary, start + i * stride) for i in range(count)]
    if acc.get("normalized") and acc["componentType"] in _NORM:
        d = _NORM[acc["componentType"]]
        out = [tuple(max(v / d, -1.0) for v in t) for t in out]
    return out


def _mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def _node_matrix(node):
    if "matrix" in node:
        m = node["matrix"]  # column-major
        return [[m[c * 4 + r] for c in range(4)] for r in range(4)]
    tx, ty, tz = node.get("translation", (0, 0, 0))
    qx, qy, qz, qw = node.get("rotation", (0, 0, 0, 1))
    sx, sy, sz = node.get("scale", (1, 1, 1))
    r = [[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)],
         [2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)],
         [2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)]]
    return [[r[0][0] * sx, r[0][1] * sy, r[0][2] * sz, tx],
            [r[1][0] * sx, r[1][1] * sy, r[1][2] * sz, ty],
            [r[2][0] * sx, r[2][1] * sy, r[2][2] * sz, tz],
            [0.0, 0.0, 0.0, 1.0]]


def parse(blob):
    """The triangle meshes of a .glb file's default scene, each a Mesh, node transforms applied."""
    if blob[:4] != b"glTF":
        raise ValueError("not a glTF binary file (no 'glTF' magic)")
    _, _, total = struct.unpack_from("<4sII", blob, 0)
    pos, doc, binary = 12, None, b""
    while pos < min(total, len(blob)):
        length, kind = struct.unpack_from("<I4s", blob, pos)
        data = blob[pos + 8:pos + 8 + length]
        if kind == b"JSON":
            doc = json.loads(data.decode("utf-8"))
        elif kind == b"BIN\x00":
            binary = data
        pos += 8 + length
    if doc is None:
        raise ValueError("glb: no JSON chunk")
    meshes = []
    scenes = doc.get("scenes") or [{"nodes": list(range(len(doc.get("nodes", []))))}]
    roots = scenes[doc.get("scene", 0)].get("nodes", [])
    ident = [[float(i == j) for j in range(4)] for i in range(4)]
    stack = [(n, ident) for n in roots]
    while stack:
        index, parent = stack.pop()
        node = doc["nodes"][index]
        m = _mat_mul(parent, _node_matrix(node))
        stack.extend((c, m) for c in node.get("children", []))
        if "mesh" not in node:
            continue
        mesh = doc["meshes"][node["mesh"]]
        for prim in mesh.get("primitives", []):
            if prim.get("mode", 4) != 4 or "POSITION" not in prim["attributes"]:
                continue
            raw = _accessor(doc, binary, prim["attributes"]["POSITION"])
            verts = [tuple(m[r][0] * x + m[r][1] * y + m[r][2] * z + m[r][3] for r in range(3))
                     for x, y, z in raw]
            if "indices" in prim:
                flat = [t[0] for t in _accessor(doc, binary, prim["indices"])]
            else:
                flat = list(range(len(verts)))
            tris = [tuple(flat[i:i + 3]) for i in range(0, len(flat) - 2, 3)]
            colors = None
            if "COLOR_0" in prim["attributes"]:
                raw_colors = _accessor(doc, binary, prim["attributes"]["COLOR_0"])
                colors = [tuple(c[:3]) for c in raw_colors]
            meshes.append(Mesh(verts, tris, colors, mesh.get("name", "")))
    return meshes


def read(path):
    """parse() of a file."""
    with open(path, "rb") as f:
        return parse(f.read())


def bounds(vertices):
    """((min x, y, z), (max x, y, z)) of a vertex list."""
    lo = [math.inf] * 3
    hi = [-math.inf] * 3
    for v in vertices:
        for i in range(3):
            lo[i] = min(lo[i], v[i])
            hi[i] = max(hi[i], v[i])
    return tuple(lo), tuple(hi)
