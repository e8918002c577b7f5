// What the trainers share: the resumable checkpoint file, the loss log (CSV + PNG curves) and the
// per-step random streams.
//
// Checkpoint (<run>/checkpoint.safetensors, written atomically): the weights of every trained
// module under "<module>.<key>", the AdamW moments under "adam.m.<module>.<key>" /
// "adam.v.<module>.<key>", and metadata {"format": "vecset-train-checkpoint/1", "kind", "step",
// "options" (JSON), "rng"}. Randomness is counter-based: every draw of update `step` comes from
// generators seeded with mix(seed, step, stream), so (seed, step) is the whole RNG state and a
// resumed run continues exactly as an uninterrupted one.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "train/optim.h"

namespace vecset::train {

constexpr const char* kCheckpointFormat = "vecset-train-checkpoint/1";

struct CheckpointMeta {
  std::string kind;    // "vae" / "dit"
  int64_t step = 0;    // updates done
  double seconds = 0;  // training wall time up to this step, over all invocations
  nlohmann::json options;
};

// modules: (prefix, module) pairs; prefixes name the module in the file ("vae", "transformer").
void save_checkpoint(const std::string& path,
                     const std::vector<std::pair<std::string, torch::nn::Module*>>& modules,
                     const AdamW& optimizer, const CheckpointMeta& meta);
// Strict: every key of every module and every optimizer moment must be present with its shape.
CheckpointMeta load_checkpoint(
    const std::string& path, const std::vector<std::pair<std::string, torch::nn::Module*>>& modules,
    AdamW* optimizer);
CheckpointMeta read_checkpoint_meta(const std::string& path);

// A CPU generator for update `step`, stream `stream` (deterministic in seed, step, stream).
torch::Generator step_generator(uint64_t seed, int64_t step, uint64_t stream);
uint64_t step_seed(uint64_t seed, int64_t step, uint64_t stream);

// Rows of (step, lr, seconds, named values); CSV with a header line.
class LossLog {
 public:
  explicit LossLog(std::vector<std::string> columns);
  // Reads an existing CSV (same columns) and keeps the rows with step <= max_step.
  void load(const std::string& csv_path, int64_t max_step);
  void add(int64_t step, double lr, double seconds, const std::vector<double>& values);
  // Writes the CSV and a PNG of the columns listed in `plot` (raw values faint, EMA bold).
  void write(const std::string& csv_path, const std::string& png_path,
             const std::vector<std::string>& plot, const std::string& title) const;
  size_t size() const { return steps_.size(); }
  // The mean of column `name` over the last `n` rows (NaN when empty).
  double recent_mean(const std::string& name, size_t n) const;

 private:
  std::vector<std::string> columns_;
  std::vector<int64_t> steps_;
  std::vector<double> lrs_, seconds_;
  std::vector<std::vector<double>> values_;  // per column
};

// "12m34s" style durations for progress lines.
std::string format_duration(double seconds);

}  // namespace vecset::train
