#include "io/gltf_scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "expect_error.h"
#include "geometry/primitives.h"
#include "io/mesh_io.h"

namespace {
using nlohmann::json;
using vecset::ErrorCode;
using vecset::Image;
using vecset::geometry::Mesh;
using vecset::geometry::Tri;
using vecset::geometry::Vec2;
using vecset::geometry::Vec3;
using vecset::io::GltfScene;
using vecset::io::SceneNode;
using vecset::testing::code_of;

std::string tmp_path(const std::string& name) {
  auto dir = std::filesystem::temp_directory_path() / "vecset_gltf_scene_test";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

void write_file(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream(path, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back((v >> (8 * i)) & 0xff);
}

uint32_t get_u32(const std::vector<uint8_t>& b, size_t at) {
  uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

// A .glb from a glTF JSON document and its buffer 0 (test-side, from the specification).
std::vector<uint8_t> make_glb(const json& gltf, std::vector<uint8_t> bin) {
  while (bin.size() % 4) bin.push_back(0);
  std::string js = gltf.dump();
  while (js.size() % 4) js.push_back(' ');
  std::vector<uint8_t> out;
  put_u32(out, 0x46546C67);
  put_u32(out, 2);
  put_u32(out, uint32_t(28 + js.size() + bin.size()));
  put_u32(out, uint32_t(js.size()));
  put_u32(out, 0x4E4F534A);
  out.insert(out.end(), js.begin(), js.end());
  put_u32(out, uint32_t(bin.size()));
  put_u32(out, 0x004E4942);
  out.insert(out.end(), bin.begin(), bin.end());
  return out;
}

// A second parse of a .glb, independent of the library: its JSON and its BIN chunk.
struct Glb {
  json gltf;
  std::vector<uint8_t> bin;
};

Glb parse_glb(const std::vector<uint8_t>& bytes) {
  Glb g;
  EXPECT_GE(bytes.size(), 20u);
  EXPECT_EQ(get_u32(bytes, 0), 0x46546C67u);
  EXPECT_EQ(get_u32(bytes, 8), bytes.size());
  const size_t js = get_u32(bytes, 12);
  EXPECT_EQ(get_u32(bytes, 16), 0x4E4F534Au);
  g.gltf = json::parse(bytes.begin() + 20, bytes.begin() + 20 + std::ptrdiff_t(js));
  const size_t at = 20 + js;
  if (at + 8 <= bytes.size()) {
    EXPECT_EQ(get_u32(bytes, at + 4), 0x004E4942u);
    const size_t n = get_u32(bytes, at);
    g.bin.assign(bytes.begin() + std::ptrdiff_t(at + 8),
                 bytes.begin() + std::ptrdiff_t(at + 8 + n));
  }
  return g;
}

// The bytes of a bufferView of buffer 0.
std::vector<uint8_t> view_bytes(const Glb& g, int view) {
  const json& v = g.gltf["bufferViews"][size_t(view)];
  EXPECT_EQ(v["buffer"], 0);
  const size_t off = v.value("byteOffset", size_t(0)), len = v["byteLength"];
  EXPECT_LE(off + len, g.bin.size());
  return std::vector<uint8_t>(g.bin.begin() + std::ptrdiff_t(off),
                              g.bin.begin() + std::ptrdiff_t(off + len));
}

// The bytes an accessor reads (tightly packed views, as the test scene has).
std::vector<uint8_t> accessor_bytes(const Glb& g, int accessor) {
  const json& a = g.gltf["accessors"][size_t(accessor)];
  const std::vector<uint8_t> v = view_bytes(g, a["bufferView"]);
  const size_t component = a["componentType"] == 5126 || a["componentType"] == 5125 ? 4 : 2;
  const size_t n = a["type"] == "VEC3" ? 3 : a["type"] == "VEC2" ? 2 : 1;
  const size_t off = a.value("byteOffset", size_t(0)), len = size_t(a["count"]) * n * component;
  EXPECT_LE(off + len, v.size());
  return std::vector<uint8_t>(v.begin() + std::ptrdiff_t(off),
                              v.begin() + std::ptrdiff_t(off + len));
}

template <typename T>
json add_view(std::vector<uint8_t>& bin, const std::vector<T>& values) {
  while (bin.size() % 4) bin.push_back(0);
  const size_t off = bin.size();
  bin.resize(off + values.size() * sizeof(T));
  std::memcpy(bin.data() + off, values.data(), values.size() * sizeof(T));
  return {{"buffer", 0}, {"byteOffset", off}, {"byteLength", values.size() * sizeof(T)}};
}

// Appends a mesh's positions (float VEC3) and indices (uint16 or uint32) as views and accessors;
// returns the primitive's attributes and indices as {position accessor, index accessor}.
std::pair<int, int> add_geometry(json& gltf, std::vector<uint8_t>& bin, const Mesh& m,
                                 bool wide_indices) {
  std::vector<float> pos;
  for (const auto& v : m.vertices) pos.insert(pos.end(), {v.x(), v.y(), v.z()});
  Vec3 lo = m.vertices[0], hi = m.vertices[0];
  for (const auto& v : m.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  gltf["bufferViews"].push_back(add_view(bin, pos));
  gltf["accessors"].push_back({{"bufferView", gltf["bufferViews"].size() - 1},
                               {"componentType", 5126},
                               {"count", m.vertices.size()},
                               {"type", "VEC3"},
                               {"min", {lo.x(), lo.y(), lo.z()}},
                               {"max", {hi.x(), hi.y(), hi.z()}}});
  const int position = int(gltf["accessors"].size()) - 1;
  if (wide_indices) {
    std::vector<uint32_t> idx;
    for (const auto& f : m.faces)
      idx.insert(idx.end(), {uint32_t(f[0]), uint32_t(f[1]), uint32_t(f[2])});
    gltf["bufferViews"].push_back(add_view(bin, idx));
  } else {
    std::vector<uint16_t> idx;
    for (const auto& f : m.faces)
      idx.insert(idx.end(), {uint16_t(f[0]), uint16_t(f[1]), uint16_t(f[2])});
    gltf["bufferViews"].push_back(add_view(bin, idx));
  }
  gltf["accessors"].push_back({{"bufferView", gltf["bufferViews"].size() - 1},
                               {"componentType", wide_indices ? 5125 : 5123},
                               {"count", m.faces.size() * 3},
                               {"type", "SCALAR"}});
  return {position, int(gltf["accessors"].size()) - 1};
}

Mesh tetrahedron() {
  Mesh m;
  m.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
  m.faces = {Tri(0, 2, 1), Tri(0, 1, 3), Tri(0, 3, 2), Tri(1, 2, 3)};
  return m;
}

Mesh quad() {
  Mesh m;
  m.vertices = {Vec3(-1, 0, -1), Vec3(1, 0, -1), Vec3(1, 0, 1), Vec3(-1, 0, 1)};
  m.faces = {Tri(0, 2, 1), Tri(0, 3, 2)};
  return m;
}

// The test scene: a "table" node (a quad, blue) at translation (1, 2, 3) turned 90 degrees about
// +Y, with two children: "left" (a box, red, uint16 indices) at translation (-1, 0, 0) and "right"
// (a tetrahedron, green, uint32 indices) with a matrix: scale 0.5, translation (1, 0, 0.5). The
// node array lists the children first: nodes 0 "left", 1 "right", 2 "table"; meshes 0 box,
// 1 tetrahedron, 2 quad; materials 0 red, 1 green, 2 blue.
struct Scene {
  json gltf;
  std::vector<uint8_t> bin;
};

Scene make_scene() {
  Scene s;
  json& g = s.gltf;
  g = {{"asset", {{"version", "2.0"}, {"generator", "gltf_scene_test"}}},
       {"bufferViews", json::array()},
       {"accessors", json::array()}};
  const Mesh box =
      vecset::geometry::make_box(Vec3(-0.25f, -0.25f, -0.25f), Vec3(0.25f, 0.5f, 0.25f));
  const auto [box_pos, box_idx] = add_geometry(g, s.bin, box, false);
  const auto [tet_pos, tet_idx] = add_geometry(g, s.bin, tetrahedron(), true);
  const auto [quad_pos, quad_idx] = add_geometry(g, s.bin, quad(), false);
  auto mesh = [](const char* name, int pos, int idx, int material) {
    return json{
        {"name", name},
        {"primitives",
         {{{"attributes", {{"POSITION", pos}}}, {"indices", idx}, {"material", material}}}}};
  };
  g["meshes"] = {mesh("box", box_pos, box_idx, 0), mesh("tetrahedron", tet_pos, tet_idx, 1),
                 mesh("quad", quad_pos, quad_idx, 2)};
  auto material = [](const char* name, std::vector<double> color) {
    return json{{"name", name},
                {"pbrMetallicRoughness",
                 {{"baseColorFactor", color}, {"metallicFactor", 0.25}, {"roughnessFactor", 0.75}}},
                {"doubleSided", true},
                {"extras", {{"tag", name}}}};
  };
  g["materials"] = {material("red", {1, 0, 0, 1}), material("green", {0, 1, 0, 1}),
                    material("blue", {0, 0, 1, 1})};
  const double h = std::sqrt(0.5);
  g["nodes"] = {{{"name", "left"}, {"mesh", 0}, {"translation", {-1, 0, 0}}},
                {{"name", "right"},
                 {"mesh", 1},
                 {"matrix", {0.5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0.5, 0, 1, 0, 0.5, 1}}},
                {{"name", "table"},
                 {"mesh", 2},
                 {"translation", {1, 2, 3}},
                 {"rotation", {0, h, 0, h}},
                 {"children", {0, 1}}}};
  g["scenes"] = {{{"nodes", {2}}}};
  g["scene"] = 0;
  while (s.bin.size() % 4) s.bin.push_back(0);
  g["buffers"] = {{{"byteLength", s.bin.size()}}};
  return s;
}

std::string write_scene(const Scene& s, const std::string& name) {
  const std::string path = tmp_path(name);
  write_file(path, make_glb(s.gltf, s.bin));
  return path;
}

Eigen::Matrix4d rows(std::initializer_list<double> v) {
  Eigen::Matrix4d m;
  auto it = v.begin();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = *it++;
  return m;
}

// World matrices by hand: R = rotation of 90 degrees about +Y maps x -> -z and z -> x.
const Eigen::Matrix4d kTableWorld = rows({0, 0, 1, 1, 0, 1, 0, 2, -1, 0, 0, 3, 0, 0, 0, 1});
// T(1, 2, 3) R T(-1, 0, 0): translation (1, 2, 3) + R (-1, 0, 0) = (1, 2, 4).
const Eigen::Matrix4d kLeftWorld = rows({0, 0, 1, 1, 0, 1, 0, 2, -1, 0, 0, 4, 0, 0, 0, 1});
// T(1, 2, 3) R T(1, 0, 0.5) S(0.5): translation (1, 2, 3) + R (1, 0, 0.5) = (1.5, 2, 2).
const Eigen::Matrix4d kRightWorld = rows({0, 0, 0.5, 1.5, 0, 0.5, 0, 2, -0.5, 0, 0, 2, 0, 0, 0, 1});

Vec3 apply(const Eigen::Matrix4d& m, const Vec3& v) {
  return (m.topLeftCorner<3, 3>() * v.cast<double>() + m.topRightCorner<3, 1>()).cast<float>();
}

void expect_near(const Vec3& a, const Vec3& b) {
  EXPECT_LT((a - b).norm(), 1e-5f) << a.transpose() << " vs " << b.transpose();
}

const SceneNode& find_node(const std::vector<SceneNode>& nodes, const std::string& name) {
  for (const auto& n : nodes)
    if (n.name == name) return n;
  ADD_FAILURE() << "no node " << name;
  return nodes.front();
}

// Everything of the input document that a replacement of node `replaced` (-1: none) must keep:
// the same JSON for every object that was there (the replaced node up to its mesh index) and the
// same bytes for every accessor.
void expect_kept(const Glb& in, const Glb& out, int replaced) {
  for (const char* key :
       {"accessors", "bufferViews", "meshes", "materials", "textures", "images", "samplers"}) {
    if (!in.gltf.contains(key)) continue;
    ASSERT_TRUE(out.gltf.contains(key)) << key;
    ASSERT_GE(out.gltf[key].size(), in.gltf[key].size()) << key;
    for (size_t i = 0; i < in.gltf[key].size(); ++i)
      EXPECT_EQ(out.gltf[key][i], in.gltf[key][i]) << key << " " << i;
  }
  for (size_t a = 0; a < in.gltf["accessors"].size(); ++a)
    EXPECT_EQ(accessor_bytes(out, int(a)), accessor_bytes(in, int(a))) << "accessor " << a;
  ASSERT_EQ(out.gltf["nodes"].size(), in.gltf["nodes"].size());
  for (size_t n = 0; n < in.gltf["nodes"].size(); ++n) {
    json a = in.gltf["nodes"][n], b = out.gltf["nodes"][n];
    if (int(n) == replaced) {
      EXPECT_NE(a["mesh"], b["mesh"]);
      a.erase("mesh");
      b.erase("mesh");
    }
    EXPECT_EQ(a, b) << "node " << n;
  }
  EXPECT_EQ(out.gltf["scenes"], in.gltf["scenes"]);
  EXPECT_EQ(out.gltf["scene"], in.gltf["scene"]);
  EXPECT_EQ(out.gltf["asset"], in.gltf["asset"]);
}

TEST(UnitGltfScene, ListsTheMeshNodesDepthFirstWithTheirWorldMatrices) {
  const std::string path = write_scene(make_scene(), "three.glb");
  const GltfScene scene = GltfScene::read(path);
  EXPECT_EQ(scene.path(), path);
  const std::vector<SceneNode> nodes = scene.mesh_nodes();
  ASSERT_EQ(nodes.size(), 3u);
  EXPECT_EQ(nodes[0].node, 2);
  EXPECT_EQ(nodes[0].name, "table");
  EXPECT_EQ(nodes[0].mesh, 2);
  EXPECT_EQ(nodes[1].node, 0);
  EXPECT_EQ(nodes[1].name, "left");
  EXPECT_EQ(nodes[1].mesh, 0);
  EXPECT_EQ(nodes[2].node, 1);
  EXPECT_EQ(nodes[2].name, "right");
  EXPECT_EQ(nodes[2].mesh, 1);
  EXPECT_TRUE(nodes[0].world.isApprox(kTableWorld, 1e-12)) << nodes[0].world;
  EXPECT_TRUE(nodes[1].world.isApprox(kLeftWorld, 1e-12)) << nodes[1].world;
  EXPECT_TRUE(nodes[2].world.isApprox(kRightWorld, 1e-12)) << nodes[2].world;
}

TEST(UnitGltfScene, ReadsEachNodesMeshInItsOwnFrameOrInTheWorld) {
  const GltfScene scene = GltfScene::read(write_scene(make_scene(), "three_meshes.glb"));
  const Mesh box =
      vecset::geometry::make_box(Vec3(-0.25f, -0.25f, -0.25f), Vec3(0.25f, 0.5f, 0.25f));
  const Mesh local = scene.node_mesh(0, false);
  EXPECT_EQ(local.vertices, box.vertices);
  EXPECT_EQ(local.faces, box.faces);
  EXPECT_EQ(local.base_color, Eigen::Vector4f(1, 0, 0, 1));
  const Mesh world = scene.node_mesh(0, true);
  ASSERT_EQ(world.vertices.size(), box.vertices.size());
  for (size_t i = 0; i < box.vertices.size(); ++i)
    expect_near(world.vertices[i], apply(kLeftWorld, box.vertices[i]));
  const Mesh right = scene.node_mesh(1, true);
  ASSERT_EQ(right.vertices.size(), 4u);
  expect_near(right.vertices[3], apply(kRightWorld, Vec3(0, 0, 1)));
  EXPECT_EQ(right.base_color, Eigen::Vector4f(0, 1, 0, 1));
  EXPECT_EQ(scene.node_mesh(2).faces.size(), 2u);
  EXPECT_EQ(scene.node_mesh(2).base_color, Eigen::Vector4f(0, 0, 1, 1));
  // The whole scene, as read_mesh flattens it, still reads after the node reads.
  EXPECT_EQ(vecset::io::read_mesh(scene.path()).vertices.size(), 8u + 4u + 4u);
  EXPECT_EQ(code_of([&] { scene.node_mesh(5); }), ErrorCode::kUsage);
}

TEST(UnitGltfScene, ReplacesOneNodesMeshAndKeepsEverythingElse) {
  const Scene s = make_scene();
  const std::string path = write_scene(s, "replace_in.glb");
  const GltfScene scene = GltfScene::read(path);
  Mesh ball = vecset::geometry::make_icosphere(1, 0.3f);
  for (const auto& v : ball.vertices)
    ball.colors.push_back(Vec3(0.5f, v.y() > 0 ? 1.f : 0.f, 0.25f));
  const std::string out_path = tmp_path("replace_out.glb");
  scene.write_with(out_path, {{0, ball}});

  // (a) The replaced node: a new mesh, its name, transform and place kept.
  const GltfScene edited = GltfScene::read(out_path);
  const std::vector<SceneNode> nodes = edited.mesh_nodes();
  ASSERT_EQ(nodes.size(), 3u);
  const SceneNode& left = find_node(nodes, "left");
  EXPECT_EQ(left.node, 0);
  EXPECT_EQ(left.mesh, 3);
  EXPECT_TRUE(left.world.isApprox(kLeftWorld, 1e-12));
  EXPECT_TRUE(find_node(nodes, "right").world.isApprox(kRightWorld, 1e-12));
  EXPECT_TRUE(find_node(nodes, "table").world.isApprox(kTableWorld, 1e-12));
  const Mesh world = edited.node_mesh(0, true);
  ASSERT_EQ(world.vertices.size(), ball.vertices.size());
  EXPECT_EQ(world.faces, ball.faces);
  for (size_t i = 0; i < ball.vertices.size(); ++i)
    expect_near(world.vertices[i], apply(kLeftWorld, ball.vertices[i]));
  ASSERT_EQ(world.colors.size(), ball.colors.size());
  for (size_t i = 0; i < ball.colors.size(); ++i) expect_near(world.colors[i], ball.colors[i]);
  const Mesh local = edited.node_mesh(0, false);
  EXPECT_EQ(local.vertices, ball.vertices);  // float positions written as they are

  // (b) Everything else: same JSON, same bytes, same hierarchy; the other nodes read the same.
  const Glb in = parse_glb(read_file(path)), out = parse_glb(read_file(out_path));
  expect_kept(in, out, 0);
  EXPECT_EQ(out.gltf["meshes"].size(), 4u);
  EXPECT_EQ(out.gltf["materials"].size(), 4u);  // vertex colours: a new material
  EXPECT_EQ(out.gltf["meshes"][3]["name"], "box");
  EXPECT_EQ(out.gltf["meshes"][3]["primitives"][0]["material"], 3);
  EXPECT_EQ(std::vector<uint8_t>(out.bin.begin(), out.bin.begin() + std::ptrdiff_t(in.bin.size())),
            in.bin);
  for (int n : {1, 2}) {
    const Mesh a = scene.node_mesh(n, true), b = edited.node_mesh(n, true);
    EXPECT_EQ(a.vertices, b.vertices);
    EXPECT_EQ(a.faces, b.faces);
    EXPECT_EQ(a.base_color, b.base_color);
  }
  // The flattened scene reads with every object in it.
  EXPECT_EQ(vecset::io::read_glb_bytes(read_file(out_path)).vertices.size(),
            ball.vertices.size() + 4u + 4u);
}

TEST(UnitGltfScene, WritingWithNoReplacementGivesTheSameDocument) {
  const Scene s = make_scene();
  const std::string path = write_scene(s, "same_in.glb");
  const std::vector<uint8_t> out_bytes = GltfScene::read(path).write_glb_with({});
  const Glb in = parse_glb(read_file(path)), out = parse_glb(out_bytes);
  expect_kept(in, out, -1);
  EXPECT_EQ(out.gltf, in.gltf);
  EXPECT_EQ(out.bin, in.bin);
}

TEST(UnitGltfScene, AReplacementKeepsAnUntexturedMaterialOfItsColourAndAddsTextures) {
  const std::string path = write_scene(make_scene(), "materials_in.glb");
  const GltfScene scene = GltfScene::read(path);
  // The node's own colour: its material is kept. Another colour: a new material.
  Mesh red = vecset::geometry::make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  red.base_color = Eigen::Vector4f(1, 0, 0, 1);
  Mesh grey = vecset::geometry::make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  grey.base_color = Eigen::Vector4f(0.5f, 0.5f, 0.5f, 1);
  // A texture: new image, sampler and texture.
  Mesh textured = quad();
  textured.uvs = {Vec2(0, 0), Vec2(1, 0), Vec2(1, 1), Vec2(0, 1)};
  textured.texture = std::make_shared<Image>(2, 2, 3, 0.f);
  textured.texture->at(1, 0, 0) = 1.f;
  textured.texture->at(0, 1, 1) = 1.f;
  const Glb in = parse_glb(read_file(path));
  const Glb out = parse_glb(scene.write_glb_with({{0, red}, {1, grey}, {2, textured}}));
  for (const char* key : {"accessors", "bufferViews", "meshes", "materials"})
    for (size_t i = 0; i < in.gltf[key].size(); ++i) EXPECT_EQ(out.gltf[key][i], in.gltf[key][i]);
  const json& meshes = out.gltf["meshes"];
  ASSERT_EQ(meshes.size(), 6u);
  EXPECT_EQ(out.gltf["nodes"][0]["mesh"], 3);
  EXPECT_EQ(out.gltf["nodes"][1]["mesh"], 4);
  EXPECT_EQ(out.gltf["nodes"][2]["mesh"], 5);
  EXPECT_EQ(meshes[3]["primitives"][0]["material"], 0);  // red, kept
  EXPECT_EQ(meshes[4]["primitives"][0]["material"], 3);  // grey, new
  EXPECT_EQ(meshes[5]["primitives"][0]["material"], 4);  // textured, new
  EXPECT_EQ(out.gltf["images"].size(), 1u);
  EXPECT_EQ(out.gltf["textures"].size(), 1u);
  EXPECT_EQ(out.gltf["samplers"].size(), 1u);

  const std::string out_path = tmp_path("materials_out.glb");
  write_file(out_path, make_glb(out.gltf, out.bin));
  const GltfScene edited = GltfScene::read(out_path);
  EXPECT_EQ(edited.node_mesh(1).base_color, grey.base_color);
  const Mesh t = edited.node_mesh(2);
  ASSERT_TRUE(t.has_texture());
  EXPECT_EQ(t.uvs, textured.uvs);
  EXPECT_EQ(t.texture->width, 2);
  EXPECT_EQ(t.texture->data, textured.texture->data);
}

TEST(UnitGltfScene, ANodeThatSharesItsMeshWithAnotherKeepsTheOther) {
  Scene s = make_scene();
  s.gltf["nodes"].push_back({{"name", "left_twin"}, {"mesh", 0}, {"translation", {0, 0, 2}}});
  s.gltf["nodes"][2]["children"].push_back(3);
  const GltfScene scene = GltfScene::read(write_scene(s, "twin_in.glb"));
  ASSERT_EQ(scene.mesh_nodes().size(), 4u);
  const Mesh twin = scene.node_mesh(3);
  const std::string out_path = tmp_path("twin_out.glb");
  scene.write_with(out_path, {{0, tetrahedron()}});
  const GltfScene edited = GltfScene::read(out_path);
  EXPECT_EQ(edited.node_mesh(0).vertices.size(), 4u);
  EXPECT_EQ(edited.node_mesh(3).vertices, twin.vertices);
  EXPECT_EQ(find_node(edited.mesh_nodes(), "left_twin").mesh, 0);
}

TEST(UnitGltfScene, AGltfWithABufferFileIsWrittenAsOneGlb) {
  const Scene s = make_scene();
  json g = s.gltf;
  g["buffers"][0]["uri"] = "scene_buffer.bin";
  const std::string path = tmp_path("external.gltf");
  {
    std::ofstream(path) << g.dump(2);
    write_file(tmp_path("scene_buffer.bin"), s.bin);
  }
  const GltfScene scene = GltfScene::read(path);
  EXPECT_EQ(scene.mesh_nodes().size(), 3u);
  const std::vector<uint8_t> bytes = scene.write_glb_with({{1, quad()}});
  const Glb out = parse_glb(bytes);
  EXPECT_FALSE(out.gltf["buffers"][0].contains("uri"));
  EXPECT_EQ(std::vector<uint8_t>(out.bin.begin(), out.bin.begin() + std::ptrdiff_t(s.bin.size())),
            s.bin);
  EXPECT_EQ(vecset::io::read_glb_bytes(bytes).vertices.size(), 8u + 4u + 4u);
  EXPECT_EQ(code_of([&] { scene.write_with(tmp_path("external.gltf"), {}); }),
            ErrorCode::kUnsupported);
}

TEST(UnitGltfScene, RefusesWhatItCannotReplace) {
  Scene s = make_scene();
  s.gltf["nodes"][1]["skin"] = 0;
  s.gltf["skins"] = {{{"joints", {1}}}};
  s.gltf["meshes"][2]["primitives"][0]["targets"] = {{{"POSITION", 4}}};
  const std::string path = write_scene(s, "limits.glb");
  const GltfScene scene = GltfScene::read(path);
  const Mesh m = tetrahedron();
  vecset::testing::expect_error(
      [&] {
        scene.write_glb_with({{1, m}});
      },
      ErrorCode::kUnsupported, "skin");
  vecset::testing::expect_error(
      [&] {
        scene.write_glb_with({{2, m}});
      },
      ErrorCode::kUnsupported, "morph targets");
  EXPECT_EQ(code_of([&] { scene.write_glb_with({{7, m}}); }), ErrorCode::kUsage);
  EXPECT_EQ(code_of([&] { scene.write_glb_with({{0, Mesh()}}); }), ErrorCode::kInvalidInput);
  EXPECT_EQ(code_of([&] { scene.write_with(path, {{0, m}}); }), ErrorCode::kUsage);
  EXPECT_NO_THROW(scene.write_glb_with({{0, m}}));
}

TEST(UnitGltfScene, MissingAndCorruptFilesFailNamingTheFile) {
  const std::string missing = tmp_path("missing.glb");
  std::filesystem::remove(missing);
  vecset::testing::expect_error([&] { GltfScene::read(missing); }, ErrorCode::kNotFound, missing);
  const std::string corrupt = tmp_path("corrupt.glb");
  write_file(corrupt, std::vector<uint8_t>{'n', 'o', 't', ' ', 'g', 'l', 'T', 'F', 0, 1, 2, 3});
  vecset::testing::expect_error([&] { GltfScene::read(corrupt); }, ErrorCode::kCorrupt, corrupt);
  const std::string cyclic = tmp_path("cyclic.glb");
  Scene s = make_scene();
  s.gltf["nodes"][0]["children"] = {2};
  write_file(cyclic, make_glb(s.gltf, s.bin));
  vecset::testing::expect_error([&] { GltfScene::read(cyclic); }, ErrorCode::kCorrupt, cyclic);
  EXPECT_EQ(code_of([&] { GltfScene::read(tmp_path("scene.obj")); }), ErrorCode::kUnsupported);
}

// encode_glb_scene: one root node per object with its name and matrix; read back, each node's mesh
// in its own frame is the one written, its world matrix the one given, and a node with the
// identity matrix writes none.
TEST(UnitGltfScene, AWrittenSceneReadsBackNodeByNode) {
  Mesh box = vecset::geometry::make_box(Vec3(-0.2f, -0.2f, -0.2f), Vec3(0.2f, 0.3f, 0.2f));
  box.colors.assign(box.vertices.size(), Vec3(0.9f, 0.1f, 0.1f));
  const Mesh tet = tetrahedron();
  std::vector<vecset::io::GlbNode> nodes(2);
  nodes[0].name = "box";
  nodes[0].parts = {&box};
  nodes[0].matrix = rows({0, 0, 2, 1.5, 0, 2, 0, -1, -2, 0, 0, 0.25, 0, 0, 0, 1});
  nodes[1].name = "tet";
  nodes[1].parts = {&tet, &box};
  const std::string path = tmp_path("written_scene.glb");
  vecset::io::write_glb_scene(path, nodes);
  const GltfScene scene = GltfScene::read(path);
  const auto listed = scene.mesh_nodes();
  ASSERT_EQ(listed.size(), 2u);
  EXPECT_EQ(listed[0].name, "box");
  EXPECT_EQ(listed[1].name, "tet");
  EXPECT_TRUE(listed[0].world.isApprox(nodes[0].matrix, 1e-12));
  EXPECT_TRUE(listed[1].world.isIdentity(0.0));
  const Mesh b = scene.node_mesh(listed[0].node, false);
  EXPECT_EQ(b.vertices, box.vertices);
  EXPECT_EQ(b.faces, box.faces);
  ASSERT_EQ(b.colors.size(), box.colors.size());
  EXPECT_LT((b.colors[0] - box.colors[0]).norm(), 1e-6f);
  const Mesh w = scene.node_mesh(listed[0].node, true);
  for (size_t i = 0; i < box.vertices.size(); ++i)
    expect_near(w.vertices[i], apply(nodes[0].matrix, box.vertices[i]));
  const Mesh t = scene.node_mesh(listed[1].node, false);  // both parts, merged
  EXPECT_EQ(t.vertices.size(), tet.vertices.size() + box.vertices.size());
  const json doc = parse_glb(read_file(path)).gltf;
  EXPECT_TRUE(doc["nodes"][0].contains("matrix"));
  EXPECT_FALSE(doc["nodes"][1].contains("matrix"));
  EXPECT_EQ(doc["scenes"][0]["nodes"], json::array({0, 1}));
  EXPECT_EQ(code_of([&] { vecset::io::encode_glb_scene({}); }), ErrorCode::kUsage);
  EXPECT_EQ(code_of([&] { vecset::io::encode_glb_scene({vecset::io::GlbNode{}}); }),
            ErrorCode::kUsage);
}

}  // namespace
