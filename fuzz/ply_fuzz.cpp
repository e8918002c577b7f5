// PLY input: the reader of our own (io/obj_ply_read.cpp), then the mesh checks every reader
// result passes. Only vecset::Error is a clean refusal.
#include <vecset/error.h>

#include "fuzz_common.h"
#include "geometry/mesh.h"
#include "io/mesh_io_parts.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = vecset::fuzz::write_input("input.ply", data, size);
  try {
    const vecset::geometry::Mesh mesh = vecset::io::detail::read_ply_native(path, "fuzz.ply");
    vecset::geometry::validate(mesh, "fuzz.ply");
  } catch (const vecset::Error&) {
  }
  return 0;
}
