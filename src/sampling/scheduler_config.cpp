#include "sampling/scheduler_config.h"

#include "core/error.h"
#include "core/fs.h"
#include "core/json_field.h"

namespace vecset::sampling {

SchedulerConfig SchedulerConfig::from_json(const nlohmann::json& j, const std::string& what) {
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": expected a JSON object");
  SchedulerConfig c;
  auto get = [&](const char* key, auto& out) { read_field(j, key, out, what); };
  get("num_train_timesteps", c.num_train_timesteps);
  get("shift", c.shift);
  get("use_dynamic_shifting", c.use_dynamic_shifting);
  // Released flow schedulers train on 1000 steps and shift by 1 to 10.
  VECSET_CHECK(c.num_train_timesteps > 0 && c.num_train_timesteps <= 1000000, ErrorCode::kCorrupt,
               what, ": num_train_timesteps is ", c.num_train_timesteps, "; expected 1 to 1000000");
  VECSET_CHECK(c.shift > 0 && c.shift <= 1000, ErrorCode::kCorrupt, what, ": shift is ", c.shift,
               "; expected more than 0, at most 1000");
  return c;
}

SchedulerConfig SchedulerConfig::load(const std::string& path) {
  return from_json(fs::read_json(path, "scheduler config"), path);
}

}  // namespace vecset::sampling
