#include "train/random_model.h"

#include <cmath>

#include <torch/torch.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/state_dict.h"
#include "sampling/runtime_bench.h"
#include "train/export.h"

namespace vecset::train {

namespace {

nlohmann::json options_json(const RandomModelOptions& o) {
  return {{"quick", o.quick},
          {"seed", o.seed},
          {"sphere_radius", o.sphere_radius},
          {"sphere_band", o.sphere_band},
          {"weights", o.weights}};
}

// The decoder's field becomes s (1/sqrt(1 + r^2) - 1/sqrt(1 + r0^2)) (see the header).
void make_sphere_field(model::TripoSGVAEImpl& vae, double r0, double band) {
  torch::NoGradGuard ng;
  auto& dec = *vae.decoder;
  auto& cross = dec.blocks.back();
  cross->attn2->to_out0->weight.zero_();
  cross->attn2->to_out0->bias.zero_();
  cross->ff->out->weight.zero_();
  cross->ff->out->bias.zero_();
  auto& pq = dec.proj_query;  // [Wd, F]; the embedding starts with x, y, z
  pq->weight.zero_();
  pq->bias.zero_();
  for (int axis = 0; axis < 3; ++axis) {
    pq->weight[2 * axis][axis] = 1.0;
    pq->weight[2 * axis + 1][axis] = -1.0;
  }
  pq->bias[6] = 1.0;
  pq->bias[7] = -1.0;
  // h has mean 0 and mean square 2 (1 + r^2) / Wd, so LayerNorm's channel 6 is
  // sqrt(Wd / 2) / sqrt(1 + r^2) (weight 1, bias 0).
  dec.norm_out->weight.fill_(1.0);
  dec.norm_out->bias.zero_();
  const double wd = static_cast<double>(pq->weight.size(0));
  const double s = sphere_field_scale(r0, band);
  dec.proj_out->weight.zero_();
  dec.proj_out->weight[0][6] = -s / std::sqrt(wd / 2.0);
  dec.proj_out->bias.fill_(s / std::sqrt(1.0 + r0 * r0));  // query() negates proj_out
}

}  // namespace

double sphere_field_scale(double r0, double band) {
  VECSET_CHECK(r0 > 0 && band > 0, ErrorCode::kUsage, "random model: sphere radius ", r0,
               " and band ", band, " must be positive");
  // |d/dr (1 + r^2)^(-1/2)| at r0, so that |field| = 0.95 about `band` from the surface.
  const double slope = r0 / std::pow(1.0 + r0 * r0, 1.5);
  return 0.95 / (band * slope);
}

namespace {

int64_t count(torch::nn::Module& m) {
  int64_t n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

}  // namespace

nlohmann::json write_random_model(const std::string& dir, const RandomModelOptions& o) {
  const std::string stamp = fs::join(dir, "random_model.json");
  if (fs::exists(stamp)) {
    const auto j = fs::read_json(stamp, "random model stamp");
    if (j.value("options", nlohmann::json()) == options_json(o)) {
      log::info("random model: ", dir, " already holds these weights");
      return j;
    }
  }
  torch::NoGradGuard ng;
  const auto dtype = parse_export_dtype(o.weights);
  nlohmann::json j;
  j["options"] = options_json(o);

  model::TripoSGVAEConfig vc;
  model::TripoSGDiTConfig dc;
  model::Dinov2Config ic;
  int64_t tokens = 0;  // the released folder states none (TripoSG's 2048)
  if (o.quick) {
    vc = sampling::quick_vae_config();
    dc.num_attention_heads = 4;
    dc.width = 256;
    dc.num_layers = 5;
    dc.cross_attention_dim = 128;
    ic.hidden_size = 128;
    ic.num_hidden_layers = 4;
    ic.num_attention_heads = 4;
    tokens = 512;
  }
  {
    log::info("random model: VAE");
    torch::manual_seed(o.seed);
    model::TripoSGVAE vae(vc);
    make_sphere_field(*vae, o.sphere_radius, o.sphere_band);
    j["vae_parameters"] = count(*vae);
    write_vae(dir, *vae, dtype, tokens);
  }
  {
    log::info("random model: transformer");
    torch::manual_seed(o.seed + 1);
    model::TripoSGDiT dit(dc);
    j["transformer_parameters"] = count(*dit);
    write_transformer(dir, *dit, dtype);
  }
  {
    log::info("random model: image encoder");
    torch::manual_seed(o.seed + 2);
    model::Dinov2Model enc(ic);
    j["image_encoder_parameters"] = count(*enc);
    write_image_encoder(dir, *enc, dtype);
  }
  write_feature_extractor(dir, model::BitImageProcessorConfig{});
  write_scheduler(dir, sampling::SchedulerConfig{});
  write_model_index(dir);
  fs::write_json_atomic(stamp, j);
  return j;
}

}  // namespace vecset::train
