#!/usr/bin/env python3
"""Checks that every #include of the source tree points down the layer graph.

Usage: python3 scripts/check_layers.py [ROOT]   (ROOT: the repository, default: this script's)
       python3 scripts/check_layers.py --self-test   (a tree with deliberate upward includes fails)

The graph (src/CMakeLists.txt states it too): a layer may include its own headers and those of the
layers it depends on, directly or not. The research tier (src/research/...) may include any
product layer; no product layer includes the research tier. The programs (apps/, examples/ and
the API tests, tests/api/) include only the public headers <vecset/...> (and the standard
library, CLI11, GoogleTest). Exit 1 names every include
that breaks the graph, with its file and line.
"""
import pathlib
import re
import sys

# layer -> the layers it may include besides itself (direct dependencies; closed transitively).
DEPENDS = {
    "core": [],
    "geometry": ["core"],
    "io": ["geometry"],
    "render": ["geometry"],
    "model": ["io"],
    "sampling": ["model"],
    "texture": ["render"],
    "edit": ["sampling", "texture"],
    "api": ["edit"],
    # research tier
    "toy": ["render", "io"],
    "eval": ["edit", "toy"],
    "train": ["eval"],
    "lab": ["train", "api"],
}
RESEARCH = {"toy", "eval", "train", "lab"}
# Programs over the public library, and the <...> folders they may include besides the standard
# library: the public headers, CLI11, nlohmann JSON, GoogleTest (tests/api), POSIX; and the
# program libraries of apps/ (apps/serve).
PROGRAMS = ["apps", "examples", "tests/api"]
ANGLED = {"vecset", "CLI", "gtest", "sys", "nlohmann"}
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


def closure(layer, seen=None):
    seen = set() if seen is None else seen
    for dep in DEPENDS[layer]:
        if dep not in seen:
            seen.add(dep)
            closure(dep, seen)
    return seen


def layer_of(path, root):
    rel = path.relative_to(root).parts
    if rel[0] != "src":
        return None
    if rel[1] == "research":
        return rel[2]
    return rel[1]


def check(root):
    root = pathlib.Path(root).resolve()
    problems = []
    for path in sorted(root.glob("src/**/*")):
        if path.suffix not in (".h", ".cpp"):
            continue
        layer = layer_of(path, root)
        if layer not in DEPENDS:
            problems.append(f"{path.relative_to(root)}: folder '{layer}' is not in the layer graph")
            continue
        allowed = closure(layer) | {layer}
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            m = INCLUDE.match(line)
            if not m or m.group(1) != '"':
                continue
            target = m.group(2).split("/")[0]
            if target not in DEPENDS:
                continue
            if target not in allowed:
                kind = ("the research tier" if target in RESEARCH and layer not in RESEARCH
                        else f"layer '{target}'")
                problems.append(f"{path.relative_to(root)}:{n}: layer '{layer}' includes "
                                f"\"{m.group(2)}\" from {kind}, which is not below it")
    programs = [p for d in PROGRAMS for p in sorted(root.glob(d + "/**/*"))]
    for path in programs:
        if path.suffix not in (".h", ".cpp"):
            continue
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            m = INCLUDE.match(line)
            if not m:
                continue
            name = m.group(2)
            # Quoted: a header beside the file, or one of a program library in apps/ (serve/...).
            local = m.group(1) == '"' and (("/" not in name and (path.parent / name).exists())
                                           or (root / "apps" / name).exists())
            public = m.group(1) == "<" and ("/" not in name or name.split("/")[0] in ANGLED)
            if not (local or public):
                problems.append(f"{path.relative_to(root)}:{n}: a program includes \"{name}\"; "
                                "programs include only the public headers <vecset/...>")
    return problems


def self_test():
    """The check itself: a tree with upward includes must fail, naming each; a clean one passes."""
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        t = pathlib.Path(tmp)
        files = {
            "src/geometry/mesh.cpp": '#include "geometry/mesh.h"\n#include "core/error.h"\n',
            "src/edit/a.cpp": '#include "sampling/pipeline.h"\n#include "render/camera.h"\n',
            "apps/vecset/main.cpp": '#include <vecset/vecset.h>\n#include <cstdio>\n',
        }
        for name, text in files.items():
            (t / name).parent.mkdir(parents=True, exist_ok=True)
            (t / name).write_text(text)
        assert check(t) == [], check(t)
        (t / "src/geometry/up.cpp").write_text('#include "edit/mesh_edit.h"\n')
        (t / "src/edit/b.cpp").write_text('#include "eval/metrics.h"\n')
        (t / "apps/vecset/cmd.cpp").write_text('#include "core/log.h"\n#include <torch/torch.h>\n')
        found = check(t)
        expect = ["src/geometry/up.cpp:1: layer 'geometry' includes \"edit/mesh_edit.h\"",
                  "src/edit/b.cpp:1: layer 'edit' includes \"eval/metrics.h\" from the research",
                  "apps/vecset/cmd.cpp:1: a program includes \"core/log.h\"",
                  "apps/vecset/cmd.cpp:2: a program includes \"torch/torch.h\""]
        for e in expect:
            assert any(f.startswith(e) for f in found), (e, found)
        assert len(found) == len(expect), found
    print("check_layers: the self-test caught every deliberate upward include")
    return 0


def main():
    if sys.argv[1:] == ["--self-test"]:
        return self_test()
    root = sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parent.parent
    problems = check(root)
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"check_layers: {len(problems)} include(s) break the layer graph", file=sys.stderr)
        return 1
    print("check_layers: every include points down the layer graph")
    return 0


if __name__ == "__main__":
    sys.exit(main())
