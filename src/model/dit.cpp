#include "model/dit.h"

#include <algorithm>

#include "core/error.h"
#include "core/log.h"

namespace vecset::model {

DiTBlockImpl::DiTBlockImpl(const DiTBlockOptions& opts, const torch::TensorOptions& options)
    : opts_(opts) {
  const int64_t W = opts.dim;
  if (opts.self_attention) {
    norm1 = register_module("norm1", FP32LayerNorm(W, 1e-5, options));
    AttentionOptions a;
    a.query_dim = W;
    a.heads = opts.heads;
    a.qk_norm = opts.qk_norm;
    attn1 = register_module("attn1", Attention(a, options));
  }
  if (opts.cross_attention) {
    norm2 = register_module("norm2", FP32LayerNorm(W, 1e-5, options));
    AttentionOptions a;
    a.query_dim = W;
    a.heads = opts.heads;
    a.context_dim = opts.cross_attention_dim > 0 ? opts.cross_attention_dim : W;
    a.qk_norm = opts.qk_norm;
    a.norm_cross = opts.norm_cross;
    attn2 = register_module("attn2", Attention(a, options));
  }
  norm3 = register_module("norm3", FP32LayerNorm(W, 1e-5, options));
  ff = register_module("ff", FeedForward(W, 4, options));
  if (opts.skip) {
    skip_norm = register_module("skip_norm", FP32LayerNorm(W, 1e-5, options));
    skip_linear = register_module("skip_linear", Linear(2 * W, W, true, options));
  }
}

torch::Tensor DiTBlockImpl::forward(torch::Tensor x, const torch::Tensor& context,
                                    const torch::Tensor& skip, const TapPoint& tap) {
  KeyValue kv;
  if (attn2) {
    VECSET_CHECK(context.defined(), ErrorCode::kUsage, "DiTBlock ", tap.block,
                 ": cross-attention needs a context");
    kv = attn2->project_kv(context);
  }
  return forward_kv(std::move(x), kv, skip, tap);
}

torch::Tensor DiTBlockImpl::forward_kv(torch::Tensor x, const KeyValue& kv,
                                       const torch::Tensor& skip, const TapPoint& tap,
                                       const KeySelection& select) {
  if (skip_linear) {
    VECSET_CHECK(skip.defined(), ErrorCode::kUsage, "DiTBlock ", tap.block, ": missing skip input");
    // Skip first, then Linear, then the norm ("skip_norm_last" upstream, as trained).
    x = skip_norm(skip_linear(torch::cat({skip, x}, -1)));
  }
  if (attn1) x = x + attn1->forward(norm1(x), torch::Tensor(), tap);
  if (attn2) {
    VECSET_CHECK(kv.first.defined() && kv.second.defined(), ErrorCode::kUsage, "DiTBlock ",
                 tap.block, ": cross-attention needs keys and values");
    x = x + cross(norm2(x), kv, tap, select);
  }
  return x + ff(norm3(x));
}

// A batch row whose values are all zero attends to nothing but zeros: whatever the softmax
// weights, its attention output is exactly zero and attn2's output exactly to_out.0's bias. That
// row is the unconditional one of a CFG batch (a zero condition, and the DiT's to_k / to_v have no
// bias: triposg-spec 5.5), half of every guided forward's cross-attention; it is left out and gets
// the bias, the other rows are attended alone. Row by row the same computation, but the matrix
// multiplies of fewer rows round differently (about 1e-7 of the values in fp32: the GEMM kernels
// depend on the row count), so fp32, the reference path, attends every row as before, bit for
// bit; bf16 and fp16, whose own rounding is 1e-3, leave the zero rows out. An observer that reads
// a kept row sees it at its place in the kept rows; one that reads a zero row or the whole batch
// gets the whole batch attended.
torch::Tensor DiTBlockImpl::cross(const torch::Tensor& x, const KeyValue& kv, const TapPoint& tap,
                                  const KeySelection& select) {
  const int64_t B = x.size(0);
  if (!opts_.zero_rows || x.scalar_type() == torch::kFloat || B < 1 ||
      !attn2->to_out0->bias.defined() || kv.second.size(0) != B)
    return attn2->attend(x, kv, tap, select);
  const torch::Tensor nonzero = kv.second.reshape({B, -1}).ne(0).any(1).to(torch::kCPU);
  std::vector<int64_t> live;
  for (int64_t b = 0; b < B; ++b)
    if (nonzero[b].item<bool>()) live.push_back(b);
  if (static_cast<int64_t>(live.size()) == B) return attn2->attend(x, kv, tap, select);
  int64_t observed = -1;  // the observer's row among the kept ones
  if (tap.observer) {
    const auto it = std::find(live.begin(), live.end(), tap.observer->cond_batch_index);
    if (it == live.end()) return attn2->attend(x, kv, tap, select);  // a zero row, or every row
    observed = it - live.begin();
  }
  zero_rows_left_out_ += B - static_cast<int64_t>(live.size());
  torch::Tensor out =
      attn2->to_out0->bias.to(x.scalar_type()).view({1, 1, -1}).expand(x.sizes()).contiguous();
  if (live.empty()) return out;
  const auto rows = torch::tensor(live, torch::kLong).to(x.device());
  struct Restore {  // the observer's own row index, whatever attend throws
    AttentionObserver* o;
    int64_t index;
    ~Restore() {
      if (o) o->cond_batch_index = index;
    }
  } restore{observed >= 0 ? tap.observer : nullptr,
            tap.observer ? tap.observer->cond_batch_index : -1};
  if (observed >= 0) tap.observer->cond_batch_index = observed;
  const KeyValue kept{kv.first.index_select(0, rows), kv.second.index_select(0, rows)};
  out.index_copy_(0, rows, attn2->attend(x.index_select(0, rows), kept, tap, select));
  return out;
}

TripoSGDiTImpl::TripoSGDiTImpl(const TripoSGDiTConfig& config, const torch::TensorOptions& options)
    : config_(config) {
  const int64_t W = config.width;
  time_proj = register_module("time_proj", TimestepEmbedding(W, 4 * W, W, options));
  proj_in = register_module("proj_in", Linear(config.in_channels, W, true, options));
  auto list = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < config.num_layers; ++i) {
    DiTBlockOptions b;
    b.dim = W;
    b.heads = config.num_attention_heads;
    b.cross_attention_dim = config.cross_attention_dim;
    b.qk_norm = true;
    b.skip = i > config.num_layers / 2;
    b.zero_rows = true;
    blocks.push_back(DiTBlock(b, options));
    list->push_back(blocks.back());
  }
  norm_out = register_module("norm_out", LayerNorm(W, 1e-5, options));
  proj_out = register_module("proj_out", Linear(W, config.in_channels, true, options));
}

torch::Tensor TripoSGDiTImpl::forward(const torch::Tensor& x, const torch::Tensor& t,
                                      const torch::Tensor& cond, AttentionObserver* observer,
                                      TensorTrace* trace) {
  return run(x, t, cond, observer, trace, -1);
}

void TripoSGDiTImpl::observe(const torch::Tensor& x, const torch::Tensor& t,
                             const torch::Tensor& cond, AttentionObserver* observer,
                             int64_t last_block) {
  VECSET_CHECK(observer, ErrorCode::kUsage, "TripoSGDiT::observe needs an observer");
  run(x, t, cond, observer, nullptr, last_block);
}

void TripoSGDiTImpl::set_context_cache(int entries) {
  VECSET_CHECK(entries >= 0, ErrorCode::kUsage, "TripoSGDiT: context cache entries must be >= 0");
  context_entries_ = entries;
  if (static_cast<int>(context_cache_.size()) > entries)
    context_cache_.erase(context_cache_.begin(), context_cache_.end() - entries);
}

int64_t TripoSGDiTImpl::kv_weights_version() const {
  int64_t v = 0;
  for (const auto& b : blocks) {
    if (!b->attn2) continue;
    for (const auto& p : b->attn2->parameters()) v += p._version();
  }
  return v;
}

const std::vector<KeyValue>* TripoSGDiTImpl::context_kv(const torch::Tensor& cond) {
  if (context_entries_ <= 0 || torch::GradMode::is_enabled()) return nullptr;
  const int64_t version = kv_weights_version();
  for (size_t i = 0; i < context_cache_.size(); ++i) {
    auto& e = context_cache_[i];
    if (e.weights_version == version && e.cond.sizes() == cond.sizes() &&
        e.cond.scalar_type() == cond.scalar_type() && e.cond.device() == cond.device() &&
        torch::equal(e.cond, cond)) {
      ++context_hits_;
      std::rotate(context_cache_.begin() + i, context_cache_.begin() + i + 1, context_cache_.end());
      return &context_cache_.back().kv;
    }
  }
  ++context_misses_;
  if (static_cast<int>(context_cache_.size()) >= context_entries_)
    context_cache_.erase(context_cache_.begin());
  ContextEntry e;
  e.cond = cond.clone();
  e.weights_version = version;
  e.kv.reserve(blocks.size());
  for (auto& b : blocks) e.kv.push_back(b->attn2 ? b->attn2->project_kv(cond) : KeyValue{});
  context_cache_.push_back(std::move(e));
  return &context_cache_.back().kv;
}

torch::Tensor TripoSGDiTImpl::run(const torch::Tensor& x, const torch::Tensor& t,
                                  const torch::Tensor& cond, AttentionObserver* observer,
                                  TensorTrace* trace, int64_t last_block) {
  VECSET_CHECK(x.dim() == 3 && x.size(2) == config_.in_channels, ErrorCode::kShape,
               "TripoSGDiT: expected latents [B, N, ", config_.in_channels, "], got ", x.sizes());
  const int64_t B = x.size(0), N = x.size(1);
  VECSET_CHECK(cond.dim() == 3 && cond.size(0) == B && cond.size(2) == config_.cross_attention_dim,
               ErrorCode::kShape, "TripoSGDiT: expected condition [", B, ", M, ",
               config_.cross_attention_dim, "], got ", cond.sizes());
  torch::Tensor tb = t.dim() == 0 ? t.reshape({1}).expand({B}) : t;
  VECSET_CHECK(tb.dim() == 1 && tb.size(0) == B, ErrorCode::kShape,
               "TripoSGDiT: expected timesteps [", B, "], got ", t.sizes());
  auto put = [&](const char* name, const torch::Tensor& v) {
    if (trace) (*trace)[name] = v;
  };
  const std::vector<KeyValue>* kv = context_kv(cond);

  auto h = proj_in(x);  // [B, N, W]
  put("proj_in", h);
  auto temb = timestep_sinusoid(tb.to(x.device()), config_.width);  // [B, W] fp32
  put("temb_sinusoid", temb);
  temb = time_proj(temb.to(h.scalar_type()));  // [B, W]
  put("temb", temb);
  h = torch::cat({temb.unsqueeze(1), h}, 1);  // [B, 1 + N, W], time token first

  const int64_t L = config_.num_layers;
  std::vector<torch::Tensor> skips;
  for (int64_t i = 0; i < L; ++i) {
    torch::Tensor skip;
    if (i > L / 2) {
      skip = skips.back();
      skips.pop_back();
    }
    const TapPoint tap{observer, AttentionSite::kTransformer, int(i)};
    h = kv ? blocks[i]->forward_kv(h, (*kv)[i], skip, tap) : blocks[i]->forward(h, cond, skip, tap);
    if (i == last_block) return {};
    if (i < L / 2) skips.push_back(h);
    if (trace) (*trace)["block" + std::to_string(i) + ".out"] = h;
  }
  h = norm_out(h);
  put("norm_out", h);
  h = proj_out(h.narrow(1, h.size(1) - N, N));  // drop the time token: [B, N, C]
  put("output", h);
  return h;
}

}  // namespace vecset::model
