"""The edit's camera convention in Blender terms (no bpy needed; docs/blender.md has the formulas).

Frames:
  * Blender object frame B: the object's local coordinates, +Z up, front towards -Y.
  * glTF object frame G: what the glTF exporter writes with +Y up (export_yup, its default):
      G = (Bx, Bz, -By)        and back        B = (Gx, -Gz, Gy).
    The server's cameras live in G.
  * The edit's camera at (azimuth a, elevation e) sits in the direction
    c_G = (sin a cos e, sin e, cos a cos e) from the point it looks at; up is +Y_G.
    In B: c_B = (sin a cos e, -cos a cos e, sin e); the view direction (camera -> target) is
    v_B = -c_B. By default it is the model's own camera, placed by the server about the mesh as
    the edit frames it (perspective or orthographic; its distance, target and size depend on
    the mesh): a render says where it sat (X-Vecset-Camera, client.parse_camera), and
    placed_camera_matrix / placed_camera_data turn that into a Blender camera. The explicit
    perspective camera looks at the origin from DISTANCE with FOV_DEG (camera_matrix).
  * A view direction in Blender world space w becomes v_B = inverse(L) w, L the 3x3 part of the
    object's matrix_world (a direction follows the inverse map of points).

So Blender's Front view (looking along +Y) is azimuth 0, Right (looking along -X) is 90, Back is
180, Left is -90, and a view from above has a positive elevation.
"""

import math

DISTANCE = 1.8  # the explicit perspective camera's distance from the object's origin
FOV_DEG = 49.13  # its full vertical field of view (square images)
MAX_ELEVATION = 89.9  # the API's range for elevation


def _norm(v):
    n = math.sqrt(sum(c * c for c in v))
    if n < 1e-12:
        raise ValueError("direction: expected a non-zero vector, got %r" % (tuple(v),))
    return tuple(c / n for c in v)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def blender_to_gltf(v):
    """A point or direction of the Blender object frame in the exported glTF frame."""
    x, y, z = v[0], v[1], v[2]
    return (x, z, -y)


def gltf_to_blender(v):
    """A point or direction of the glTF frame in the Blender object frame."""
    x, y, z = v[0], v[1], v[2]
    return (x, -z, y)


def wrap_azimuth(azimuth):
    """The same azimuth in (-180, 180]."""
    a = math.fmod(azimuth, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return a


def snap_angles(azimuth, elevation, step):
    """Azimuth and elevation rounded to multiples of step degrees (step <= 0: unchanged)."""
    if step and step > 0:
        azimuth = round(azimuth / step) * step
        elevation = round(elevation / step) * step
    elevation = max(-MAX_ELEVATION, min(MAX_ELEVATION, elevation))
    return wrap_azimuth(azimuth) + 0.0, elevation + 0.0


def camera_direction_gltf(azimuth, elevation):
    """Unit vector from the origin to the edit's camera, glTF frame."""
    a, e = math.radians(azimuth), math.radians(elevation)
    return (math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e))


def view_direction(azimuth, elevation):
    """Unit view direction (camera -> origin) of the edit's camera, Blender object frame."""
    c = gltf_to_blender(camera_direction_gltf(azimuth, elevation))
    return (-c[0], -c[1], -c[2])


def angles_from_view(direction, snap=0.0):
    """(azimuth, elevation) in degrees of a view direction given in the Blender object frame.

    The direction points from the eye into the scene (need not be unit length). Elevation is
    clamped to the API's +-89.9 degrees; straight up or down gives azimuth 0. snap > 0 rounds
    both angles to multiples of snap degrees.
    """
    v = _norm(direction)
    c = (-v[0], -v[1], -v[2])  # origin -> camera, Blender object frame
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, c[2]))))
    horizontal = math.hypot(c[0], c[1])
    azimuth = 0.0 if horizontal < 1e-9 else math.degrees(math.atan2(c[0], -c[1]))
    return snap_angles(azimuth, elevation, snap)


def _linear(matrix):
    return [[float(matrix[r][c]) for c in range(3)] for r in range(3)]


def _solve3(m, v):
    """x with m x = v (Cramer's rule); m a 3x3 list of rows."""
    det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    if abs(det) < 1e-15:
        raise ValueError("matrix_world: singular (an object scaled to zero)")
    out = []
    for k in range(3):
        mk = [[v[r] if c == k else m[r][c] for c in range(3)] for r in range(3)]
        d = (mk[0][0] * (mk[1][1] * mk[2][2] - mk[1][2] * mk[2][1]) -
             mk[0][1] * (mk[1][0] * mk[2][2] - mk[1][2] * mk[2][0]) +
             mk[0][2] * (mk[1][0] * mk[2][1] - mk[1][1] * mk[2][0]))
        out.append(d / det)
    return tuple(out)


def world_to_object_direction(matrix_world, direction):
    """A world-space direction in the object's frame: inverse(L) d, L = matrix_world's 3x3."""
    return _norm(_solve3(_linear(matrix_world), direction))


def object_to_world_direction(matrix_world, direction):
    """An object-frame direction in world space: L d, normalised."""
    m = _linear(matrix_world)
    return _norm(tuple(sum(m[r][c] * direction[c] for c in range(3)) for r in range(3)))


def angles_from_world_view(matrix_world, direction, snap=0.0):
    """(azimuth, elevation) of a world-space view direction for the object at matrix_world."""
    return angles_from_view(world_to_object_direction(matrix_world, direction), snap)


def world_view_from_angles(matrix_world, azimuth, elevation):
    """The world-space view direction of the edit's camera for the object at matrix_world."""
    return object_to_world_direction(matrix_world, view_direction(azimuth, elevation))


def camera_matrix(azimuth, elevation, distance=DISTANCE):
    """4x4 (rows) placing a Blender camera as the explicit perspective camera (the origin from
    distance), in the Blender object frame.

    Blender cameras look along their local -Z with +Y up: the columns are right, up, -forward
    and the eye position. Up is the object's +Z (glTF +Y), as on the server.
    """
    f = view_direction(azimuth, elevation)
    right = _cross(f, (0.0, 0.0, 1.0))
    if math.sqrt(sum(c * c for c in right)) < 1e-9:
        right = _cross(f, (1.0, 0.0, 0.0) if abs(f[0]) < 0.9 else (0.0, -1.0, 0.0))
    right = _norm(right)
    up = _cross(right, f)
    eye = tuple(-distance * c for c in f)
    cols = (right, up, tuple(-c for c in f), eye)
    return [[cols[c][r] for c in range(4)] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]


def look_at_matrix(eye, target, up):
    """4x4 (rows) of a Blender camera at eye looking at target with up leaning to up (one frame).

    The columns are right, up, -forward (Blender cameras look along their local -Z) and eye.
    """
    f = _norm(tuple(t - e for t, e in zip(target, eye)))
    right = _cross(f, up)
    if math.sqrt(sum(c * c for c in right)) < 1e-9:
        raise ValueError("camera: up %r is parallel to the view direction" % (tuple(up),))
    right = _norm(right)
    true_up = _cross(right, f)
    cols = (right, true_up, tuple(-c for c in f), tuple(float(c) for c in eye))
    return [[cols[c][r] for c in range(4)] for r in range(3)] + [[0.0, 0.0, 0.0, 1.0]]


def placed_camera_matrix(camera):
    """4x4 (rows) of a Blender camera where a render's camera sat, in the Blender object frame.

    camera: the X-Vecset-Camera header as a dict (client.parse_camera), in the glTF frame.
    """
    return look_at_matrix(gltf_to_blender(camera["eye"]), gltf_to_blender(camera["target"]),
                          gltf_to_blender(camera["up"]))


def placed_camera_data(camera, scale=1.0):
    """The Blender camera settings of a render's camera, for an object scaled by `scale`.

    A dict of Camera data attributes: type ("ORTHO" or "PERSP"), sensor_fit "VERTICAL" (the
    server's angle and half height are vertical), ortho_scale = 2 ortho_half (Blender's
    ortho_scale is the full extent along the fitted side; the full width of the larger side for
    square images), or angle_y (radians) and lens_unit "FOV"; clip_start / clip_end about the
    distance to the target.
    """
    d = math.sqrt(sum((a - b) ** 2 for a, b in zip(camera["eye"], camera["target"]))) * scale
    out = {"sensor_fit": "VERTICAL", "clip_start": max(1e-4, 0.01 * d),
           "clip_end": max(1.0, 100.0 * d)}
    if camera.get("projection") == "orthographic":
        out["type"] = "ORTHO"
        out["ortho_scale"] = 2.0 * float(camera["ortho_half"]) * scale
    else:
        out["type"] = "PERSP"
        out["lens_unit"] = "FOV"
        out["angle_y"] = math.radians(float(camera.get("fov_deg") or FOV_DEG))
    return out


def angles_from_camera(camera):
    """(azimuth, elevation) of a render's camera (its view direction, glTF frame)."""
    v = tuple(t - e for t, e in zip(camera["target"], camera["eye"]))
    return angles_from_view(gltf_to_blender(v))
