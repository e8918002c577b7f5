// scheduler/scheduler_config.json of a model folder (the rectified-flow scheduler's settings), read
// and checked without LibTorch.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace vecset::sampling {

struct SchedulerConfig {
  int num_train_timesteps = 1000;
  double shift = 1.0;
  bool use_dynamic_shifting = false;

  // Reads the fields above from a parsed scheduler_config.json; absent fields keep their defaults,
  // wrong types throw kCorrupt naming `what` and the field.
  static SchedulerConfig from_json(const nlohmann::json& j, const std::string& what = "scheduler");
  static SchedulerConfig load(const std::string& path);
};

}  // namespace vecset::sampling
