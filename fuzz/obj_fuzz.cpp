// OBJ input: the reader of our own (io/obj_ply_read.cpp), then the mesh checks. The file sits
// alone in its folder, so mtllib/map_Kd references resolve to missing files. Only vecset::Error
// is a clean refusal.
#include <vecset/error.h>

#include "fuzz_common.h"
#include "geometry/mesh.h"
#include "io/mesh_io_parts.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = vecset::fuzz::write_input("input.obj", data, size);
  try {
    const vecset::geometry::Mesh mesh = vecset::io::detail::read_obj_native(path, "fuzz.obj");
    vecset::geometry::validate(mesh, "fuzz.obj");
  } catch (const vecset::Error&) {
  }
  return 0;
}
