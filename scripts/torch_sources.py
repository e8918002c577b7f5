#!/usr/bin/env python3
"""Prints the .cpp files of src/, tests/ and apps/ that include LibTorch, directly or through the
repository's own headers, one absolute path per line.

CMake uses the list at configure time (cmake/VecsetTarget.cmake): only these files are compiled
with the shared precompiled header of LibTorch; loading that 600 MB header costs more than it saves
in a file that never parses LibTorch. A file missing from the list still builds, only slower.
"""
import functools
import pathlib
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]', re.M)
TORCH = ("torch/", "ATen/", "c10/")


def main():
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".").resolve()
    search = [root / "src", root / "src" / "research", root / "include", root / "tests"]

    def find(name, here):
        for base in [here] + search:
            p = base / name
            if p.is_file():
                return p.resolve()
        return None

    @functools.lru_cache(maxsize=None)
    def uses_torch(path):
        for name in INCLUDE.findall(path.read_text(errors="replace")):
            if name.startswith(TORCH):
                return True
            dep = find(name, path.parent)
            if dep is not None and dep != path and uses_torch(dep):
                return True
        return False

    for top in ("src", "tests", "apps", "examples"):
        for path in sorted((root / top).rglob("*.cpp")):
            if uses_torch(path.resolve()):
                print(path.resolve())
    return 0


if __name__ == "__main__":
    sys.exit(main())
