"""A schema check of the add-on's blender_manifest.toml, for Blenders without
`blender --command extension validate` (before 4.2) and for Python without Blender.

    python3 tests/blender/manifest_check.py [integrations/blender/vecset_edit]

The rules are those Blender 4.2's validator applies when it builds or validates an extension
(strict): the required fields and their types, an identifier `id`, semantic versions, a
`blender_version_min` of three numbers, a non-empty `license` list, a tagline and permission
reasons of at most 64 characters without trailing punctuation, permissions out of Blender's
list; and, for this add-on, that it is an add-on for Blender 4.2 or later whose id is its folder's
name, with SPDX licences and the name and version of bl_info in __init__.py (which Blender 3.4
to 4.1 read instead).
"""

import ast
import os
import re
import sys

REQUIRED = (("schema_version", str), ("id", str), ("version", str), ("name", str),
            ("tagline", str), ("maintainer", str), ("type", str), ("blender_version_min", str),
            ("license", list))
OPTIONAL = (("blender_version_max", str), ("website", str), ("copyright", list),
            ("permissions", dict), ("tags", list), ("platforms", list), ("wheels", list),
            ("build", dict))
PERMISSIONS = {"files", "network", "clipboard", "camera", "microphone"}
ADDON_TAGS = {"3D View", "Add Curve", "Add Mesh", "Animation", "Bake", "Camera", "Compositing",
              "Development", "Game Engine", "Geometry Nodes", "Grease Pencil", "Import-Export",
              "Lighting", "Material", "Modeling", "Mesh", "Node", "Object", "Paint", "Pipeline",
              "Physics", "Render", "Rigging", "Scene", "Sculpt", "Sequencer", "System",
              "Text Editor", "Tracking", "User Interface", "UV"}
SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)"
                    r"(?:-[0-9A-Za-z-]+(?:\.[0-9A-Za-z-]+)*)?(?:\+[0-9A-Za-z-]+(?:\.[0-9A-Za-z-]+)*)?$")
CONTROL = re.compile(r"[\x00-\x1f\x7f]")
TERSE_MAX = 64


def load_toml(path):
    """The manifest as a dict: tomllib where Python has it (3.11+), else a reader of the subset
    a manifest uses (tables, strings, lists of strings, comments)."""
    try:
        import tomllib
    except ImportError:
        tomllib = None
    if tomllib is not None:
        with open(path, "rb") as f:
            return tomllib.load(f)
    data, table = {}, None
    with open(path, encoding="utf-8") as f:
        text = f.read()
    for n, raw in enumerate(text.splitlines(), 1):
        line = _strip_comment(raw).strip()
        if not line:
            continue
        if line.startswith("["):
            name = line.strip("[]").strip()
            table = data
            for part in name.split("."):
                table = table.setdefault(part.strip(), {})
            continue
        key, eq, value = line.partition("=")
        if not eq:
            raise ValueError("%s:%d: not 'key = value': %r" % (path, n, raw))
        (table if table is not None else data)[key.strip()] = ast.literal_eval(value.strip())
    return data


def _strip_comment(line):
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def _text_error(value):
    if not value.strip():
        return "a non-empty string expected"
    if value != value.strip():
        return "text without leading/trailing white space expected"
    if CONTROL.search(value):
        return "text without control characters expected"
    return None


def _terse_error(value):
    if len(value) > TERSE_MAX:
        return "at most %d characters expected, found %d" % (TERSE_MAX, len(value))
    error = _text_error(value)
    if error:
        return error
    if not (value[-1].isalnum() or value[-1] in ")]}"):
        return "must not end with punctuation"
    return None


def _version_tuple(text):
    return tuple(int(x) for x in text.split("."))


def bl_info_of(addon_dir):
    """bl_info of the add-on's __init__.py, read without importing it."""
    with open(os.path.join(addon_dir, "__init__.py"), encoding="utf-8") as f:
        tree = ast.parse(f.read())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "bl_info"
                                                for t in node.targets):
            return ast.literal_eval(node.value)
    return None


def check_manifest(addon_dir):
    """The problems of addon_dir/blender_manifest.toml as sentences (empty: none)."""
    path = os.path.join(addon_dir, "blender_manifest.toml")
    if not os.path.isfile(path):
        return ["%s: no such file" % path]
    try:
        m = load_toml(path)
    except Exception as e:  # noqa: BLE001 - reported
        return ["%s: not TOML: %s" % (path, e)]
    errors = []
    known = dict(REQUIRED + OPTIONAL)
    for key, ty in REQUIRED:
        if key not in m:
            errors.append("missing %r" % key)
        elif not isinstance(m[key], ty):
            errors.append("%r must be a %s, not %s" % (key, ty.__name__, type(m[key]).__name__))
    for key, ty in OPTIONAL:
        if key in m and not isinstance(m[key], ty):
            errors.append("%r must be a %s, not %s" % (key, ty.__name__, type(m[key]).__name__))
    errors += ["unknown key %r" % k for k in m if k not in known]
    if errors:
        return errors

    pid = m["id"]
    if not pid.isidentifier() or "__" in pid or pid.startswith("_") or pid.endswith("_"):
        errors.append("id %r: a Python identifier without leading, trailing or double '_'" % pid)
    for key in ("schema_version", "version"):
        if not SEMVER.match(m[key]):
            errors.append("%s %r is not a semantic version" % (key, m[key]))
    for key in ("name", "maintainer"):
        error = _text_error(m[key])
        if error:
            errors.append("%s: %s" % (key, error))
    error = _terse_error(m["tagline"])
    if error:
        errors.append("tagline %r: %s" % (m["tagline"], error))
    if m["type"] not in ("add-on", "theme"):
        errors.append("type %r: 'add-on' or 'theme' expected" % m["type"])
    for key in ("blender_version_min", "blender_version_max"):
        if key in m and not re.match(r"^\d+\.\d+\.\d+$", m[key]):
            errors.append("%s %r: three numbers separated by '.' expected" % (key, m[key]))
    if not m["license"] or not all(isinstance(x, str) and x.strip() for x in m["license"]):
        errors.append("license: a non-empty list of non-empty strings expected")
    for key in ("tags", "platforms", "copyright", "wheels"):
        if key in m and not all(isinstance(x, str) and x.strip() for x in m[key]):
            errors.append("%s: a list of non-empty strings expected" % key)
    for key, reason in (m.get("permissions") or {}).items():
        if key not in PERMISSIONS:
            errors.append("permission %r: one of %s expected" % (key, sorted(PERMISSIONS)))
        elif not isinstance(reason, str) or _terse_error(reason):
            errors.append("permission %r: reason %r: %s" % (
                key, reason, _terse_error(reason) if isinstance(reason, str) else "a string"))
    if m["type"] == "add-on":
        errors += ["tag %r is not one of Blender's add-on tags" % t for t in m.get("tags", [])
                   if t not in ADDON_TAGS]
    for pattern in (m.get("build") or {}).get("paths_exclude_pattern", []):
        if not isinstance(pattern, str) or not pattern:
            errors.append("build.paths_exclude_pattern: non-empty strings expected")
    if errors:
        return errors

    # This add-on's own rules.
    if m["schema_version"] != "1.0.0":
        errors.append("schema_version %r: 1.0.0 expected" % m["schema_version"])
    if m["type"] != "add-on":
        errors.append("type %r: 'add-on' expected" % m["type"])
    if _version_tuple(m["blender_version_min"]) < (4, 2, 0):
        errors.append("blender_version_min %r: extensions start with 4.2.0" %
                      m["blender_version_min"])
    if pid != os.path.basename(os.path.normpath(addon_dir)):
        errors.append("id %r is not the add-on folder's name" % pid)
    if not all(x.startswith("SPDX:") for x in m["license"]):
        errors.append("license %r: SPDX identifiers ('SPDX:...') expected" % m["license"])
    info = bl_info_of(addon_dir)
    if info is None:
        errors.append("__init__.py has no bl_info (Blender before 4.2 needs it)")
    else:
        if info.get("name") != m["name"]:
            errors.append("name %r is not bl_info's %r" % (m["name"], info.get("name")))
        if ".".join(str(x) for x in info.get("version", ())) != m["version"]:
            errors.append("version %r is not bl_info's %r" % (m["version"], info.get("version")))
        if tuple(info.get("blender", ())) >= (4, 2, 0):
            errors.append("bl_info's blender %r: the legacy add-on is for Blender before 4.2" %
                          (info.get("blender"),))
    return errors


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    folder = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        here, "..", "..", "integrations", "blender", "vecset_edit")
    problems = check_manifest(folder)
    for p in problems:
        print("manifest: " + p)
    print("manifest: %s" % ("ok" if not problems else "%d problem(s)" % len(problems)))
    sys.exit(1 if problems else 0)
