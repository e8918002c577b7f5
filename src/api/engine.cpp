// vecset::Engine: one loaded model folder and the jobs that need it (edit, generate, round trip).
#include <algorithm>
#include <chrono>
#include <cmath>

#include "api/convert.h"
#include "api/scene_job.h"
#include "core/clock.h"
#include "core/error.h"
#include "core/fs.h"
#include "edit/bake_edit.h"
#include "edit/mesh_edit.h"
#include "geometry/metrics.h"
#include "geometry/sample.h"
#include "io/mesh_io.h"
#include "io/safetensors.h"
#include "sampling/pipeline.h"

namespace vecset {
namespace {

// Forwards progress to the caller and stops the job when its cancel flag is set.
struct Control {
  const JobControl& ctl;
  void check() const {
    if (ctl.cancel && ctl.cancel->load())
      fail(ErrorCode::kCancelled, "the job was cancelled; nothing was written");
  }
  void report(const std::string& stage, long step, long steps) const {
    if (ctl.on_progress) ctl.on_progress({stage, static_cast<int>(step), static_cast<int>(steps)});
    check();
  }
};

// "view 2 of 3 (azimuth 90, elevation 0; more_views[1])": how a later view's errors and log
// lines name it (`where`: its field or its files).
std::string view_name(size_t index, size_t count, const ViewCamera& c, const std::string& where) {
  return str("view ", index + 1, " of ", count, " (azimuth ", c.azimuth_deg, ", elevation ",
             c.elevation_deg, "; ", where, ")");
}

// Runs f, naming the view in any error it throws (the code kept).
template <typename F>
auto for_view(const std::string& name, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const Error& e) {
    throw Error(e.code(), name + ": " + e.what());
  }
}

// A later view of a several-view edit, its inputs read and checked.
struct LaterView {
  std::string name;
  edit::EditInputs inputs;
  Image source_view, edited_view, mask;
};

// Each view's report, for the several-view report's "views".
nlohmann::json view_entry(const std::string& name, const edit::EditJob& job,
                          const nlohmann::json& report) {
  nlohmann::json j = report;
  j.erase("views");
  j["view"] = {{"name", name},
               {"azimuth_deg", job.inputs.azimuth_deg},
               {"elevation_deg", job.inputs.elevation_deg},
               {"width", job.edited_view.width},
               {"height", job.edited_view.height},
               {"source_rendered", job.source_rendered}};
  return j;
}

bool is_mesh_output(const std::string& path) {
  const std::string ext = fs::extension_lower(path);
  return ext == ".glb" || ext == ".ply" || ext == ".obj";
}

EditResult to_result(const edit::EditOutput& out) {
  EditResult r;
  r.mesh = api::to_buffer(out.edited);
  const auto* ks = out.kept_source ? &*out.kept_source : nullptr;
  if (ks && !ks->region_empty && !ks->added.empty()) {
    r.parts.push_back(api::to_buffer(ks->kept));
    r.parts.push_back(api::to_buffer(ks->added));
  } else {
    r.parts.push_back(r.mesh);
  }
  const auto& t = out.report["edit"]["tokens"];
  r.source_tokens = t.value("source", int64_t{0});
  r.editable_tokens = t.value("editable", int64_t{0});
  r.pruned_tokens = t.value("pruned", int64_t{0});
  r.seconds = out.report["seconds"].value("total", 0.0);
  r.report_json = out.report.dump(2);
  if (!out.token_overlay.empty()) r.images["tokens"] = api::to_buffer(out.token_overlay);
  if (!out.side_by_side.empty()) r.images["side_by_side"] = api::to_buffer(out.side_by_side);
  if (!out.keep_overlay.empty()) r.images["kept_source"] = api::to_buffer(out.keep_overlay);
  if (!out.editable_only.empty()) r.meshes["editable_only"] = api::to_buffer(out.editable_only);
  if (!out.preserved_only.empty()) r.meshes["preserved_only"] = api::to_buffer(out.preserved_only);
  return r;
}

sampling::EncodeOptions encode_options(const EncodeSettings& e, uint64_t seed,
                                       const api::ModelDefaults& defaults) {
  VECSET_CHECK(e.surface_points >= 0, ErrorCode::kUsage,
               "--surface-points must be positive (0: the model's), got ", e.surface_points);
  VECSET_CHECK(e.tokens >= 0, ErrorCode::kUsage, "--tokens must be positive (0: the model's), got ",
               e.tokens);
  sampling::EncodeOptions eo;
  eo.surface_points = e.surface_points > 0 ? e.surface_points : defaults.surface_points;
  eo.tokens = e.tokens;
  eo.seed = seed;
  eo.latent = e.sample_posterior ? sampling::LatentChoice::kSample : sampling::LatentChoice::kMean;
  return eo;
}

}  // namespace

// The settings that need no model, checked before any input is read or the model opened.
void check_edit_settings(const EditSettings& s) {
  edit::check_params(api::to_internal(s.preset), s.params);
  VECSET_CHECK(s.mask_threshold < 1.f, ErrorCode::kUsage,
               "--mask-threshold must be in [0, 1) (negative: the model's), got ",
               s.mask_threshold);
  encode_options(s.encode, s.seed, {});
  api::extract_resolutions(s.extract, {});
}

struct Engine::Impl {
  EngineOptions options;
  sampling::PipelineOptions pipeline_options;
  std::unique_ptr<sampling::Pipeline> pipeline;  // opened on first use
  api::ModelDefaults model_defaults;

  ModelCamera camera;  // the folder's statements, read at construction (no weights)
  ModelDomain domain;

  explicit Impl(const EngineOptions& o) : options(o) {
    pipeline_options.device = api::to_internal(o.device);
    pipeline_options.dtype = api::to_internal(o.dtype, o.device);
    VECSET_CHECK(o.adaptive_kv >= 0.f && o.adaptive_kv <= 1.f, ErrorCode::kUsage,
                 "adaptive_kv: expected a share of the tokens in [0, 1] (0: full attention), got ",
                 o.adaptive_kv);
    pipeline_options.adaptive_kv.keep = o.adaptive_kv;
    VECSET_CHECK(!o.model_dir.empty(), ErrorCode::kUsage, "the model folder is empty");
    const auto d = api::model_defaults(o.model_dir);
    camera = api::to_public(d.camera);
    domain.domain = d.domain;
    domain.notice = api::domain_notice(d.domain);
  }

  // The job's notices beside the edit's own (edit::camera_warnings): a toy model given a mesh
  // file that is not a toy-world object (`mesh_file`: the request's; empty for a mesh given in
  // memory, which gets the notice), an explicit camera that is not the model's.
  void add_warnings(const edit::EditJob& job, const EditSettings& s, const std::string& mesh_file,
                    nlohmann::json& report) const {
    auto& w = report["warnings"];
    if (!w.is_array()) w = nlohmann::json::array();
    const std::string notice = domain.notice_for(mesh_file);
    if (!notice.empty()) w.push_back(notice);
    const auto& in = job.inputs;
    if (!in.model_camera) {
      edit::EditInputs placed = in;
      edit::place_model_camera(placed, job.mesh, api::to_model_camera(camera),
                               api::to_internal(s.frame));
      const auto a = edit::view_camera(in, 64, 64), b = edit::view_camera(placed, 64, 64);
      const float scale = std::max(1e-6f, (b.eye - b.target).norm());
      const bool same =
          a.orthographic == b.orthographic && (a.eye - b.eye).norm() < 0.02f * scale &&
          (a.target - b.target).norm() < 0.02f * scale &&
          (a.orthographic ? std::fabs(a.ortho_half - b.ortho_half) < 0.02f * b.ortho_half
                          : std::fabs(a.fov_deg - b.fov_deg) < 0.5f);
      if (!same) {
        const auto text =
            str("the views' camera (", a.orthographic ? "orthographic" : "perspective",
                ", distance ", in.distance, ") is not the model's own (",
                api::camera_json(api::to_model_camera(camera)).dump(),
                "): views rendered another way than the model's training views "
                "give weaker edits; leave the camera to the model where you can");
        log::warn("edit: ", text);
        w.push_back(text);
      }
    }
  }

  // The edit's inputs for a camera: the model's own camera placed with the job's frame rule.
  edit::EditInputs inputs(const ViewCamera& c, const EditSettings& s) const {
    return api::to_inputs(c, api::to_model_camera(camera), api::to_internal(s.frame));
  }

  sampling::Pipeline& pipe() {
    if (!pipeline) {
      fs::require_dir(options.model_dir, "model folder");
      auto p = std::make_unique<sampling::Pipeline>(options.model_dir, pipeline_options);
      model_defaults = api::model_defaults(options.model_dir);
      pipeline = std::move(p);
    }
    return *pipeline;
  }
  const api::ModelDefaults& defaults() {
    pipe();
    return model_defaults;
  }

  // While alive, routes the pipeline's own stage events (load, encode, sample, decode) through
  // `c` (its cancel check included).
  struct Attached {
    sampling::Pipeline& pipe;
    Attached(sampling::Pipeline& p, const Control& c) : pipe(p) {
      pipe.set_progress(
          [&c](const sampling::ProgressEvent& e) { c.report(e.stage, e.step, e.total); });
    }
    ~Attached() { pipe.set_progress({}); }
  };

  // The transformer's block count from its config (no weights are loaded for it).
  int blocks() { return static_cast<int>(pipe().folder().transformer_config().num_layers); }

  // Image to 3D from a checked image, under the job's progress and cancel (defined below).
  sampling::GenerateResult run_generate(const Image& image, const GenerateSettings& s,
                                        const Control& c);

  edit::EditOptions edit_options(const EditSettings& s) {
    check_edit_settings(s);
    const auto preset = api::to_internal(s.preset);
    const auto& d = defaults();
    edit::EditOptions opt;
    opt.params = edit::preset_params(pipe(), preset);
    opt.params.edit_seed = s.seed;
    auto params = schedule_params(s.schedule);  // the explicit parameters win
    for (const auto& [name, value] : s.params) params[name] = value;
    edit::set_params(opt.params, params);
    opt.frame = api::to_internal(s.frame);
    opt.encode = encode_options(s.encode, s.seed, d);
    opt.extract.resolutions = api::extract_resolutions(s.extract, d);
    opt.extract.reference_scale = s.extract.reference_scale;
    opt.decode_everywhere = s.extract.everywhere;
    opt.mask_mapping =
        s.full_frame_mask ? model::MaskMapping::kFullFrame : model::MaskMapping::kCropAligned;
    opt.mask_patch_threshold = s.mask_threshold >= 0.f ? s.mask_threshold : d.mask_threshold;
    opt.diagnostics = s.diagnostics;
    return opt;
  }

  edit::EditOutput run_edit(const edit::EditJob& job, const EditSettings& s, const Control& c,
                            const std::string& mesh_file) {
    const auto opt = edit_options(s);
    c.check();
    const Attached attached(pipe(), c);
    auto out = edit::run_edit(
        pipe(), job, opt,
        [&c](const std::string& stage, int step, int steps) { c.report(stage, step, steps); });
    add_warnings(job, s, mesh_file, out.report);
    if (s.texture) {
      c.report("texture", 0, 1);
      out.report["texture"] = edit::bake_edit_result(job, &out).to_json();
      c.report("texture", 1, 1);
    }
    return out;
  }

  // The later views of a several-view edit, checked against the mesh as given (each is checked
  // again, against the mesh of its turn, when it runs).
  LaterView later_view(const edit::EditJob& first, const std::string& name, const ViewCamera& c,
                       const EditSettings& s, Image source, Image edited, Image mask) const {
    LaterView v;
    v.name = name;
    v.inputs = inputs(c, s);
    v.source_view = std::move(source);
    v.edited_view = std::move(edited);
    v.mask = std::move(mask);
    for_view(v.name, [&] {
      return edit::make_edit_job(v.inputs, first.mesh, v.source_view, v.edited_view, v.mask);
    });
    return v;
  }

  // EditRequest::more_views: each view's edit starts from the previous one's result.
  edit::EditOutput run_views(const edit::EditJob& first, const std::vector<LaterView>& later,
                             const EditSettings& s, const Control& c) {
    const size_t count = later.size() + 1;
    if (count > 1) log::info("edit: view 1 of ", count);
    auto out = run_edit(first, s, c, first.inputs.mesh_path);
    if (later.empty()) return out;
    nlohmann::json views = nlohmann::json::array();
    views.push_back(view_entry(str("view 1 of ", count), first, out.report));
    for (size_t i = 0; i < later.size(); ++i) {
      const LaterView& v = later[i];
      log::info("edit: ", v.name);
      EditSettings si = s;
      si.seed = s.seed + i + 1;
      out = for_view(v.name, [&] {
        const auto job = edit::make_edit_job(v.inputs, out.edited, v.source_view, v.edited_view,
                                             v.mask, &first.mesh);
        auto o = run_edit(job, si, c, first.inputs.mesh_path);
        views.push_back(view_entry(v.name, job, o.report));
        return o;
      });
    }
    out.report["views"] = views;
    return out;
  }
};

Engine::Engine(const EngineOptions& options) try : impl_(std::make_unique<Impl>(options)) {}
VECSET_API_CATCH
Engine::~Engine() = default;
Engine::Engine(Engine&&) noexcept = default;
Engine& Engine::operator=(Engine&&) noexcept = default;

int Engine::transformer_blocks() const {
  return impl_->blocks();
}

const ModelCamera& Engine::camera() const {
  return impl_->camera;
}

const ModelDomain& Engine::domain() const {
  return impl_->domain;
}

void Engine::load() try { impl_->pipe().load_all(); }
VECSET_API_CATCH

std::string Engine::describe_json() const {
  nlohmann::json j;
  j["model"] = impl_->options.model_dir;
  j["device"] = impl_->pipe().options().device.str();
  j["dtype"] = sampling::dtype_label(impl_->pipe().options().dtype);
  j["transformer_blocks"] = impl_->blocks();  // configs only: nothing here loads weights
  j["tokens"] = impl_->pipe().default_tokens();
  j["camera"] = api::camera_json(api::to_model_camera(impl_->camera));
  j["domain"] = impl_->domain.domain;
  return j.dump(2);
}

EditResult Engine::edit(const EditRequest& r, const JobControl& control) try {
  const Control c{control};
  c.check();
  check_edit_settings(r.settings);  // parameters before the inputs
  const auto job = edit::make_edit_job(
      impl_->inputs(r.camera, r.settings), api::to_mesh(r.mesh, "mesh"),
      api::to_image(r.source_view, "source_view"), api::to_image(r.edited_view, "edited_view"),
      api::to_image(r.mask, "mask"));
  std::vector<LaterView> later;
  for (size_t i = 0; i < r.more_views.size(); ++i) {
    const EditView& v = r.more_views[i];
    const std::string where = str("more_views[", i, "]"), field = where + ".";
    later.push_back(
        impl_->later_view(job, view_name(i + 1, r.more_views.size() + 1, v.camera, where), v.camera,
                          r.settings, api::to_image(v.source_view, field + "source_view"),
                          api::to_image(v.edited_view, field + "edited_view"),
                          api::to_image(v.mask, field + "mask")));
  }
  return to_result(impl_->run_views(job, later, r.settings, c));
}
VECSET_API_CATCH

EditResult Engine::edit(const EditFiles& f, const JobControl& control) try {
  const Control c{control};
  c.check();
  VECSET_CHECK(!f.output.empty(), ErrorCode::kUsage, "the output path is empty");
  VECSET_CHECK(is_mesh_output(f.output), ErrorCode::kUsage, "output ", f.output,
               ": expected a .glb, .ply or .obj file");
  check_edit_settings(f.settings);  // parameters before any file is read or the model opened
  edit::EditInputs in = impl_->inputs(f.camera, f.settings);
  in.mesh_path = f.mesh;
  in.source_view_path = f.source_view;
  in.edited_view_path = f.edited_view;
  in.mask_path = f.mask;
  // Before the edit runs (and again when writing): no output may be one of the inputs.
  std::vector<std::string> inputs{f.mesh, f.source_view, f.edited_view, f.mask};
  for (const auto& v : f.more_views)
    inputs.insert(inputs.end(), {v.source_view, v.edited_view, v.mask});
  fs::check_not_input(f.output, inputs);
  if (!f.report.empty()) fs::check_not_input(f.report, inputs);
  const auto job = edit::load_edit_job(in);
  std::vector<LaterView> later;
  const size_t count = f.more_views.size() + 1;
  for (size_t i = 0; i < f.more_views.size(); ++i) {
    const EditViewFiles& v = f.more_views[i];
    const std::string name =
        view_name(i + 1, count, v.camera,
                  str("edited view ", v.edited_view, ", mask ", v.mask,
                      v.source_view.empty() ? std::string() : ", source view " + v.source_view));
    auto read = [&](const std::string& path, const char* what) {
      return for_view(name, [&] {
        fs::require_file(path, what);
        return read_image(path, str(what, " ", path));
      });
    };
    Image source = v.source_view.empty() ? Image() : read(v.source_view, "source view");
    Image edited = read(v.edited_view, "edited view");
    Image mask = read(v.mask, "mask");
    later.push_back(impl_->later_view(job, name, v.camera, f.settings, std::move(source),
                                      std::move(edited), std::move(mask)));
  }
  const auto out = impl_->run_views(job, later, f.settings, c);
  c.check();  // the last chance to stop before anything is written
  edit::write_edit_outputs(out, job, f.output, f.report, f.diagnostics);
  return to_result(out);
}
VECSET_API_CATCH

SceneEditResult Engine::edit_scene(const SceneEditFiles& f, const JobControl& control) try {
  const Control c{control};
  c.check();
  check_edit_settings(f.settings);  // parameters before any file is read or the model opened
  api::SceneEditHooks hooks;
  hooks.inputs = [&](const ViewCamera& camera) { return impl_->inputs(camera, f.settings); };
  hooks.run = [&](const edit::EditJob& job, uint64_t seed) {
    EditSettings s = f.settings;
    s.seed = seed;
    return impl_->run_edit(job, s, c, f.scene);
  };
  hooks.check = [&] { c.check(); };
  hooks.model_camera = api::to_model_camera(impl_->camera);
  return api::run_scene_edit(f, hooks);
}
VECSET_API_CATCH

namespace {

sampling::GenerateOptions generate_options(const GenerateSettings& s,
                                           const api::ModelDefaults& model) {
  VECSET_CHECK(s.steps >= 1 && s.steps <= 1000, ErrorCode::kUsage, "steps ", s.steps,
               " must be in 1..1000");
  VECSET_CHECK(s.tokens >= 0, ErrorCode::kUsage, "tokens must be positive (0: the model's)");
  sampling::GenerateOptions go;
  go.steps = s.steps;
  go.guidance = s.guidance;
  go.seed = s.seed;
  go.tokens = s.tokens;
  go.extract.resolutions = api::extract_resolutions(s.extract, model);
  go.extract.reference_scale = s.extract.reference_scale;
  return go;
}

nlohmann::json generate_report(const sampling::Pipeline& pipe, const GenerateSettings& s,
                               const sampling::GenerateResult& r) {
  nlohmann::json j;
  j["command"] = "generate";
  j["device"] = pipe.options().device.str();
  j["dtype"] = sampling::dtype_label(pipe.options().dtype);
  j["steps"] = s.steps;
  j["guidance"] = s.guidance;
  j["seed"] = s.seed;
  j["tokens"] = r.latents.size(1);
  j["condition_tokens"] = r.cond.size(1);
  j["encode_image_seconds"] = r.encode_image_seconds;
  j["sample_seconds"] = r.sample_seconds;
  j["decode"] = r.decoded.to_json();
  return j;
}

GenerateResult to_result(const sampling::GenerateResult& r, const nlohmann::json& report) {
  GenerateResult out;
  out.mesh = api::to_buffer(r.decoded.mesh);
  const auto lat = r.latents.to(torch::kCPU).to(torch::kFloat32).contiguous();
  out.latent_shape.assign(lat.sizes().begin(), lat.sizes().end());
  out.latents.assign(lat.data_ptr<float>(), lat.data_ptr<float>() + lat.numel());
  out.report_json = report.dump(2);
  return out;
}

}  // namespace

sampling::GenerateResult Engine::Impl::run_generate(const Image& image, const GenerateSettings& s,
                                                    const Control& c) {
  const auto go = generate_options(s, defaults());
  const Attached attached(pipe(), c);
  return pipe().generate(image, go);
}

GenerateResult Engine::generate(const GenerateRequest& r, const JobControl& control) try {
  const Control c{control};
  c.check();
  const auto t0 = Clock::now();
  generate_options(r.settings, {});  // the settings, then the image, before the model opens
  const Image image = api::to_image(r.image, "image");
  VECSET_CHECK(!image.empty(), ErrorCode::kInvalidInput, "image is empty");
  const sampling::GenerateResult g = impl_->run_generate(image, r.settings, c);
  VECSET_CHECK(!g.decoded.mesh.empty(), ErrorCode::kInvalidInput,
               "the generated field has no surface inside the decode box (", g.decoded.queries,
               " queries)");
  auto report = generate_report(impl_->pipe(), r.settings, g);
  report["seconds"] = seconds_since(t0);
  return to_result(g, report);
}
VECSET_API_CATCH

GenerateResult Engine::generate(const GenerateFiles& f, const JobControl& control) try {
  const Control c{control};
  c.check();
  const auto t0 = Clock::now();
  fs::require_file(f.image, "--image");
  fs::check_not_input(f.output, {f.image});
  if (!f.latents.empty()) fs::check_not_input(f.latents, {f.image, f.output});
  if (!f.report.empty()) fs::check_not_input(f.report, {f.image, f.output, f.latents});
  VECSET_CHECK(is_mesh_output(f.output), ErrorCode::kUsage, "-o ", f.output,
               ": expected a .glb, .ply or .obj output");
  VECSET_CHECK(f.latents.empty() || fs::extension_lower(f.latents) == ".safetensors",
               ErrorCode::kUsage, "--latents ", f.latents, ": expected a .safetensors file");
  generate_options(f.settings, {});
  const Image image = read_image(f.image, "--image");
  const sampling::GenerateResult g = impl_->run_generate(image, f.settings, c);
  c.check();
  const auto& s = f.settings;
  if (!f.latents.empty()) {
    io::save_safetensors(f.latents, {{"latents", g.latents.to(torch::kCPU)}},
                         {{"seed", std::to_string(s.seed)},
                          {"steps", std::to_string(s.steps)},
                          {"guidance", std::to_string(s.guidance)},
                          {"image", f.image}});
    log::info("generate: latents ", g.latents.sizes(), " -> ", f.latents);
  }
  VECSET_CHECK(!g.decoded.mesh.empty(), ErrorCode::kInvalidInput,
               "the generated field has no surface inside the decode box (", g.decoded.queries,
               " queries); nothing written to ", f.output);
  io::write_mesh(f.output, g.decoded.mesh);
  const double total = seconds_since(t0);
  log::info("generate: wrote ", f.output, " (", g.decoded.mesh.vertices.size(), " vertices, ",
            g.decoded.mesh.faces.size(), " faces) in ", total, " s");
  auto report = generate_report(impl_->pipe(), s, g);
  report["model"] = impl_->options.model_dir;
  report["image"] = f.image;
  report["output"] = f.output;
  report["seconds"] = total;
  if (!f.report.empty()) fs::write_json_atomic(f.report, report);
  return to_result(g, report);
}
VECSET_API_CATCH

namespace {

struct RoundtripRun {
  int64_t surface_points = 0;
  sampling::FrameChoice frame;
  sampling::EncodedMesh enc;
  sampling::DecodeResult dec;
  geometry::Mesh output;  // user frame
};

RoundtripRun roundtrip_mesh(sampling::Pipeline& pipe, const api::ModelDefaults& defaults,
                            const geometry::Mesh& input, const RoundtripSettings& s,
                            const std::string& name) {
  const sampling::EncodeOptions eo = encode_options(s.encode, s.seed, defaults);
  const sampling::FrameMode mode = api::to_internal(s.frame);
  geometry::ExtractOptions extract;
  extract.resolutions = api::extract_resolutions(s.extract, defaults);
  extract.reference_scale = s.extract.reference_scale;
  RoundtripRun r;
  r.frame = sampling::choose_frame(input, mode);
  log::info("roundtrip: ", name, " (", input.vertices.size(), " vertices, ", input.faces.size(),
            " faces), frame ", sampling::frame_mode_name(r.frame.mode), " (scale ",
            r.frame.to_model.scale, ")");
  const geometry::Mesh model_mesh = geometry::transformed(input, r.frame.to_model);
  r.surface_points = eo.surface_points;
  r.enc = pipe.encode_mesh(model_mesh, eo);
  r.dec = pipe.decode_to_mesh(r.enc.latents, extract);
  VECSET_CHECK(!r.dec.mesh.empty(), ErrorCode::kInvalidInput,
               "the decoded field has no surface inside the decode box (", r.dec.queries,
               " queries)");
  r.output = geometry::transformed(r.dec.mesh, r.frame.to_user());
  return r;
}

// With `chamfer`, also the Chamfer distance between input and output (two more surface samplings
// and a nearest-neighbour pass: only when someone reads it).
nlohmann::json roundtrip_report(const sampling::Pipeline& pipe, const geometry::Mesh& input,
                                const RoundtripSettings& s, const RoundtripRun& r, bool chamfer) {
  nlohmann::json j;
  j["command"] = "roundtrip";
  j["device"] = pipe.options().device.str();
  j["dtype"] = sampling::dtype_label(pipe.options().dtype);
  j["seed"] = s.seed;
  j["tokens"] = r.enc.latents.size(1);
  j["latent_channels"] = r.enc.latents.size(2);
  j["surface_points"] = r.surface_points;  // the model's default when the settings left it 0
  j["latent"] = s.encode.sample_posterior ? "posterior_sample" : "posterior_mean";
  j["frame"] = r.frame.to_json();
  j["input_mesh"] = {{"vertices", input.vertices.size()}, {"faces", input.faces.size()}};
  j["encode"] = {{"sample_seconds", r.enc.sample_seconds},
                 {"select_seconds", r.enc.select_seconds},
                 {"encode_seconds", r.enc.encode_seconds}};
  j["decode"] = r.dec.to_json();
  if (!chamfer) return j;
  // Chamfer distance between input and output in the input's frame (20,480 seeded surface
  // samples each, 0.5 * (mean NN a->b + mean NN b->a), not squared).
  const auto sa = geometry::sample_surface(input, 20480, s.seed);
  const auto sb = geometry::sample_surface(r.output, 20480, s.seed + 1);
  j["chamfer_input_frame"] = geometry::chamfer_distance(sa.points, sb.points);
  return j;
}

}  // namespace

RoundtripResult Engine::roundtrip(const RoundtripRequest& req, const JobControl& control) try {
  const Control c{control};
  c.check();
  const auto t0 = Clock::now();
  const geometry::Mesh input = api::to_mesh(req.mesh, "mesh");
  geometry::validate(input, "mesh");
  RoundtripRun r;
  {
    const Impl::Attached attached(impl_->pipe(), c);
    r = roundtrip_mesh(impl_->pipe(), impl_->defaults(), input, req.settings, "mesh");
  }
  auto report = roundtrip_report(impl_->pipe(), input, req.settings, r, true);
  report["seconds"] = seconds_since(t0);
  return {api::to_buffer(r.output), report.dump(2)};
}
VECSET_API_CATCH

RoundtripResult Engine::roundtrip(const RoundtripFiles& f, const JobControl& control) try {
  const Control c{control};
  c.check();
  const auto t0 = Clock::now();
  fs::require_file(f.mesh, "--mesh");
  fs::check_not_input(f.output, {f.mesh});
  if (!f.report.empty()) fs::check_not_input(f.report, {f.mesh, f.output});
  VECSET_CHECK(is_mesh_output(f.output), ErrorCode::kUsage, "-o ", f.output,
               ": expected a .glb, .ply or .obj output");
  const geometry::Mesh input = io::read_mesh(f.mesh, "--mesh");
  RoundtripRun r;
  {
    const Impl::Attached attached(impl_->pipe(), c);
    r = roundtrip_mesh(impl_->pipe(), impl_->defaults(), input, f.settings, f.mesh);
  }
  c.check();
  io::write_mesh(f.output, r.output);
  const double total = seconds_since(t0);
  log::info("roundtrip: wrote ", f.output, " (", r.output.vertices.size(), " vertices, ",
            r.output.faces.size(), " faces) in ", total, " s");
  auto report = roundtrip_report(impl_->pipe(), input, f.settings, r, !f.report.empty());
  report["model"] = impl_->options.model_dir;
  report["input"] = f.mesh;
  report["output"] = f.output;
  report["seconds"] = total;
  if (!f.report.empty()) {
    fs::write_json_atomic(f.report, report);
    log::info("roundtrip: report ", f.report, " (chamfer ",
              report["chamfer_input_frame"].get<double>(), ")");
  }
  return {api::to_buffer(r.output), report.dump(2)};
}
VECSET_API_CATCH

}  // namespace vecset
