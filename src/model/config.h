// The configs of a TripoSG model folder as plain structs: vae/config.json, transformer/config.json,
// image_encoder_dinov2/config.json and feature_extractor_dinov2/preprocessor_config.json. They are
// read and checked here without LibTorch (the modules are built from them; fuzz/config_fuzz.cpp
// reads them under sanitizers). Every reader throws kCorrupt or kUnsupported naming `what` (the
// file) and the field, and checks each size against model/config_range.h before a module is built.
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace vecset::model {

// Reads an integer / boolean config field; throws kCorrupt naming `what` and the field.
int64_t config_int(const nlohmann::json& j, const std::string& key, const std::string& what);
bool config_bool(const nlohmann::json& j, const std::string& key, const std::string& what,
                 bool fallback);

struct TripoSGVAEConfig {
  int64_t in_channels = 3;
  int64_t latent_channels = 64;
  int64_t num_attention_heads = 8;
  int64_t width_encoder = 512;
  int64_t width_decoder = 1024;
  int64_t num_layers_encoder = 8;   // self-attention blocks after the cross block
  int64_t num_layers_decoder = 16;  // self-attention blocks before the cross block
  std::string embedding_type = "frequency";
  int64_t embed_frequency = 8;
  bool embed_include_pi = false;

  // All fields required except embedding_type ("frequency") and embed_include_pi (false).
  static TripoSGVAEConfig from_json(const nlohmann::json& j, const std::string& what);
  nlohmann::json to_json() const;
};

struct TripoSGDiTConfig {
  int64_t num_attention_heads = 16;
  int64_t width = 2048;
  int64_t in_channels = 64;
  int64_t num_layers = 21;
  int64_t cross_attention_dim = 1024;
  bool use_cross_attention_2 = false;  // the scribble variant; not supported

  // Required: num_attention_heads, width, in_channels, num_layers, cross_attention_dim.
  // `what` names the source in errors (e.g. the file path).
  static TripoSGDiTConfig from_json(const nlohmann::json& j, const std::string& what);
  nlohmann::json to_json() const;
};

struct Dinov2Config {
  int64_t hidden_size = 1024;
  int64_t num_hidden_layers = 24;
  int64_t num_attention_heads = 16;
  int64_t patch_size = 14;
  int64_t image_size = 518;
  int64_t num_channels = 3;
  double mlp_ratio = 4.0;
  double layer_norm_eps = 1e-6;
  double layerscale_value = 1.0;
  bool qkv_bias = true;
  bool use_swiglu_ffn = false;  // true is not supported (DINOv2-g)
  std::string hidden_act = "gelu";

  int64_t grid() const { return image_size / patch_size; }  // side of the position table
  int64_t mlp_dim() const { return static_cast<int64_t>(hidden_size * mlp_ratio); }

  // facebook/dinov2-large, the image encoder of TripoSG.
  static Dinov2Config large();
  // Parses image_encoder_dinov2/config.json; absent fields keep the defaults above; unsupported
  // variants (SwiGLU FFN, other activations) throw kUnsupported.
  static Dinov2Config from_json(const nlohmann::json& j, const std::string& what = "dinov2 config");
  static Dinov2Config load(const std::string& path);
};

// PIL's convolution resampling filters, by their PIL number (Image.Resampling). NEAREST (0) is a
// different code path in PIL and is not offered.
enum class Resample : int { kLanczos = 1, kBilinear = 2, kBicubic = 3, kBox = 4, kHamming = 5 };

struct BitImageProcessorConfig {
  bool do_resize = true;
  int shortest_edge = 256;         // size.shortest_edge; 0 when an explicit size is used
  int resize_h = 0, resize_w = 0;  // size.{height,width} when given instead of shortest_edge
  Resample resample = Resample::kBicubic;
  bool do_center_crop = true;
  int crop_h = 224, crop_w = 224;
  bool do_rescale = true;
  double rescale_factor = 1.0 / 255.0;
  bool do_normalize = true;
  std::array<float, 3> image_mean = {0.485f, 0.456f, 0.406f};
  std::array<float, 3> image_std = {0.229f, 0.224f, 0.225f};
  bool do_convert_rgb = true;

  // Parses preprocessor_config.json (size as {"shortest_edge": s}, {"height","width"} or an int;
  // crop_size as {"height","width"} or an int). Throws kCorrupt naming `what` and the field.
  static BitImageProcessorConfig from_json(const nlohmann::json& j,
                                           const std::string& what = "preprocessor config");
  static BitImageProcessorConfig load(const std::string& path);
};

}  // namespace vecset::model
