// GLB bytes: io::read_glb_bytes (tinygltf parses, io/gltf_read.cpp interprets, merge and mesh
// checks). Only vecset::Error is a clean refusal.
#include <vecset/error.h>

#include <vector>

#include "fuzz_common.h"
#include "io/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  vecset::fuzz::scratch_dir();  // quiet log
  const std::vector<uint8_t> bytes(data, data + size);
  try {
    vecset::io::read_glb_bytes(bytes, "fuzz.glb");
  } catch (const vecset::Error&) {
  }
  return 0;
}
