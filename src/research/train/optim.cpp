#include "train/optim.h"

#include <cmath>

#include "core/error.h"

namespace vecset::train {

AdamW::AdamW(NamedTensors params, AdamWOptions options)
    : params_(std::move(params)), options_(options) {
  torch::NoGradGuard no_grad;
  for (const auto& [name, p] : params_) {
    m_.push_back(torch::zeros_like(p));
    v_.push_back(torch::zeros_like(p));
    decay_.push_back(p.dim() >= 2);
  }
}

void AdamW::zero_grad() {
  for (auto& [name, p] : params_) {
    auto& g = p.mutable_grad();
    if (g.defined()) g.zero_();
  }
}

void AdamW::step(double lr) {
  torch::NoGradGuard no_grad;
  ++step_;
  const double b1 = options_.beta1, b2 = options_.beta2;
  const double bc1 = 1.0 - std::pow(b1, double(step_));
  const double bc2 = 1.0 - std::pow(b2, double(step_));
  for (size_t i = 0; i < params_.size(); ++i) {
    auto& p = params_[i].second;
    const auto& g = p.grad();
    if (!g.defined()) continue;
    m_[i].mul_(b1).add_(g, 1.0 - b1);
    v_[i].mul_(b2).addcmul_(g, g, 1.0 - b2);
    if (decay_[i] && options_.weight_decay > 0) p.mul_(1.0 - lr * options_.weight_decay);
    auto denom = (v_[i] / bc2).sqrt_().add_(options_.eps);
    p.addcdiv_(m_[i], denom, -lr / bc1);
  }
}

NamedTensors AdamW::state() const {
  NamedTensors out;
  for (size_t i = 0; i < params_.size(); ++i) {
    out.emplace_back("adam.m." + params_[i].first, m_[i]);
    out.emplace_back("adam.v." + params_[i].first, v_[i]);
  }
  return out;
}

void AdamW::load_state(const io::SafeTensors& file, int64_t step) {
  torch::NoGradGuard no_grad;
  std::string problems;
  for (size_t i = 0; i < params_.size(); ++i) {
    for (int k = 0; k < 2; ++k) {
      const std::string key = (k == 0 ? "adam.m." : "adam.v.") + params_[i].first;
      if (!file.contains(key)) {
        problems += " missing " + key + ";";
        continue;
      }
      auto t = file.load(key);
      auto& dst = k == 0 ? m_[i] : v_[i];
      if (t.sizes() != dst.sizes()) {
        problems += " mis-shaped " + key + ";";
        continue;
      }
      dst.copy_(t);
    }
  }
  VECSET_CHECK(problems.empty(), ErrorCode::kCorrupt, file.path(),
               ": optimizer state does not match the model:", problems);
  step_ = step;
}

double clip_grad_norm(const NamedTensors& params, double max_norm) {
  torch::NoGradGuard no_grad;
  double total = 0;
  for (const auto& [name, p] : params)
    if (p.grad().defined()) total += p.grad().pow(2).sum().item<double>();
  total = std::sqrt(total);
  if (max_norm > 0 && total > max_norm) {
    const double s = max_norm / (total + 1e-6);
    for (const auto& [name, p] : params)
      if (p.grad().defined()) p.grad().mul_(s);
  }
  return total;
}

double lr_at(int64_t step, const LrSchedule& s) {
  if (s.warmup > 0 && step < s.warmup) return s.lr * double(step + 1) / double(s.warmup);
  if (s.constant) {
    const int64_t start = s.total - s.cooldown;
    if (s.cooldown <= 0 || step < start) return s.lr;
    const double progress = std::min(1.0, double(step - start + 1) / double(s.cooldown));
    return s.lr * (1.0 - (1.0 - s.min_ratio) * progress);
  }
  const int64_t span = std::max<int64_t>(1, s.total - s.warmup);
  const double progress = std::min(1.0, double(step - s.warmup) / double(span));
  const double cosine = 0.5 * (1.0 + std::cos(M_PI * progress));
  return s.lr * (s.min_ratio + (1.0 - s.min_ratio) * cosine);
}

NamedTensors named_parameters(const torch::nn::Module& module, const std::string& prefix) {
  NamedTensors out;
  for (const auto& item : module.named_parameters(/*recurse=*/true))
    out.emplace_back(prefix + item.key(), item.value());
  return out;
}

}  // namespace vecset::train
