// A TripoSG model folder (diffusers layout) and strict loading of its modules.
//
//   <root>/transformer/               config.json + weights   -> TripoSGDiT
//   <root>/vae/                       config.json + weights   -> TripoSGVAE
//   <root>/image_encoder_dinov2/      config.json + weights   (DINOv2; built in model/dinov2.h)
//   <root>/feature_extractor_dinov2/  preprocessor_config.json
//   <root>/scheduler/                 scheduler_config.json
// Weights are the first present of diffusion_pytorch_model.safetensors, model.safetensors,
// weights.safetensors.
//
//   ModelFolder folder(root);          kNotFound when root is not a folder
//   folder.has(name) / dir(name) / config(name) / weights_path(name)   kNotFound naming the path
//   folder.transformer_config() / vae_config()                         kCorrupt for a bad field
//   folder.manifest()                  JSON: per component presence, files, config, tensor count,
//                                      params and dtypes from the safetensors header, missing files
//   load_transformer / load_vae / load_image_encoder (folder, options)
//                                      build on options' device/dtype, then strict load (every
//                                      missing, unexpected or mis-shaped key reported, kCorrupt)
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/dinov2.h"
#include "model/dit.h"
#include "model/vae.h"

namespace vecset::model {

extern const char* const kTransformer;         // "transformer"
extern const char* const kVae;                 // "vae"
extern const char* const kImageEncoderDinov2;  // "image_encoder_dinov2"
extern const char* const kFeatureExtractor;    // "feature_extractor_dinov2"
extern const char* const kScheduler;           // "scheduler"

// Every component the folder reader knows, in manifest order.
const std::vector<std::string>& component_names();
// The config file of a component ("config.json", "scheduler_config.json", ...).
std::string component_config_file(const std::string& component);
// Whether a component carries weights.
bool component_has_weights(const std::string& component);
// Accepted weights file names, in order of preference.
const std::vector<std::string>& weights_file_names();

class ModelFolder {
 public:
  explicit ModelFolder(std::string root);
  const std::string& root() const { return root_; }

  bool has(const std::string& component) const;
  std::string dir(const std::string& component) const;  // kNotFound when absent
  std::string config_path(const std::string& component) const;
  nlohmann::json config(const std::string& component) const;
  std::string weights_path(const std::string& component) const;
  // Files a component needs that are absent (paths relative to root).
  std::vector<std::string> missing_files(const std::string& component) const;

  TripoSGDiTConfig transformer_config() const;
  TripoSGVAEConfig vae_config() const;

  nlohmann::json manifest() const;

 private:
  std::string root_;
};

// Summary of one safetensors file from its header: tensor count, parameter count, dtypes.
nlohmann::json weights_summary(const std::string& path);

TripoSGDiT load_transformer(const ModelFolder& folder, const torch::TensorOptions& options = {});
TripoSGVAE load_vae(const ModelFolder& folder, const torch::TensorOptions& options = {});
// image_encoder_dinov2/: config.json (Dinov2Config::from_json) and its weights.
Dinov2Model load_image_encoder(const ModelFolder& folder, const torch::TensorOptions& options = {});

// Strict load of `module` from one safetensors file (the path is named in every error).
void load_weights(torch::nn::Module& module, const std::string& path);

}  // namespace vecset::model
