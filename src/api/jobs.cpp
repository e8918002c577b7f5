// The public API's functions that need no model: files, settings, rendering, baking and the
// description of a model folder.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "api/convert.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/threads.h"
#include "edit/mesh_edit.h"
#include "edit/vecset_edit.h"
#include "io/mesh_io.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "render/renderer.h"
#include "texture/bake.h"
#include "texture/measure.h"

namespace vecset {

std::string version_string() {
  return str("vecset ", VECSET_VERSION_STRING, " (LibTorch ", TORCH_VERSION, ", CUDA ",
             torch::cuda::is_available() ? "available" : "not available", ", ",
             torch::get_num_threads(), " threads, allocator: ", allocator_policy(), ")");
}

void set_log_sink(LogSink sink) {
  if (!sink) {
    log::set_sink({});
    return;
  }
  log::set_sink([sink = std::move(sink)](log::Level l, const std::string& m) {
    sink(static_cast<LogLevel>(l), m);
  });
}
void set_log_level(LogLevel level) {
  log::set_level(static_cast<log::Level>(level));
}
void write_log(LogLevel level, const std::string& message) {
  const auto l = static_cast<log::Level>(level);
  if (log::level() <= l) log::write(l, message);
}

namespace {
int g_threads = 0;
}
void set_threads(int n) {
  VECSET_CHECK(n >= 0, ErrorCode::kUsage, "threads must be >= 0 (0: every core), got ", n);
  g_threads = n;
  set_cpu_threads(n);
}
int threads() {
  return g_threads;
}
void release_freed_memory() {
  vecset::trim_freed_memory();
}
bool keep_freed_memory_for_reuse() {
  return vecset::keep_freed_memory_for_reuse(std::size_t(1) << 30);
}
void restart_with_tuned_allocator(char** argv) {
  vecset::restart_with_allocator_tunables(argv);
}
std::string allocator_policy() {
  return vecset::allocator_policy_in_force();
}

MeshBuffer load_mesh(const std::string& path, const std::string& what) {
  return api::to_buffer(io::read_mesh(path, what));
}
MeshBuffer load_mesh(const std::string& path, const std::string& what,
                     const MeshReadOptions& options) {
  io::MeshReadOptions o;
  o.external_references = options.external_references;
  o.ignored = options.ignored_references;
  return api::to_buffer(io::read_mesh(path, what, o));
}
ImageBuffer load_image(const std::string& path, const std::string& what) {
  return api::to_buffer(vecset::read_image(path, what));
}
void save_mesh(const std::string& path, const MeshBuffer& mesh) {
  io::write_mesh(path, api::to_mesh(mesh, "mesh"));
}
void save_mesh_parts(const std::string& path, const std::vector<MeshBuffer>& parts) {
  VECSET_CHECK(!parts.empty(), ErrorCode::kUsage, "save_mesh_parts: no parts");
  VECSET_CHECK(fs::extension_lower(path) == ".glb" || parts.size() == 1, ErrorCode::kUsage, path,
               ": a mesh of ", parts.size(), " parts needs a .glb file");
  if (parts.size() == 1) return save_mesh(path, parts[0]);
  std::vector<geometry::Mesh> meshes;
  for (size_t i = 0; i < parts.size(); ++i)
    meshes.push_back(api::to_mesh(parts[i], str("parts[", i, "]")));
  std::vector<const geometry::Mesh*> ptrs;
  for (const auto& m : meshes) ptrs.push_back(&m);
  io::write_glb_parts(path, ptrs);
}
void save_scene(const std::string& path, const std::vector<SceneObject>& objects) try {
  VECSET_CHECK(!objects.empty(), ErrorCode::kUsage, "save_scene: no objects");
  VECSET_CHECK(fs::extension_lower(path) == ".glb", ErrorCode::kUsage, path,
               ": a scene is written as a .glb file");
  std::vector<geometry::Mesh> meshes;
  for (size_t i = 0; i < objects.size(); ++i)
    meshes.push_back(api::to_mesh(objects[i].mesh, str("objects[", i, "].mesh")));
  std::vector<io::GlbNode> nodes(objects.size());
  for (size_t i = 0; i < objects.size(); ++i) {
    nodes[i].name = objects[i].name;
    nodes[i].parts = {&meshes[i]};
    for (int k = 0; k < 16; ++k) {
      VECSET_CHECK(std::isfinite(objects[i].matrix[k]), ErrorCode::kInvalidInput, "objects[", i,
                   "].matrix has a non-finite value");
      nodes[i].matrix(k % 4, k / 4) = objects[i].matrix[k];
    }
  }
  io::write_glb_scene(path, nodes);
}
VECSET_API_CATCH
void save_png(const std::string& path, const ImageBuffer& image) {
  vecset::write_png(path, api::to_image(image, "image"));
}
std::vector<uint8_t> encode_png(const ImageBuffer& image) try {
  return vecset::encode_png(api::to_image(image, "image"));
}
VECSET_API_CATCH
void save_text(const std::string& path, const std::string& text) {
  fs::write_text_atomic(path, text);
}
void check_not_input(const std::string& output, const std::vector<std::string>& inputs) {
  fs::check_not_input(output, inputs);
}

std::vector<EditParameter> edit_parameters(int transformer_blocks) try {
  VECSET_CHECK(transformer_blocks >= 0, ErrorCode::kUsage, "transformer_blocks must be >= 0, got ",
               transformer_blocks);
  const int blocks = transformer_blocks > 0 ? transformer_blocks : 21;
  std::vector<EditParameter> out;
  for (const auto& s : edit::param_specs()) {
    EditParameter e;
    e.name = s.name;
    e.help = s.help;
    e.is_switch = s.flag;
    e.is_integer = s.integer;
    std::tie(e.min, e.max) = edit::param_range(s.name);
    for (auto preset : {edit::Preset::kOfficial, edit::Preset::kPaper})
      e.defaults[edit::preset_name(preset)] =
          edit::get_param(edit::EditParams::preset_params(preset, blocks), s.name);
    out.push_back(std::move(e));
  }
  return out;
}
VECSET_API_CATCH

RenderSettings::RenderSettings() {
  camera.elevation_deg = render::kBenchElevationDeg;
  size = render::kBenchSize;
}

namespace {
// The camera of a render of `mesh` at size x size: a benchmark view, or the settings' camera (the
// model's placed about the mesh, or an explicit one).
render::Camera settings_camera(const geometry::Mesh& mesh, const RenderSettings& s, int size) {
  if (s.benchmark_view >= 0) {
    VECSET_CHECK(s.benchmark_view < 16, ErrorCode::kUsage, "--view ", s.benchmark_view,
                 " must be in 0..15");
    return render::benchmark_views(size)[s.benchmark_view];
  }
  return api::to_camera(s.camera, mesh, api::to_model_camera(s.model), api::to_internal(s.frame),
                        size, size);
}

render::RenderResult render_mesh(const geometry::Mesh& mesh, const RenderSettings& s) {
  VECSET_CHECK(s.size > 0 && s.size <= 16384, ErrorCode::kUsage, "--size ", s.size,
               " must be in 1..16384");
  const render::Camera cam = settings_camera(mesh, s, s.size);
  render::RenderOptions opt;
  opt.supersample = s.supersample;
  opt.shading = !s.unlit;
  opt.smooth_normals = s.smooth;
  opt.threads = threads();
  return render::render(mesh, cam, opt);
}

render::Pass to_internal(RenderPass p) {
  switch (p) {
    case RenderPass::kNormal:
      return render::Pass::kNormal;
    case RenderPass::kDepth:
      return render::Pass::kDepth;
    case RenderPass::kMask:
      return render::Pass::kMask;
    case RenderPass::kFace:
      return render::Pass::kFaceId;
    case RenderPass::kColor:
    case RenderPass::kView:
      break;
  }
  return render::Pass::kColor;
}
}  // namespace

ImageBuffer render_view(const MeshBuffer& mesh, const RenderSettings& s) try {
  if (s.pass == RenderPass::kView) {
    VECSET_CHECK(s.size > 0 && s.size <= 16384, ErrorCode::kUsage, "--size ", s.size,
                 " must be in 1..16384");
    VECSET_CHECK(s.benchmark_view < 0, ErrorCode::kUsage,
                 "the view pass takes the edit's camera, not a benchmark view");
    const geometry::Mesh m = api::to_mesh(mesh, "mesh");
    return api::to_buffer(edit::render_shaded(m, settings_camera(m, s, s.size)));
  }
  return api::to_buffer(render_mesh(api::to_mesh(mesh, "mesh"), s).pass_image(to_internal(s.pass)));
}
VECSET_API_CATCH

std::string PlacedCamera::to_json() const {
  return nlohmann::json{{"eye", {eye[0], eye[1], eye[2]}},
                        {"target", {target[0], target[1], target[2]}},
                        {"up", {up[0], up[1], up[2]}},
                        {"projection", orthographic ? "orthographic" : "perspective"},
                        {"fov_deg", fov_deg},
                        {"ortho_half", ortho_half}}
      .dump();
}

PlacedCamera place_camera(const MeshBuffer& mesh, const RenderSettings& s) try {
  const render::Camera cam = settings_camera(api::to_mesh(mesh, "mesh"), s, 16);
  PlacedCamera p;
  const auto up = cam.true_up();
  for (int k = 0; k < 3; ++k) {
    p.eye[k] = cam.eye[k];
    p.target[k] = cam.target[k];
    p.up[k] = up[k];
  }
  p.orthographic = cam.orthographic;
  p.fov_deg = cam.fov_deg;
  p.ortho_half = cam.ortho_half;
  return p;
}
VECSET_API_CATCH

void render_view_file(const std::string& mesh_path, const std::string& output,
                      const RenderSettings& s) try {
  const bool view = s.pass == RenderPass::kView;
  fs::require_file(mesh_path, "--mesh");
  fs::check_not_input(output, {mesh_path});
  const geometry::Mesh mesh = io::read_mesh(mesh_path, "--mesh");
  log::Progress progress("render", 1, 0.0);
  if (view) {
    const ImageBuffer img = render_view(api::to_buffer(mesh), s);
    save_png(output, img);
  } else {
    vecset::write_png(output, render_mesh(mesh, s).pass_image(to_internal(s.pass)));
  }
  progress.step(1, str(output, " (", to_string(s.pass), ", ", s.size, " px)"));
}
VECSET_API_CATCH

namespace {
texture::BakeOptions bake_options(const BakeSettings& s) {
  texture::BakeOptions opt;
  opt.detection = s.detect == ChangeDetection::kRender ? texture::ChangeDetection::kRenderSpace
                                                       : texture::ChangeDetection::kSurfaceDistance;
  opt.tau = s.tau;
  opt.tau_model = s.tau_model;
  opt.frame_scale = s.frame_scale;
  opt.shrink_rings = s.shrink;
  opt.grow_rings = s.grow;
  for (size_t i = 0; i < s.multiview_images.size(); ++i)
    opt.multiview_results.push_back(
        api::to_image(s.multiview_images[i], str("multiview_images[", i, "]")));
  return opt;
}

struct Baked {
  texture::BakeResult result;
  nlohmann::json report;
};

// The edited view's camera about the source.
render::Camera bake_camera(const geometry::Mesh& source, const Image& view, const BakeSettings& s) {
  return api::to_camera(s.camera, source, api::to_model_camera(s.model), api::to_internal(s.frame),
                        view.width, view.height);
}

Baked bake_meshes(const geometry::Mesh& source, const geometry::Mesh& edited, const Image& view,
                  const BakeSettings& s, nlohmann::json report) {
  const auto opt = bake_options(s);
  const auto& c = s.camera;
  const render::Camera cam = bake_camera(source, view, s);
  Baked b{texture::bake_texture(source, edited, view, cam, opt), std::move(report)};
  b.report["camera"] = {{"azimuth", c.azimuth_deg},
                        {"elevation", c.elevation_deg},
                        {"projection", to_string(c.projection)},
                        {"distance", (cam.eye - cam.target).norm()},
                        {"fov", cam.fov_deg},
                        {"orthographic", cam.orthographic},
                        {"ortho_half", cam.ortho_half}};
  b.report["detection"] = to_string(s.detect);
  b.report["stats"] = b.result.stats.to_json();
  if (s.measure)
    b.report["preservation"] = texture::measure_preservation(b.result.mesh, source).to_json();
  return b;
}

BakeResult to_result(const Baked& b) {
  BakeResult out;
  out.mesh = api::to_buffer(b.result.mesh);
  out.report_json = b.report.dump(2);
  const auto& st = b.result.stats;
  char line[200];
  std::snprintf(line, sizeof(line),
                "changed %.4f projected %.4f multiview %.4f filled %.4f (tau %.6g user, %.6g "
                "model)",
                st.changed_fraction, st.projected_fraction, st.multiview_fraction,
                st.filled_fraction, st.tau_user, st.tau_model);
  out.summary = line;
  return out;
}
}  // namespace

BakeResult bake(const MeshBuffer& source, const MeshBuffer& edited, const ImageBuffer& view,
                const BakeSettings& s) try {
  return to_result(bake_meshes(api::to_mesh(source, "source"), api::to_mesh(edited, "edited"),
                               api::to_image(view, "edited_view"), s, nlohmann::json::object()));
}
VECSET_API_CATCH

void write_multiview_inputs(const MeshBuffer& source, const MeshBuffer& edited,
                            const ImageBuffer& view, const BakeSettings& s,
                            const std::string& folder) try {
  const auto src = api::to_mesh(source, "source");
  const auto img = api::to_image(view, "edited_view");
  texture::write_multiview_inputs(src, api::to_mesh(edited, "edited"), img,
                                  bake_camera(src, img, s), bake_options(s), folder);
}
VECSET_API_CATCH

void write_multiview_inputs(const BakeFiles& f, const std::string& folder) try {
  fs::require_file(f.source, "--source");
  fs::require_file(f.edited, "--edited");
  fs::require_file(f.edited_view, "--edited-view");
  const geometry::Mesh source = io::read_mesh(f.source, "--source");
  const Image view = vecset::read_image(f.edited_view, "--edited-view");
  texture::write_multiview_inputs(source, io::read_mesh(f.edited, "--edited"), view,
                                  bake_camera(source, view, f.settings), bake_options(f.settings),
                                  folder);
}
VECSET_API_CATCH

BakeResult bake(const BakeFiles& f) try {
  fs::require_file(f.source, "--source");
  fs::require_file(f.edited, "--edited");
  fs::require_file(f.edited_view, "--edited-view");
  fs::check_not_input(f.output, {f.source, f.edited, f.edited_view});
  if (!f.report.empty())
    fs::check_not_input(f.report, {f.source, f.edited, f.edited_view, f.output});
  VECSET_CHECK(fs::extension_lower(f.output) == ".glb", ErrorCode::kUsage, "-o ", f.output,
               ": the output must be a .glb");
  bake_options(f.settings);  // settings before the files are read
  const geometry::Mesh source = io::read_mesh(f.source, "--source");
  const geometry::Mesh edited = io::read_mesh(f.edited, "--edited");
  const Image view = vecset::read_image(f.edited_view, "--edited-view");
  nlohmann::json report = {{"source", f.source},
                           {"edited", f.edited},
                           {"edited_view", f.edited_view},
                           {"output", f.output}};
  const Baked b = bake_meshes(source, edited, view, f.settings, report);
  io::write_glb(f.output, b.result.mesh);
  log::info("bake: wrote ", f.output);
  if (!f.report.empty()) fs::write_json_atomic(f.report, b.report);
  return to_result(b);
}
VECSET_API_CATCH

}  // namespace vecset
