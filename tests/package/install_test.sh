#!/usr/bin/env bash
# The library as a package: installs the build into a fresh prefix, checks what landed there and
# what libvecset.so exports, then configures, builds and runs examples/consumer against the
# prefix with find_package(vecset), as a program outside this repository would.
#   tests/package/install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$(cd "$1" && pwd)"
src="$(cd "$2" && pwd)"
work="$(mktemp -d "${TMPDIR:-/tmp}/vecset-package.XXXXXX")"
trap 'rm -rf "$work"' EXIT
prefix="$work/prefix"
fail() { echo "FAIL: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$prefix" > "$work/install.log" || {
  cat "$work/install.log"; fail "cmake --install"; }

# What is installed: the four public headers (not the research header), the library with its
# version links, the package files.
for f in include/vecset/vecset.h include/vecset/error.h include/vecset/export.h \
         include/vecset/version.h lib/cmake/vecset/vecsetConfig.cmake \
         lib/cmake/vecset/vecsetConfigVersion.cmake lib/cmake/vecset/vecsetTargets.cmake; do
  [ -f "$prefix/$f" ] || fail "the install has no $f"
done
[ ! -e "$prefix/include/vecset/lab.h" ] || fail "the research header lab.h was installed"
lib="$(ls "$prefix"/lib/libvecset.so.*.*.* 2>/dev/null | head -n 1)"
[ -n "$lib" ] || fail "no versioned libvecset.so in $prefix/lib"
[ -L "$prefix/lib/libvecset.so" ] || fail "lib/libvecset.so is not a link to the versioned file"
version="$(sed -n 's/^#define VECSET_VERSION_STRING "\(.*\)"/\1/p' "$src/include/vecset/version.h")"
case "$lib" in *"libvecset.so.$version") ;; *) fail "$lib is not version $version" ;; esac

# The exported symbols: the API of <vecset/vecset.h> and <vecset/error.h> only.
nm -D --defined-only "$lib" | awk '$2 != "A" {print $3}' | c++filt > "$work/symbols.txt"
count="$(wc -l < "$work/symbols.txt")"
[ "$count" -gt 20 ] || fail "only $count exported symbols"
bad="$(grep -Ev '^(vecset::|typeinfo for vecset::|typeinfo name for vecset::|vtable for vecset::)' \
       "$work/symbols.txt" || true)"
[ -z "$bad" ] || { echo "$bad" | head -n 20 >&2; fail "symbols outside the API are exported"; }
internal="$(grep -E '^vecset::(api|edit|io|geometry|model|sampling|render|texture|fs|log|toy|eval|train|lab|detail)::' \
            "$work/symbols.txt" || true)"
[ -z "$internal" ] || { echo "$internal" | head -n 20 >&2; fail "internal symbols are exported"; }
for api in 'vecset::Engine::edit(' 'vecset::render_view(' 'vecset::version[abi:cxx11]()' \
           'typeinfo for vecset::Error' 'vecset::parse_frame('; do
  grep -qF "$api" "$work/symbols.txt" || fail "the API symbol $api is not exported"
done
echo "libvecset.so exports $count symbols, all of the API"

# A program outside the build, against the prefix only.
cmake -S "$src/examples/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$prefix" \
      -DCMAKE_BUILD_TYPE=Release > "$work/configure.log" 2>&1 || {
  cat "$work/configure.log"; fail "configuring examples/consumer with find_package(vecset)"; }
cmake --build "$work/consumer" > "$work/build.log" 2>&1 || {
  cat "$work/build.log"; fail "building examples/consumer"; }
grep -q -- "-I$src/src\b\|$src/src " "$work/build.log" && fail "the consumer saw vecset's src/"
mkdir -p "$work/out"
"$work/consumer/vecset_consumer" "$src/models/vecset-tiny" "$work/out" > "$work/run.log" 2>&1 || {
  cat "$work/run.log"; fail "vecset_consumer"; }
cat "$work/run.log"
grep -q "^refused: frame: 'sideways'" "$work/run.log" || fail "the library's error was not caught"
[ -s "$work/out/box_mask.png" ] && [ -s "$work/out/box_roundtrip.glb" ] || fail "no outputs"
# The program runs on the installed library, not on the build's.
ldd "$work/consumer/vecset_consumer" > "$work/ldd.txt"
grep -q "$prefix/lib/libvecset.so" "$work/ldd.txt" || {
  cat "$work/ldd.txt"; env | grep -E "^LD_|PATH" || true
  fail "vecset_consumer does not load $prefix/lib/libvecset.so"; }
echo "PASS"
