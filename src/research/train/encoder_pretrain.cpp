#include "train/encoder_pretrain.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/log.h"
#include "train/optim.h"
#include "train/run.h"

namespace vecset::train {

torch::Tensor patch_occupancy(const toy::Shape& shape, int grid, int rays, int depths) {
  VECSET_CHECK(grid > 0 && rays > 0 && depths > 0, ErrorCode::kUsage,
               "patch_occupancy: grid, rays and depths must be > 0");
  const int K = rays * rays * depths;
  auto out = torch::empty({grid * grid, K}, torch::kFloat32);
  float* o = out.data_ptr<float>();
  const double cell = 2.0 / grid;
  for (int r = 0; r < grid; ++r)
    for (int c = 0; c < grid; ++c) {
      float* row = o + int64_t(r * grid + c) * K;
      int k = 0;
      for (int ry = 0; ry < rays; ++ry)
        for (int rx = 0; rx < rays; ++rx) {
          const double x = -1.0 + cell * (c + (rx + 0.5) / rays);  // image x = +X
          const double y = 1.0 - cell * (r + (ry + 0.5) / rays);   // image y down = -Y
          for (int d = 0; d < depths; ++d) {
            const double z = 1.0 - 2.0 * (d + 0.5) / depths;  // from the camera side
            row[k++] = shape.sdf(toy::Vec3(float(x), float(y), float(z))) < 0.f ? 1.f : 0.f;
          }
        }
    }
  return out;
}

nlohmann::json EncoderPretrainResult::to_json() const {
  return {{"train_bce", train_bce},
          {"val_bce", val_bce},
          {"val_accuracy", val_accuracy},
          {"val_empty_accuracy", val_empty_accuracy},
          {"seconds", seconds}};
}

EncoderPretrainResult pretrain_encoder(model::Dinov2ModelImpl& encoder, const torch::Tensor& pixels,
                                       const torch::Tensor& targets,
                                       const EncoderPretrainOptions& o, uint64_t seed) {
  const int64_t S = pixels.size(0);
  VECSET_CHECK(targets.dim() == 3 && targets.size(0) == S, ErrorCode::kShape,
               "pretrain_encoder: targets [S, P, K] for ", S, " images, got ", targets.sizes());
  VECSET_CHECK(o.steps > 0 && o.batch > 0 && o.val_shapes >= 1 && o.val_shapes < S,
               ErrorCode::kUsage,
               "pretrain_encoder: steps and batch must be > 0 and 1 <= ", "val_shapes < ", S,
               ", got ", o.val_shapes);
  const auto t0 = std::chrono::steady_clock::now();
  const int64_t P = targets.size(1), K = targets.size(2), D = encoder.config().hidden_size;
  const int64_t n_train = S - o.val_shapes;
  torch::manual_seed(seed);
  torch::nn::Linear head(torch::nn::LinearOptions(D, K));
  auto params = named_parameters(encoder, "image_encoder.");
  for (auto& p : named_parameters(*head, "head.")) params.push_back(p);
  AdamW opt(params);
  const LrSchedule sched{o.lr, o.warmup, o.steps, 0.05};
  auto bce = [&](const torch::Tensor& pix, const torch::Tensor& tgt) {
    auto tokens = encoder.forward(pix);  // [B, 1 + P, D]
    VECSET_CHECK(tokens.size(1) == 1 + P, ErrorCode::kShape, "pretrain_encoder: the encoder has ",
                 tokens.size(1) - 1, " patch tokens, the targets ", P, " patches");
    auto logits = head->forward(tokens.narrow(1, 1, P));  // [B, P, K]
    return std::make_pair(torch::binary_cross_entropy_with_logits(logits, tgt.to(torch::kFloat32)),
                          logits);
  };
  encoder.train();
  EncoderPretrainResult res;
  double acc = 0;
  int acc_n = 0;
  log::Progress progress("encoder pre-training", o.steps, 10.0);
  for (int64_t step = 0; step < o.steps; ++step) {
    auto gen = step_generator(seed, step, 3);
    auto idx = torch::randint(n_train, {o.batch}, gen, torch::kInt64);
    opt.zero_grad();
    auto loss = bce(pixels.index_select(0, idx), targets.index_select(0, idx)).first;
    loss.backward();
    clip_grad_norm(params, 1.0);
    opt.step(lr_at(step, sched));
    acc += loss.item<double>();
    ++acc_n;
    if ((step + 1) % 50 == 0 || step + 1 == o.steps) {
      char buf[64];
      std::snprintf(buf, sizeof(buf), "bce %.4f", acc / acc_n);
      progress.step(step + 1, buf);
      res.train_bce = acc / acc_n;
      acc = 0;
      acc_n = 0;
    }
  }
  encoder.eval();
  {
    torch::NoGradGuard ng;
    auto vp = pixels.narrow(0, n_train, o.val_shapes);
    auto vt = targets.narrow(0, n_train, o.val_shapes).to(torch::kFloat32);
    auto [l, logits] = bce(vp, vt);
    res.val_bce = l.item<double>();
    res.val_accuracy =
        ((logits > 0).to(torch::kFloat32) == vt).to(torch::kFloat32).mean().item<double>();
    res.val_empty_accuracy = (vt == 0).to(torch::kFloat32).mean().item<double>();
  }
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  log::info("encoder pre-training: val BCE ", res.val_bce, ", occupancy accuracy ",
            res.val_accuracy, " (all-empty predictor ", res.val_empty_accuracy, ")");
  return res;
}

}  // namespace vecset::train
