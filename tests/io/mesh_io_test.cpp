#include "io/mesh_io.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>

#include <sys/stat.h>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "geometry/metrics.h"
#include "geometry/primitives.h"
#include "geometry/sample.h"
#include "io/gltf_doc.h"
#include "io/mesh_io_parts.h"

namespace {
using vecset::Error;
using vecset::ErrorCode;
using vecset::Image;
using namespace vecset::geometry;
using nlohmann::json;
namespace io = vecset::io;

std::string tmp_path(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / "vecset_mesh_io_test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

using vecset::testing::code_of;

// Assembles a .glb from a glTF JSON document and its binary buffer (test-side, from the spec).
std::vector<uint8_t> make_glb(json gltf, std::vector<uint8_t> bin) {
  while (bin.size() % 4) bin.push_back(0);
  gltf["asset"] = {{"version", "2.0"}};
  gltf["buffers"] = {{{"byteLength", bin.size()}}};
  std::string js = gltf.dump();
  while (js.size() % 4) js.push_back(' ');
  std::vector<uint8_t> out;
  auto u32 = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back((v >> (8 * i)) & 0xff);
  };
  u32(0x46546C67);
  u32(2);
  u32(uint32_t(28 + js.size() + bin.size()));
  u32(uint32_t(js.size()));
  u32(0x4E4F534A);
  out.insert(out.end(), js.begin(), js.end());
  u32(uint32_t(bin.size()));
  u32(0x004E4942);
  out.insert(out.end(), bin.begin(), bin.end());
  return out;
}

// Appends raw values to a buffer (4-byte aligned) and returns a bufferView JSON for them.
template <typename T>
json add_view(std::vector<uint8_t>& bin, const std::vector<T>& values) {
  while (bin.size() % 4) bin.push_back(0);
  const size_t off = bin.size();
  bin.resize(off + values.size() * sizeof(T));
  std::memcpy(bin.data() + off, values.data(), values.size() * sizeof(T));
  return {{"buffer", 0}, {"byteOffset", off}, {"byteLength", values.size() * sizeof(T)}};
}

json primitive(json attributes, int indices = -1, int mode = -1, int material = -1) {
  json p = json::object();
  p["attributes"] = attributes;
  if (indices >= 0) p["indices"] = indices;
  if (mode >= 0) p["mode"] = mode;
  if (material >= 0) p["material"] = material;
  return p;
}

json mesh_of(json prim) {
  json m = json::object();
  m["primitives"] = json::array({prim});
  return m;
}

json textured_material(int texture, std::vector<double> factor = {}) {
  json pbr = json::object();
  pbr["baseColorTexture"] = json::object({{"index", texture}});
  if (!factor.empty()) pbr["baseColorFactor"] = factor;
  return json::object({{"pbrMetallicRoughness", pbr}});
}

json plain_material(std::vector<double> factor) {
  json pbr = json::object();
  pbr["baseColorFactor"] = factor;
  return json::object({{"pbrMetallicRoughness", pbr}});
}

// A 2 x 2 texture with exactly representable 8-bit values.
std::shared_ptr<Image> checker(float r, float g) {
  auto im = std::make_shared<Image>(2, 2, 3);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) {
      im->at(x, y, 0) = (x + y) % 2 ? r : 51 / 255.f;
      im->at(x, y, 1) = g;
      im->at(x, y, 2) = (10 * (x + 2 * y)) / 255.f;
    }
  return im;
}

void expect_same(const Mesh& a, const Mesh& b) {
  EXPECT_EQ(a.vertices, b.vertices);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.uvs, b.uvs);
  EXPECT_EQ(a.base_color, b.base_color);
  ASSERT_EQ(bool(a.texture), bool(b.texture));
  if (a.texture) {
    EXPECT_EQ(a.texture->width, b.texture->width);
    EXPECT_EQ(a.texture->channels, b.texture->channels);
    EXPECT_EQ(a.texture->data, b.texture->data);
  }
}

// Reads a .glb from memory and from a file (tinygltf's two entry points); both must agree.
Mesh read_both(const std::vector<uint8_t>& bytes) {
  const std::string p = tmp_path("read_both.glb");
  write_file(p, std::string(bytes.begin(), bytes.end()));
  const Mesh m = io::read_glb_bytes(bytes);
  expect_same(m, io::read_mesh(p));
  return m;
}

TEST(UnitMeshIo, GlbRoundTripWithColoursIsExact) {
  Mesh m = make_icosphere(2, 0.37f, Vec3(0.1f, -0.2f, 0.3f));
  for (size_t i = 0; i < m.vertices.size(); ++i)
    m.colors.push_back(Vec3(float(i % 7) / 7, 0.25f, 1.f / float(i + 1)));
  const std::string p = tmp_path("colors.glb");
  io::write_glb(p, m);
  const Mesh r = io::read_mesh(p);
  expect_same(r, read_both(vecset::fs::read_bytes(p, "glb")));
  EXPECT_EQ(r.vertices, m.vertices);
  EXPECT_EQ(r.faces, m.faces);
  EXPECT_EQ(r.colors, m.colors);
  EXPECT_FALSE(r.has_texture());
  EXPECT_EQ(r.base_color, Eigen::Vector4f(1, 1, 1, 1));
}

// The JSON chunk of a .glb.
json glb_json(const std::vector<uint8_t>& glb) {
  uint32_t len = 0;
  std::memcpy(&len, glb.data() + 12, 4);
  return json::parse(std::string(glb.begin() + 20, glb.begin() + 20 + len));
}

TEST(UnitMeshIo, GlbPartsKeepEachPartsOwnMaterialAndOnePartIsThePlainFile) {
  Mesh tex = make_box(Vec3(-0.5f, -0.5f, -0.5f), Vec3(0.5f, 0.25f, 0.5f));
  for (size_t i = 0; i < tex.vertices.size(); ++i) tex.uvs.emplace_back(0.1f * i, 1.f - 0.05f * i);
  tex.texture = checker(204 / 255.f, 102 / 255.f);
  Mesh col = make_icosphere(1, 0.3f, Vec3(0, 1, 0));
  col.colors.assign(col.vertices.size(), Vec3(0.9f, 0.5f, 0.1f));
  EXPECT_EQ(io::encode_glb_parts({&tex}), io::encode_glb(tex));
  const auto bytes = io::encode_glb_parts({&tex, &col, &tex});
  const json j = glb_json(bytes);
  ASSERT_EQ(j["meshes"][0]["primitives"].size(), 3u);
  EXPECT_EQ(j["materials"].size(), 3u);
  EXPECT_EQ(j["images"].size(), 1u);  // the two textured parts share one image
  EXPECT_TRUE(j["materials"][0]["pbrMetallicRoughness"].contains("baseColorTexture"));
  EXPECT_FALSE(j["materials"][1]["pbrMetallicRoughness"].contains("baseColorTexture"));
  EXPECT_TRUE(j["meshes"][0]["primitives"][1]["attributes"].contains("COLOR_0"));
  EXPECT_TRUE(j["meshes"][0]["primitives"][2]["attributes"].contains("TEXCOORD_0"));
  // Read back: the parts merged in order, positions exact.
  const Mesh r = io::read_glb_bytes(bytes);
  ASSERT_EQ(r.vertices.size(), 2 * tex.vertices.size() + col.vertices.size());
  for (size_t v = 0; v < tex.vertices.size(); ++v) EXPECT_EQ(r.vertices[v], tex.vertices[v]);
  for (size_t v = 0; v < col.vertices.size(); ++v)
    EXPECT_EQ(r.vertices[tex.vertices.size() + v], col.vertices[v]);
  EXPECT_THROW(io::encode_glb_parts({}), Error);
}

TEST(UnitMeshIo, GlbRoundTripWithTextureIsExact) {
  Mesh m = make_box(Vec3(-0.5f, -0.5f, -0.5f), Vec3(0.5f, 0.25f, 0.5f));
  for (size_t i = 0; i < m.vertices.size(); ++i) m.uvs.emplace_back(0.1f * i, 1.f - 0.05f * i);
  m.texture = checker(204 / 255.f, 102 / 255.f);
  m.base_color = Eigen::Vector4f(0.5f, 1.f, 0.75f, 1.f);
  const std::string p = tmp_path("textured.glb");
  io::write_glb(p, m);
  const Mesh r = io::read_mesh(p);
  expect_same(r, read_both(vecset::fs::read_bytes(p, "glb")));
  EXPECT_EQ(r.vertices, m.vertices);
  EXPECT_EQ(r.faces, m.faces);
  EXPECT_EQ(r.uvs, m.uvs);
  ASSERT_TRUE(r.has_texture());
  EXPECT_EQ(r.texture->width, 2);
  EXPECT_EQ(r.texture->channels, 3);
  EXPECT_EQ(r.texture->data, m.texture->data);
  EXPECT_EQ(r.base_color, m.base_color);
  // Same surface colours.
  for (int f = 0; f < 12; ++f)
    EXPECT_TRUE(surface_color(r, f, 0.3f, 0.3f).isApprox(surface_color(m, f, 0.3f, 0.3f)));
  // Plain mesh: base colour carried by the material.
  Mesh plain = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  plain.base_color = Eigen::Vector4f(0.2f, 0.4f, 0.6f, 1.f);
  const Mesh rp = io::read_glb_bytes(io::encode_glb(plain));
  EXPECT_FALSE(rp.has_colors());
  EXPECT_EQ(rp.base_color, plain.base_color);
}

TEST(UnitMeshIo, SceneGraphTransformsStripsAndAttributeTypes) {
  // Node 0 (translation (1,2,3), child 1); node 1 (scale 2, rotation 90 deg about +Z) holds mesh 0:
  // one non-indexed triangle with normalized ubyte COLOR_0. Node 2 (mirror x via matrix) holds
  // mesh 1: an indexed uint16 strip of two triangles with float colours.
  std::vector<uint8_t> bin;
  json views = json::array(), accessors = json::array();
  auto accessor = [&](json view, int comp, size_t count, const char* type, bool norm = false) {
    views.push_back(view);
    json a = {{"bufferView", views.size() - 1},
              {"componentType", comp},
              {"count", count},
              {"type", type}};
    if (norm) a["normalized"] = true;
    accessors.push_back(a);
    return int(accessors.size()) - 1;
  };
  const int pos0 = accessor(add_view<float>(bin, {0, 0, 0, 1, 0, 0, 0, 1, 0}), 5126, 3, "VEC3");
  const int col0 =
      accessor(add_view<uint8_t>(bin, {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255}), 5121, 3,
               "VEC4", true);
  const int pos1 =
      accessor(add_view<float>(bin, {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}), 5126, 4, "VEC3");
  const int col1 = accessor(add_view<float>(bin, {0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f, 0.5f,
                                                  0.5f, 0.5f, 0.5f, 0.5f}),
                            5126, 4, "VEC3");
  const int idx1 = accessor(add_view<uint16_t>(bin, {0, 1, 2, 3}), 5123, 4, "SCALAR");
  const double s = std::sqrt(0.5);
  json gltf = {
      {"scene", 0},
      {"scenes", {{{"nodes", {0, 2}}}}},
      {"nodes",
       {{{"translation", {1, 2, 3}}, {"children", {1}}},
        {{"scale", {2, 2, 2}}, {"rotation", {0, 0, s, s}}, {"mesh", 0}},
        {{"matrix", {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}}, {"mesh", 1}}}},
      {"meshes",
       json::array(
           {mesh_of(primitive(json::object({{"POSITION", pos0}, {"COLOR_0", col0}}))),
            mesh_of(primitive(json::object({{"POSITION", pos1}, {"COLOR_0", col1}}), idx1, 5))})},
      {"bufferViews", views},
      {"accessors", accessors}};
  const Mesh m = read_both(make_glb(gltf, bin));
  ASSERT_EQ(m.vertices.size(), 7u);
  ASSERT_EQ(m.faces.size(), 3u);
  // Node 1 world transform: T(1,2,3) * Rz(90) * S(2): (1,0,0) -> (1,4,3), (0,1,0) -> (-1,2,3).
  EXPECT_TRUE(m.vertices[0].isApprox(Vec3(1, 2, 3), 1e-6f));
  EXPECT_TRUE(m.vertices[1].isApprox(Vec3(1, 4, 3), 1e-6f));
  EXPECT_TRUE(m.vertices[2].isApprox(Vec3(-1, 2, 3), 1e-6f));
  EXPECT_TRUE(m.vertices[4].isApprox(Vec3(-1, 0, 0)));  // mirrored
  // Colours: COLOR_0 (baked since the parts differ; default factor 1).
  ASSERT_TRUE(m.has_colors());
  EXPECT_TRUE(m.colors[0].isApprox(Vec3(1, 0, 0)));
  EXPECT_TRUE(m.colors[2].isApprox(Vec3(0, 0, 1)));
  EXPECT_TRUE(m.colors[5].isApprox(Vec3(0.5f, 0.5f, 0.5f)));
  // Strip 0 1 2 3 -> (0,1,2), (2,1,3); the mirror flips both: normals keep pointing to +z.
  EXPECT_EQ(m.faces[1], Tri(3, 5, 4));
  EXPECT_EQ(m.faces[2], Tri(5, 6, 4));
  for (int f = 0; f < 3; ++f) EXPECT_GT(face_normal(m, f).z(), 0.99f) << f;
}

TEST(UnitMeshIo, DifferentTexturesArePackedIntoAnAtlasWithColoursKept) {
  // Two primitives (separate nodes), each with its own PNG texture and factor.
  std::vector<uint8_t> bin;
  json views = json::array(), accessors = json::array(), images = json::array();
  auto accessor = [&](json view, int comp, size_t count, const char* type) {
    views.push_back(view);
    accessors.push_back({{"bufferView", views.size() - 1},
                         {"componentType", comp},
                         {"count", count},
                         {"type", type}});
    return int(accessors.size()) - 1;
  };
  const auto tex_a = checker(204 / 255.f, 102 / 255.f);
  auto tex_b = std::make_shared<Image>(3, 1, 3);
  for (int x = 0; x < 3; ++x)
    for (int k = 0; k < 3; ++k) tex_b->at(x, 0, k) = (40 * x + 60 * k) / 255.f;
  for (const auto& t : {tex_a, tex_b}) {
    const auto png = vecset::encode_png(*t);
    views.push_back(add_view<uint8_t>(bin, png));
    images.push_back({{"bufferView", views.size() - 1}, {"mimeType", "image/png"}});
  }
  const std::vector<float> tri = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const int pa = accessor(add_view<float>(bin, tri), 5126, 3, "VEC3");
  const int ua =
      accessor(add_view<float>(bin, {0.1f, 0.2f, 0.9f, 0.3f, 0.5f, 0.95f}), 5126, 3, "VEC2");
  const int pb = accessor(add_view<float>(bin, tri), 5126, 3, "VEC3");
  // UVs in [2, 3] (one period, shifted by two repeats).
  const int ub =
      accessor(add_view<float>(bin, {2.05f, 2.5f, 2.95f, 2.5f, 2.4f, 2.7f}), 5126, 3, "VEC2");
  json gltf = {
      {"scene", 0},
      {"scenes", {{{"nodes", {0, 1}}}}},
      {"nodes", {{{"mesh", 0}}, {{"mesh", 1}, {"translation", {0, 0, 1}}}}},
      {"meshes",
       json::array(
           {mesh_of(primitive(json::object({{"POSITION", pa}, {"TEXCOORD_0", ua}}), -1, -1, 0)),
            mesh_of(primitive(json::object({{"POSITION", pb}, {"TEXCOORD_0", ub}}), -1, -1, 1))})},
      {"materials",
       json::array({textured_material(0), textured_material(1, {0.5, 1.0, 0.25, 1.0})})},
      {"textures", {{{"source", 0}}, {{"source", 1}}}},
      {"images", images},
      {"bufferViews", views},
      {"accessors", accessors}};
  const Mesh m = read_both(make_glb(gltf, bin));
  ASSERT_TRUE(m.has_texture());
  EXPECT_EQ(m.base_color, Eigen::Vector4f(1, 1, 1, 1));
  // Reference colours from each part alone (texture x factor), at many barycentric points.
  Mesh a, b;
  a.vertices = b.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  a.faces = b.faces = {{0, 1, 2}};
  a.uvs = {{0.1f, 0.2f}, {0.9f, 0.3f}, {0.5f, 0.95f}};
  b.uvs = {{2.05f, 2.5f}, {2.95f, 2.5f}, {2.4f, 2.7f}};
  a.texture = tex_a;
  b.texture = tex_b;
  b.base_color = Eigen::Vector4f(0.5f, 1.f, 0.25f, 1.f);
  for (float b1 = 0; b1 <= 1.f; b1 += 0.125f)
    for (float b2 = 0; b1 + b2 <= 1.f; b2 += 0.125f) {
      EXPECT_LT((surface_color(m, 0, b1, b2) - surface_color(a, 0, b1, b2)).norm(), 2e-5f);
      EXPECT_LT((surface_color(m, 1, b1, b2) - surface_color(b, 0, b1, b2)).norm(), 2e-5f);
    }
}

TEST(UnitMeshIo, RepeatingUvsFallBackToVertexColours) {
  std::vector<uint8_t> bin;
  json views = json::array(), accessors = json::array();
  auto accessor = [&](json view, int comp, size_t count, const char* type) {
    views.push_back(view);
    accessors.push_back({{"bufferView", views.size() - 1},
                         {"componentType", comp},
                         {"count", count},
                         {"type", type}});
    return int(accessors.size()) - 1;
  };
  auto tex = std::make_shared<Image>(1, 1, 3, 0.6f);  // uniform: colour independent of UV
  views.push_back(add_view<uint8_t>(bin, vecset::encode_png(*tex)));
  const int p = accessor(add_view<float>(bin, {0, 0, 0, 1, 0, 0, 0, 1, 0}), 5126, 3, "VEC3");
  const int u = accessor(add_view<float>(bin, {0, 0, 5, 0, 0, 5}), 5126, 3, "VEC2");  // 5 repeats
  json gltf = {
      {"scenes", {{{"nodes", {0, 1}}}}},
      {"nodes", {{{"mesh", 0}}, {{"mesh", 1}}}},
      {"meshes", json::array({mesh_of(primitive(json::object({{"POSITION", p}, {"TEXCOORD_0", u}}),
                                                -1, -1, 0)),
                              mesh_of(primitive(json::object({{"POSITION", p}}), -1, -1, 1))})},
      {"materials", json::array({textured_material(0), plain_material({0.0, 0.5, 1.0, 1.0})})},
      {"textures", {{{"source", 0}}}},
      {"images", {{{"bufferView", 0}, {"mimeType", "image/png"}}}},
      {"bufferViews", views},
      {"accessors", accessors}};
  const Mesh m = read_both(make_glb(gltf, bin));
  EXPECT_FALSE(m.has_texture());
  ASSERT_TRUE(m.has_colors());
  const float v = std::round(0.6f * 255) / 255;
  EXPECT_TRUE(m.colors[0].isApprox(Vec3(v, v, v)));
  EXPECT_TRUE(m.colors[4].isApprox(Vec3(0, 0.5f, 1)));
}

// A one-triangle .gltf document whose buffer is the file `bin_name` (written beside it), with
// no scenes or nodes yet.
json triangle_gltf_with_external_buffer(const std::string& bin_name) {
  const std::vector<float> pos = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::vector<uint32_t> idx = {0, 1, 2};
  std::string bin(reinterpret_cast<const char*>(pos.data()), 36);
  bin.append(reinterpret_cast<const char*>(idx.data()), 12);
  write_file(tmp_path(bin_name), bin);
  return {{"asset", {{"version", "2.0"}}},
          {"buffers", {{{"uri", bin_name}, {"byteLength", 48}}}},
          {"bufferViews",
           {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 36}},
            {{"buffer", 0}, {"byteOffset", 36}, {"byteLength", 12}}}},
          {"accessors",
           {{{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}},
            {{"bufferView", 1}, {"componentType", 5125}, {"count", 3}, {"type", "SCALAR"}}}},
          {"meshes", json::array({mesh_of(primitive(json::object({{"POSITION", 0}}), 1))})}};
}

TEST(UnitMeshIo, TheToyWorldMarkIsWrittenInTheAssetExtrasAndReadFromGlbOrGltf) {
  const Mesh m = make_icosphere(1, 0.5f);
  io::GlbWriteOptions marked;
  marked.toy_world = {{"family", "snowman"}, {"seed", 12}};
  const std::string with = tmp_path("marked.glb"), without = tmp_path("unmarked.glb");
  io::write_glb(with, m, marked);
  io::write_glb(without, m);
  // Written where the glTF schema keeps an application's own data, and nothing else changes.
  const json doc = glb_json(vecset::fs::read_bytes(with, "glb"));
  EXPECT_EQ(doc["asset"]["extras"]["vecset_toy_world"]["family"], "snowman");
  EXPECT_EQ(doc["asset"]["version"], "2.0");
  EXPECT_EQ(io::read_mesh(with).vertices, io::read_mesh(without).vertices);
  EXPECT_EQ(io::toy_world_mark(with), marked.toy_world);
  EXPECT_TRUE(io::toy_world_mark(without).is_null());
  // A .gltf: the document itself.
  json gltf = triangle_gltf_with_external_buffer("tri.bin");
  gltf["asset"]["extras"] = {{"vecset_toy_world", {{"family", "lamp"}}}};
  write_file(tmp_path("marked.gltf"), gltf.dump());
  EXPECT_EQ(io::toy_world_mark(tmp_path("marked.gltf"))["family"], "lamp");
  write_file(tmp_path("bom.gltf"), "\xEF\xBB\xBF" + gltf.dump());  // read as the mesh reader reads
  EXPECT_EQ(io::toy_world_mark(tmp_path("bom.gltf"))["family"], "lamp");
  // Anything else is not marked, and nothing throws: other formats, a missing or cut file, a mark
  // that is not an object, extras that are not an object, a JSON chunk that is not JSON.
  write_file(tmp_path("tri_mark.ply"), "ply\nformat ascii 1.0\nend_header\n");
  EXPECT_TRUE(io::toy_world_mark(tmp_path("tri_mark.ply")).is_null());
  EXPECT_TRUE(io::toy_world_mark(tmp_path("absent.glb")).is_null());
  const std::string device = tmp_path("zero.glb");
  std::filesystem::remove(device);
  std::filesystem::create_symlink("/dev/zero", device);
  EXPECT_TRUE(io::toy_world_mark(device).is_null());
  const std::string fifo = tmp_path("fifo.glb");
  std::filesystem::remove(fifo);
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_TRUE(io::toy_world_mark(fifo).is_null());  // not opened: no writer would ever come
  std::filesystem::remove(fifo);
  const auto bytes = vecset::fs::read_bytes(with, "glb");
  write_file(tmp_path("cut.glb"), std::string(bytes.begin(), bytes.begin() + 40));
  EXPECT_TRUE(io::toy_world_mark(tmp_path("cut.glb")).is_null());
  for (const json& extras : {json{{"vecset_toy_world", 5}}, json(json::array({1})),
                             json{{"other", {{"family", "snowman"}}}}}) {
    gltf["asset"]["extras"] = extras;
    write_file(tmp_path("odd.gltf"), gltf.dump());
    EXPECT_TRUE(io::toy_world_mark(tmp_path("odd.gltf")).is_null()) << extras.dump();
  }
  write_file(tmp_path("odd.gltf"), "{\"asset\": ");
  EXPECT_TRUE(io::toy_world_mark(tmp_path("odd.gltf")).is_null());
}

TEST(UnitMeshIo, AsciiGltfWithExternalBuffer) {
  json gltf = triangle_gltf_with_external_buffer("tri.bin");
  gltf["nodes"] = {{{"mesh", 0}}};  // no scenes: root nodes are used
  write_file(tmp_path("tri.gltf"), gltf.dump());
  const Mesh m = io::read_mesh(tmp_path("tri.gltf"));
  ASSERT_EQ(m.faces.size(), 1u);
  EXPECT_EQ(m.vertices[1], Vec3(1, 0, 0));
}

TEST(UnitMeshIo, ClearErrors) {
  EXPECT_EQ(code_of([] { io::read_mesh(tmp_path("absent.glb")); }), ErrorCode::kNotFound);
  EXPECT_EQ(code_of([] { io::read_mesh(tmp_path("x.fbx")); }), ErrorCode::kUnsupported);
  write_file(tmp_path("garbage.glb"), "this is not a glb file at all....");
  EXPECT_EQ(code_of([] { io::read_mesh(tmp_path("garbage.glb")); }), ErrorCode::kCorrupt);
  // Truncated: a valid file cut in half.
  auto bytes = io::encode_glb(make_box(Vec3(0, 0, 0), Vec3(1, 1, 1)));
  bytes.resize(bytes.size() / 2);
  EXPECT_EQ(code_of([&] { io::read_glb_bytes(bytes); }), ErrorCode::kCorrupt);
  // A GLB header declaring 1000 bytes over a 28-byte file.
  const std::vector<uint8_t> junk = {'g', 'l', 'T', 'F', 2,   0,   0,   0,   0xe8, 3,
                                     0,   0,   8,   0,   0,   0,   'J', 'S', 'O',  'N',
                                     '{', '}', ' ', ' ', ' ', ' ', ' ', ' '};
  EXPECT_EQ(code_of([&] { io::read_glb_bytes(junk, "junk"); }), ErrorCode::kCorrupt);
  write_file(tmp_path("bad_json.gltf"), "{}}");
  EXPECT_EQ(code_of([] { io::read_mesh(tmp_path("bad_json.gltf")); }), ErrorCode::kCorrupt);
  // NaN vertex.
  Mesh bad = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  std::vector<uint8_t> bin;
  std::vector<float> pos;
  for (const auto& v : bad.vertices) pos.insert(pos.end(), {v.x(), v.y(), v.z()});
  pos[4] = std::nanf("");
  json gltf = {
      {"nodes", {{{"mesh", 0}}}},
      {"meshes", json::array({mesh_of(primitive(json::object({{"POSITION", 0}})))})},
      {"bufferViews",
       json::array({add_view<float>(bin, std::vector<float>(pos.begin(), pos.begin() + 9))})},
      {"accessors",
       json::array({json::object(
           {{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}})})}};
  EXPECT_EQ(code_of([&] { io::read_glb_bytes(make_glb(gltf, bin)); }), ErrorCode::kInvalidInput);
  // Index out of range.
  json bad_idx = gltf;
  std::vector<uint8_t> bin2 = bin;
  bad_idx["bufferViews"].push_back(add_view<uint32_t>(bin2, {0, 1, 7}));
  bad_idx["accessors"].push_back(
      {{"bufferView", 1}, {"componentType", 5125}, {"count", 3}, {"type", "SCALAR"}});
  bad_idx["meshes"][0]["primitives"][0]["indices"] = 1;
  EXPECT_EQ(code_of([&] { io::read_glb_bytes(make_glb(bad_idx, bin2)); }), ErrorCode::kCorrupt);
  // Compressed geometry is refused rather than read as zeros.
  json draco = gltf;
  draco["extensionsUsed"] = {"KHR_draco_mesh_compression"};
  draco["extensionsRequired"] = {"KHR_draco_mesh_compression"};
  EXPECT_EQ(code_of([&] { io::read_glb_bytes(make_glb(draco, bin)); }), ErrorCode::kUnsupported);
  // No triangles at all (a point primitive only).
  json points = gltf;
  points["meshes"][0]["primitives"][0]["mode"] = 0;
  EXPECT_EQ(code_of([&] { io::read_glb_bytes(make_glb(points, bin)); }), ErrorCode::kInvalidInput);
  EXPECT_EQ(
      code_of([] { io::write_mesh(tmp_path("out.fbx"), make_box(Vec3(0, 0, 0), Vec3(1, 1, 1))); }),
      ErrorCode::kUnsupported);
}

TEST(UnitMeshIo, ObjThroughAssimpAndPlyThroughReadMesh) {
  if (!io::assimp_supported()) GTEST_SKIP() << "built without assimp";
  // A unit square as one quad plus a triangle; OBJ v is up, the reader flips it to glTF's v down.
  write_file(tmp_path("quad.obj"),
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\n"
             "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
             "f 1 2 3 4\nf 2 5 3\n");
  const Mesh q = io::read_mesh(tmp_path("quad.obj"));
  EXPECT_EQ(q.faces.size(), 3u);
  EXPECT_NEAR(surface_area(q), 1.5f, 1e-6f);
  for (int f = 0; f < 3; ++f) EXPECT_GT(face_normal(q, f).z(), 0.99f);
  // PLY written by us (binary, uchar colours) read back by read_mesh (our reader,
  // docs/robustness.md).
  Mesh m = make_icosphere(1, 0.5f);
  for (size_t i = 0; i < m.vertices.size(); ++i) m.colors.push_back(Vec3(i % 2, 0.2f, 1));
  io::write_ply(tmp_path("sphere.ply"), m);
  const Mesh r = io::read_mesh(tmp_path("sphere.ply"));
  ASSERT_EQ(r.faces.size(), m.faces.size());
  EXPECT_NEAR(surface_area(r), surface_area(m), 1e-5f);
  EXPECT_NEAR(signed_volume(r), signed_volume(m), 1e-6);
  ASSERT_TRUE(r.has_colors());
  // Each read vertex matches an original one with its colour (8-bit quantised).
  for (size_t i = 0; i < r.vertices.size(); ++i) {
    size_t j = 0;
    while (j < m.vertices.size() && (m.vertices[j] - r.vertices[i]).norm() > 1e-6f) ++j;
    ASSERT_LT(j, m.vertices.size());
    EXPECT_LT((r.colors[i] - m.colors[j]).cwiseAbs().maxCoeff(), 0.5f / 255 + 1e-6f);
  }
  // OBJ written by us.
  io::write_obj(tmp_path("sphere.obj"), m);
  const Mesh o = io::read_mesh(tmp_path("sphere.obj"));
  EXPECT_NEAR(surface_area(o), surface_area(m), 1e-5f);
}

// Seeded mutations of a binary and an ASCII PLY (bytes changed, cut short, counts changed, bytes
// inserted), and a binary header cut before end_header (which hung assimp's reader): every file
// either reads as a valid mesh or is refused with vecset::Error, never a crash or a hang.
TEST(UnitMeshIo, MutatedPlyFilesAreReadOrRefusedNeverCrash) {
  Mesh m = make_icosphere(1, 0.5f);
  for (size_t i = 0; i < m.vertices.size(); ++i) m.colors.push_back(Vec3(i % 2, 0.2f, 1));
  io::write_ply(tmp_path("base.ply"), m);
  std::string binary;
  {
    std::ifstream in(tmp_path("base.ply"), std::ios::binary);
    binary.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string ascii =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
      "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n";
  std::vector<std::string> cases = {
      "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float "
      "y\n"};
  std::mt19937 rng(11);
  auto pick = [&](size_t n) { return std::uniform_int_distribution<size_t>(0, n - 1)(rng); };
  for (const std::string* base : {&binary, &ascii})
    for (int i = 0; i < 100; ++i) {
      std::string d = *base;
      switch (i % 4) {
        case 0:
          for (size_t k = 0, n = 1 + pick(8); k < n; ++k) d[pick(d.size())] = char(pick(256));
          break;
        case 1:
          d.resize(pick(d.size()));
          break;
        case 2: {
          const size_t at = d.find(i % 8 < 4 ? "vertex " : "face ");
          const char* counts[] = {"0", "4294967295", "-1", "100000000", "13", "2000000000"};
          if (at != std::string::npos)
            d.replace(at, d.find('\n', at) - at,
                      (i % 8 < 4 ? "vertex " : "face ") + std::string(counts[pick(6)]));
          break;
        }
        default:
          d.insert(pick(d.size()), std::string(1 + pick(20), char(pick(256))));
      }
      cases.push_back(d);
    }
  int read = 0, refused = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    write_file(tmp_path("mutated.ply"), cases[i]);
    try {
      const Mesh r = io::read_mesh(tmp_path("mutated.ply"));
      for (const auto& f : r.faces)
        for (int k = 0; k < 3; ++k) ASSERT_LT(size_t(f[k]), r.vertices.size()) << "case " << i;
      ++read;
    } catch (const vecset::Error& e) {
      EXPECT_NE(std::string(e.what()).find("mutated.ply"), std::string::npos) << e.what();
      ++refused;
    }
  }
  EXPECT_GT(refused, 100);  // most mutations break the file, and each is named
  EXPECT_GT(read, 0);       // some change only values
}

TEST(UnitMeshIo, OwnObjAndPlyReaders) {
  namespace d = vecset::io::detail;
  // PLY written by us: exact positions and faces, 8-bit colours.
  Mesh m = make_icosphere(1, 0.5f);
  for (size_t i = 0; i < m.vertices.size(); ++i) m.colors.push_back(Vec3(i % 2, 0.2f, 1));
  io::write_ply(tmp_path("own.ply"), m);
  const Mesh p = d::read_ply_native(tmp_path("own.ply"), "ply");
  EXPECT_EQ(p.vertices, m.vertices);
  EXPECT_EQ(p.faces, m.faces);
  ASSERT_TRUE(p.has_colors());
  for (size_t i = 0; i < m.colors.size(); ++i)
    EXPECT_LT((p.colors[i] - m.colors[i]).cwiseAbs().maxCoeff(), 0.5f / 255 + 1e-6f);
  // ASCII PLY with a quad, an extra element and an extra property.
  write_file(tmp_path("quad.ply"),
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
             "property float z\nproperty float confidence\nelement face 1\n"
             "property list uchar int vertex_indices\nelement edge 1\nproperty int a\n"
             "property int b\nend_header\n0 0 0 1\n2 0 0 1\n2 1 0 1\n0 1 0 1\n4 0 1 2 3\n0 1\n");
  const Mesh q = d::read_ply_native(tmp_path("quad.ply"), "quad");
  EXPECT_EQ(q.faces.size(), 2u);
  EXPECT_NEAR(surface_area(q), 2.f, 1e-6f);
  // OBJ written by us, and one with a material, a quad and negative indices.
  io::write_obj(tmp_path("own.obj"), m);
  const Mesh o = d::read_obj_native(tmp_path("own.obj"), "obj");
  EXPECT_EQ(o.faces, m.faces);
  for (size_t i = 0; i < m.vertices.size(); ++i)
    EXPECT_LT((o.vertices[i] - m.vertices[i]).norm(), 1e-6f);
  write_file(tmp_path("mat.mtl"), "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n");
  write_file(tmp_path("mat.obj"),
             "mtllib mat.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf -4 -3 -2 -1\n"
             "v 0 0 1\nv 1 0 1\nv 0 1 1\nusemtl blue\nf 5 6 7\n");
  const Mesh c = d::read_obj_native(tmp_path("mat.obj"), "mat");
  ASSERT_EQ(c.faces.size(), 3u);
  ASSERT_TRUE(c.has_colors());
  EXPECT_TRUE(surface_color(c, 0, 0.2f, 0.2f).isApprox(Vec3(1, 0, 0)));
  EXPECT_TRUE(surface_color(c, 2, 0.2f, 0.2f).isApprox(Vec3(0, 0, 1)));
  EXPECT_EQ(code_of([&] {
              write_file(tmp_path("bad.obj"), "v 0 0 0\nf 1 2 3\n");
              d::read_obj_native(tmp_path("bad.obj"), "bad");
            }),
            ErrorCode::kCorrupt);
  EXPECT_EQ(code_of([&] {
              write_file(tmp_path("cut.ply"),
                         "ply\nformat binary_little_endian 1.0\nelement vertex 9\n"
                         "property float x\nproperty float y\nproperty float z\nend_header\n");
              d::read_ply_native(tmp_path("cut.ply"), "cut");
            }),
            ErrorCode::kCorrupt);
  // The same files through assimp agree.
  if (!io::assimp_supported()) return;
  for (const char* f : {"own.ply", "quad.ply", "own.obj", "mat.obj"}) {
    const Mesh a = d::read_assimp_file(tmp_path(f), f);
    const Mesh b = std::string(f).find(".ply") != std::string::npos
                       ? d::read_ply_native(tmp_path(f), f)
                       : d::read_obj_native(tmp_path(f), f);
    EXPECT_EQ(a.faces.size(), b.faces.size()) << f;
    EXPECT_NEAR(surface_area(a), surface_area(b), 1e-5f) << f;
    EXPECT_NEAR(signed_volume(a), signed_volume(b), 1e-6) << f;
  }
}

TEST(UnitMeshIo, ChickenRacerExample) {
  const std::string dir = std::string(VECSET_SHARED_DIR) + "/data/chicken_racer";
  if (!vecset::fs::exists(dir + "/model.glb")) GTEST_SKIP() << "no " << dir;
  const Mesh m = io::read_mesh(dir + "/model.glb");
  expect_same(m, io::read_glb_bytes(vecset::fs::read_bytes(dir + "/model.glb", "model")));
  EXPECT_EQ(m.vertices.size(), 10064u);
  EXPECT_EQ(m.faces.size(), 16788u);
  const Bounds b = bounds(m);
  EXPECT_NEAR(b.min.x(), -0.4604f, 1e-3f);
  EXPECT_NEAR(b.max.y(), 0.5004f, 1e-3f);
  EXPECT_NEAR(b.min.z(), -0.4427f, 1e-3f);
  ASSERT_TRUE(m.has_texture());
  EXPECT_EQ(m.texture->width, 1024);
  EXPECT_EQ(m.texture->height, 1024);
  EXPECT_EQ(m.texture->channels, 3);
  // The texture is not blank: sampled colours vary.
  const SurfaceSamples s = sample_surface(m, 2000, 1);
  const auto cols = sample_colors(m, s);
  Vec3 lo = cols[0], hi = cols[0];
  for (const auto& c : cols) {
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  EXPECT_GT((hi - lo).maxCoeff(), 0.5f);

  const Mesh region = io::read_mesh(dir + "/3d_edit_region.glb");
  EXPECT_EQ(region.faces.size(), 960u);
  const Bounds rb = bounds(region);
  // UV sphere of radius ~0.347 (node scale) around (-0.0038, 0.2052, -0.1026) (node translation).
  EXPECT_NEAR(rb.extent().maxCoeff() / 2, 0.3467f, 0.003f);
  EXPECT_LT((rb.center() - Vec3(-0.0038f, 0.2052f, -0.1026f)).norm(), 0.005f);
  EXPECT_GT(signed_volume(region), 0.0);
  // Closed once seam vertices are welded, so inside tests take the ray-parity path; it agrees
  // with the winding number around the region.
  EXPECT_TRUE(is_closed(region));
  const auto around = sample_surface(m, 3000, 2).points;
  const auto inside = inside_volume(region, around);
  int n_inside = 0;
  for (size_t i = 0; i < around.size(); ++i) {
    const double w = winding_number(region, around[i]);
    if (std::abs(std::abs(w) - 0.5) > 0.25) {
      EXPECT_EQ(inside[i], std::abs(w) >= 0.5 ? 1 : 0);
    }
    n_inside += inside[i];
  }
  EXPECT_GT(n_inside, 100);  // the head
  EXPECT_LT(n_inside, 2000);
}

// Every file in fuzz/regressions/<target>/ (inputs that once crashed a reader under the fuzzers,
// fuzz/README.md) goes through the normal readers: each is read as a valid mesh or refused with
// vecset::Error, and never anything else.
std::vector<std::string> fuzz_regressions(const std::string& target) {
  std::vector<std::string> files;
  const std::filesystem::path dir =
      std::filesystem::path(VECSET_SOURCE_DIR) / "fuzz" / "regressions" / target;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

// Calls f; true when it returned, false when it threw vecset::Error (anything else fails the
// test by escaping).
bool reads_or_refuses(const std::string& file, const std::function<void()>& f) {
  try {
    f();
    return true;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("fuzz"), std::string::npos) << file << ": " << e.what();
    return false;
  }
}

TEST(UnitMeshIo, FuzzRegressionsAreReadOrRefused) {
  namespace d = vecset::io::detail;
  size_t n = 0;
  for (const std::string& f : fuzz_regressions("ply")) {
    reads_or_refuses(f, [&] { io::read_mesh(f, "fuzz ply"); });
    reads_or_refuses(f, [&] { validate(d::read_ply_native(f, "fuzz ply"), "fuzz ply"); });
    ++n;
  }
  for (const std::string& f : fuzz_regressions("obj")) {
    reads_or_refuses(f, [&] { validate(d::read_obj_native(f, "fuzz obj"), "fuzz obj"); });
    reads_or_refuses(f, [&] { io::read_mesh(f, "fuzz obj"); });
    ++n;
  }
  for (const std::string& f : fuzz_regressions("glb")) {
    reads_or_refuses(
        f, [&] { io::read_glb_bytes(vecset::fs::read_bytes(f, "fuzz glb"), "fuzz glb"); });
    reads_or_refuses(f, [&] { io::read_mesh(f, "fuzz glb"); });
    ++n;
  }
  for (const std::string& f : fuzz_regressions("image")) {
    const std::vector<uint8_t> bytes = vecset::fs::read_bytes(f, "fuzz image");
    reads_or_refuses(f, [&] { d::decode_image(bytes.data(), bytes.size(), "fuzz image"); });
    ++n;
  }
  EXPECT_GE(n, 4u);
  // The inputs behind the fixes are refused, and say why.
  const std::string dir = std::string(VECSET_SOURCE_DIR) + "/fuzz/regressions/";
  vecset::testing::expect_error(
      [&] { d::read_ply_native(dir + "ply/face_index_out_of_int_range.ply", "fuzz ply"); },
      ErrorCode::kCorrupt, "is not an index from 0 to 2^31-1");
  vecset::testing::expect_error(
      [&] { d::read_obj_native(dir + "obj/face_corner_without_vertex_index.obj", "fuzz obj"); },
      ErrorCode::kCorrupt, "has no vertex index");
  vecset::testing::expect_error(
      [&] {
        io::read_glb_bytes(
            vecset::fs::read_bytes(dir + "glb/image_bufferview_past_buffer.glb", "glb"),
            "fuzz glb");
      },
      ErrorCode::kCorrupt, "runs past its buffer");
  // A float where an integer field belongs (once crashed the glTF reader of our own, removed since;
  // tinygltf refuses it too).
  vecset::testing::expect_error(
      [&] { io::read_mesh(dir + "glb/float_index_out_of_int_range.glb", "fuzz glb"); },
      ErrorCode::kCorrupt, "is not a positive integer");
  const std::vector<uint8_t> jpeg =
      vecset::fs::read_bytes(dir + "image/jpeg_huffman_table_over_256_codes.jpg", "jpeg");
  vecset::testing::expect_error([&] { d::decode_image(jpeg.data(), jpeg.size(), "fuzz jpeg"); },
                                ErrorCode::kCorrupt,
                                "fuzz jpeg: cannot decode image (Premature end of JPEG file)");
}

}  // namespace

// Nodes that each list the next one twice as a child: 2^40 paths through 41 nodes (a reader that
// follows them all runs for days). Refused at the second visit of a node.
TEST(UnitMeshIo, ANodeGraphThatReachesANodeTwiceIsCorruptAndRefusedAtOnce) {
  json nodes = json::array();
  for (int i = 0; i < 40; ++i) nodes.push_back({{"children", {i + 1, i + 1}}});
  nodes.push_back({{"mesh", 0}});
  json gltf = triangle_gltf_with_external_buffer("dag.bin");
  gltf["scenes"] = {{{"nodes", {0}}}};
  gltf["nodes"] = nodes;
  write_file(tmp_path("dag.gltf"), gltf.dump());
  vecset::testing::expect_error([] { io::read_mesh(tmp_path("dag.gltf")); }, ErrorCode::kCorrupt,
                                "reached twice");
}
