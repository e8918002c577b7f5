// GLB bytes through the glTF reader of our own (io/gltf_native.cpp, used by builds without
// tinygltf), then the same interpretation and mesh checks as read_glb_bytes. Only vecset::Error
// is a clean refusal.
#include <vecset/error.h>

#include <vector>

#include "fuzz_common.h"
#include "io/gltf_doc.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  vecset::fuzz::scratch_dir();  // quiet log
  const std::vector<uint8_t> bytes(data, data + size);
  try {
    const vecset::io::detail::GltfDoc doc = vecset::io::detail::parse_gltf(bytes, "", "fuzz.glb");
    const vecset::geometry::Mesh mesh = vecset::io::detail::gltf_to_mesh(doc, "fuzz.glb");
    vecset::geometry::validate(mesh, "fuzz.glb");
  } catch (const vecset::Error&) {
  }
  return 0;
}
