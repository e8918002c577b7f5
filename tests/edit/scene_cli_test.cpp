// E2E: `vecset edit --scene` on the bundled vecset-tiny, through the path a person takes: a glTF
// scene of three objects, its view rendered by `vecset render`, a part of one object painted over
// in the background colour and masked. Only that object changes; every other node is written back
// byte for byte (its node, mesh, accessors, buffer views, materials and their bytes).
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include "cli_run.h"
#include "core/image.h"
#include "geometry/primitives.h"
#include "io/gltf_scene.h"
#include "io/mesh_io.h"

namespace {
namespace stdfs = std::filesystem;
using namespace vecset;
using geometry::Vec3;
using nlohmann::json;

const std::string kTiny = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";

struct Glb {
  json gltf;
  std::vector<uint8_t> bin;
};

// The JSON and BIN chunks of a .glb, read here without the library.
Glb parse_glb(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  const std::vector<uint8_t> b((std::istreambuf_iterator<char>(f)), {});
  auto u32 = [&](size_t at) {
    uint32_t v;
    std::memcpy(&v, b.data() + at, 4);
    return v;
  };
  Glb g;
  const uint32_t json_len = u32(12);
  g.gltf = json::parse(b.begin() + 20, b.begin() + 20 + json_len);
  const size_t bin_at = 20 + json_len;
  if (bin_at + 8 <= b.size()) {
    const uint32_t bin_len = u32(bin_at);
    g.bin.assign(b.begin() + bin_at + 8, b.begin() + bin_at + 8 + bin_len);
  }
  return g;
}

// Everything node `n` refers to, as JSON values and the bytes of its accessors.
json node_closure(const Glb& g, int n) {
  json out = {{"node", g.gltf["nodes"][n]}};
  const json& mesh = g.gltf["meshes"][g.gltf["nodes"][n]["mesh"].get<int>()];
  out["mesh"] = mesh;
  json accessors = json::array();
  for (const auto& p : mesh["primitives"]) {
    std::vector<int> ids;
    for (const auto& [k, v] : p["attributes"].items()) ids.push_back(v.get<int>());
    if (p.contains("indices")) ids.push_back(p["indices"].get<int>());
    for (int a : ids) {
      const json& acc = g.gltf["accessors"][a];
      const json& view = g.gltf["bufferViews"][acc["bufferView"].get<int>()];
      const size_t off = view.value("byteOffset", size_t{0}), len = view["byteLength"];
      accessors.push_back(
          {{"accessor", acc},
           {"view", view},
           {"bytes", std::vector<uint8_t>(g.bin.begin() + off, g.bin.begin() + off + len)}});
    }
    if (p.contains("material"))
      out["materials"].push_back(g.gltf["materials"][p["material"].get<int>()]);
  }
  out["accessors"] = accessors;
  return out;
}

class E2ESceneEdit : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!stdfs::exists(VECSET_BINARY)) GTEST_SKIP() << "vecset binary not built";
    // One folder per test: ctest runs them side by side.
    dir = stdfs::temp_directory_path() /
          (std::string("vecset_scene_edit_") +
           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    stdfs::remove_all(dir);
    stdfs::create_directories(dir);
    // left: a red cube; middle: a green box turned 90 degrees about +Y; right: a blue tower of
    // two boxes (a base and a top), the top painted away in the edited view.
    geometry::Mesh cube = geometry::make_box(Vec3(-0.3f, -0.3f, -0.3f), Vec3(0.3f, 0.3f, 0.3f));
    cube.base_color = {0.8f, 0.2f, 0.2f, 1.f};
    geometry::Mesh box = geometry::make_box(Vec3(-0.15f, -0.3f, -0.3f), Vec3(0.15f, 0.2f, 0.3f));
    box.base_color = {0.2f, 0.7f, 0.3f, 1.f};
    geometry::Mesh tower = geometry::make_box(Vec3(-0.3f, -0.3f, -0.3f), Vec3(0.3f, 0.0f, 0.3f));
    const geometry::Mesh top =
        geometry::make_box(Vec3(-0.12f, 0.0f, -0.12f), Vec3(0.12f, 0.35f, 0.12f));
    const int base = int(tower.vertices.size());
    tower.vertices.insert(tower.vertices.end(), top.vertices.begin(), top.vertices.end());
    for (const auto& f : top.faces) tower.faces.emplace_back(f + geometry::Tri::Constant(base));
    tower.base_color = {0.2f, 0.3f, 0.8f, 1.f};
    std::vector<io::GlbNode> nodes(3);
    nodes[0] = {"left", {&cube}, Eigen::Matrix4d::Identity()};
    nodes[0].matrix(0, 3) = -1.0;
    nodes[1] = {"middle", {&box}, Eigen::Matrix4d::Identity()};
    nodes[1].matrix.topLeftCorner<3, 3>() << 0, 0, 1, 0, 1, 0, -1, 0, 0;
    nodes[2] = {"right", {&tower}, Eigen::Matrix4d::Identity()};
    nodes[2].matrix(0, 3) = 1.0;
    io::write_glb_scene(path("scene.glb"), nodes);
  }
  std::string path(const std::string& f) const { return (dir / f).string(); }
  static std::string camera() {
    return " --azimuth 0 --elevation 0 --ortho --ortho-half 1.35 --distance 3";
  }
  stdfs::path dir;
};

TEST_F(E2ESceneEdit, OnlyTheMaskedObjectChangesAndTheOthersAreWrittenBackByteForByte) {
  // The scene's view as `vecset render` gives it (2:1, the three objects side by side).
  auto r = vecset::testing::run_vecset("render --mesh " + path("scene.glb") + " -o " +
                                       path("view.png") + " --size 192" + camera());
  ASSERT_EQ(r.code, 0) << r.out;
  Image view = read_image(path("view.png"));
  ASSERT_EQ(view.width, 192);
  // The right object's top (x 1 +- 0.12, y 0 .. 0.35 in a view 2.7 high and wide) painted white
  // and masked, with a margin.
  Image mask(view.width, view.height, 1, 0.f);
  const float px = view.height / 2.7f;  // pixels per unit
  int masked = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const float wx = (x + 0.5f - 96.f) / px, wy = (96.f - y - 0.5f) / px;
      if (std::fabs(wx - 1.0f) < 0.2f && wy > -0.02f && wy < 0.45f) {
        mask.at(x, y, 0) = 1.f;
        ++masked;
        if (wy > 0.01f)
          for (int c = 0; c < view.channels; ++c) view.at(x, y, c) = 1.f;
      }
    }
  ASSERT_GT(masked, 20);
  write_png(path("edited.png"), view);
  write_png(path("mask.png"), mask);

  r = vecset::testing::run_vecset(
      "edit --scene --model " + kTiny + " --mesh " + path("scene.glb") + " --edited-view " +
      path("edited.png") + " --mask " + path("mask.png") + " -o " + path("out.glb") + " --report " +
      path("report.json") + " --diagnostics " + path("diag") +
      " --resolution 32 --steps 10 --surface-points 8192 --seed 5" + camera());
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream rf(path("report.json"));
  const json report = json::parse(rf);
  ASSERT_EQ(report.at("edited"), json::array({"right"}));
  for (const auto& o : report.at("objects")) {
    EXPECT_EQ(o.at("picked").get<bool>(), o.at("name") == "right") << o.dump();
    EXPECT_GT(o.at("visible_pixels").get<int>(), 100) << o.dump();
  }
  EXPECT_TRUE(report["objects"][2].contains("edit"));
  for (const char* f : {"scene_ids.png", "scene_before_after.png", "object_2_edited_view.png",
                        "object_2_mask.png", "object_2_source_view.png"})
    EXPECT_TRUE(stdfs::exists(path(std::string("diag/") + f))) << f;

  const Glb in = parse_glb(path("scene.glb")), out = parse_glb(path("out.glb"));
  ASSERT_EQ(out.gltf["nodes"].size(), 3u);
  for (int n : {0, 1}) EXPECT_EQ(node_closure(in, n), node_closure(out, n)) << "node " << n;
  // The edited node keeps its name and transform and points at a new mesh.
  EXPECT_EQ(out.gltf["nodes"][2]["name"], "right");
  EXPECT_EQ(out.gltf["nodes"][2]["matrix"], in.gltf["nodes"][2]["matrix"]);
  EXPECT_NE(out.gltf["nodes"][2]["mesh"], in.gltf["nodes"][2]["mesh"]);
  EXPECT_EQ(out.gltf["scenes"], in.gltf["scenes"]);
  // Its new mesh lies where the object was, in the node's frame (the node moves it by +1 in x).
  const io::GltfScene edited = io::GltfScene::read(path("out.glb"));
  const geometry::Mesh right = edited.node_mesh(2, false);
  const auto b = geometry::bounds(right);
  EXPECT_LT(std::fabs(b.center().x()), 0.2f) << b.center().transpose();
  EXPECT_GT(b.extent().x(), 0.3f);
}

TEST_F(E2ESceneEdit, ABadSceneEditIsRefusedByNameAndWritesNothing) {
  Image view(128, 128, 3, 1.f);
  write_png(path("edited.png"), view);
  Image corner(128, 128, 1, 0.f);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 6; ++x) corner.at(x, y, 0) = 1.f;
  write_png(path("corner.png"), corner);
  auto edit = [&](const std::string& mask, const std::string& extra, const std::string& out) {
    return vecset::testing::run_vecset(
        "edit --scene --model " + kTiny + " --mesh " + path("scene.glb") + " --edited-view " +
        path("edited.png") + " --mask " + path(mask) + " -o " + path(out) + camera() + " " + extra);
  };
  vecset::testing::expect_cli_failure(edit("corner.png", "", "out.glb"), 6,
                                      "covers no object of the scene", {path("out.glb")});
  vecset::testing::expect_cli_failure(
      edit("corner.png", "--view 30,0," + path("edited.png") + "," + path("corner.png"), "out.glb"),
      2, "--view: a scene edit takes one view of the scene", {path("out.glb")});
  Image small(64, 64, 3, 1.f);
  write_png(path("small.png"), small);
  vecset::testing::expect_cli_failure(
      edit("corner.png", "--source-view " + path("small.png"), "out.glb"), 5,
      "both views must have the same size", {path("out.glb")});
  vecset::testing::expect_cli_failure(edit("corner.png", "", "out.ply"), 2,
                                      "writes the scene as a .glb", {path("out.ply")});
  vecset::testing::expect_cli_failure(edit("corner.png", "--scene-min-share 1.5", "out.glb"), 2,
                                      "--scene-min-share", {path("out.glb")});
  vecset::testing::expect_cli_failure(edit("corner.png", "", "scene.glb"), 2, "scene.glb", {});
}

}  // namespace
