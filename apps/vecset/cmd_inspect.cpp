// vecset inspect --model DIR [--load] [--json FILE]: what a TripoSG model folder holds
// (components, configs, dtypes, parameter counts, missing files); --load builds every module and
// loads it strictly.
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <string>

#include "cli.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"

namespace {

struct InspectArgs {
  std::string model;
  std::string json;
  std::string dtype = "f32";
  std::string device = "cpu";
  bool load = false;
};

torch::TensorOptions load_options(const InspectArgs& a) {
  using vecset::ErrorCode;
  torch::ScalarType dt = torch::kFloat32;
  if (a.dtype == "f16")
    dt = torch::kFloat16;
  else if (a.dtype == "bf16")
    dt = torch::kBFloat16;
  else
    VECSET_CHECK(a.dtype == "f32", ErrorCode::kUsage, "--dtype must be f32, f16 or bf16, got ",
                 a.dtype);
  VECSET_CHECK(a.device == "cpu" || a.device == "cuda", ErrorCode::kUsage,
               "--device must be cpu or cuda, got ", a.device);
  VECSET_CHECK(a.device == "cpu" || torch::cuda::is_available(), ErrorCode::kUnsupported,
               "--device cuda: CUDA is not available in this build");
  return torch::TensorOptions().dtype(dt).device(a.device == "cuda" ? torch::kCUDA : torch::kCPU);
}

void run(const InspectArgs& a) {
  using namespace vecset;
  model::ModelFolder folder(a.model);
  auto m = folder.manifest();
  auto& comps = m["components"];
  for (auto& [name, c] : comps.items()) {
    if (c.contains("num_params")) c["params"] = c["num_params"];
  }
  if (a.load) {
    torch::NoGradGuard no_grad;
    const auto opts = load_options(a);
    using clock = std::chrono::steady_clock;
    auto since = [](clock::time_point t0) {
      return std::chrono::duration<double>(clock::now() - t0).count();
    };
    auto loaded = [&](const std::string& name, const torch::nn::Module& mod, double seconds) {
      comps[name]["loaded"] = true;
      comps[name]["params"] = io::count_parameters(mod);
      comps[name]["load_seconds"] = seconds;
      log::info("inspect: ", name, " built and loaded strictly (", io::count_parameters(mod),
                " parameters, ", seconds, " s)");
    };
    log::Progress progress("inspect --load", 3, 0.0);
    long done = 0;
    if (folder.has(model::kTransformer)) {
      const auto t0 = clock::now();
      auto dit = model::load_transformer(folder, opts);
      loaded(model::kTransformer, *dit, since(t0));
    }
    progress.step(++done, "transformer");
    if (folder.has(model::kVae)) {
      const auto t0 = clock::now();
      auto vae = model::load_vae(folder, opts);
      loaded(model::kVae, *vae, since(t0));
    }
    progress.step(++done, "vae");
    if (folder.has(model::kImageEncoderDinov2)) {
      const auto t0 = clock::now();
      auto enc = model::load_image_encoder(folder, opts);
      loaded(model::kImageEncoderDinov2, *enc, since(t0));
    }
    progress.step(++done, "image_encoder_dinov2");
  }

  std::printf("model folder %s\n", a.model.c_str());
  for (const auto& name : model::component_names()) {
    const auto& c = comps.at(name);
    if (!c.at("present").get<bool>()) {
      std::printf("  %-26s absent\n", name.c_str());
      continue;
    }
    std::string line = "  " + name;
    line.resize(28, ' ');
    if (c.contains("params")) line += str(c["params"].get<int64_t>(), " params");
    if (c.contains("dtypes")) {
      line += " [";
      bool first = true;
      for (const auto& [dt, n] : c["dtypes"].items()) {
        line += str(first ? "" : ", ", dt, " x", n.get<int64_t>());
        first = false;
      }
      line += "]";
    }
    if (c.value("loaded", false)) line += " loaded";
    std::printf("%s\n", line.c_str());
    if (c.contains("weights_file"))
      std::printf("      weights %s\n", c["weights_file"].get<std::string>().c_str());
    if (c.contains("config")) {
      std::string cfg;
      for (const auto& [k, v] : c["config"].items())
        if (k.empty() || k[0] != '_') cfg += str(cfg.empty() ? "" : ", ", k, "=", v.dump());
      std::printf("      config  %s\n", cfg.c_str());
    }
    for (const char* err : {"config_error", "weights_error"})
      if (c.contains(err)) std::printf("      error   %s\n", c[err].get<std::string>().c_str());
  }
  const auto missing = m["missing"].get<std::vector<std::string>>();
  if (!missing.empty()) {
    std::printf("missing:");
    for (const auto& f : missing) std::printf(" %s", f.c_str());
    std::printf("\n");
  }
  if (!a.json.empty()) {
    fs::check_not_input(a.json, {a.model});
    fs::write_json_atomic(a.json, m);
  }
}

vecset::cli::Registrar reg("inspect", [](CLI::App& root) {
  auto* cmd = root.add_subcommand("inspect", "describe a TripoSG model folder");
  auto args = std::make_shared<InspectArgs>();
  cmd->add_option("--model", args->model, "model folder (transformer/, vae/, ...)")->required();
  cmd->add_flag("--load", args->load, "build every module and load its weights strictly");
  cmd->add_option("--json", args->json, "write the description as JSON");
  cmd->add_option("--dtype", args->dtype, "dtype for --load: f32, f16 or bf16");
  cmd->add_option("--device", args->device, "device for --load: cpu or cuda");
  cmd->callback([args] { run(*args); });
});

}  // namespace
