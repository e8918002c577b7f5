// Writes the generated part of the seed corpora (fuzz/seeds/<target>/) with vecset's own writers:
// PLY and OBJ (io::write_ply / write_obj), GLB (io::encode_glb / encode_glb_parts, plain, with
// vertex colours, textured, two parts), PNG (encode_png, 1/3/4 channels) and a small JPEG
// (stb_image_write). Hand-written seeds sit beside them. Built and run by fuzz/build.sh seeds.
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

// A private copy of the stb writer for the JPEG seeds (its JPEG code shifts negative values, which
// UBSan reports; this program is built without that check).
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb_image_write.h>

#include "core/fs.h"
#include "core/image.h"
#include "io/mesh_io.h"

namespace {

using vecset::Image;
using vecset::geometry::Mesh;
using vecset::geometry::Tri;
using vecset::geometry::Vec2;
using vecset::geometry::Vec3;

Mesh tetra() {
  Mesh m;
  m.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
  m.faces = {Tri(0, 2, 1), Tri(0, 1, 3), Tri(0, 3, 2), Tri(1, 2, 3)};
  return m;
}

Image pattern(int w, int h, int c) {
  Image im(w, h, c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k) im.at(x, y, k) = float((x * 3 + y * 5 + k * 7) % 11) / 10.f;
  return im;
}

void put(const std::string& path, const std::vector<uint8_t>& bytes) {
  vecset::fs::write_bytes_atomic(path, bytes.data(), bytes.size());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds SEEDS_DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  Mesh plain = tetra();
  Mesh colored = tetra();
  colored.colors = {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1), Vec3(0.5f, 0.5f, 0.5f)};
  Mesh textured = tetra();
  textured.uvs = {Vec2(0, 0), Vec2(1, 0), Vec2(0, 1), Vec2(0.5f, 0.5f)};
  textured.texture = std::make_shared<Image>(pattern(4, 4, 3));
  Mesh textured_rgba = textured;
  textured_rgba.texture = std::make_shared<Image>(pattern(2, 2, 4));
  textured_rgba.base_color = Eigen::Vector4f(0.5f, 0.8f, 1.f, 1.f);

  vecset::io::write_ply(dir + "/ply/tetra_written.ply", plain);
  vecset::io::write_ply(dir + "/ply/tetra_colors_written.ply", colored);
  vecset::io::write_obj(dir + "/obj/tetra_written.obj", plain);
  vecset::io::write_obj(dir + "/obj/tetra_colors_uv_written.obj", textured);
  vecset::io::write_obj(dir + "/obj/tetra_vertex_colors_written.obj", colored);

  put(dir + "/glb/tetra.glb", vecset::io::encode_glb(plain));
  put(dir + "/glb/tetra_colors.glb", vecset::io::encode_glb(colored));
  put(dir + "/glb/tetra_textured.glb", vecset::io::encode_glb(textured));
  put(dir + "/glb/two_parts.glb", vecset::io::encode_glb_parts({&textured, &textured_rgba}));

  put(dir + "/image/grey_3x2.png", vecset::encode_png(pattern(3, 2, 1)));
  put(dir + "/image/rgb_4x4.png", vecset::encode_png(pattern(4, 4, 3)));
  put(dir + "/image/rgba_5x3.png", vecset::encode_png(pattern(5, 3, 4)));
  const Image rgb = pattern(8, 8, 3);
  std::vector<uint8_t> px(rgb.data.size());
  for (size_t i = 0; i < px.size(); ++i) px[i] = uint8_t(std::lround(rgb.data[i] * 255.f));
  if (!stbi_write_jpg((dir + "/image/rgb_8x8.jpg").c_str(), 8, 8, 3, px.data(), 80)) return 1;
  std::vector<uint8_t> grey(16 * 8);
  for (size_t i = 0; i < grey.size(); ++i) grey[i] = uint8_t(i * 2);
  if (!stbi_write_jpg((dir + "/image/grey_16x8.jpg").c_str(), 16, 8, 1, grey.data(), 60)) return 1;
  return 0;
}
