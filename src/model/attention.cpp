#include "model/attention.h"

#include <cmath>
#include <vector>

#include "core/error.h"

namespace vecset::model {

const char* attention_kind_name(AttentionKind kind) {
  return kind == AttentionKind::kSelf ? "self" : "cross";
}

const char* attention_site_name(AttentionSite site) {
  switch (site) {
    case AttentionSite::kTransformer:
      return "transformer";
    case AttentionSite::kVaeEncoder:
      return "vae.encoder";
    case AttentionSite::kVaeDecoder:
      return "vae.decoder";
  }
  return "?";
}

torch::Tensor attention_probs(const AttentionTap& tap) {
  auto q = tap.q.to(torch::kFloat32), k = tap.k.to(torch::kFloat32);
  return torch::softmax(torch::matmul(q, k.transpose(-2, -1)) * tap.scale, -1);
}

torch::Tensor attention_probs_mean(const AttentionTap& tap) {
  const int64_t H = tap.q.size(1);
  torch::Tensor acc;
  for (int64_t h = 0; h < H; ++h) {
    auto q = tap.q.select(1, h).to(torch::kFloat32);  // [B, Lq, d]
    auto k = tap.k.select(1, h).to(torch::kFloat32);  // [B, Lk, d]
    auto p = torch::softmax(torch::matmul(q, k.transpose(-2, -1)) * tap.scale, -1);
    acc = h == 0 ? p : acc + p;
  }
  return acc / static_cast<double>(H);
}

torch::Tensor scaled_dot_product(const torch::Tensor& q, const torch::Tensor& k,
                                 const torch::Tensor& v, double scale, int64_t max_scores) {
  VECSET_CHECK(q.dim() == 4 && k.dim() == 4 && v.dim() == 4, ErrorCode::kShape,
               "attention: expected [B, H, L, d] tensors, got q ", q.sizes(), " k ", k.sizes(),
               " v ", v.sizes());
  const int64_t B = q.size(0), H = q.size(1), Lq = q.size(2), d = q.size(3);
  const int64_t Lk = k.size(2), dv = v.size(3);
  const int64_t rows = std::max<int64_t>(1, max_scores / std::max<int64_t>(1, B * H * Lk));
#if TORCH_VERSION_MAJOR >= 2
  // Fused kernel; the default scale of scaled_dot_product_attention is 1/sqrt(d).
  const bool fused = std::abs(scale * std::sqrt(static_cast<double>(d)) - 1.0) < 1e-12;
#else
  const bool fused = false;
#endif
  if (fused) {
#if TORCH_VERSION_MAJOR >= 2
    if (Lq <= rows) return at::scaled_dot_product_attention(q, k, v);
    std::vector<torch::Tensor> parts;
    for (int64_t i = 0; i < Lq; i += rows)
      parts.push_back(
          at::scaled_dot_product_attention(q.narrow(2, i, std::min(rows, Lq - i)), k, v));
    return torch::cat(parts, 2);
#endif
  }
  auto q2 = (q * scale).reshape({B * H, Lq, d});
  auto kt = k.reshape({B * H, Lk, d}).transpose(1, 2);
  auto v2 = v.reshape({B * H, Lk, dv});
  const bool half = q.scalar_type() == torch::kFloat16 || q.scalar_type() == torch::kBFloat16;
  const int64_t chunk = std::min(rows, Lq);
  auto softmax = [&](const torch::Tensor& s) {
    return half ? torch::softmax(s, -1, torch::kFloat32).to(q.scalar_type())
                : torch::softmax(s, -1);
  };
  torch::Tensor out;
  if (torch::GradMode::is_enabled() &&
      (q.requires_grad() || k.requires_grad() || v.requires_grad())) {
    // Training: out= products do not record a graph, so each chunk is its own tensor.
    std::vector<torch::Tensor> parts;
    for (int64_t i = 0; i < Lq; i += chunk)
      parts.push_back(
          torch::bmm(softmax(torch::bmm(q2.narrow(1, i, std::min(chunk, Lq - i)), kt)), v2));
    out = parts.size() == 1 ? parts[0] : torch::cat(parts, 1);
  } else {
    // Inference: one head at a time, `chunk` queries at a time (the same rows as the training
    // path), in score buffers reused across chunks, each chunk's values written straight into
    // the output. Per head, a chunk's scores stay in the cache between the two products and the
    // softmax. The products are the same per head and row, so fp32 results are the training
    // path's bit for bit (the released DiT's attention core on this project's 2-core CPU: fp32
    // 1.87 -> 1.44 s, bf16 2.36 -> 0.23 s; docs/benchmarks.md).
    out = torch::empty({B * H, Lq, dv}, q.options());
    auto scores = torch::empty({1, chunk, Lk}, q.options());
    auto probs = torch::empty({1, chunk, Lk}, q.options());
    for (int64_t h = 0; h < B * H; ++h) {
      const auto qh = q2.narrow(0, h, 1), kh = kt.narrow(0, h, 1), vh = v2.narrow(0, h, 1);
      auto oh = out.narrow(0, h, 1);
      for (int64_t i = 0; i < Lq; i += chunk) {
        const int64_t r = std::min(chunk, Lq - i);
        auto s = scores.narrow(1, 0, r), p = probs.narrow(1, 0, r);  // [1, r, Lk]
        torch::bmm_out(s, qh.narrow(1, i, r), kh);
        if (half)
          p.copy_(torch::softmax(s, -1, torch::kFloat32));  // fp32 softmax, rounded once
        else
          at::_softmax_out(p, s, -1, false);
        auto o = oh.narrow(1, i, r);  // [1, r, dv]
        torch::bmm_out(o, p, vh);
      }
    }
  }
  return out.view({B, H, Lq, dv});
}

AttentionImpl::AttentionImpl(const AttentionOptions& opts, const torch::TensorOptions& options)
    : opts_(opts), cross_(opts.context_dim > 0) {
  const int64_t C = opts.query_dim;
  VECSET_CHECK(C > 0 && opts.heads > 0 && C % opts.heads == 0, ErrorCode::kUsage,
               "Attention: width ", C, " is not a positive multiple of heads ", opts.heads);
  VECSET_CHECK(cross_ || !opts.norm_cross, ErrorCode::kUsage,
               "Attention: norm_cross needs a context (cross-attention)");
  head_dim_ = C / opts.heads;
  scale_ = 1.0 / std::sqrt(static_cast<double>(head_dim_));
  const int64_t Cc = cross_ ? opts.context_dim : C;
  // Registration order as in diffusers Attention: norm_q, norm_k, norm_cross, to_q, to_k, to_v,
  // to_out.
  if (opts.qk_norm) {
    norm_q = register_module("norm_q", RMSNorm(head_dim_, 1e-6, options));
    norm_k = register_module("norm_k", RMSNorm(head_dim_, 1e-6, options));
  }
  if (opts.norm_cross) norm_cross = register_module("norm_cross", LayerNorm(Cc, 1e-5, options));
  to_q = register_module("to_q", Linear(C, C, false, options));
  to_k = register_module("to_k", Linear(Cc, C, false, options));
  to_v = register_module("to_v", Linear(Cc, C, false, options));
  auto to_out = register_module("to_out", make_container());
  to_out0 = Linear(C, C, true, options);
  to_out->register_module("0", to_out0);
}

torch::Tensor AttentionImpl::forward(const torch::Tensor& x, const torch::Tensor& context,
                                     const TapPoint& tap) {
  VECSET_CHECK(x.dim() == 3 && x.size(2) == opts_.query_dim, ErrorCode::kShape,
               "Attention: expected x [B, L, ", opts_.query_dim, "], got ", x.sizes());
  if (cross_) {
    VECSET_CHECK(context.defined(), ErrorCode::kUsage,
                 "Attention: cross-attention needs a context");
    return attend(x, project_kv(context), tap);
  }
  VECSET_CHECK(!context.defined(), ErrorCode::kUsage,
               "Attention: a self-attention module takes no context");
  const int64_t B = x.size(0), L = x.size(1), H = opts_.heads, d = head_dim_;
  // [B, L, 3C] viewed [B, L, H, 3d]: per head q | k | v (interleaved split).
  auto qkv = torch::cat({to_q(x), to_k(x), to_v(x)}, -1).view({B, L, H, 3 * d});
  auto q = qkv.narrow(-1, 0, d);
  auto k = qkv.narrow(-1, d, d);
  auto v = qkv.narrow(-1, 2 * d, d);
  if (norm_q) {
    q = norm_q(q);
    k = norm_k(k);
  }
  return finish(q.transpose(1, 2), k.transpose(1, 2), v.transpose(1, 2), AttentionKind::kSelf, tap,
                B, L);
}

std::pair<torch::Tensor, torch::Tensor> AttentionImpl::project_kv(const torch::Tensor& context) {
  VECSET_CHECK(cross_, ErrorCode::kUsage, "Attention: project_kv on a self-attention module");
  VECSET_CHECK(context.dim() == 3 && context.size(2) == opts_.context_dim, ErrorCode::kShape,
               "Attention: expected context [B, M, ", opts_.context_dim, "], got ",
               context.sizes());
  const int64_t B = context.size(0), M = context.size(1), H = opts_.heads, d = head_dim_;
  auto c = norm_cross ? norm_cross(context) : context;
  // [B, M, 2C] viewed [B, M, H, 2d]: per head k | v.
  auto kv = torch::cat({to_k(c), to_v(c)}, -1).view({B, M, H, 2 * d});
  auto k = kv.narrow(-1, 0, d);
  auto v = kv.narrow(-1, d, d);
  if (norm_k) k = norm_k(k);
  return {k.transpose(1, 2), v.transpose(1, 2)};
}

torch::Tensor AttentionImpl::attend(const torch::Tensor& x,
                                    const std::pair<torch::Tensor, torch::Tensor>& kv,
                                    const TapPoint& tap, const KeySelection& select) {
  VECSET_CHECK(x.dim() == 3 && x.size(2) == opts_.query_dim, ErrorCode::kShape,
               "Attention: expected x [B, L, ", opts_.query_dim, "], got ", x.sizes());
  const int64_t B = x.size(0), L = x.size(1), H = opts_.heads, d = head_dim_;
  VECSET_CHECK(kv.first.size(0) == B, ErrorCode::kShape, "Attention: batch ", B,
               " of the queries differs from batch ", kv.first.size(0), " of the keys");
  auto q = to_q(x).view({B, L, H, d});
  if (norm_q) q = norm_q(q);
  q = q.transpose(1, 2);  // [B, H, L, d]
  const int64_t M = kv.first.size(2);
  if (select.keep <= 0 || select.keep >= M || L == 0)
    return finish(q, kv.first, kv.second, AttentionKind::kCross, tap, B, L);
  VECSET_CHECK(select.probe_stride >= 1, ErrorCode::kUsage,
               "Attention: the key selection's probe stride must be >= 1, got ",
               select.probe_stride);
  // Each head's keys ranked by their mean score over the probe queries (fp32 scores).
  const auto probe = q.slice(2, 0, L, select.probe_stride).to(torch::kFloat32);  // [B, H, P, d]
  const auto score =
      torch::matmul(probe, kv.first.to(torch::kFloat32).transpose(-1, -2)).mean(2);  // [B, H, M]
  const auto best = std::get<1>(score.topk(select.keep, -1));                        // [B, H, k]
  const auto index = best.unsqueeze(-1).expand({B, H, select.keep, d});
  return finish(q, kv.first.gather(2, index), kv.second.gather(2, index), AttentionKind::kCross,
                tap, B, L);
}

torch::Tensor AttentionImpl::finish(const torch::Tensor& q, const torch::Tensor& k,
                                    const torch::Tensor& v, AttentionKind kind, const TapPoint& tap,
                                    int64_t B, int64_t L) {
  if (tap.observer) {
    AttentionTap t;
    t.site = tap.site;
    t.block = tap.block;
    t.kind = kind;
    t.scale = scale_;
    const int64_t ib = tap.observer->cond_batch_index;
    if (ib >= 0) {
      VECSET_CHECK(ib < B, ErrorCode::kUsage, "attention observer wants batch row ", ib,
                   " but the batch has ", B, " rows");
      t.q = q.narrow(0, ib, 1);
      t.k = k.narrow(0, ib, 1);
      t.v = v.narrow(0, ib, 1);
    } else {
      t.q = q;
      t.k = k;
      t.v = v;
    }
    tap.observer->observe(t);
  }
  auto o = scaled_dot_product(q, k, v, scale_);            // [B, H, L, d]
  o = o.transpose(1, 2).reshape({B, L, opts_.query_dim});  // heads in order
  return to_out0(o);
}

}  // namespace vecset::model
