// vecset edit: VecSet-Edit from the command line (a thin layer over vecset::Engine::edit).
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "cli.h"

namespace {
using namespace vecset;

void run(const cli::ModelJob<EditFiles>& a) {
  Engine engine(a.engine);
  const std::string notice = engine.domain().notice_for(a.files.mesh);
  if (!notice.empty()) write_log(LogLevel::kWarn, "note: " + notice);
  const EditResult r = engine.edit(a.files);
  write_log(LogLevel::kInfo, "edited " + a.files.mesh + " -> " + a.files.output + ": " +
                                 std::to_string(r.editable_tokens) + " of " +
                                 std::to_string(r.source_tokens) + " tokens editable, " +
                                 std::to_string(r.pruned_tokens) + " pruned, " +
                                 std::to_string(r.seconds) + " s");
}

// --scene: the mesh is a glTF scene of several objects; the view is of the whole scene.
void run_scene(const cli::ModelJob<EditFiles>& a, double min_share) {
  const EditFiles& e = a.files;
  if (!e.more_views.empty())
    throw Error(ErrorCode::kUsage, "--view: a scene edit takes one view of the scene");
  SceneEditFiles f;
  f.scene = e.mesh;
  f.source_view = e.source_view;
  f.edited_view = e.edited_view;
  f.mask = e.mask;
  f.output = e.output;
  f.report = e.report;
  f.diagnostics = e.diagnostics;
  f.camera = e.camera;
  f.settings = e.settings;
  f.settings.diagnostics = false;  // the scene's own diagnostics (its views, ids and result)
  f.min_share = min_share;
  Engine engine(a.engine);
  const std::string notice = engine.domain().notice_for(f.scene);
  if (!notice.empty()) write_log(LogLevel::kWarn, "note: " + notice);
  const SceneEditResult r = engine.edit_scene(f);
  std::string names;
  for (const auto& n : r.edited_nodes) names += (names.empty() ? "" : ", ") + n;
  write_log(LogLevel::kInfo, "edited " + std::to_string(r.edited_nodes.size()) + " object(s) of " +
                                 e.mesh + " (" + names + ") -> " + e.output + ", " +
                                 std::to_string(r.seconds) + " s");
}

// --view AZ,EL,EDITED,MASK[,SOURCE]: a later view, with the first view's projection.
EditViewFiles parse_view(const std::string& text, const ViewCamera& first) {
  std::vector<std::string> f;
  size_t start = 0;
  for (size_t comma; (comma = text.find(',', start)) != std::string::npos; start = comma + 1)
    f.push_back(text.substr(start, comma - start));
  f.push_back(text.substr(start));
  if (f.size() != 4 && f.size() != 5)
    throw Error(ErrorCode::kUsage,
                "--view '" + text + "': expected AZIMUTH,ELEVATION,EDITED_VIEW,MASK[,SOURCE_VIEW]");
  auto angle = [&](const std::string& v, const char* what) {
    char* end = nullptr;
    const float x = std::strtof(v.c_str(), &end);
    if (v.empty() || !end || *end != '\0')
      throw Error(ErrorCode::kUsage,
                  "--view '" + text + "': the " + what + " '" + v + "' is not a number");
    return x;
  };
  EditViewFiles v;
  v.camera = first;
  v.camera.azimuth_deg = angle(f[0], "azimuth");
  v.camera.elevation_deg = angle(f[1], "elevation");
  v.edited_view = f[2];
  v.mask = f[3];
  if (f.size() == 5) v.source_view = f[4];
  return v;
}

}  // namespace

namespace vecset::cli {

void add_edit_command(CLI::App& root) {
  auto a = std::make_shared<cli::ModelJob<EditFiles>>();
  auto& f = a->files;
  auto& s = f.settings;
  auto* c = root.add_subcommand(
      "edit", "VecSet-Edit: change the masked part of a mesh from one edited view");
  cli::add_model_options(c, a->engine);
  c->add_option("--mesh", f.mesh, "input mesh (.glb/.gltf/.obj/.ply)")->required();
  c->add_option("--source-view", f.source_view,
                "source view I_S (rendered from the camera when omitted)");
  c->add_option("--edited-view", f.edited_view, "edited view I_E")->required();
  c->add_option("--mask", f.mask, "2-D edit mask (white = edit), the views' aspect ratio")
      ->required();
  auto cam = std::make_shared<cli::CameraFlags>();
  cli::add_camera_options(c, f.camera, *cam);
  auto views = std::make_shared<std::vector<std::string>>();
  c->add_option(
      "--view", *views,
      "AZ,EL,EDITED,MASK[,SOURCE]: one more view, applied after the first (repeatable, in "
      "order; each view's edit starts from the previous result; the first view's "
      "projection)");
  auto scene = std::make_shared<bool>(false);
  auto min_share = std::make_shared<double>(0.05);
  c->add_flag("--scene", *scene,
              "the mesh is a glTF scene of several objects and the views are of the whole scene: "
              "the objects the mask covers are edited, each in its own frame, the rest written "
              "back as they were (docs/scenes.md)");
  c->add_option("--scene-min-share", *min_share,
                "with --scene: the share of an object's visible pixels the mask must cover for "
                "the object to be edited (0.05)");
  c->add_option("-o,--out,--output", f.output, "edited mesh (.glb)")->required();
  c->add_option("--report", f.report,
                "JSON report (token counts, thresholds, timings, parameters)");
  c->add_option("--diagnostics", f.diagnostics,
                "folder for token overlay, V_E/V_P meshes, side-by-side PNG");
  cli::add_choice(c, "--preset", s.preset, parse_preset, "official | paper (docs/edit-presets.md)");
  cli::add_choice(c, "--schedule", s.schedule, parse_schedule,
                  "preset | fast (20 / 20 / 25 seeding / gating / edit steps) | faster (10 / 10 / "
                  "15): shorter schedules for CPUs, their cost in docs/benchmarks.md");
  c->add_option("--seed", s.seed, "seed of every random draw");
  cli::add_edit_param_options(c, s.params);
  c->add_flag("--texture", s.texture,
              "bake colours onto the result: the source's where the geometry is unchanged, the "
              "edited view's where it changed");
  c->add_option("--mask-threshold", s.mask_threshold,
                "share of an image patch the mask must cover for the patch to count (0.5)")
      ->check(CLI::Range(0.0f, 0.99f));
  c->add_flag("--full-frame-mask", s.full_frame_mask,
              "map the mask from the full frame as the reference does");
  cli::add_choice(c, "--frame", s.frame, parse_frame, "auto | bench | normalize | model");
  cli::add_encode_options(c, s.encode);
  cli::add_extract_options(c, s.extract);
  c->add_flag("--decode-everywhere", s.extract.everywhere,
              "keeping the source, refine the decodes over the whole box, not only near the mask")
      ->group("Extraction");
  c->callback([a, cam, views, scene, min_share] {
    cli::finish_camera(a->files.camera, *cam);
    for (const auto& v : *views) a->files.more_views.push_back(parse_view(v, a->files.camera));
    a->files.settings.diagnostics = !a->files.diagnostics.empty();
    if (*scene)
      run_scene(*a, *min_share);
    else
      run(*a);
  });
}

}  // namespace vecset::cli
