// vecset bench edit-time: one whole edit at TripoSG's released sizes (seeded random weights, no
// download) on an Edit3D-Bench sample, through the program's own edit path (Engine::edit, as
// `vecset edit`), with the seconds of every stage, the DiT forwards, the decode queries, the peak
// memory and what this CPU and LibTorch brought to it.
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <vecset/vecset.h>

#include "core/allocator.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "core/threads.h"
#include "lab/lab_cli.h"
#include "sampling/runtime_bench.h"
#include "train/random_model.h"

namespace {

using namespace vecset;
using Clock = std::chrono::steady_clock;

struct EditTimeArgs {
  std::string sample, work = "edit-time", json;
  std::string dtype = "auto", preset = "official", schedule = "preset";
  std::vector<std::string> params;  // NAME=VALUE on top of the preset
  bool quick = false, no_texture = false, decode_everywhere = false;
  float azimuth = 0.f, elevation = 0.f;
  train::RandomModelOptions model;
};

std::map<std::string, double> parse_params(const std::vector<std::string>& list) {
  std::map<std::string, double> out;
  for (const auto& p : list) {
    const auto eq = p.find('=');
    VECSET_CHECK(eq != std::string::npos && eq > 0, ErrorCode::kUsage, "--param '", p,
                 "': expected NAME=VALUE (an option of vecset edit without its dashes)");
    char* end = nullptr;
    const std::string v = p.substr(eq + 1);
    const double x = std::strtod(v.c_str(), &end);
    VECSET_CHECK(!v.empty() && end && *end == '\0', ErrorCode::kUsage, "--param '", p,
                 "': the value is not a number");
    out[p.substr(0, eq)] = x;
  }
  return out;
}

nlohmann::json run(const EditTimeArgs& a) {
  const std::vector<std::pair<std::string, std::string>> files = {{"model.glb", "mesh"},
                                                                  {"2d_render.png", "view"},
                                                                  {"2d_edit.png", "edited view"},
                                                                  {"2d_mask.png", "mask"}};
  for (const auto& [name, what] : files)
    VECSET_CHECK(fs::exists(fs::join(a.sample, name)), ErrorCode::kNotFound, "--sample ", a.sample,
                 ": no ", name, " (the ", what,
                 "; an Edit3D-Bench sample folder holds model.glb, 2d_render.png, 2d_edit.png "
                 "and 2d_mask.png)");
  const auto t_all = Clock::now();
  fs::make_dirs(a.work);
  train::RandomModelOptions mo = a.model;
  mo.quick = a.quick;
  const std::string model_dir = fs::join(a.work, a.quick ? "model-quick" : "model-released");
  log::info("edit-time: random-weight model in ", model_dir);
  const auto t_model = Clock::now();
  const auto model_json = train::write_random_model(model_dir, mo);
  const double model_seconds = std::chrono::duration<double>(Clock::now() - t_model).count();

  sampling::reset_peak_rss();
  EngineOptions eo;
  eo.model_dir = model_dir;
  eo.dtype = parse_dtype(a.dtype, "--dtype");
  Engine engine(eo);

  EditFiles f;
  f.mesh = fs::join(a.sample, "model.glb");
  f.source_view = fs::join(a.sample, "2d_render.png");
  f.edited_view = fs::join(a.sample, "2d_edit.png");
  f.mask = fs::join(a.sample, "2d_mask.png");
  f.output = fs::join(a.work, "edited.glb");
  f.report = fs::join(a.work, "edit_report.json");
  f.camera.azimuth_deg = a.azimuth;
  f.camera.elevation_deg = a.elevation;
  f.settings.preset = parse_preset(a.preset, "--preset");
  f.settings.schedule = parse_schedule(a.schedule, "--schedule");
  f.settings.params = parse_params(a.params);
  f.settings.params["pin-mask-tokens"] = 1;
  f.settings.texture = !a.no_texture;
  f.settings.extract.everywhere = a.decode_everywhere;
  if (a.quick) {  // two levels, so that the decodes' region is refined as in a full run
    f.settings.encode.surface_points = 20480;
    f.settings.extract.resolution = 128;
  }

  // Each stage's first and last event, for the seconds between them and a line per stage.
  std::string stage;
  auto stage_start = Clock::now();
  JobControl control;
  control.on_progress = [&](const Progress& p) {
    if (p.stage != stage) {
      if (!stage.empty())
        log::info("edit-time: ", stage, " done in ",
                  std::chrono::duration<double>(Clock::now() - stage_start).count(), " s");
      stage = p.stage;
      stage_start = Clock::now();
    }
  };
  const auto t_edit = Clock::now();
  const EditResult r = engine.edit(f, control);
  const double edit_seconds = std::chrono::duration<double>(Clock::now() - t_edit).count();
  const auto report = nlohmann::json::parse(r.report_json);

  nlohmann::json j;
  j["sample"] = a.sample;
  j["quick"] = a.quick;
  j["model"] = model_json;
  j["model_write_seconds"] = model_seconds;
  j["dtype"] = to_string(resolve_dtype(eo.dtype, eo.device));
  j["dtype_asked"] = a.dtype;
  j["threads"] = torch::get_num_threads();
  j["blas_pool_threads"] = blas_pool_threads();
  j["cpu_features"] = cpu_features().names();
  j["allocator"] = allocator_policy_in_force();
  j["torch_version"] = TORCH_VERSION;
  j["preset"] = a.preset;
  j["schedule"] = a.schedule;
  j["params"] = f.settings.params;
  j["edit_seconds"] = edit_seconds;  // model load included (the weights load on first use)
  j["stage_seconds"] = report.value("seconds", nlohmann::json::object());
  if (report.contains("texture")) {
    j["texture"] = report["texture"];
    j["stage_seconds"]["texture"] = report["texture"].value("seconds", 0.0);
  }
  const auto& e = report.value("edit", nlohmann::json::object());
  j["dit_forwards"] = e.value("dit_forwards", nlohmann::json());
  j["tokens"] = e.value("tokens", nlohmann::json());
  j["decode"] = report.value("decode", nlohmann::json());
  j["source_tokens"] = r.source_tokens;
  j["editable_tokens"] = r.editable_tokens;
  j["peak_rss_mb"] = sampling::peak_rss_mb();
  j["total_seconds"] = std::chrono::duration<double>(Clock::now() - t_all).count();
  return j;
}

vecset::lab::Registrar registered_bench_edit_time("bench_edit_time", [](CLI::App& root) {
  auto* cmd = vecset::lab::group(root, "bench", "measure performance on this machine")
                  ->add_subcommand("edit-time",
                                   "one whole edit at TripoSG's released sizes (random weights) "
                                   "on an Edit3D-Bench sample: seconds per stage, memory");
  auto a = std::make_shared<EditTimeArgs>();
  cmd->add_option("--sample", a->sample,
                  "Edit3D-Bench sample folder (model.glb, 2d_render.png, 2d_edit.png, 2d_mask.png)")
      ->required();
  cmd->add_option("--work", a->work, "folder for the random-weight model and the outputs")
      ->capture_default_str();
  cmd->add_option("--json", a->json, "write the figures to this JSON file");
  cmd->add_flag("--quick", a->quick, "small model sizes and a coarse extraction (under a minute)");
  cmd->add_flag("--decode-everywhere", a->decode_everywhere,
                "refine the decodes over the whole box (vecset edit --decode-everywhere)");
  cmd->add_option("--dtype", a->dtype, "auto | fp32 | bf16")->capture_default_str();
  cmd->add_option("--preset", a->preset, "official | paper")->capture_default_str();
  cmd->add_option("--schedule", a->schedule, "preset | fast | faster (vecset edit --schedule)")
      ->capture_default_str();
  cmd->add_option("--param", a->params,
                  "NAME=VALUE: an edit parameter on top of the preset (vecset edit's options "
                  "without their dashes, e.g. seeding-steps=20); repeatable");
  cmd->add_flag("--no-texture", a->no_texture, "leave out the texture bake");
  cmd->add_option("--azimuth", a->azimuth, "the views' azimuth (the sample's: 0)");
  cmd->add_option("--elevation", a->elevation, "the views' elevation (the sample's: 0)");
  cmd->add_option("--weights", a->model.weights, "f16 | f32 on disk")->capture_default_str();
  cmd->add_option("--sphere-band", a->model.sphere_band,
                  "half-width of the decoder field's |v| < 0.95 shell about its sphere, model "
                  "units (how much the extraction refines; a real decoder's is unmeasured)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->callback([a] {
    const auto j = run(*a);
    if (!a->json.empty()) fs::write_json_atomic(a->json, j);
    std::printf("%s\n", j.dump(2).c_str());
  });
});

}  // namespace
