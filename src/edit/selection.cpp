#include "edit/selection.h"

#include <algorithm>
#include <map>
#include <numeric>

#include "core/error.h"

namespace vecset::edit {
namespace {

std::vector<int> top_blocks_by(const std::map<int, double>& d, int k) {
  std::vector<std::pair<double, int>> v;
  for (const auto& [b, x] : d) v.emplace_back(x, b);
  std::stable_sort(v.begin(), v.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<int> out;
  for (int i = 0; i < std::min<int>(k, v.size()); ++i) out.push_back(v[i].second);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<int> steps_of(const std::vector<CrossStats>& stats) {
  std::vector<int> s;
  for (const auto& c : stats) s.push_back(c.step);
  std::sort(s.begin(), s.end());
  s.erase(std::unique(s.begin(), s.end()), s.end());
  return s;
}

TokenSet above(const torch::Tensor& score, double tau, bool inclusive) {
  auto m = inclusive ? score.ge(tau) : score.gt(tau);
  return to_token_set(m);
}

}  // namespace

std::vector<int> top_k_blocks(const std::vector<CrossStats>& stats, int step, int k) {
  std::map<int, double> d;
  for (const auto& s : stats)
    if (s.step == step) d[s.block] += s.layer_kl;
  return top_blocks_by(d, k);
}

std::vector<int> top_k_blocks_global(const std::vector<CrossStats>& stats, int k) {
  std::map<int, double> d;
  for (const auto& s : stats) d[s.block] += s.layer_kl;  // D^(l) = sum_t sum_i KL
  return top_blocks_by(d, k);
}

double top_fraction_threshold(const torch::Tensor& score, double fraction, double scale) {
  const int64_t n = std::max<int64_t>(1, static_cast<int64_t>(fraction * score.numel()));
  auto top = std::get<0>(torch::topk(score, std::min<int64_t>(n, score.numel())));
  return scale * top.mean().item<double>();
}

double bottom_p_threshold(const torch::Tensor& score, const TokenSet& reference, double p) {
  VECSET_CHECK(!reference.empty(), ErrorCode::kInvalidInput, "gating reference set is empty");
  auto ref = score.index_select(0, torch::tensor(reference, torch::kInt64));
  const int64_t n = std::max<int64_t>(1, static_cast<int64_t>(p * reference.size()));
  auto low = std::get<0>(torch::topk(ref, std::min<int64_t>(n, ref.numel()), 0, /*largest=*/false));
  return low.mean().item<double>();
}

SeedingResult token_seeding(const std::vector<CrossStats>& stats, const SeedingParams& p) {
  VECSET_CHECK(!stats.empty(), ErrorCode::kRuntime, "token seeding: no cross-attention statistics");
  SeedingResult r;
  const int64_t N = stats.front().mask_mass.numel();
  r.score = torch::zeros({N}, torch::kFloat32);
  if (p.rule == SelectionRule::kOfficial) {
    // S(i) = sum_s sum_{b in L_s} sum_{j in M} A_ij log(A_ij / m_j)   (method doc §2.3)
    for (int step : steps_of(stats)) {
      auto layers = top_k_blocks(stats, step, p.top_k_layers);
      r.layers_per_step.push_back(layers);
      for (const auto& s : stats)
        if (s.step == step && std::binary_search(layers.begin(), layers.end(), s.block))
          r.score += s.mask_kl;
    }
    r.threshold = top_fraction_threshold(r.score, p.top_fraction, p.beta);
    r.tokens = above(r.score, r.threshold, /*inclusive=*/false);
  } else {
    // eq. a~_M(i) = E_{l in L_attn, t}[a_M^(l,t)(i)], L_attn = TopK_l D^(l)   (App. B)
    auto layers = top_k_blocks_global(stats, p.top_k_layers);
    r.layers_per_step.push_back(layers);
    int count = 0;
    for (const auto& s : stats)
      if (std::binary_search(layers.begin(), layers.end(), s.block)) {
        r.score += s.mask_mass;
        ++count;
      }
    if (count) r.score /= count;
    // eq. (threshold): tau_I = (alpha_I / 100) mean(Top10%(a~_M)); see alpha_scale.
    r.threshold = top_fraction_threshold(r.score, p.top_fraction, p.alpha * p.alpha_scale);
    r.tokens = above(r.score, r.threshold, /*inclusive=*/false);
  }
  return r;
}

GatingResult token_gating(const std::vector<SelfStats>& stats, const TokenSet& reference,
                          const GatingParams& p) {
  VECSET_CHECK(!stats.empty(), ErrorCode::kRuntime, "token gating: no self-attention statistics");
  GatingResult r;
  r.score = torch::zeros({stats.front().mass.numel()}, torch::kFloat32);
  for (const auto& s : stats) r.score += s.mass;  // eq. a~_self: uniform over blocks and steps
  r.score /= static_cast<double>(stats.size());
  if (p.rule == SelectionRule::kOfficial) {
    r.threshold = bottom_p_threshold(r.score, reference, p.cut_off_p);
    r.tokens = above(r.score, r.threshold, /*inclusive=*/true);
  } else {
    r.threshold = top_fraction_threshold(r.score, p.top_fraction, p.alpha * p.alpha_scale);
    r.tokens = above(r.score, r.threshold, /*inclusive=*/false);
  }
  return r;
}

TokenSet set_difference(const TokenSet& a, const TokenSet& b) {
  TokenSet out;
  std::set_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(out));
  return out;
}
TokenSet set_union(const TokenSet& a, const TokenSet& b) {
  TokenSet out;
  std::set_union(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(out));
  return out;
}
TokenSet set_intersection(const TokenSet& a, const TokenSet& b) {
  TokenSet out;
  std::set_intersection(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(out));
  return out;
}
TokenSet complement(const TokenSet& a, int64_t n) {
  TokenSet all(n);
  std::iota(all.begin(), all.end(), 0);
  return set_difference(all, a);
}

TokenSet to_token_set(const torch::Tensor& t) {
  torch::Tensor idx = t.scalar_type() == torch::kBool ? t.nonzero().flatten() : t.flatten();
  idx = idx.to(torch::kInt64).contiguous();
  TokenSet out(idx.data_ptr<int64_t>(), idx.data_ptr<int64_t>() + idx.numel());
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace vecset::edit
