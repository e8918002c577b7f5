#include "model/vae.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <numeric>
#include <random>

#include "core/error.h"
#include "geometry/fps.h"

namespace vecset::model {

Posterior Posterior::from_moments(const torch::Tensor& moments) {
  VECSET_CHECK(moments.dim() >= 1 && moments.size(-1) % 2 == 0, ErrorCode::kShape,
               "Posterior: moments need an even last dimension, got ", moments.sizes());
  const int64_t C = moments.size(-1) / 2;
  Posterior p;
  p.mean = moments.narrow(-1, 0, C);
  p.logvar = moments.narrow(-1, C, C).clamp(-30.0, 20.0);
  p.std = torch::exp(0.5 * p.logvar);
  return p;
}

torch::Tensor Posterior::sample(uint64_t seed) const {
  auto gen = at::detail::createCPUGenerator(seed);
  auto eps = torch::randn(mean.sizes(), gen, torch::TensorOptions().dtype(torch::kFloat32));
  return sample_with(eps.to(mean.device(), mean.scalar_type()));
}

namespace {
DiTBlockOptions vae_block(int64_t width, int64_t heads, bool cross) {
  DiTBlockOptions b;
  b.dim = width;
  b.heads = heads;
  b.self_attention = !cross;
  b.cross_attention = cross;
  b.cross_attention_dim = width;
  b.norm_cross = cross;
  return b;
}
}  // namespace

TripoSGEncoderImpl::TripoSGEncoderImpl(const TripoSGVAEConfig& c, int64_t in_features,
                                       const torch::TensorOptions& options) {
  const int64_t W = c.width_encoder, H = c.num_attention_heads;
  proj_in = register_module("proj_in", Linear(in_features, W, true, options));
  auto list = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i <= c.num_layers_encoder; ++i) {
    blocks.push_back(DiTBlock(vae_block(W, H, /*cross=*/i == 0), options));
    list->push_back(blocks.back());
  }
  norm_out = register_module("norm_out", LayerNorm(W, 1e-5, options));
}

torch::Tensor TripoSGEncoderImpl::forward(const torch::Tensor& x_q, const torch::Tensor& x_kv,
                                          AttentionObserver* observer, TensorTrace* trace) {
  auto q = proj_in(x_q);    // [B, T, We]
  auto kv = proj_in(x_kv);  // [B, Np, We]
  for (size_t i = 0; i < blocks.size(); ++i) {
    TapPoint tap{observer, AttentionSite::kVaeEncoder, int(i)};
    q = blocks[i]->forward(q, i == 0 ? kv : torch::Tensor(), torch::Tensor(), tap);
    if (trace) (*trace)["block" + std::to_string(i) + ".out"] = q;
  }
  q = norm_out(q);
  if (trace) (*trace)["out"] = q;
  return q;
}

TripoSGDecoderImpl::TripoSGDecoderImpl(const TripoSGVAEConfig& c, int64_t in_features,
                                       const torch::TensorOptions& options) {
  const int64_t W = c.width_decoder, H = c.num_attention_heads;
  auto list = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i <= c.num_layers_decoder; ++i) {
    blocks.push_back(DiTBlock(vae_block(W, H, /*cross=*/i == c.num_layers_decoder), options));
    list->push_back(blocks.back());
  }
  proj_query = register_module("proj_query", Linear(in_features, W, true, options));
  norm_out = register_module("norm_out", LayerNorm(W, 1e-5, options));
  proj_out = register_module("proj_out", Linear(W, 1, true, options));
}

TripoSGVAEImpl::TripoSGVAEImpl(const TripoSGVAEConfig& config, const torch::TensorOptions& options)
    : config_(config),
      embedder_(config.embed_frequency, config.embed_include_pi, config.in_channels) {
  const int64_t F = embedder_.out_dim();
  encoder = register_module("encoder", TripoSGEncoder(config, F + 3, options));  // + normals
  decoder = register_module("decoder", TripoSGDecoder(config, F, options));
  quant = register_module("quant",
                          Linear(config.width_encoder, 2 * config.latent_channels, true, options));
  post_quant = register_module("post_quant",
                               Linear(config.latent_channels, config.width_decoder, true, options));
}

torch::Tensor TripoSGVAEImpl::point_features(const torch::Tensor& surface) const {
  VECSET_CHECK(surface.dim() >= 1 && surface.size(-1) == 6, ErrorCode::kShape,
               "VAE: expected surface points [..., 6] (xyz, normal), got ", surface.sizes());
  // The embedding in float32 (FourierEmbedder), then the modules' dtype.
  return torch::cat({embed(surface.narrow(-1, 0, 3)), surface.narrow(-1, 3, 3).to(torch::kFloat32)},
                    -1)
      .to(quant->weight.scalar_type());
}

torch::Tensor TripoSGVAEImpl::fps_local(const torch::Tensor& surface,
                                        const torch::Tensor& candidates, int64_t num_tokens) {
  VECSET_CHECK(surface.dim() == 3 && surface.size(2) >= 3, ErrorCode::kShape,
               "VAE: expected surface [B, Np, 6], got ", surface.sizes());
  VECSET_CHECK(candidates.dim() == 1 && candidates.size(0) >= num_tokens, ErrorCode::kShape,
               "VAE: need at least ", num_tokens, " FPS candidates, got ", candidates.sizes());
  const int64_t B = surface.size(0), M = candidates.size(0);
  auto cand = candidates.to(torch::kCPU, torch::kInt64);
  auto out = torch::empty({B, num_tokens}, torch::kInt64);
  for (int64_t b = 0; b < B; ++b) {
    auto xyz = surface[b]
                   .to(torch::kCPU)
                   .index_select(0, cand)
                   .narrow(1, 0, 3)
                   .to(torch::kFloat32)
                   .contiguous();  // [M, 3]
    auto idx = geometry::farthest_point_sampling(xyz.data_ptr<float>(), M, num_tokens, 0);
    std::copy(idx.begin(), idx.end(), out[b].data_ptr<int64_t>());
  }
  return out;
}

torch::Tensor TripoSGVAEImpl::select_queries(const torch::Tensor& surface, int64_t num_tokens,
                                             uint64_t seed) const {
  VECSET_CHECK(surface.dim() == 3 && surface.size(2) == 6, ErrorCode::kShape,
               "VAE: expected surface [B, Np, 6], got ", surface.sizes());
  VECSET_CHECK(num_tokens > 0, ErrorCode::kUsage, "VAE: num_tokens must be positive");
  const int64_t Np = surface.size(1), M = 4 * num_tokens;
  VECSET_CHECK(Np > 0, ErrorCode::kInvalidInput, "VAE: empty surface point set");
  std::mt19937_64 rng(seed);
  auto below = [&rng](uint64_t n) {  // uniform in [0, n) without modulo bias
    const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
    uint64_t r;
    do r = rng();
    while (r >= limit);
    return r % n;
  };
  std::vector<int64_t> cand(M);
  if (Np >= M) {  // partial Fisher-Yates: M distinct indices
    std::vector<int64_t> perm(Np);
    std::iota(perm.begin(), perm.end(), 0);
    for (int64_t i = 0; i < M; ++i) std::swap(perm[i], perm[i + below(Np - i)]);
    std::copy(perm.begin(), perm.begin() + M, cand.begin());
  } else {
    for (auto& c : cand) c = static_cast<int64_t>(below(Np));
  }
  auto candidates = torch::tensor(cand, torch::kInt64);
  auto local = fps_local(surface, candidates, num_tokens);  // [B, T]
  return candidates.index_select(0, local.flatten()).view_as(local).to(surface.device());
}

Posterior TripoSGVAEImpl::encode(const torch::Tensor& surface, const torch::Tensor& query_idx,
                                 AttentionObserver* observer, TensorTrace* trace) {
  VECSET_CHECK(surface.dim() == 3 && surface.size(2) == 6, ErrorCode::kShape,
               "VAE: expected surface [B, Np, 6], got ", surface.sizes());
  const int64_t B = surface.size(0);
  VECSET_CHECK(query_idx.dim() == 2 && query_idx.size(0) == B, ErrorCode::kShape,
               "VAE: expected query indices [", B, ", T], got ", query_idx.sizes());
  auto idx = query_idx.to(surface.device(), torch::kInt64);
  const int64_t Np = surface.size(1);
  VECSET_CHECK(
      idx.numel() == 0 || (idx.min().item<int64_t>() >= 0 && idx.max().item<int64_t>() < Np),
      ErrorCode::kInvalidInput, "VAE: query indices outside [0, ", Np, ")");
  auto query_points = torch::gather(surface, 1, idx.unsqueeze(-1).expand({B, idx.size(1), 6}));
  auto x_kv = point_features(surface);      // [B, Np, F + 3]
  auto x_q = point_features(query_points);  // [B, T, F + 3]
  if (trace) {
    (*trace)["kv_embed"] = x_kv;
    (*trace)["q_embed"] = x_q;
    (*trace)["query_points"] = query_points;
  }
  auto h = encoder->forward(x_q, x_kv, observer, trace);  // [B, T, We]
  auto moments = quant(h);                                // [B, T, 2C]
  if (trace) (*trace)["moments"] = moments;
  return Posterior::from_moments(moments);
}

DecoderCache TripoSGVAEImpl::prepare(const torch::Tensor& latent, AttentionObserver* observer,
                                     TensorTrace* trace) {
  VECSET_CHECK(latent.dim() == 3 && latent.size(2) == config_.latent_channels, ErrorCode::kShape,
               "VAE: expected latents [B, T, ", config_.latent_channels, "], got ", latent.sizes());
  auto h = post_quant(latent);  // [B, T, Wd]
  if (trace) (*trace)["post_quant"] = h;
  const int64_t L = config_.num_layers_decoder;
  for (int64_t i = 0; i < L; ++i) {
    h = decoder->blocks[i]->forward(h, torch::Tensor(), torch::Tensor(),
                                    TapPoint{observer, AttentionSite::kVaeDecoder, int(i)});
    if (trace) (*trace)["block" + std::to_string(i) + ".out"] = h;
  }
  if (trace) (*trace)["kv_cache"] = h;
  DecoderCache cache;
  cache.kv_cache = h;
  std::tie(cache.k, cache.v) = decoder->blocks[L]->attn2->project_kv(h);
  return cache;
}

torch::Tensor TripoSGVAEImpl::query(const DecoderCache& cache, const torch::Tensor& points,
                                    int64_t chunk, AttentionObserver* observer,
                                    TensorTrace* trace) {
  VECSET_CHECK(cache.kv_cache.defined(), ErrorCode::kUsage, "VAE: query needs a prepared cache");
  const int64_t B = cache.kv_cache.size(0);
  VECSET_CHECK(points.dim() == 3 && points.size(0) == B && points.size(2) == 3, ErrorCode::kShape,
               "VAE: expected query points [", B, ", Q, 3], got ", points.sizes());
  VECSET_CHECK(chunk > 0, ErrorCode::kUsage, "VAE: chunk size must be positive");
  const int64_t Q = points.size(1), L = config_.num_layers_decoder;
  const TapPoint tap{observer, AttentionSite::kVaeDecoder, int(L)};
  std::vector<torch::Tensor> logits, embeds, crosses;
  for (int64_t s = 0; s < Q || (Q == 0 && s == 0); s += chunk) {
    auto p = points.narrow(1, s, std::min(chunk, Q - s));  // [B, q, 3]
    torch::Tensor e, h;
    logits.push_back(field_of(p, {cache.k, cache.v}, tap, {}, &e, &h));
    if (trace) {
      embeds.push_back(e);
      crosses.push_back(h);
    }
    if (Q == 0) break;
  }
  auto out = logits.size() == 1 ? logits[0] : torch::cat(logits, 1);
  if (trace) {
    (*trace)["query_embed"] = torch::cat(embeds, 1);
    (*trace)["cross_block.out"] = torch::cat(crosses, 1);
    (*trace)["logits"] = out;
  }
  return out;
}

torch::Tensor TripoSGVAEImpl::field_of(const torch::Tensor& points, const KeyValue& kv,
                                       const TapPoint& tap, const KeySelection& select,
                                       torch::Tensor* embedded, torch::Tensor* crossed) {
  auto e = embed(points).to(decoder->proj_query->weight.scalar_type());  // [B, q, F]
  auto h = decoder->blocks[config_.num_layers_decoder]->forward_kv(decoder->proj_query(e), kv, {},
                                                                   tap, select);  // [B, q, Wd]
  if (embedded) *embedded = e;
  if (crossed) *crossed = h;
  return -decoder->proj_out(decoder->norm_out(h));  // [B, q, 1]
}

torch::Tensor TripoSGVAEImpl::query_adaptive(const DecoderCache& cache, const torch::Tensor& points,
                                             const AdaptiveKv& a) {
  VECSET_CHECK(a.keep >= 0 && a.keep <= 1, ErrorCode::kUsage,
               "VAE: the adaptive KV share must be in [0, 1], got ", a.keep);
  VECSET_CHECK(a.group >= 1 && a.probe_stride >= 1 && a.bins >= 1, ErrorCode::kUsage,
               "VAE: adaptive KV group, probe stride and bins must be >= 1");
  VECSET_CHECK(cache.kv_cache.defined(), ErrorCode::kUsage, "VAE: query needs a prepared cache");
  const int64_t B = cache.kv_cache.size(0), T = cache.k.size(2);
  const int64_t keep = std::min<int64_t>(T, static_cast<int64_t>(std::ceil(a.keep * double(T))));
  if (a.keep == 0 || keep >= T) return query(cache, points, a.group);
  VECSET_CHECK(points.dim() == 3 && points.size(0) == B && points.size(2) == 3, ErrorCode::kShape,
               "VAE: expected query points [", B, ", Q, 3], got ", points.sizes());
  const int64_t Q = points.size(1);
  const KeySelection select{keep, a.probe_stride};
  std::vector<torch::Tensor> items;
  for (int64_t b = 0; b < B; ++b) {
    const auto p = points[b].to(torch::kFloat32);  // [Q, 3]
    if (Q == 0) {
      items.push_back(torch::zeros({0, 1}, cache.kv_cache.options()));
      continue;
    }
    // Sub-volume of each point in its bounding box, and the points sorted by it (stable).
    const auto lo = std::get<0>(p.min(0)), hi = std::get<0>(p.max(0));
    const auto cell = (hi - lo).clamp_min(1e-12) / double(a.bins);
    const auto ijk = ((p - lo) / cell).floor().clamp(0, double(a.bins - 1)).to(torch::kLong);
    const auto key = (ijk.select(1, 0) * a.bins + ijk.select(1, 1)) * a.bins + ijk.select(1, 2);
    const auto order = std::get<1>(key.sort(/*stable=*/true, 0, false));
    const auto sorted = points[b].index_select(0, order).unsqueeze(0);  // [1, Q, 3]
    const KeyValue kv{cache.k.narrow(0, b, 1), cache.v.narrow(0, b, 1)};
    std::vector<torch::Tensor> logits;
    for (int64_t s = 0; s < Q; s += a.group) {
      auto g = sorted.narrow(1, s, std::min(a.group, Q - s));    // [1, q, 3]
      logits.push_back(field_of(g, kv, {}, select).squeeze(0));  // [q, 1]
    }
    const auto in_order = logits.size() == 1 ? logits[0] : torch::cat(logits, 0);
    items.push_back(torch::empty_like(in_order).index_copy_(0, order, in_order));
  }
  return torch::stack(items, 0);  // [B, Q, 1]
}

torch::Tensor TripoSGVAEImpl::decode(const torch::Tensor& latent, const torch::Tensor& points,
                                     int64_t chunk, AttentionObserver* observer) {
  return query(prepare(latent, observer), points, chunk, observer);
}

}  // namespace vecset::model
