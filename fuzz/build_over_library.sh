#!/usr/bin/env bash
# Builds the libFuzzer targets that run over the library as a normal build made it, because what
# they call links LibTorch: `serve` (fuzz/serve_fuzz.cpp, the server's request checks) and `bench`
# (fuzz/bench_fuzz.cpp, the benchmark files of research/eval), into fuzz/out/. The target, and
# for `serve` apps/serve's sources, are compiled here with clang 14, ASan + UBSan and coverage;
# the library under them (gcc, not instrumented) is taken from the normal build, with LibTorch.
#   fuzz/build_over_library.sh [--build BUILD_DIR] [serve] [bench]   (default: build/, both)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
build="$root/build"
if [ "${1:-}" = --build ]; then
  build="$2"
  shift 2
fi
build="$(cd "$build" && pwd)"
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(serve bench)
CXX="${CXX:-clang++-14}"
[ -f "$build/src/api/libvecset_api.a" ] || { echo "no normal build in $build" >&2; exit 1; }
flags=(-std=c++17 -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=undefined
       -fno-omit-frame-pointer -D_GLIBCXX_USE_CXX11_ABI=1
       -I"$root/src" -I"$root/src/research" -I"$root/include" -I"$root/apps" -I"$here"
       -isystem /usr/include/eigen3 -isystem /usr/include/torch/csrc/api/include)
t=/usr/lib/x86_64-linux-gnu
system_libs=(-Wl,--no-as-needed "$t/libtorch_cpu.so.1.13" "$t/libtorch.so.1.13" "$t/libc10.so.1.13"
             -Wl,--as-needed "$t/libtinygltf.so.2.7.0" "$t/libassimp.so.5" "$t/libembree3.so.3"
             -ljpeg -lpthread -ldl)
# The sources compiled here, instrumented; their objects come before the libraries, so that the
# libraries' own copies of them are not linked.
compile() {  # TARGET SOURCES...
  local target=$1 s o
  shift
  mkdir -p "$here/out/$target-obj"
  for s in "$@"; do
    o="$here/out/$target-obj/$(basename "$s" .cpp).o"
    if [ ! -f "$o" ] || [ "$root/$s" -nt "$o" ] || [ "$0" -nt "$o" ]; then
      echo "compile $s"
      nice -n 19 "$CXX" "${flags[@]}" -fsanitize=fuzzer-no-link -c "$root/$s" -o "$o"
    fi
    objs+=("$o")
  done
}
for target in "${targets[@]}"; do
  objs=()
  case "$target" in
    serve)
      compile serve apps/serve/{assets,http_error,jobs,requests,sha256}.cpp
      layers=(api edit sampling model io texture render geometry core) ;;
    bench)
      # The readers: the work folder and results (eval), Edit3D-Bench metadata, the toy case
      # index and the JSON files under them.
      compile bench src/research/eval/{bench_run,edit3d}.cpp src/research/toy/cases.cpp \
        src/core/fs.cpp
      layers=(eval toy edit sampling model io texture render geometry core) ;;
    *) echo "unknown target $target (serve or bench)" >&2; exit 2 ;;
  esac
  libs=()
  for l in "${layers[@]}"; do
    a=$(find "$build/src" -name "libvecset_$l.a" | head -n 1)
    [ -n "$a" ] || { echo "no libvecset_$l.a in $build" >&2; exit 1; }
    libs+=("$a")
  done
  echo "link $target"
  nice -n 19 "$CXX" "${flags[@]}" -fsanitize=fuzzer "$here/${target}_fuzz.cpp" "${objs[@]}" \
    -Wl,--start-group "${libs[@]}" -Wl,--end-group "${system_libs[@]}" -o "$here/out/${target}_fuzz"
done
