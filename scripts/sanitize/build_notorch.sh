#!/usr/bin/env bash
# The LibTorch-free part of scripts/sanitize.sh (--no-torch): compiles, with clang and the flags it
# is given, the sources of the layers core, geometry, io and render that do not parse LibTorch's
# headers (scripts/torch_sources.py decides, as it does for the precompiled header), and one test
# program per layer from that layer's tests that need nothing else; no CMake.
#   bash scripts/sanitize/build_notorch.sh BUILD_DIR "FLAGS"
# One exception: geometry/closest_point.cpp and geometry/metrics.cpp include only
# <ATen/Parallel.h> (LibTorch's thread pool, a 2 s header); they are compiled too and the
# programs link libc10/libtorch_cpu for at::parallel_for, so that the tests of the mesh readers,
# which measure their meshes with metrics.cpp, run. Left out: the files that include
# <torch/torch.h> or a header that does (core/threads.cpp, io/safetensors.cpp, io/state_dict.cpp,
# tests/geometry/fps_test.cpp, tests/io/safetensors_test.cpp) and the tests that run the vecset
# program (tests/*/cli_test.cpp).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
BUILD_DIR=$1
FLAGS=$2
CXX=${CXX:-clang++}
LAYERS=(core geometry io render)
# Sources whose only LibTorch include is <ATen/Parallel.h>.
PARALLEL_ONLY=(src/geometry/closest_point.cpp src/geometry/metrics.cpp)
JOBS=${JOBS:-$(nproc)}

mapfile -t TORCH < <(python3 scripts/torch_sources.py "$ROOT" | sed "s|^$ROOT/||")
for f in "${PARALLEL_ONLY[@]}"; do  # the exception holds while no header reaches <torch/...>
  if "$CXX" -std=c++17 -H -fsyntax-only -Isrc -Iinclude -isystem /usr/include/eigen3 "$f" 2>&1 |
     grep -q '^\.* .*/torch/'; then
    echo "build_notorch.sh: $f includes more of LibTorch than <ATen/Parallel.h>" >&2
    exit 1
  fi
done
uses_torch() {
  local f
  for f in "${PARALLEL_ONLY[@]}"; do [ "$f" = "$1" ] && return 1; done
  for f in "${TORCH[@]}"; do [ "$f" = "$1" ] && return 0; done
  return 1
}
skipped() { grep -q 'cli_run.h\|VECSET_BINARY' "$1"; }

out="$ROOT/$BUILD_DIR"
mkdir -p "$out/obj"
common=(-std=c++17 $FLAGS -Wall -Wextra -Wno-unused-parameter -I"$ROOT/src" -I"$ROOT/include"
        -I"$ROOT/tests" -isystem /usr/include/eigen3 -isystem /usr/include/stb
        -DVECSET_HAVE_EMBREE=1 -DVECSET_HAVE_ASSIMP=1 -DVECSET_HAVE_TINYGLTF=1 -DVECSET_HAVE_LIBJPEG=1
        -DVECSET_TEST_DATA="\"$ROOT/tests/data\"" -DVECSET_SOURCE_DIR="\"$ROOT\""
        -DVECSET_SHARED_DIR="\"$ROOT/../shared\"" -DVECSET_BINARY="\"$out/vecset\"")

# A small make: every object is rebuilt when its source, a header of src/ or tests/, or this
# script is newer; the compiles run JOBS at a time.
newest_header=$(find src include tests -name '*.h' -newer "$out/obj/.stamp" 2>/dev/null | head -1 || true)
[ -f "$out/obj/.stamp" ] || newest_header=all
compile() {  # SRC OBJ [extra flags]
  local src=$1 obj=$2
  shift 2
  if [ -n "$newest_header" ] || [ ! -f "$obj" ] || [ "$src" -nt "$obj" ] || [ "$0" -nt "$obj" ]; then
    echo "compile $src"
    nice -n 19 "$CXX" "${common[@]}" "$@" -c "$ROOT/$src" -o "$obj" || touch "$out/obj/.failed"
  fi
}
wait_some() {
  while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
}
rm -f "$out/obj/.failed"

lib_objs=()
declare -A test_srcs
for layer in "${LAYERS[@]}"; do
  for s in src/$layer/*.cpp; do
    uses_torch "$s" && continue
    o="$out/obj/${s//\//_}.o"
    wait_some
    compile "$s" "$o" &
    lib_objs+=("$o")
  done
  test_srcs[$layer]=""
  for t in tests/$layer/*_test.cpp; do
    { uses_torch "$t" || skipped "$t"; } && continue
    o="$out/obj/${t//\//_}.o"
    wait_some
    compile "$t" "$o" &
    test_srcs[$layer]+=" $o"
  done
done
main_obj="$out/obj/test_main_notorch.o"
compile tests/test_main.cpp "$main_obj" -DVECSET_TEST_NO_TORCH=1 &
wait
if [ -f "$out/obj/.failed" ]; then
  echo "build_notorch.sh: a compile failed" >&2
  exit 1
fi
touch "$out/obj/.stamp"

libs=(-lgmock -lgtest -lembree3 -lassimp -ltinygltf -ljpeg -ltorch_cpu -lc10 -lpthread -ldl)
for layer in "${LAYERS[@]}"; do
  [ -n "${test_srcs[$layer]}" ] || continue
  echo "link test_$layer"
  # shellcheck disable=SC2086
  nice -n 19 "$CXX" $FLAGS ${test_srcs[$layer]} "$main_obj" "${lib_objs[@]}" "${libs[@]}" \
    -o "$out/test_$layer"
done

# The fuzz targets as replay programs (fuzz/replay_main.cpp): run_notorch.sh gives each its seeds
# and regressions under the sanitizers. The config target also needs the model folder's config
# readers, which are free of LibTorch (model/config.cpp, sampling/scheduler_config.cpp), and the
# toycase target the toy world and its case files (src/research/toy, free of LibTorch but for
# samples.cpp).
extra_objs=()
for s in src/model/config.cpp src/sampling/scheduler_config.cpp fuzz/replay_main.cpp \
         src/research/toy/{cases,mesher,primitives,view,world,world_edits,world_json}.cpp; do
  o="$out/obj/${s//\//_}.o"
  wait_some
  compile "$s" "$o" -I"$ROOT/src/research" &
  extra_objs+=("$o")
done
fuzz_objs=()
for t in fuzz/*_fuzz.cpp; do
  # The server's and the benchmark files' targets run over layers that need LibTorch
  # (fuzz/build_over_library.sh).
  case "$t" in fuzz/serve_fuzz.cpp | fuzz/bench_fuzz.cpp) continue ;; esac
  o="$out/obj/${t//\//_}.o"
  wait_some
  compile "$t" "$o" -I"$ROOT/fuzz" -I"$ROOT/src/research" &
  fuzz_objs+=("$o")
done
wait
if [ -f "$out/obj/.failed" ]; then
  echo "build_notorch.sh: a compile of the fuzz replays failed" >&2
  exit 1
fi
rm -f "$out"/fuzz_replay_*  # a target that was removed must not be replayed from an old build
for o in "${fuzz_objs[@]}"; do
  name=$(basename "$o" .cpp.o)
  name=${name#fuzz_}
  echo "link fuzz_replay_${name%_fuzz}"
  nice -n 19 "$CXX" $FLAGS "$o" "${extra_objs[@]}" "${lib_objs[@]}" "${libs[@]}" \
    -o "$out/fuzz_replay_${name%_fuzz}"
done
