#include "model/checkpoint.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/safetensors.h"
#include "io/state_dict.h"

namespace vecset::model {

const char* const kTransformer = "transformer";
const char* const kVae = "vae";
const char* const kImageEncoderDinov2 = "image_encoder_dinov2";
const char* const kFeatureExtractor = "feature_extractor_dinov2";
const char* const kScheduler = "scheduler";

const std::vector<std::string>& component_names() {
  static const std::vector<std::string> names{kTransformer, kVae, kImageEncoderDinov2,
                                              kFeatureExtractor, kScheduler};
  return names;
}

std::string component_config_file(const std::string& component) {
  if (component == kScheduler) return "scheduler_config.json";
  if (component == kFeatureExtractor) return "preprocessor_config.json";
  return "config.json";
}

bool component_has_weights(const std::string& component) {
  return component == kTransformer || component == kVae || component == kImageEncoderDinov2;
}

const std::vector<std::string>& weights_file_names() {
  static const std::vector<std::string> names{"diffusion_pytorch_model.safetensors",
                                              "model.safetensors", "weights.safetensors"};
  return names;
}

ModelFolder::ModelFolder(std::string root) : root_(std::move(root)) {
  fs::require_dir(root_, "model folder");
}

bool ModelFolder::has(const std::string& component) const {
  return fs::is_dir(fs::join(root_, component));
}

std::string ModelFolder::dir(const std::string& component) const {
  const std::string d = fs::join(root_, component);
  VECSET_CHECK(fs::is_dir(d), ErrorCode::kNotFound, "model folder ", root_, " has no ", component,
               "/ component (expected folder ", d, ")");
  return d;
}

std::string ModelFolder::config_path(const std::string& component) const {
  return fs::join(dir(component), component_config_file(component));
}

nlohmann::json ModelFolder::config(const std::string& component) const {
  const std::string p = config_path(component);
  return fs::read_json(p, component + " config");
}

std::string ModelFolder::weights_path(const std::string& component) const {
  const std::string d = dir(component);
  std::string tried;
  for (const auto& name : weights_file_names()) {
    const std::string p = fs::join(d, name);
    if (fs::exists(p) && !fs::is_dir(p)) return p;
    tried += (tried.empty() ? "" : ", ") + name;
  }
  const std::string index = fs::join(d, "diffusion_pytorch_model.safetensors.index.json");
  VECSET_CHECK(!fs::exists(index), ErrorCode::kUnsupported, index,
               ": sharded checkpoints are not supported; merge the shards into one file");
  fail(ErrorCode::kNotFound, "no weights file in ", d, " (tried ", tried, ")");
}

std::vector<std::string> ModelFolder::missing_files(const std::string& component) const {
  std::vector<std::string> missing;
  const std::string d = fs::join(root_, component);
  if (!fs::is_dir(d)) return {component + "/"};
  if (!fs::exists(fs::join(d, component_config_file(component))))
    missing.push_back(component + "/" + component_config_file(component));
  if (component_has_weights(component)) {
    bool any = false;
    for (const auto& name : weights_file_names()) any = any || fs::exists(fs::join(d, name));
    if (!any) missing.push_back(component + "/" + weights_file_names().front());
  }
  return missing;
}

TripoSGDiTConfig ModelFolder::transformer_config() const {
  return TripoSGDiTConfig::from_json(config(kTransformer), config_path(kTransformer));
}

TripoSGVAEConfig ModelFolder::vae_config() const {
  return TripoSGVAEConfig::from_json(config(kVae), config_path(kVae));
}

nlohmann::json weights_summary(const std::string& path) {
  io::SafeTensors st(path);
  int64_t params = 0;
  std::map<std::string, int64_t> dtypes;
  for (const auto& t : st.tensors()) {
    params += t.numel();
    dtypes[io::dtype_name(t.dtype)] += 1;
  }
  nlohmann::json j;
  j["file"] = path;
  j["num_tensors"] = st.tensors().size();
  j["num_params"] = params;
  j["dtypes"] = dtypes;
  return j;
}

nlohmann::json ModelFolder::manifest() const {
  nlohmann::json out;
  out["root"] = root_;
  nlohmann::json comps = nlohmann::json::object();
  std::vector<std::string> all_missing;
  for (const auto& name : component_names()) {
    nlohmann::json c;
    c["present"] = has(name);
    auto missing = missing_files(name);
    all_missing.insert(all_missing.end(), missing.begin(), missing.end());
    c["missing"] = missing;
    if (has(name)) {
      const std::string cp = fs::join(fs::join(root_, name), component_config_file(name));
      if (fs::exists(cp)) {
        c["config_file"] = cp;
        try {
          c["config"] = fs::read_json(cp, name + " config");
        } catch (const Error& e) {
          c["config_error"] = e.what();
        }
      }
      if (component_has_weights(name)) {
        try {
          auto w = weights_summary(weights_path(name));
          c["weights_file"] = w["file"];
          c["num_tensors"] = w["num_tensors"];
          c["num_params"] = w["num_params"];
          c["dtypes"] = w["dtypes"];
        } catch (const Error& e) {
          c["weights_error"] = e.what();
        }
      }
    }
    comps[name] = c;
  }
  out["components"] = comps;
  out["missing"] = all_missing;
  return out;
}

void load_weights(torch::nn::Module& module, const std::string& path) {
  io::SafeTensors st(path);
  io::load_state_dict_strict(module, st);
}

namespace {
// Before a model is built from its config: the config's largest matrices alone need at least
// `min_params` values of 2 bytes (fp16/bf16, the smallest dtype a checkpoint holds); a weights file
// smaller than that cannot be loaded strictly, so nothing is allocated for it.
void check_weights_can_hold(const std::string& weights, double min_params,
                            const std::string& config_path) {
  std::error_code ec;
  const auto size = std::filesystem::file_size(weights, ec);
  if (ec) return;  // the loader names an unreadable file itself
  VECSET_CHECK(double(size) >= 2 * min_params, ErrorCode::kShape, config_path,
               ": the config needs at least ", static_cast<int64_t>(min_params), " parameters (",
               static_cast<int64_t>(2 * min_params), " bytes), but ", weights, " has ", size,
               " bytes");
}
}  // namespace

TripoSGDiT load_transformer(const ModelFolder& folder, const torch::TensorOptions& options) {
  auto config = folder.transformer_config();
  const std::string w = folder.weights_path(kTransformer);
  // Every block has a width x width query projection.
  check_weights_can_hold(w, double(config.num_layers) * config.width * config.width,
                         folder.config_path(kTransformer));
  TripoSGDiT model(config, options);
  load_weights(*model, w);
  model->eval();
  log::debug("loaded transformer from ", w, ": ", io::count_parameters(*model), " parameters");
  return model;
}

TripoSGVAE load_vae(const ModelFolder& folder, const torch::TensorOptions& options) {
  auto config = folder.vae_config();
  const std::string w = folder.weights_path(kVae);
  // Every self-attention block has a width x width query projection.
  check_weights_can_hold(w,
                         double(std::max<int64_t>(config.num_layers_encoder - 1, 0)) *
                                 config.width_encoder * config.width_encoder +
                             double(std::max<int64_t>(config.num_layers_decoder - 1, 0)) *
                                 config.width_decoder * config.width_decoder,
                         folder.config_path(kVae));
  TripoSGVAE model(config, options);
  load_weights(*model, w);
  model->eval();
  log::debug("loaded vae from ", w, ": ", io::count_parameters(*model), " parameters");
  return model;
}

Dinov2Model load_image_encoder(const ModelFolder& folder, const torch::TensorOptions& options) {
  auto config = Dinov2Config::from_json(folder.config(kImageEncoderDinov2),
                                        folder.config_path(kImageEncoderDinov2));
  const std::string w = folder.weights_path(kImageEncoderDinov2);
  check_weights_can_hold(w,
                         double(config.num_hidden_layers) * config.hidden_size * config.hidden_size,
                         folder.config_path(kImageEncoderDinov2));
  Dinov2Model model(config, options);
  load_weights(*model, w);
  model->eval();
  log::debug("loaded image encoder from ", w, ": ", io::count_parameters(*model), " parameters");
  return model;
}

}  // namespace vecset::model
