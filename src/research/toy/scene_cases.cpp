#include "toy/scene_cases.h"

#include <cmath>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "geometry/primitives.h"
#include "io/mesh_io.h"
#include "toy/rng.h"

namespace vecset::toy {
namespace {

geometry::Mesh shifted(geometry::Mesh m, float dx) {
  for (auto& v : m.vertices) v.x() += dx;
  return m;
}

}  // namespace

std::vector<geometry::Mesh> ToyScene::world_meshes(bool target) const {
  std::vector<geometry::Mesh> out;
  for (size_t j = 0; j < objects.size(); ++j) {
    const auto& o = objects[j];
    const bool t = target && int(j) == edited;
    out.push_back(shifted(t ? o.c.target_mesh : o.c.source_mesh, o.offset_x));
  }
  out.push_back(ground);
  return out;
}

ToyScene make_toy_scene(uint64_t seed, const SceneCaseOptions& o) {
  VECSET_CHECK(o.min_objects >= 1 && o.max_objects >= o.min_objects && o.max_objects <= 16,
               ErrorCode::kUsage, "toy scene: objects ", o.min_objects, "..", o.max_objects,
               " (expected 1 <= min <= max <= 16)");
  VECSET_CHECK(o.spacing > 0.9f && o.pixels_per_unit >= 8, ErrorCode::kUsage,
               "toy scene: spacing must exceed the objects' 0.9 and pixels_per_unit be >= 8");
  ToyScene s;
  s.seed = seed;
  s.name = "scene_" + std::to_string(seed);
  const int n =
      o.min_objects + int(mix_seed(seed, 1000) % uint64_t(o.max_objects - o.min_objects + 1));
  s.edited = int(mix_seed(seed, 1001) % uint64_t(n));
  for (int j = 0; j < n; ++j) {
    ToySceneObject obj;
    obj.name = "object_" + std::to_string(j);
    obj.c = make_toy_case(mix_seed(seed, uint64_t(j)), o.object);
    obj.offset_x = (float(j) - 0.5f * float(n - 1)) * o.spacing;
    s.objects.push_back(std::move(obj));
  }
  const float half_w = 0.5f * float(n - 1) * o.spacing + 0.55f;
  s.ground = geometry::make_box(geometry::Vec3(-half_w, -0.5f, -0.5f),
                                geometry::Vec3(half_w, -0.47f, 0.5f));
  s.ground.colors.assign(s.ground.vertices.size(), geometry::Vec3(0.6f, 0.6f, 0.6f));

  const View& cv = s.objects[0].c.view;  // the cases' camera (benchmark frame)
  s.view = cv;
  s.view.azimuth_deg = 0.f;
  s.view.elevation_deg = 0.f;
  s.view.orthographic = true;
  s.view.ortho_half = 0.6f;
  s.view.height = int(std::lround(1.2f * float(o.pixels_per_unit)));
  s.view.width = int(std::lround((float(n - 1) * o.spacing + 1.2f) * float(o.pixels_per_unit)));
  s.source_view =
      render_view(geometry::concatenated(s.world_meshes(false)), s.view, o.object.render);
  s.edited_view =
      render_view(geometry::concatenated(s.world_meshes(true)), s.view, o.object.render);
  const ToyCase& e = s.objects[s.edited].c;
  s.mask = difference_mask(s.source_view, s.edited_view, e.mask_threshold, e.mask_dilate);
  return s;
}

void write_toy_scene(const ToyScene& s, const std::string& dir) {
  fs::make_dirs(dir);
  auto nodes_of = [&](bool target) {
    std::vector<io::GlbNode> nodes;
    for (size_t j = 0; j < s.objects.size(); ++j) {
      const auto& o = s.objects[j];
      io::GlbNode node;
      node.name = o.name;
      node.parts = {target && int(j) == s.edited ? &o.c.target_mesh : &o.c.source_mesh};
      node.matrix(0, 3) = o.offset_x;
      nodes.push_back(node);
    }
    io::GlbNode ground;
    ground.name = "ground";
    ground.parts = {&s.ground};
    nodes.push_back(ground);
    return nodes;
  };
  io::GlbWriteOptions marked;
  marked.toy_world = {{"seed", s.seed}, {"role", "scene"}, {"objects", s.objects.size()}};
  io::write_glb_scene(fs::join(dir, "scene.glb"), nodes_of(false), marked);
  marked.toy_world["role"] = "target_scene";
  io::write_glb_scene(fs::join(dir, "target_scene.glb"), nodes_of(true), marked);
  write_png(fs::join(dir, "source_view.png"), s.source_view);
  write_png(fs::join(dir, "edited_view.png"), s.edited_view);
  write_png(fs::join(dir, "mask.png"), s.mask);
  nlohmann::json objects = nlohmann::json::array();
  for (size_t j = 0; j < s.objects.size(); ++j) {
    const auto& o = s.objects[j];
    write_toy_case(o.c, fs::join(dir, o.name));
    objects.push_back({{"name", o.name},
                       {"case", o.name},
                       {"case_seed", o.c.seed},
                       {"offset", {o.offset_x, 0.0, 0.0}},
                       {"edited", int(j) == s.edited}});
  }
  fs::write_json_atomic(
      fs::join(dir, "scene.json"),
      {{"format", kToySceneFormat},
       {"name", s.name},
       {"seed", s.seed},
       {"frame", "benchmark (the cases' frame; each object's node translates it)"},
       {"camera", to_json(s.view)},
       {"files",
        {{"scene", "scene.glb"},
         {"target_scene", "target_scene.glb"},
         {"source_view", "source_view.png"},
         {"edited_view", "edited_view.png"},
         {"mask", "mask.png"}}},
       {"objects", objects},
       {"edited", s.objects[s.edited].name}});
}

}  // namespace vecset::toy
