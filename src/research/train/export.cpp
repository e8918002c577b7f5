#include "train/export.h"

#include "core/error.h"
#include "core/fs.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"

namespace vecset::train {

model::TripoSGVAEConfig tiny_vae_config() {
  model::TripoSGVAEConfig c;
  c.in_channels = 3;
  c.latent_channels = 16;
  c.num_attention_heads = 4;
  c.width_encoder = 128;
  c.width_decoder = 192;
  c.num_layers_encoder = 1;
  c.num_layers_decoder = 4;
  c.embedding_type = "frequency";
  c.embed_frequency = 4;
  c.embed_include_pi = false;
  return c;
}

model::TripoSGDiTConfig tiny_dit_config(int64_t latent_channels, int64_t cross_attention_dim) {
  model::TripoSGDiTConfig c;
  c.num_attention_heads = 4;
  c.width = 192;
  c.in_channels = latent_channels;
  c.num_layers = 7;
  c.cross_attention_dim = cross_attention_dim;
  c.use_cross_attention_2 = false;
  return c;
}

model::Dinov2Config tiny_dinov2_config() {
  model::Dinov2Config c;
  c.hidden_size = 128;
  c.num_hidden_layers = 4;
  c.num_attention_heads = 4;
  c.patch_size = 8;
  c.image_size = 64;
  c.num_channels = 3;
  c.mlp_ratio = 4.0;
  c.layer_norm_eps = 1e-6;
  c.layerscale_value = 1.0;
  c.qkv_bias = true;
  c.use_swiglu_ffn = false;
  c.hidden_act = "gelu";
  return c;
}

model::BitImageProcessorConfig tiny_processor_config(int image_size) {
  model::BitImageProcessorConfig c;
  c.do_resize = true;
  c.shortest_edge = image_size;
  c.resample = model::Resample::kBicubic;
  c.do_center_crop = true;
  c.crop_h = c.crop_w = image_size;
  return c;
}

nlohmann::json vae_config_json(const model::TripoSGVAEConfig& c) {
  auto j = c.to_json();
  j["_class_name"] = "TripoSGVAEModel";
  return j;
}

nlohmann::json dit_config_json(const model::TripoSGDiTConfig& c) {
  auto j = c.to_json();
  j["_class_name"] = "TripoSGDiTModel";
  return j;
}

nlohmann::json dinov2_config_json(const model::Dinov2Config& c) {
  return {{"architectures", {"Dinov2Model"}},
          {"model_type", "dinov2"},
          {"hidden_size", c.hidden_size},
          {"num_hidden_layers", c.num_hidden_layers},
          {"num_attention_heads", c.num_attention_heads},
          {"patch_size", c.patch_size},
          {"image_size", c.image_size},
          {"num_channels", c.num_channels},
          {"mlp_ratio", c.mlp_ratio},
          {"layer_norm_eps", c.layer_norm_eps},
          {"layerscale_value", c.layerscale_value},
          {"qkv_bias", c.qkv_bias},
          {"use_swiglu_ffn", c.use_swiglu_ffn},
          {"hidden_act", c.hidden_act},
          {"hidden_dropout_prob", 0.0},
          {"attention_probs_dropout_prob", 0.0},
          {"drop_path_rate", 0.0},
          {"initializer_range", 0.02},
          {"torch_dtype", "float32"}};
}

nlohmann::json processor_config_json(const model::BitImageProcessorConfig& c) {
  nlohmann::json size;
  if (c.shortest_edge > 0)
    size = {{"shortest_edge", c.shortest_edge}};
  else
    size = {{"height", c.resize_h}, {"width", c.resize_w}};
  return {{"image_processor_type", "BitImageProcessor"},
          {"do_resize", c.do_resize},
          {"size", size},
          {"resample", static_cast<int>(c.resample)},
          {"do_center_crop", c.do_center_crop},
          {"crop_size", {{"height", c.crop_h}, {"width", c.crop_w}}},
          {"do_rescale", c.do_rescale},
          {"rescale_factor", c.rescale_factor},
          {"do_normalize", c.do_normalize},
          {"image_mean", {c.image_mean[0], c.image_mean[1], c.image_mean[2]}},
          {"image_std", {c.image_std[0], c.image_std[1], c.image_std[2]}},
          {"do_convert_rgb", c.do_convert_rgb}};
}

nlohmann::json scheduler_config_json(const sampling::SchedulerConfig& c) {
  return {{"_class_name", "RectifiedFlowScheduler"},
          {"num_train_timesteps", c.num_train_timesteps},
          {"shift", c.shift},
          {"use_dynamic_shifting", c.use_dynamic_shifting}};
}

namespace {
void write_weights(const std::string& path, torch::nn::Module& module, torch::ScalarType dtype) {
  torch::NoGradGuard no_grad;
  auto sd = io::state_dict(module);
  for (auto& [name, t] : sd) t = t.detach().to(torch::kCPU, dtype).contiguous();
  io::save_safetensors(path, sd, {{"format", "pt"}});
}

std::string component_dir(const std::string& root, const std::string& name) {
  const std::string d = fs::join(root, name);
  fs::make_dirs(d);
  return d;
}
}  // namespace

void write_vae(const std::string& root, model::TripoSGVAEImpl& vae, torch::ScalarType dtype,
               int64_t num_tokens) {
  const std::string d = component_dir(root, model::kVae);
  auto j = vae_config_json(vae.config());
  if (num_tokens > 0) j["num_tokens"] = num_tokens;
  fs::write_json_atomic(fs::join(d, "config.json"), j);
  write_weights(fs::join(d, "diffusion_pytorch_model.safetensors"), vae, dtype);
}

void write_transformer(const std::string& root, model::TripoSGDiTImpl& dit,
                       torch::ScalarType dtype) {
  const std::string d = component_dir(root, model::kTransformer);
  fs::write_json_atomic(fs::join(d, "config.json"), dit_config_json(dit.config()));
  write_weights(fs::join(d, "diffusion_pytorch_model.safetensors"), dit, dtype);
}

void write_image_encoder(const std::string& root, model::Dinov2ModelImpl& encoder,
                         torch::ScalarType dtype) {
  const std::string d = component_dir(root, model::kImageEncoderDinov2);
  auto j = dinov2_config_json(encoder.config());
  j["torch_dtype"] = dtype == torch::kFloat16 ? "float16" : "float32";
  fs::write_json_atomic(fs::join(d, "config.json"), j);
  write_weights(fs::join(d, "model.safetensors"), encoder, dtype);
}

void write_feature_extractor(const std::string& root, const model::BitImageProcessorConfig& c) {
  const std::string d = component_dir(root, model::kFeatureExtractor);
  fs::write_json_atomic(fs::join(d, "preprocessor_config.json"), processor_config_json(c));
}

void write_scheduler(const std::string& root, const sampling::SchedulerConfig& c) {
  const std::string d = component_dir(root, model::kScheduler);
  fs::write_json_atomic(fs::join(d, "scheduler_config.json"), scheduler_config_json(c));
}

void write_model_index(const std::string& root) {
  fs::make_dirs(root);
  nlohmann::json j = {{"_class_name", "TripoSGPipeline"},
                      {"vae", {"triposg", "TripoSGVAEModel"}},
                      {"transformer", {"triposg", "TripoSGDiTModel"}},
                      {"image_encoder_dinov2", {"transformers", "Dinov2Model"}},
                      {"feature_extractor_dinov2", {"transformers", "BitImageProcessor"}},
                      {"scheduler", {"triposg", "RectifiedFlowScheduler"}}};
  fs::write_json_atomic(fs::join(root, "model_index.json"), j);
}

torch::ScalarType parse_export_dtype(const std::string& name) {
  if (name == "f32" || name == "float32") return torch::kFloat32;
  if (name == "f16" || name == "float16") return torch::kFloat16;
  fail(ErrorCode::kUsage, "export dtype must be f32 or f16, got '", name, "'");
}

}  // namespace vecset::train
