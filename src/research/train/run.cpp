#include "train/run.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"
#include "core/plot.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "toy/rng.h"

namespace vecset::train {

void save_checkpoint(const std::string& path,
                     const std::vector<std::pair<std::string, torch::nn::Module*>>& modules,
                     const AdamW& optimizer, const CheckpointMeta& meta) {
  torch::NoGradGuard no_grad;
  NamedTensors all;
  for (const auto& [prefix, m] : modules)
    for (auto& [name, t] : io::state_dict(*m)) all.emplace_back(prefix + "." + name, t.detach());
  for (auto& kv : optimizer.state()) all.push_back(kv);
  std::map<std::string, std::string> md{
      {"format", kCheckpointFormat},       {"kind", meta.kind},
      {"step", std::to_string(meta.step)}, {"seconds", std::to_string(meta.seconds)},
      {"options", meta.options.dump()},    {"rng", "counter: mix(seed, step, stream)"}};
  io::save_safetensors(path, all, md);
}

CheckpointMeta read_checkpoint_meta(const std::string& path) {
  io::SafeTensors st(path);
  const auto& md = st.metadata();
  auto get = [&](const char* key) {
    auto it = md.find(key);
    VECSET_CHECK(it != md.end(), ErrorCode::kCorrupt, path, ": checkpoint metadata has no '", key,
                 "'");
    return it->second;
  };
  VECSET_CHECK(get("format") == kCheckpointFormat, ErrorCode::kCorrupt, path,
               ": not a training checkpoint (format '", get("format"), "')");
  CheckpointMeta meta;
  meta.kind = get("kind");
  meta.step = std::stoll(get("step"));
  meta.seconds = std::stod(get("seconds"));
  meta.options = nlohmann::json::parse(get("options"));
  return meta;
}

CheckpointMeta load_checkpoint(
    const std::string& path, const std::vector<std::pair<std::string, torch::nn::Module*>>& modules,
    AdamW* optimizer) {
  CheckpointMeta meta = read_checkpoint_meta(path);
  io::SafeTensors st(path);
  for (const auto& [prefix, m] : modules) {
    // Strict per module: keys of other modules and the optimizer are outside the prefix.
    std::string problems;
    torch::NoGradGuard no_grad;
    size_t expected = 0;
    for (auto& [name, t] : io::state_dict(*m)) {
      ++expected;
      const std::string key = prefix + "." + name;
      if (!st.contains(key)) {
        problems += " missing " + key + ";";
        continue;
      }
      auto v = st.load(key, t.scalar_type());
      if (v.sizes() != t.sizes()) {
        problems += " mis-shaped " + key + ";";
        continue;
      }
      t.copy_(v);
    }
    size_t present = 0;
    for (const auto& info : st.tensors())
      if (info.name.rfind(prefix + ".", 0) == 0) ++present;
    if (present != expected)
      problems += " " + std::to_string(present) + " tensors under '" + prefix + ".' for " +
                  std::to_string(expected) + " module keys;";
    VECSET_CHECK(problems.empty(), ErrorCode::kCorrupt, path,
                 ": checkpoint does not match the model:", problems);
  }
  if (optimizer) optimizer->load_state(st, meta.step);
  return meta;
}

uint64_t step_seed(uint64_t seed, int64_t step, uint64_t stream) {
  return toy::mix_seed(toy::mix_seed(seed, static_cast<uint64_t>(step)), stream);
}

torch::Generator step_generator(uint64_t seed, int64_t step, uint64_t stream) {
  return at::detail::createCPUGenerator(step_seed(seed, step, stream));
}

LossLog::LossLog(std::vector<std::string> columns)
    : columns_(std::move(columns)), values_(columns_.size()) {}

void LossLog::load(const std::string& csv_path, int64_t max_step) {
  steps_.clear();
  lrs_.clear();
  seconds_.clear();
  for (auto& v : values_) v.clear();
  if (!fs::exists(csv_path)) return;
  std::istringstream in(fs::read_text(csv_path, "loss log"));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::vector<double> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell == "nan" ? NAN : std::stod(cell));
    VECSET_CHECK(cells.size() == 3 + columns_.size(), ErrorCode::kCorrupt, csv_path, ": row with ",
                 cells.size(), " cells, expected ", 3 + columns_.size());
    const int64_t step = static_cast<int64_t>(cells[0]);
    if (step > max_step) break;
    steps_.push_back(step);
    lrs_.push_back(cells[1]);
    seconds_.push_back(cells[2]);
    for (size_t c = 0; c < columns_.size(); ++c) values_[c].push_back(cells[3 + c]);
  }
}

void LossLog::add(int64_t step, double lr, double seconds, const std::vector<double>& values) {
  VECSET_CHECK(values.size() == columns_.size(), ErrorCode::kUsage, "loss log: ", values.size(),
               " values for ", columns_.size(), " columns");
  steps_.push_back(step);
  lrs_.push_back(lr);
  seconds_.push_back(seconds);
  for (size_t c = 0; c < columns_.size(); ++c) values_[c].push_back(values[c]);
}

double LossLog::recent_mean(const std::string& name, size_t n) const {
  for (size_t c = 0; c < columns_.size(); ++c) {
    if (columns_[c] != name) continue;
    double s = 0;
    size_t k = 0;
    for (size_t i = values_[c].size(); i > 0 && k < n; --i) {
      if (!std::isfinite(values_[c][i - 1])) continue;
      s += values_[c][i - 1];
      ++k;
    }
    return k ? s / double(k) : NAN;
  }
  fail(ErrorCode::kUsage, "loss log: no column ", name);
}

void LossLog::write(const std::string& csv_path, const std::string& png_path,
                    const std::vector<std::string>& plot, const std::string& title) const {
  std::ostringstream out;
  out << "step,lr,seconds";
  for (const auto& c : columns_) out << "," << c;
  out << "\n";
  char buf[64];
  for (size_t i = 0; i < steps_.size(); ++i) {
    out << steps_[i];
    std::snprintf(buf, sizeof(buf), ",%.6g,%.2f", lrs_[i], seconds_[i]);
    out << buf;
    for (size_t c = 0; c < columns_.size(); ++c) {
      if (std::isfinite(values_[c][i]))
        std::snprintf(buf, sizeof(buf), ",%.6g", values_[c][i]);
      else
        std::snprintf(buf, sizeof(buf), ",nan");
      out << buf;
    }
    out << "\n";
  }
  fs::write_text_atomic(csv_path, out.str());
  if (png_path.empty()) return;
  static const std::array<float, 3> palette[] = {
      {0.12f, 0.35f, 0.75f}, {0.85f, 0.35f, 0.1f}, {0.1f, 0.6f, 0.25f}, {0.6f, 0.2f, 0.65f}};
  std::vector<PlotSeries> series;
  std::vector<double> x(steps_.begin(), steps_.end());
  int k = 0;
  for (const auto& name : plot) {
    size_t c = 0;
    while (c < columns_.size() && columns_[c] != name) ++c;
    if (c == columns_.size()) continue;
    const auto col = palette[k++ % 4];
    // Sparse columns (validation) are plotted on their own rows only.
    std::vector<double> xs, ys;
    for (size_t i = 0; i < steps_.size(); ++i)
      if (std::isfinite(values_[c][i])) {
        xs.push_back(x[i]);
        ys.push_back(values_[c][i]);
      }
    const bool dense = xs.size() > 50;
    if (dense) {
      PlotSeries raw{
          "", xs, ys, {0.5f + 0.5f * col[0], 0.5f + 0.5f * col[1], 0.5f + 0.5f * col[2]}};
      series.push_back(raw);
      series.push_back({name, xs, ema(ys, 0.05), col});
    } else {
      series.push_back({name, xs, ys, col});
    }
  }
  PlotOptions po;
  po.title = title;
  write_png(png_path, line_plot(series, po));  // atomic
}

std::string format_duration(double s) {
  char buf[32];
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = static_cast<long>(s + 0.5);
  if (t >= 3600)
    std::snprintf(buf, sizeof(buf), "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60)
    std::snprintf(buf, sizeof(buf), "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(buf, sizeof(buf), "%lds", t);
  return buf;
}

}  // namespace vecset::train
