#include "api/scene_job.h"

#include <Eigen/LU>

#include <chrono>
#include <map>

#include "api/convert.h"
#include "core/error.h"
#include "core/fs.h"
#include "edit/scene_edit.h"
#include "io/gltf_scene.h"
#include "render/object_ids.h"
#include "render/renderer.h"

namespace vecset::api {
namespace {

std::string node_label(const io::SceneNode& n) {
  return n.name.empty() ? str("node ", n.node) : n.name;
}

// A mesh of the scene's frame in its node's frame (node_mesh(node, true) undone).
geometry::Mesh to_node_frame(geometry::Mesh m, const Eigen::Matrix4d& world,
                             const std::string& name) {
  const double det = world.topLeftCorner<3, 3>().determinant();
  VECSET_CHECK(std::isfinite(det) && std::fabs(det) > 1e-12, ErrorCode::kInvalidInput, "object ",
               name, ": its node's world matrix is singular (determinant ", det,
               "); its edit cannot be put back under it");
  const Eigen::Matrix4d inv = world.inverse();
  for (auto& v : m.vertices) {
    const Eigen::Vector4d p = inv * Eigen::Vector4d(v.x(), v.y(), v.z(), 1.0);
    v = p.head<3>().cast<float>();
  }
  if (det < 0)
    for (auto& f : m.faces) std::swap(f[1], f[2]);
  return m;
}

// The id render as colours (nothing white), for the diagnostics.
Image id_picture(const std::vector<int>& ids, int w, int h) {
  Image im(w, h, 3, 1.f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int id = ids[size_t(y) * w + x];
      if (id < 0) continue;
      const float hue = std::fmod(0.618034f * float(id), 1.f) * 6.f;
      const int k = int(hue);
      const float f = hue - k, q = 1.f - f;
      const float rgb[6][3] = {{1, f, 0}, {q, 1, 0}, {0, 1, f}, {0, q, 1}, {f, 0, 1}, {1, 0, q}};
      for (int c = 0; c < 3; ++c) im.at(x, y, c) = 0.15f + 0.7f * rgb[k % 6][c];
    }
  return im;
}

Image rgb_view(const Image& image, const render::ModelCamera& model) {
  if (image.channels == 4)
    return composite_over(image, model.background.x(), model.background.y(), model.background.z());
  if (image.channels == 3) return image;
  return to_rgb(image);
}

}  // namespace

SceneEditResult run_scene_edit(const SceneEditFiles& f, const SceneEditHooks& hooks) {
  const auto t0 = std::chrono::steady_clock::now();
  VECSET_CHECK(!f.output.empty(), ErrorCode::kUsage, "the output path is empty");
  VECSET_CHECK(fs::extension_lower(f.output) == ".glb", ErrorCode::kUsage, "output ", f.output,
               ": a scene edit writes the scene as a .glb");
  VECSET_CHECK(f.min_share > 0.0 && f.min_share <= 1.0, ErrorCode::kUsage,
               "--scene-min-share: expected a share of an object's visible pixels in (0, 1], got ",
               f.min_share);
  const edit::EditInputs scene_inputs = hooks.inputs(f.camera);  // checks the camera
  const std::vector<std::string> inputs{f.scene, f.source_view, f.edited_view, f.mask};
  fs::check_not_input(f.output, inputs);
  if (!f.report.empty()) fs::check_not_input(f.report, inputs);
  fs::require_file(f.scene, "--mesh");
  fs::require_file(f.edited_view, "--edited-view");
  fs::require_file(f.mask, "--mask");

  const io::GltfScene scene = io::GltfScene::read(f.scene);
  const std::vector<io::SceneNode> nodes = scene.mesh_nodes();
  VECSET_CHECK(!nodes.empty(), ErrorCode::kInvalidInput, "--mesh ", f.scene,
               ": the scene has no node with a mesh");
  std::vector<geometry::Mesh> world;
  std::vector<std::pair<int, geometry::Mesh>> objects;
  for (size_t i = 0; i < nodes.size(); ++i) {
    world.push_back(scene.node_mesh(nodes[i].node, true));
    objects.emplace_back(static_cast<int>(i), world.back());
  }
  const Image edited =
      rgb_view(read_image(f.edited_view, "--edited-view " + f.edited_view), hooks.model_camera);
  const int W = edited.width, H = edited.height;
  const Image mask =
      edit::binary_mask(read_image(f.mask, "--mask " + f.mask), W, H, "--mask " + f.mask);
  Image scene_source;
  if (!f.source_view.empty()) {
    fs::require_file(f.source_view, "--source-view");
    scene_source =
        rgb_view(read_image(f.source_view, "--source-view " + f.source_view), hooks.model_camera);
    VECSET_CHECK(scene_source.width == W && scene_source.height == H, ErrorCode::kShape,
                 "--source-view ", f.source_view, " is ", scene_source.width, "x",
                 scene_source.height, " but --edited-view ", f.edited_view, " is ", W, "x", H,
                 ": both views must have the same size");
  }
  const render::Camera scene_camera = [&] {
    edit::EditInputs in = scene_inputs;
    if (in.model_camera)
      edit::place_model_camera(in, geometry::concatenated(world), *in.model_camera, in.frame);
    return edit::view_camera(in, W, H);
  }();
  const std::vector<int> ids = render::render_object_ids(objects, scene_camera);
  const auto picks =
      edit::pick_objects(ids, W, H, mask, static_cast<int>(nodes.size()), f.min_share);

  nlohmann::json listed = nlohmann::json::array();
  for (size_t i = 0; i < nodes.size(); ++i) {
    listed.push_back({{"node", nodes[i].node},
                      {"name", nodes[i].name},
                      {"visible_pixels", picks[i].visible_pixels},
                      {"masked_pixels", picks[i].masked_pixels},
                      {"share", picks[i].share},
                      {"mask_part", picks[i].mask_part},
                      {"picked", picks[i].picked},
                      {"picked_by", picks[i].by_most_pixels ? "most_masked_pixels"
                                    : picks[i].picked       ? "share"
                                                            : "none"}});
  }
  const bool any = std::any_of(picks.begin(), picks.end(), [](const auto& p) { return p.picked; });
  VECSET_CHECK(any, ErrorCode::kInvalidInput, "--mask ", f.mask,
               " covers no object of the scene seen from the view's camera (", nodes.size(),
               " objects; check the camera and the mask)");

  {  // what cannot be replaced (a skin, morph targets) is refused before any edit runs
    geometry::Mesh probe;
    probe.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    probe.faces = {{0, 1, 2}};
    std::map<int, geometry::Mesh> probes;
    for (size_t i = 0; i < nodes.size(); ++i)
      if (picks[i].picked) probes[nodes[i].node] = probe;
    scene.write_glb_with(probes);
  }
  if (!f.diagnostics.empty()) fs::make_dirs(f.diagnostics);
  std::map<int, geometry::Mesh> replacements;
  std::vector<geometry::Mesh> result_world = world;
  std::vector<std::string> warnings;
  SceneEditResult result;
  const int S = hooks.model_camera.image_size;
  int order = 0;
  for (size_t i = 0; i < nodes.size(); ++i) {
    if (!picks[i].picked) continue;
    hooks.check();
    const std::string name = node_label(nodes[i]);
    const std::string what = str("object ", name, " (", order + 1, " of the picked objects)");
    log::info("edit: ", what, ", ", picks[i].masked_pixels, " of its ", picks[i].visible_pixels,
              " visible pixels masked");
    const geometry::Vec3 centre = geometry::bounds(world[i]).center();
    const auto [az, el] = edit::view_angles_of(scene_camera, centre);
    ViewCamera vc;
    vc.azimuth_deg = az;
    vc.elevation_deg = el;
    vc.projection = Projection::kModel;
    edit::EditInputs in = hooks.inputs(vc);
    edit::place_model_camera(in, world[i], *in.model_camera, in.frame);
    const render::Camera object_camera = edit::view_camera(in, S, S);
    // Its source view: the scene's own where it shows the object (or nothing), else rendered.
    Image source = edit::render_shaded(world[i], object_camera);
    if (!scene_source.empty())
      source = edit::carry_view(scene_camera, ids, scene_source, Image(), static_cast<int>(i),
                                object_camera, centre, source)
                   .edited_view;
    const edit::CarriedView carried = edit::carry_view(
        scene_camera, ids, edited, mask, static_cast<int>(i), object_camera, centre, source);
    // An object the model's view shows too thin or small to meet its carried mask (a ground
    // seen edge-on) is left as it was, with a warning, rather than failing the scene.
    const Image silhouette = render::render(world[i], object_camera, render::RenderOptions{}).mask;
    int64_t overlap = 0;
    for (size_t p = 0; p < silhouette.data.size(); ++p)
      overlap += silhouette.data[p] > 0.5f && carried.mask.data[p] > 0.5f;
    if (overlap == 0) {
      const std::string why = str(what, ": its own view (", S,
                                  " px, the model's camera) shows none of the masked "
                                  "part (the object is too thin or small there); left as it was");
      log::warn("edit: ", why);
      warnings.push_back(why);
      listed[i]["picked"] = false;
      listed[i]["skipped"] = why;
      continue;
    }
    in.edited_view_path = str(f.edited_view, " carried to ", what);
    in.mask_path = str(f.mask, " carried to ", what);
    edit::EditOutput out = [&] {
      try {
        const auto job =
            edit::make_edit_job(in, world[i], source, carried.edited_view, carried.mask);
        return hooks.run(job, f.settings.seed + order);
      } catch (const Error& e) {
        throw Error(e.code(), what + ": " + e.what());
      }
    }();
    if (!f.diagnostics.empty()) {
      const std::string base = fs::join(f.diagnostics, str("object_", nodes[i].node, "_"));
      write_png(base + "source_view.png", source);
      write_png(base + "edited_view.png", carried.edited_view);
      write_png(base + "mask.png", carried.mask);
    }
    replacements[nodes[i].node] = to_node_frame(out.edited, nodes[i].world, name);
    result_world[i] = out.edited;
    nlohmann::json& entry = listed[i];
    entry["azimuth_deg"] = az;
    entry["elevation_deg"] = el;
    entry["carried_mask_pixels"] = carried.mask_pixels;
    entry["edit"] = out.report;
    result.edited_nodes.push_back(name);
    ++order;
  }
  VECSET_CHECK(!replacements.empty(), ErrorCode::kInvalidInput, "--mask ", f.mask,
               ": no picked object of the scene shows the masked part in its own view (",
               warnings.empty() ? std::string() : warnings.front(), ")");
  hooks.check();  // the last chance to stop before anything is written
  scene.write_with(f.output, replacements);
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json report = {
      {"command", "edit-scene"},
      {"scene", f.scene},
      {"source_view", f.source_view.empty() ? "(each object's rendered)" : f.source_view},
      {"edited_view", f.edited_view},
      {"mask", f.mask},
      {"output", f.output},
      {"view", {{"width", W}, {"height", H}}},
      {"min_share", f.min_share},
      {"seed", f.settings.seed},
      {"objects", listed},
      {"edited", result.edited_nodes},
      {"warnings", warnings},
      {"seconds", result.seconds}};
  if (!f.diagnostics.empty()) {
    write_png(fs::join(f.diagnostics, "scene_ids.png"), id_picture(ids, W, H));
    const Image after = edit::render_shaded(geometry::concatenated(result_world), scene_camera);
    const Image before = scene_source.empty()
                             ? edit::render_shaded(geometry::concatenated(world), scene_camera)
                             : scene_source;
    write_png(fs::join(f.diagnostics, "scene_before_after.png"), hstack({before, edited, after}));
  }
  if (!f.report.empty()) fs::write_json_atomic(f.report, report);
  log::info("edit: wrote ", f.output, " (", result.edited_nodes.size(), " of ", nodes.size(),
            " objects edited) in ", result.seconds, " s");
  result.report_json = report.dump(2);
  return result;
}

}  // namespace vecset::api
