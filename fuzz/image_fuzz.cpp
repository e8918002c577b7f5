// Image input: core::read_image from a file (PNG/BMP/TGA via stb, JPEG via libjpeg-turbo), the
// in-memory decoder the glTF reader uses for textures (io::detail::decode_image), and the channel
// conversions a mask or reference image goes through (to_grey, to_rgb, composite_over). Only
// vecset::Error is a clean refusal.
#include <vecset/error.h>

#include "core/image.h"
#include "fuzz_common.h"
#include "io/mesh_io_parts.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = vecset::fuzz::write_input("input.img", data, size);
  try {
    const vecset::Image img = vecset::read_image(path, "fuzz image");
    const vecset::Image grey = vecset::to_grey(img, img.channels == 4);
    const vecset::Image rgb = vecset::to_rgb(grey);
    if (img.channels == 4) vecset::composite_over(img, 1.f, 1.f, 1.f);
    (void)rgb;
  } catch (const vecset::Error&) {
  }
  try {
    vecset::io::detail::decode_image(data, size, "fuzz texture");
  } catch (const vecset::Error&) {
  }
  return 0;
}
