// describe_model: the components of a model folder, and with `load` each module built and loaded
// strictly (the API behind `vecset inspect`).
#include <torch/torch.h>

#include <chrono>

#include <vecset/vecset.h>

#include "api/convert.h"
#include "core/error.h"
#include "core/log.h"
#include "io/mesh_io.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"

namespace vecset {
namespace {

torch::TensorOptions load_options(const Device& device, Dtype dtype) {
  const torch::Device d = api::to_internal(device);  // kUnsupported without CUDA
  const torch::ScalarType dt = api::to_internal(dtype, device);
  sampling::check_device_dtype(d, dt);
  return torch::TensorOptions().dtype(dt).device(d);
}

}  // namespace

ModelDescription describe_model(const std::string& model_dir, bool load, const Device& device,
                                Dtype dtype) try {
  model::ModelFolder folder(model_dir);
  auto m = folder.manifest();
  auto& comps = m["components"];
  for (auto& [name, c] : comps.items()) {
    if (c.contains("num_params")) c["params"] = c["num_params"];
  }
  if (load) {
    torch::NoGradGuard no_grad;
    const auto opts = load_options(device, dtype);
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

  std::string text = str("model folder ", model_dir, "\n");
  for (const auto& name : model::component_names()) {
    const auto& c = comps.at(name);
    if (!c.at("present").get<bool>()) {
      text +=
          str("  ", name, std::string(name.size() < 26 ? 26 - name.size() : 0, ' '), " absent\n");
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
    text += line + "\n";
    if (c.contains("weights_file"))
      text += "      weights " + c["weights_file"].get<std::string>() + "\n";
    if (c.contains("config")) {
      std::string cfg;
      for (const auto& [k, v] : c["config"].items())
        if (k.empty() || k[0] != '_') cfg += str(cfg.empty() ? "" : ", ", k, "=", v.dump());
      text += "      config  " + cfg + "\n";
    }
    for (const char* err : {"config_error", "weights_error"})
      if (c.contains(err)) text += "      error   " + c[err].get<std::string>() + "\n";
  }
  {
    const auto d = api::model_defaults(model_dir);
    m["camera"] = api::camera_json(d.camera);
    m["domain"] = d.domain;
    text += "camera " + api::camera_json(d.camera).dump() + "\n";
    text += "domain " + d.domain + "\n";
  }
  const auto missing = m["missing"].get<std::vector<std::string>>();
  if (!missing.empty()) {
    text += "missing:";
    for (const auto& f : missing) text += " " + f;
    text += "\n";
  }
  return {m.dump(2), text};
}
VECSET_API_CATCH

ModelCamera model_camera(const std::string& model_dir) try {
  return api::to_public(api::model_defaults(model_dir).camera);
}
VECSET_API_CATCH

std::string model_camera_json(const ModelCamera& camera) {
  return api::camera_json(api::to_model_camera(camera)).dump();
}

ModelDomain model_domain(const std::string& model_dir) try {
  ModelDomain d;
  d.domain = api::model_defaults(model_dir).domain;
  d.notice = api::domain_notice(d.domain);
  return d;
}
VECSET_API_CATCH

std::string ModelDomain::notice_for(const std::string& mesh_path) const {
  return is_toy() && !is_toy_world_mesh(mesh_path) ? notice : std::string();
}

bool is_toy_world_mesh(const std::string& path) {
  return !io::toy_world_mark(path).is_null();
}

}  // namespace vecset
