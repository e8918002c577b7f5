#include "model/config.h"

#include <algorithm>
#include <vector>

#include "core/error.h"
#include "core/fs.h"
#include "core/json_field.h"
#include "model/config_range.h"

namespace vecset::model {

int64_t config_int(const nlohmann::json& j, const std::string& key, const std::string& what) {
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": expected a JSON object");
  auto it = j.find(key);
  VECSET_CHECK(it != j.end(), ErrorCode::kCorrupt, what, ": missing config field \"", key,
               "\" (integer)");
  VECSET_CHECK(it->is_number_integer(), ErrorCode::kCorrupt, what, ": config field \"", key,
               "\" must be an integer, got ", it->dump());
  return it->get<int64_t>();
}

bool config_bool(const nlohmann::json& j, const std::string& key, const std::string& what,
                 bool fallback) {
  auto it = j.find(key);
  if (it == j.end() || it->is_null()) return fallback;
  VECSET_CHECK(it->is_boolean(), ErrorCode::kCorrupt, what, ": config field \"", key,
               "\" must be a boolean, got ", it->dump());
  return it->get<bool>();
}

TripoSGVAEConfig TripoSGVAEConfig::from_json(const nlohmann::json& j, const std::string& what) {
  TripoSGVAEConfig c;
  c.in_channels = config_int(j, "in_channels", what);
  c.latent_channels = config_int(j, "latent_channels", what);
  c.num_attention_heads = config_int(j, "num_attention_heads", what);
  c.width_encoder = config_int(j, "width_encoder", what);
  c.width_decoder = config_int(j, "width_decoder", what);
  c.num_layers_encoder = config_int(j, "num_layers_encoder", what);
  c.num_layers_decoder = config_int(j, "num_layers_decoder", what);
  c.embed_frequency = config_int(j, "embed_frequency", what);
  check_config_range(c.latent_channels, "latent_channels", 1, kMaxConfigWidth, what);
  check_config_range(c.num_attention_heads, "num_attention_heads", 1, kMaxConfigHeads, what);
  check_config_range(c.width_encoder, "width_encoder", 1, kMaxConfigWidth, what);
  check_config_range(c.width_decoder, "width_decoder", 1, kMaxConfigWidth, what);
  check_config_range(c.num_layers_encoder, "num_layers_encoder", 0, kMaxConfigLayers, what);
  check_config_range(c.num_layers_decoder, "num_layers_decoder", 0, kMaxConfigLayers, what);
  check_config_range(c.embed_frequency, "embed_frequency", 0, 64, what);
  c.embed_include_pi = config_bool(j, "embed_include_pi", what, false);
  if (j.contains("embedding_type") && !j["embedding_type"].is_null()) {
    VECSET_CHECK(j["embedding_type"].is_string(), ErrorCode::kCorrupt, what,
                 ": config field \"embedding_type\" must be a string");
    c.embedding_type = j["embedding_type"].get<std::string>();
  }
  VECSET_CHECK(c.embedding_type == "frequency", ErrorCode::kUnsupported, what,
               ": embedding_type \"", c.embedding_type, "\" is not supported (only \"frequency\")");
  VECSET_CHECK(c.in_channels == 3, ErrorCode::kUnsupported, what, ": in_channels ", c.in_channels,
               " is not supported (xyz points: 3)");
  const int64_t H = c.num_attention_heads;
  VECSET_CHECK(H > 0 && c.width_encoder > 0 && c.width_decoder > 0 && c.width_encoder % H == 0 &&
                   c.width_decoder % H == 0,
               ErrorCode::kCorrupt, what, ": widths ", c.width_encoder, "/", c.width_decoder,
               " must be positive multiples of num_attention_heads ", H);
  VECSET_CHECK(c.latent_channels > 0 && c.num_layers_encoder >= 0 && c.num_layers_decoder >= 0 &&
                   c.embed_frequency >= 0,
               ErrorCode::kCorrupt, what, ": negative or zero sizes");
  return c;
}

nlohmann::json TripoSGVAEConfig::to_json() const {
  return {{"in_channels", in_channels},
          {"latent_channels", latent_channels},
          {"num_attention_heads", num_attention_heads},
          {"width_encoder", width_encoder},
          {"width_decoder", width_decoder},
          {"num_layers_encoder", num_layers_encoder},
          {"num_layers_decoder", num_layers_decoder},
          {"embedding_type", embedding_type},
          {"embed_frequency", embed_frequency},
          {"embed_include_pi", embed_include_pi}};
}

TripoSGDiTConfig TripoSGDiTConfig::from_json(const nlohmann::json& j, const std::string& what) {
  TripoSGDiTConfig c;
  c.num_attention_heads = config_int(j, "num_attention_heads", what);
  c.width = config_int(j, "width", what);
  c.in_channels = config_int(j, "in_channels", what);
  c.num_layers = config_int(j, "num_layers", what);
  c.cross_attention_dim = config_int(j, "cross_attention_dim", what);
  c.use_cross_attention_2 = config_bool(j, "use_cross_attention_2", what, false);
  VECSET_CHECK(!c.use_cross_attention_2, ErrorCode::kUnsupported, what,
               ": use_cross_attention_2 (the scribble variant) is not supported");
  check_config_range(c.num_layers, "num_layers", 1, kMaxConfigLayers, what);
  check_config_range(c.width, "width", 1, kMaxConfigWidth, what);
  check_config_range(c.num_attention_heads, "num_attention_heads", 1, kMaxConfigHeads, what);
  check_config_range(c.in_channels, "in_channels", 1, kMaxConfigWidth, what);
  check_config_range(c.cross_attention_dim, "cross_attention_dim", 1, kMaxConfigWidth, what);
  VECSET_CHECK(c.width > 0 && c.num_attention_heads > 0 && c.width % c.num_attention_heads == 0,
               ErrorCode::kCorrupt, what, ": width ", c.width,
               " must be a positive multiple of num_attention_heads ", c.num_attention_heads);
  VECSET_CHECK(c.in_channels > 0 && c.num_layers > 0 && c.cross_attention_dim > 0,
               ErrorCode::kCorrupt, what,
               ": in_channels, num_layers and cross_attention_dim must be positive");
  return c;
}

nlohmann::json TripoSGDiTConfig::to_json() const {
  return {{"num_attention_heads", num_attention_heads},
          {"width", width},
          {"in_channels", in_channels},
          {"num_layers", num_layers},
          {"cross_attention_dim", cross_attention_dim},
          {"use_cross_attention_2", use_cross_attention_2},
          {"cross_attention_2_dim", nullptr}};
}

Dinov2Config Dinov2Config::large() {
  return Dinov2Config{};
}

Dinov2Config Dinov2Config::from_json(const nlohmann::json& j, const std::string& what) {
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": expected a JSON object");
  Dinov2Config c;
  auto get = [&](const char* key, auto& out) { read_field(j, key, out, what); };
  get("hidden_size", c.hidden_size);
  get("num_hidden_layers", c.num_hidden_layers);
  get("num_attention_heads", c.num_attention_heads);
  get("patch_size", c.patch_size);
  get("image_size", c.image_size);
  get("num_channels", c.num_channels);
  get("mlp_ratio", c.mlp_ratio);
  get("layer_norm_eps", c.layer_norm_eps);
  get("layerscale_value", c.layerscale_value);
  get("qkv_bias", c.qkv_bias);
  get("use_swiglu_ffn", c.use_swiglu_ffn);
  get("hidden_act", c.hidden_act);
  check_config_range(c.num_hidden_layers, "num_hidden_layers", 0, kMaxConfigLayers, what);
  check_config_range(c.hidden_size, "hidden_size", 1, kMaxConfigWidth, what);
  check_config_range(c.num_attention_heads, "num_attention_heads", 1, kMaxConfigHeads, what);
  check_config_range(c.patch_size, "patch_size", 1, 1024, what);
  check_config_range(c.image_size, "image_size", 1, kMaxConfigImageSide, what);
  check_config_range(c.num_channels, "num_channels", 1, 16, what);
  VECSET_CHECK(
      c.hidden_size > 0 && c.num_attention_heads > 0 && c.hidden_size % c.num_attention_heads == 0,
      ErrorCode::kCorrupt, what, ": hidden_size ", c.hidden_size,
      " must be a positive multiple of num_attention_heads ", c.num_attention_heads);
  VECSET_CHECK(c.num_hidden_layers >= 0, ErrorCode::kCorrupt, what,
               ": num_hidden_layers must be >= 0");
  VECSET_CHECK(c.patch_size > 0 && c.image_size >= c.patch_size, ErrorCode::kCorrupt, what,
               ": patch_size ", c.patch_size, " / image_size ", c.image_size, " are invalid");
  VECSET_CHECK(c.mlp_ratio > 0 && c.mlp_ratio <= 64, ErrorCode::kCorrupt, what,
               ": config field \"mlp_ratio\" is ", c.mlp_ratio,
               "; expected more than 0, at most 64");
  VECSET_CHECK(!c.use_swiglu_ffn, ErrorCode::kUnsupported, what,
               ": use_swiglu_ffn=true (DINOv2-giant) is not supported");
  VECSET_CHECK(c.hidden_act == "gelu", ErrorCode::kUnsupported, what, ": hidden_act '",
               c.hidden_act, "' is not supported (only exact 'gelu')");
  return c;
}

Dinov2Config Dinov2Config::load(const std::string& path) {
  return from_json(fs::read_json(path, "dinov2 config"), path);
}

BitImageProcessorConfig BitImageProcessorConfig::from_json(const nlohmann::json& j,
                                                           const std::string& what) {
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": expected a JSON object");
  BitImageProcessorConfig c;
  if (j.contains("image_processor_type") && j["image_processor_type"].is_string()) {
    const std::string type = j["image_processor_type"];
    if (type != "BitImageProcessor" && type != "BitImageProcessorFast") {
      fail(ErrorCode::kUnsupported, what, ": image_processor_type '", type,
           "' is not BitImageProcessor");
    }
  }
  read_field(j, "do_resize", c.do_resize, what);
  if (j.contains("size") && !j["size"].is_null()) {
    const auto& s = j["size"];
    if (s.is_number()) {
      c.shortest_edge = detail::json_number<int>(s, "size", what);
    } else if (s.is_object() && s.contains("shortest_edge")) {
      read_field(s, "shortest_edge", c.shortest_edge, what + " size");
    } else if (s.is_object() && s.contains("height") && s.contains("width")) {
      c.shortest_edge = 0;
      read_field(s, "height", c.resize_h, what + " size");
      read_field(s, "width", c.resize_w, what + " size");
    } else {
      fail(ErrorCode::kCorrupt, what,
           ": field 'size' must be an int, {shortest_edge} or "
           "{height, width}, got ",
           s.dump());
    }
  }
  int resample = static_cast<int>(c.resample);
  read_field(j, "resample", resample, what);
  VECSET_CHECK(resample >= 1 && resample <= 5, ErrorCode::kUnsupported, what, ": resample ",
               resample, " is not a PIL convolution filter (1..5; 3 = bicubic)");
  c.resample = static_cast<Resample>(resample);
  read_field(j, "do_center_crop", c.do_center_crop, what);
  if (j.contains("crop_size") && !j["crop_size"].is_null()) {
    const auto& s = j["crop_size"];
    if (s.is_number()) {
      c.crop_h = c.crop_w = detail::json_number<int>(s, "crop_size", what);
    } else if (s.is_object() && s.contains("height") && s.contains("width")) {
      read_field(s, "height", c.crop_h, what + " crop_size");
      read_field(s, "width", c.crop_w, what + " crop_size");
    } else {
      fail(ErrorCode::kCorrupt, what, ": field 'crop_size' must be an int or {height, width}, got ",
           s.dump());
    }
  }
  read_field(j, "do_rescale", c.do_rescale, what);
  read_field(j, "rescale_factor", c.rescale_factor, what);
  read_field(j, "do_normalize", c.do_normalize, what);
  for (const char* key : {"image_mean", "image_std"}) {
    if (!j.contains(key) || j[key].is_null()) continue;
    std::vector<float> v;
    read_field(j, key, v, what);
    VECSET_CHECK(v.size() == 3, ErrorCode::kCorrupt, what, ": field '", key,
                 "' must have 3 values, got ", v.size());
    auto& dst = std::string(key) == "image_mean" ? c.image_mean : c.image_std;
    std::copy(v.begin(), v.end(), dst.begin());
  }
  read_field(j, "do_convert_rgb", c.do_convert_rgb, what);
  for (float s : c.image_std) {
    VECSET_CHECK(s > 0.f, ErrorCode::kCorrupt, what, ": image_std values must be positive");
  }
  // Sizes of the resized and cropped image: a released config resizes to 224-518 pixels.
  check_config_range(c.shortest_edge, "size.shortest_edge", 0, kMaxConfigImageSide, what);
  check_config_range(c.resize_h, "size.height", 0, kMaxConfigImageSide, what);
  check_config_range(c.resize_w, "size.width", 0, kMaxConfigImageSide, what);
  check_config_range(c.crop_h, "crop_size.height", 0, kMaxConfigImageSide, what);
  check_config_range(c.crop_w, "crop_size.width", 0, kMaxConfigImageSide, what);
  VECSET_CHECK(!c.do_resize || c.shortest_edge > 0 || (c.resize_h > 0 && c.resize_w > 0),
               ErrorCode::kCorrupt, what, ": resize size must be positive");
  VECSET_CHECK(!c.do_center_crop || (c.crop_h > 0 && c.crop_w > 0), ErrorCode::kCorrupt, what,
               ": crop_size must be positive");
  return c;
}

BitImageProcessorConfig BitImageProcessorConfig::load(const std::string& path) {
  return from_json(fs::read_json(path, "preprocessor config"), path);
}

}  // namespace vecset::model
