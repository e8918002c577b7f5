// Unit: toy scene cases (toy/scene_cases.h): the layout, the views and the mask of the edit.
#include <gtest/gtest.h>

#include <filesystem>

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "io/gltf_scene.h"
#include "io/mesh_io.h"
#include "render/object_ids.h"
#include "toy/scene_cases.h"

namespace {
using namespace vecset;

TEST(UnitToyScene, ObjectsSitApartOnTheGroundAndTheMaskLiesOnTheEditedObject) {
  for (uint64_t seed : {2000000000ull, 2000000001ull, 2000000002ull}) {
    const toy::ToyScene s = toy::make_toy_scene(seed);
    const int n = int(s.objects.size());
    ASSERT_GE(n, 2);
    ASSERT_LE(n, 4);
    ASSERT_GE(s.edited, 0);
    ASSERT_LT(s.edited, n);
    const auto world = s.world_meshes();
    ASSERT_EQ(int(world.size()), n + 1);
    for (int j = 0; j + 1 < n; ++j)  // neighbours do not touch
      EXPECT_LT(geometry::bounds(world[j]).max.x(), geometry::bounds(world[j + 1]).min.x());
    const auto ground = geometry::bounds(world[n]);
    for (int j = 0; j < n; ++j) EXPECT_GE(geometry::bounds(world[j]).min.y(), ground.max.y());
    // Every masked pixel that sees an object sees the edited one (the camera the views used).
    std::vector<std::pair<int, geometry::Mesh>> objects;
    for (int j = 0; j <= n; ++j) objects.emplace_back(j, world[j]);
    const auto cam = s.view.camera();
    ASSERT_EQ(s.mask.width, cam.width);
    const auto ids = render::render_object_ids(objects, cam);
    int on_edited = 0, on_others = 0;
    for (size_t p = 0; p < ids.size(); ++p) {
      if (s.mask.data[p] <= 0.5f || ids[p] < 0 || ids[p] == n) continue;  // nothing, ground
      (ids[p] == s.edited ? on_edited : on_others) += 1;
    }
    EXPECT_GT(on_edited, 0) << s.name;
    EXPECT_EQ(on_others, 0) << s.name;
  }
}

TEST(UnitToyScene, AWrittenSceneHasOneNodePerObjectAtItsOffset) {
  const toy::ToyScene s = toy::make_toy_scene(2000000003ull);
  const auto dir = (std::filesystem::temp_directory_path() / "vecset_toy_scene").string();
  std::filesystem::remove_all(dir);
  toy::write_toy_scene(s, dir);
  const io::GltfScene scene = io::GltfScene::read(fs::join(dir, "scene.glb"));
  EXPECT_EQ(io::toy_world_mark(fs::join(dir, "scene.glb")).value("role", ""), "scene");
  EXPECT_EQ(io::toy_world_mark(fs::join(dir, "target_scene.glb")).value("seed", 0ull), s.seed);
  const auto nodes = scene.mesh_nodes();
  ASSERT_EQ(nodes.size(), s.objects.size() + 1);
  for (size_t j = 0; j < s.objects.size(); ++j) {
    EXPECT_EQ(nodes[j].name, s.objects[j].name);
    EXPECT_FLOAT_EQ(float(nodes[j].world(0, 3)), s.objects[j].offset_x);
    EXPECT_EQ(scene.node_mesh(nodes[j].node).vertices, s.objects[j].c.source_mesh.vertices);
    EXPECT_TRUE(std::filesystem::exists(fs::join(fs::join(dir, s.objects[j].name), "case.json")));
  }
  EXPECT_EQ(nodes.back().name, "ground");
  for (const char* f :
       {"target_scene.glb", "source_view.png", "edited_view.png", "mask.png", "scene.json"})
    EXPECT_TRUE(std::filesystem::exists(fs::join(dir, f))) << f;
}

}  // namespace
