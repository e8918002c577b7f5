#include "edit/attention_stats.h"

#include "core/error.h"

namespace vecset::edit {

using model::AttentionKind;
using model::AttentionSite;
using model::AttentionTap;

torch::Tensor cross_probs_mean(const AttentionTap& tap, int64_t chunk) {
  torch::NoGradGuard ng;
  VECSET_CHECK(tap.q.size(0) == 1, ErrorCode::kUsage, "cross statistics expect one batch row, got ",
               tap.q.size(0));
  auto q = tap.q[0].to(torch::kFloat32);  // [H, L, d]
  auto k = tap.k[0].to(torch::kFloat32);  // [H, M, d]
  const int64_t L = q.size(1), M = k.size(1);
  auto out = torch::empty({L - 1, M - 1}, torch::kFloat32);
  auto kt = k.transpose(1, 2);  // [H, d, M]
  for (int64_t r0 = 1; r0 < L; r0 += chunk) {
    const int64_t r1 = std::min(L, r0 + chunk);
    auto s = torch::matmul(q.slice(1, r0, r1) * tap.scale, kt);  // [H, c, M]
    auto p = torch::softmax(s, -1).mean(0);                      // [c, M]
    out.slice(0, r0 - 1, r1 - 1).copy_(p.slice(1, 1, M));
  }
  return out;
}

torch::Tensor self_mass_mean(const AttentionTap& tap, const torch::Tensor& cols, int64_t chunk) {
  torch::NoGradGuard ng;
  VECSET_CHECK(tap.q.size(0) == 1, ErrorCode::kUsage, "self statistics expect one batch row, got ",
               tap.q.size(0));
  auto q = tap.q[0].to(torch::kFloat32);  // [H, L, d]
  auto k = tap.k[0].to(torch::kFloat32);  // [H, L, d]
  const int64_t H = q.size(0), L = q.size(1);
  auto mass = torch::zeros({L - 1}, torch::kFloat32);
  for (int64_t h = 0; h < H; ++h) {
    auto kt = k[h].transpose(0, 1);  // [d, L]
    for (int64_t r0 = 1; r0 < L; r0 += chunk) {
      const int64_t r1 = std::min(L, r0 + chunk);
      auto p = torch::softmax(torch::matmul(q[h].slice(0, r0, r1) * tap.scale, kt), -1);  // [c, L]
      mass.slice(0, r0 - 1, r1 - 1) += p.index_select(1, cols).sum(1);
    }
  }
  return mass / static_cast<double>(H * std::max<int64_t>(1, cols.numel()));
}

CrossStatsObserver::CrossStatsObserver(torch::Tensor patch_mask, ObservePlan plan, double eps)
    : mask_(patch_mask.to(torch::kFloat32).flatten()), plan_(std::move(plan)), eps_(eps) {
  cond_batch_index = 1;
}

void CrossStatsObserver::observe(const AttentionTap& tap) {
  if (tap.site != AttentionSite::kTransformer || tap.kind != AttentionKind::kCross) return;
  if (!plan_.wants(tap.block)) return;
  torch::NoGradGuard ng;
  auto A = cross_probs_mean(tap);  // [N, P]
  VECSET_CHECK(A.size(1) == mask_.numel(), ErrorCode::kShape, "patch mask has ", mask_.numel(),
               " cells but the cross-attention has ", A.size(1), " image patches");
  const double N = static_cast<double>(A.size(0));
  auto m = A.mean(0, /*keepdim=*/true);                       // [1, P] column mean
  auto kl_terms = A * ((A + eps_).log() - (m + eps_).log());  // [N, P]
  CrossStats s;
  s.step = step_;
  s.block = tap.block;
  s.layer_kl = kl_terms.sum().item<double>() / N;  // App. B, D^(l,t)
  s.mask_mass = A.matmul(mask_);                   // eq. a_M
  s.mask_kl = kl_terms.matmul(mask_);              // official S(i)
  stats_.push_back(std::move(s));
  explicit_bytes_ += tap.q.size(2) * tap.k.size(2) * 4;
}

int64_t CrossStatsObserver::bytes() const {
  int64_t b = 0;
  for (const auto& s : stats_) b += (s.mask_mass.numel() + s.mask_kl.numel()) * 4 + 16;
  return b;
}

SelfMassObserver::SelfMassObserver(std::vector<int64_t> reference, ObservePlan plan)
    : plan_(std::move(plan)) {
  VECSET_CHECK(!reference.empty(), ErrorCode::kInvalidInput,
               "token gating needs a non-empty reference set");
  ref_cols_ = torch::tensor(reference, torch::kInt64) + 1;
  cond_batch_index = 1;
}

void SelfMassObserver::observe(const AttentionTap& tap) {
  if (tap.site != AttentionSite::kTransformer || tap.kind != AttentionKind::kSelf) return;
  if (!plan_.wants(tap.block)) return;
  VECSET_CHECK(ref_cols_.max().item<int64_t>() < tap.k.size(2), ErrorCode::kShape,
               "reference token index out of range for ", tap.k.size(2) - 1, " tokens");
  SelfStats s;
  s.step = step_;
  s.block = tap.block;
  s.mass = self_mass_mean(tap, ref_cols_);  // eq. a_self (mean over the reference set)
  stats_.push_back(std::move(s));
  explicit_bytes_ += tap.q.size(2) * tap.k.size(2) * 4;
}

int64_t SelfMassObserver::bytes() const {
  int64_t b = 0;
  for (const auto& s : stats_) b += s.mass.numel() * 4 + 8;
  return b;
}

ObserverFanout::ObserverFanout(std::vector<model::AttentionObserver*> observers)
    : observers_(std::move(observers)) {
  cond_batch_index = observers_.empty() ? -1 : observers_.front()->cond_batch_index;
}

void ObserverFanout::observe(const AttentionTap& tap) {
  for (auto* o : observers_) o->observe(tap);
}

}  // namespace vecset::edit
