// Writing a trained model in the TripoSG model-folder layout (model/checkpoint.h reads it back):
//
//   <root>/vae/config.json + diffusion_pytorch_model.safetensors          TripoSGVAEModel
//   <root>/transformer/config.json + diffusion_pytorch_model.safetensors  TripoSGDiTModel
//   <root>/image_encoder_dinov2/config.json + model.safetensors           Dinov2Model
//   <root>/feature_extractor_dinov2/preprocessor_config.json              BitImageProcessor
//   <root>/scheduler/scheduler_config.json                                RectifiedFlowScheduler
//   <root>/model_index.json                                               the pipeline index
//
// The configs carry the same fields as TripoSG's (plus the usual "_class_name"). Weights are
// written in float32 or float16 (the loader converts to the module's dtype).
#pragma once

#include <torch/torch.h>

#include <string>

#include <nlohmann/json.hpp>

#include "model/dinov2.h"
#include "model/dit.h"
#include "model/image_processor.h"
#include "model/vae.h"
#include "sampling/scheduler.h"

namespace vecset::train {

// The configs of vecset-tiny.
model::TripoSGVAEConfig tiny_vae_config();
model::TripoSGDiTConfig tiny_dit_config(int64_t latent_channels, int64_t cross_attention_dim);
model::Dinov2Config tiny_dinov2_config();
// The processor scaled to the tiny encoder: shortest edge and crop both image_size (the toy
// condition images are square renders at that size), bicubic, ImageNet mean/std.
model::BitImageProcessorConfig tiny_processor_config(int image_size);

nlohmann::json vae_config_json(const model::TripoSGVAEConfig& c);
nlohmann::json dit_config_json(const model::TripoSGDiTConfig& c);
nlohmann::json dinov2_config_json(const model::Dinov2Config& c);
nlohmann::json processor_config_json(const model::BitImageProcessorConfig& c);
nlohmann::json scheduler_config_json(const sampling::SchedulerConfig& c);

// Each writes <root>/<component>/ (config and weights) atomically, file by file. write_vae adds
// "num_tokens" (the latent tokens per shape the VAE was trained with; read by the pipeline) to
// TripoSG's VAE fields when num_tokens > 0.
void write_vae(const std::string& root, model::TripoSGVAEImpl& vae, torch::ScalarType dtype,
               int64_t num_tokens);
void write_transformer(const std::string& root, model::TripoSGDiTImpl& dit,
                       torch::ScalarType dtype);
void write_image_encoder(const std::string& root, model::Dinov2ModelImpl& encoder,
                         torch::ScalarType dtype);
void write_feature_extractor(const std::string& root, const model::BitImageProcessorConfig& c);
void write_scheduler(const std::string& root, const sampling::SchedulerConfig& c);
void write_model_index(const std::string& root);

// "f32" / "f16" -> dtype (kUsage otherwise).
torch::ScalarType parse_export_dtype(const std::string& name);

}  // namespace vecset::train
