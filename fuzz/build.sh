#!/usr/bin/env bash
# Builds the libFuzzer targets into fuzz/out/ (clang 14, ASan + UBSan), straight from the sources
# of src/ they need: no CMake, no LibTorch.
#   fuzz/build.sh            all targets
#   fuzz/build.sh ply image  some of them
#   fuzz/build.sh seeds      rewrites the generated seeds (see make_seeds.cpp)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
out="$here/out"
CXX="${CXX:-clang++-14}"
flags=(-std=c++17 -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=undefined
       -fno-omit-frame-pointer -DVECSET_HAVE_LIBJPEG=1
       -I"$root/src" -I"$root/src/research" -I"$root/include" -isystem /usr/include/eigen3 -isystem /usr/include/stb)

# Sources of src/ linked into every target: files, log, images (stb; JPEG through Debian's
# libjpeg-turbo, which is not instrumented), the mesh type and
# the mesh readers (OBJ/PLY of our own, glTF through tinygltf compiled here; assimp_read.cpp
# without assimp only refuses), the safetensors header, the model folder's configs, and the toy
# world with its case files (with the renderer they make views with: our BVH, no Embree). None
# of them includes LibTorch.
sources=(
  core/fs.cpp
  core/log.cpp
  core/image.cpp
  geometry/mesh.cpp
  io/mesh_io.cpp
  io/obj_ply_read.cpp
  io/gltf_read.cpp
  io/gltf_tinygltf.cpp
  io/gltf_write.cpp
  io/assimp_read.cpp
  io/safetensors_header.cpp
  model/config.cpp
  sampling/scheduler_config.cpp
  render/camera.cpp
  render/raycast.cpp
  render/renderer.cpp
  research/toy/cases.cpp
  research/toy/mesher.cpp
  research/toy/primitives.cpp
  research/toy/view.cpp
  research/toy/world.cpp
  research/toy/world_edits.cpp
  research/toy/world_json.cpp
)
all_targets=(ply obj glb image safetensors config toycase)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all_targets[@]}")

mkdir -p "$out/obj"
objs=()
for s in "${sources[@]}"; do
  o="$out/obj/${s//\//_}.o"
  extra=()
  [ "$s" = io/gltf_tinygltf.cpp ] && extra=(-DVECSET_TINYGLTF_IMPLEMENTATION=1)
  if [ ! -f "$o" ] || [ "$root/src/$s" -nt "$o" ] || [ "$0" -nt "$o" ]; then
    echo "compile $s"
    nice -n 19 "$CXX" "${flags[@]}" -fsanitize=fuzzer-no-link "${extra[@]}" -c "$root/src/$s" -o "$o"
  fi
  objs+=("$o")
done
for t in "${targets[@]}"; do
  if [ "$t" = seeds ]; then
    # The generated seeds (fuzz/seeds/*/ *_written.*, *.glb, *.png, *.jpg) from vecset's writers.
    nice -n 19 "$CXX" "${flags[@]}" -fno-sanitize=shift "$here/make_seeds.cpp" "${objs[@]}" -ljpeg -lpthread -o "$out/make_seeds"
    "$out/make_seeds" "$here/seeds"
    continue
  fi
  echo "link $t"
  nice -n 19 "$CXX" "${flags[@]}" -fsanitize=fuzzer "$here/${t}_fuzz.cpp" "${objs[@]}" -ljpeg -lpthread \
    -o "$out/${t}_fuzz"
done
