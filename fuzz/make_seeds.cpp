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

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "core/image.h"
#include "io/mesh_io.h"
#include "toy/cases.h"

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

// A safetensors file laid out as the writer does it: tensors by name, data in that order, the
// header padded with spaces to a multiple of 8.
struct SeedTensor {
  std::string name, dtype;
  std::vector<int64_t> shape;
  size_t element_size;
};
std::vector<uint8_t> safetensors_bytes(const std::vector<SeedTensor>& tensors,
                                       const nlohmann::json& metadata) {
  nlohmann::json header = nlohmann::json::object();
  uint64_t offset = 0;
  for (const auto& t : tensors) {
    uint64_t n = t.element_size;
    for (int64_t d : t.shape) n *= uint64_t(d);
    header[t.name] = {
        {"dtype", t.dtype}, {"shape", t.shape}, {"data_offsets", {offset, offset + n}}};
    offset += n;
  }
  if (!metadata.is_null()) header["__metadata__"] = metadata;
  std::string h = header.dump();
  while (h.size() % 8 != 0) h.push_back(' ');
  std::vector<uint8_t> out(8 + h.size() + offset);
  for (int i = 0; i < 8; ++i) out[i] = uint8_t((uint64_t(h.size()) >> (8 * i)) & 0xff);
  std::copy(h.begin(), h.end(), out.begin() + 8);
  for (size_t i = 8 + h.size(); i < out.size(); ++i) out[i] = uint8_t(i * 37);
  return out;
}

// A config seed: the selector byte of fuzz/config_fuzz.cpp, then the file.
void put_config(const std::string& path, uint8_t selector, const std::string& text) {
  std::vector<uint8_t> bytes{selector};
  bytes.insert(bytes.end(), text.begin(), text.end());
  vecset::fs::write_bytes_atomic(path, bytes.data(), bytes.size());
}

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

  // safetensors: every dtype, an empty tensor, a scalar, metadata.
  put(dir + "/safetensors/small_written.safetensors",
      safetensors_bytes({{"a.weight", "F32", {2, 3}, 4},
                         {"b.bias", "F16", {3}, 2},
                         {"c", "BF16", {1, 2}, 2},
                         {"d.index", "I64", {2}, 8},
                         {"e", "BOOL", {4}, 1},
                         {"empty", "F32", {0, 5}, 4},
                         {"scalar", "F64", {}, 8}},
                        {{"format", "pt"}, {"vecset", "seed"}}));
  put(dir + "/safetensors/ints_written.safetensors", safetensors_bytes({{"i8", "I8", {3}, 1},
                                                                        {"i16", "I16", {2, 2}, 2},
                                                                        {"i32", "I32", {1}, 4},
                                                                        {"u8", "U8", {2, 1, 2}, 1}},
                                                                       nullptr));

  // Configs: the shipped model's own files, then forms the readers also accept.
  const std::string model = dir + "/../../models/vecset-tiny";
  const std::pair<const char*, uint8_t> files[] = {
      {"/vae/config.json", 0},
      {"/transformer/config.json", 1},
      {"/image_encoder_dinov2/config.json", 2},
      {"/feature_extractor_dinov2/preprocessor_config.json", 3},
      {"/scheduler/scheduler_config.json", 4}};
  const char* names[] = {"vae", "transformer", "dinov2", "preprocessor", "scheduler"};
  for (const auto& [file, selector] : files)
    put_config(dir + "/config/" + names[selector] + "_tiny.json", selector,
               vecset::fs::read_text(model + file, "seed config"));
  put_config(dir + "/config/preprocessor_int_sizes.json", 3,
             R"({"size": 224, "crop_size": 224, "resample": 2, "image_mean": [0.5, 0.5, 0.5],)"
             R"( "image_std": [0.5, 0.5, 0.5], "image_processor_type": "BitImageProcessorFast"})");
  put_config(
      dir + "/config/preprocessor_height_width.json", 3,
      R"({"size": {"height": 252, "width": 196}, "crop_size": {"height": 224, "width": 224},)"
      R"( "do_center_crop": false, "rescale_factor": 0.00392156862745098})");
  put_config(dir + "/config/dinov2_defaults.json", 2, "{}");
  put_config(dir + "/config/scheduler_shift.json", 4,
             R"({"num_train_timesteps": 1000, "shift": 3.0, "use_dynamic_shifting": false})");

  // Toy cases: the files of two real cases (vecset's own case writer, small meshes and views),
  // each file behind the selector byte of fuzz/toycase_fuzz.cpp.
  const std::string scratch = dir + "/../out/toycase-seeds";
  vecset::toy::CaseOptions small;
  small.mesh_resolution = 24;
  small.image_size = 24;
  small.min_mask_pixels = 2;
  const auto cases = vecset::toy::make_toy_cases(1000003, 2, scratch, small);
  put_config(dir + "/toycase/cases_index.json", 1,
             vecset::fs::read_text(scratch + "/cases.json", "seed case index"));
  for (const auto& name : cases)
    put_config(dir + "/toycase/" + name + "_case.json", 0,
               vecset::fs::read_text(scratch + "/" + name + "/case.json", "seed case"));
  return 0;
}
