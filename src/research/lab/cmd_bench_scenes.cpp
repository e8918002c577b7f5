// vecset bench toy-scenes: toy scene cases (toy/scene_cases.h) edited through the scene edit of
// the library (Engine::edit_scene, the path of `vecset edit --scene`) and, for comparison, the
// edited object alone in its own case's frame (Engine::edit with the case's own views); both
// scored against the case's truth, and every untouched node of the output compared with the input.
#include <cmath>
#include <memory>

#include <vecset/vecset.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "eval/metrics.h"
#include "io/gltf_scene.h"
#include "io/mesh_io.h"
#include "lab/lab_cli.h"
#include "toy/scene_cases.h"

namespace {
using namespace vecset;

struct SceneArgs {
  std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  std::string out = "toy-scenes";
  std::string json;
  uint64_t seed_base = 2000000000;  // held out: the cases' seeds are mixed from these
  int count = 8;
  double min_share = 0.05;
  std::string dtype = "auto";
};

bool same_mesh(const geometry::Mesh& a, const geometry::Mesh& b) {
  return a.vertices == b.vertices && a.faces == b.faces && a.colors == b.colors && a.uvs == b.uvs &&
         a.base_color == b.base_color;
}

// The untouched nodes of `out` against `in`: the same name, world matrix, mesh index and mesh.
bool untouched_identical(const io::GltfScene& in, const io::GltfScene& out, int edited_node) {
  const auto a = in.mesh_nodes(), b = out.mesh_nodes();
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].node != b[i].node || a[i].name != b[i].name || a[i].world != b[i].world) return false;
    if (a[i].node == edited_node) continue;
    if (a[i].mesh != b[i].mesh) return false;
    if (!same_mesh(in.node_mesh(a[i].node), out.node_mesh(b[i].node))) return false;
  }
  return true;
}

nlohmann::json figure(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

void run(const SceneArgs& a) {
  VECSET_CHECK(a.count >= 1, ErrorCode::kUsage, "--count must be at least 1, got ", a.count);
  fs::require_dir(a.model, "--model");
  EngineOptions eo;
  eo.model_dir = a.model;
  eo.dtype = parse_dtype(a.dtype);
  Engine engine(eo);
  fs::make_dirs(a.out);
  log::Progress progress("toy-scenes", a.count, 0.0);
  nlohmann::json scenes = nlohmann::json::array();
  int within = 0, identical = 0, closer = 0, scored = 0;
  double ratio_sum = 0.0;
  for (int s = 0; s < a.count; ++s) {
    const uint64_t seed = a.seed_base + uint64_t(s);
    const toy::ToyScene scene = toy::make_toy_scene(seed);
    const std::string dir = fs::join(a.out, scene.name);
    toy::write_toy_scene(scene, dir);
    const toy::ToySceneObject& obj = scene.objects[scene.edited];
    const toy::ToyCase& c = obj.c;

    SceneEditFiles sf;
    sf.scene = fs::join(dir, "scene.glb");
    sf.source_view = fs::join(dir, "source_view.png");
    sf.edited_view = fs::join(dir, "edited_view.png");
    sf.mask = fs::join(dir, "mask.png");
    sf.output = fs::join(dir, "result_scene.glb");
    sf.report = fs::join(dir, "result_scene.json");
    sf.diagnostics = fs::join(dir, "diagnostics");
    sf.camera.projection = Projection::kOrthographic;
    sf.camera.distance = scene.view.distance;
    sf.camera.ortho_half = scene.view.ortho_half;
    sf.settings.seed = seed;
    sf.min_share = a.min_share;
    nlohmann::json j = {{"scene", scene.name},
                        {"objects", scene.objects.size()},
                        {"edited", obj.name},
                        {"edit", c.edit.description}};
    try {
      const SceneEditResult r = engine.edit_scene(sf);
      j["picked"] = r.edited_nodes;
      j["scene_seconds"] = r.seconds;

      EditFiles ef;  // the same object alone, in its case's own frame and views
      const std::string case_dir = fs::join(dir, obj.name);
      ef.mesh = fs::join(case_dir, "source.glb");
      ef.source_view = fs::join(case_dir, "source_view.png");
      ef.edited_view = fs::join(case_dir, "edited_view.png");
      ef.mask = fs::join(case_dir, "mask.png");
      ef.output = fs::join(dir, "result_alone.glb");
      ef.camera.projection = Projection::kOrthographic;
      ef.camera.distance = c.view.distance;
      ef.camera.ortho_half = c.view.ortho_half;
      ef.settings.seed = seed;
      const EditResult alone = engine.edit(ef);
      j["alone_seconds"] = alone.seconds;

      const io::GltfScene in = io::GltfScene::read(sf.scene);
      const io::GltfScene out = io::GltfScene::read(sf.output);
      int edited_node = -1;
      for (const auto& n : in.mesh_nodes())
        if (n.name == obj.name) edited_node = n.node;
      geometry::Mesh in_scene = out.node_mesh(edited_node, true);
      for (auto& v : in_scene.vertices) v.x() -= obj.offset_x;
      const auto fs_scene = eval::score_toy_case(c, in_scene);
      const auto fs_alone = eval::score_toy_case(c, io::read_mesh(ef.output, "alone result"));
      const auto untouched =
          eval::edited_chamfer_to_target(c.source_mesh, c.target_mesh, c.region_mesh);
      const bool same = untouched_identical(in, out, edited_node);
      const double ratio = fs_scene.edited.chamfer / fs_alone.edited.chamfer;
      j["in_region_chamfer_scene"] = figure(fs_scene.edited.chamfer);
      j["in_region_chamfer_alone"] = figure(fs_alone.edited.chamfer);
      j["in_region_chamfer_source"] = figure(untouched.chamfer);
      j["ratio_scene_to_alone"] = figure(ratio);
      j["unedited_chamfer_scene"] = figure(fs_scene.unedited.chamfer);
      j["unedited_chamfer_alone"] = figure(fs_alone.unedited.chamfer);
      j["untouched_nodes_identical"] = same;
      j["only_the_edited_object_picked"] =
          r.edited_nodes.size() == 1 && r.edited_nodes[0] == obj.name;
      if (std::isfinite(ratio)) {
        ++scored;
        ratio_sum += ratio;
        within += ratio <= 1.2;
        closer += fs_scene.edited.chamfer < untouched.chamfer;
      }
      identical += same;
      // The diagnostics' before | edited view | after, twice the size, for reading.
      write_png(fs::join(dir, "before_after_x2.png"),
                toy::upscale_nearest(
                    read_image(fs::join(sf.diagnostics, "scene_before_after.png"), "picture"), 2));
    } catch (const Error& e) {
      j["error"] = e.what();
      log::warn("toy-scenes: ", scene.name, ": ", e.what());
    }
    scenes.push_back(j);
    progress.step(s + 1, scene.name);
  }
  const nlohmann::json summary = {
      {"scenes", a.count},
      {"scored", scored},
      {"mean_ratio_scene_to_alone", scored ? nlohmann::json(ratio_sum / scored) : nlohmann::json()},
      {"within_1_2x", within},
      {"scene_edit_closer_to_target_than_source", closer},
      {"untouched_nodes_identical", identical}};
  const nlohmann::json report = {
      {"command", "bench toy-scenes"}, {"model", a.model},   {"seed_base", a.seed_base},
      {"min_share", a.min_share},      {"summary", summary}, {"scenes", scenes}};
  if (!a.json.empty()) fs::write_json_atomic(a.json, report);
  log::info("toy-scenes: ", summary.dump());
}

vecset::lab::Registrar registered_bench_toy_scenes("bench_toy_scenes", [](CLI::App& root) {
  auto* bench = vecset::lab::group(root, "bench", "measure performance on this machine");
  auto a = std::make_shared<SceneArgs>();
  auto* c = bench->add_subcommand(
      "toy-scenes",
      "toy scenes of 2-4 objects: the scene edit against the edited object alone (docs/scenes.md)");
  c->add_option("--model", a->model, "model folder (vecset-tiny)");
  c->add_option("-o,--out", a->out, "output folder (a folder per scene)");
  c->add_option("--json", a->json, "summary JSON");
  c->add_option("--seed-base", a->seed_base, "first scene seed");
  c->add_option("--count", a->count, "scenes");
  c->add_option("--scene-min-share", a->min_share, "the scene edit's pick threshold");
  c->add_option("--dtype", a->dtype, "auto | fp32 | bf16");
  c->callback([a] { run(*a); });
});

}  // namespace
