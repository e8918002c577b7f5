#!/usr/bin/env bash
# Builds the libFuzzer target of the server's request checks (fuzz/serve_fuzz.cpp) into
# fuzz/out/serve_fuzz: the target and apps/serve's sources compiled here with clang 14, ASan +
# UBSan and coverage; the library under them (the public API and its layers, gcc, not
# instrumented) taken from a normal build, with LibTorch.
#   fuzz/build_serve.sh [BUILD_DIR]      (default: build; scripts/setup.sh makes it)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
build="$(cd "${1:-$root/build}" && pwd)"
CXX="${CXX:-clang++-14}"
[ -f "$build/src/api/libvecset_api.a" ] || { echo "no normal build in $build" >&2; exit 1; }
flags=(-std=c++17 -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=undefined
       -fno-omit-frame-pointer -D_GLIBCXX_USE_CXX11_ABI=1
       -I"$root/src" -I"$root/include" -I"$root/apps" -I"$here")
mkdir -p "$here/out/serve-obj"
objs=()
for s in apps/serve/{assets,http_error,jobs,requests,sha256}.cpp; do
  o="$here/out/serve-obj/$(basename "$s" .cpp).o"
  if [ ! -f "$o" ] || [ "$root/$s" -nt "$o" ] || [ "$0" -nt "$o" ]; then
    echo "compile $s"
    nice -n 19 "$CXX" "${flags[@]}" -fsanitize=fuzzer-no-link -c "$root/$s" -o "$o"
  fi
  objs+=("$o")
done
libs=()
for l in api edit sampling model io texture render geometry core; do libs+=("$build/src/$l/libvecset_$l.a"); done
t=/usr/lib/x86_64-linux-gnu
echo "link serve"
nice -n 19 "$CXX" "${flags[@]}" -fsanitize=fuzzer "$here/serve_fuzz.cpp" "${objs[@]}" \
  -Wl,--start-group "${libs[@]}" -Wl,--end-group \
  -Wl,--no-as-needed "$t/libtorch_cpu.so.1.13" "$t/libtorch.so.1.13" "$t/libc10.so.1.13" -Wl,--as-needed \
  "$t/libtinygltf.so.2.7.0" "$t/libassimp.so.5" "$t/libembree3.so.3" -ljpeg -lpthread -ldl \
  -o "$here/out/serve_fuzz"
