// Optional pre-training of the image encoder on a per-patch 3-D target, before it is trained
// (or frozen) with the DiT. The target comes from the toy shapes' analytic SDF, never from the
// DiT or the VAE: for every patch of the front condition image (orthographic from +Z, [-1, 1]^2,
// image x = +X, image y down = -Y), the occupancy (sdf < 0) at rays x rays rays through the
// patch, `depths` samples along each ray from z = +1 to z = -1. A linear head on each patch
// token predicts them (BCE); the head is dropped afterwards, the encoder keeps the TripoSG layout.
//
//   patch_occupancy(shape, grid, rays, depths)   [grid^2, rays^2 * depths] float 0 / 1, patches
//                                                row-major like the encoder's tokens
//   pretrain_encoder(encoder, pixels, targets, o, seed)
//                                                o.steps AdamW updates on random batches;
//                                                returns the figures of the last updates and of
//                                                a held-back validation slice
#pragma once

#include <torch/torch.h>

#include <cstdint>

#include <nlohmann/json.hpp>

#include "model/dinov2.h"
#include "toy/world.h"

namespace vecset::train {

struct EncoderPretrainOptions {
  int64_t steps = 0;  // 0: no pre-training
  int64_t batch = 64;
  double lr = 1e-3;
  int64_t warmup = 50;
  int rays = 4;     // per patch side
  int depths = 16;  // samples per ray
  int64_t val_shapes = 64;
};

torch::Tensor patch_occupancy(const toy::Shape& shape, int grid, int rays, int depths);

struct EncoderPretrainResult {
  double train_bce = NAN;
  double val_bce = NAN;
  double val_accuracy = NAN;
  double val_empty_accuracy = NAN;  // the "everything empty" predictor, for scale
  double seconds = 0;
  nlohmann::json to_json() const;
};

// pixels [S, 3, h, w] preprocessed images, targets [S, P, K] (uint8 or float). The last
// o.val_shapes items are held back for the validation figures.
EncoderPretrainResult pretrain_encoder(model::Dinov2ModelImpl& encoder, const torch::Tensor& pixels,
                                       const torch::Tensor& targets,
                                       const EncoderPretrainOptions& o, uint64_t seed);

}  // namespace vecset::train
