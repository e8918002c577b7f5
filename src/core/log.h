// One small logging header: levels, a global threshold, stderr sink, and a progress line with ETA.
#pragma once

#include <chrono>
#include <functional>
#include <string>

#include "core/error.h"

namespace vecset::log {

enum class Level { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kQuiet = 4 };

void set_level(Level level);
Level level();
void write(Level level, const std::string& message);
// Where messages go: a host program's function, or stderr ("vecset <level>: <message>") when
// empty. Called under a lock, one message at a time.
using Sink = std::function<void(Level level, const std::string& message)>;
void set_sink(Sink sink);

template <typename... Args>
void debug(Args&&... args) {
  if (level() <= Level::kDebug) write(Level::kDebug, str(std::forward<Args>(args)...));
}
template <typename... Args>
void info(Args&&... args) {
  if (level() <= Level::kInfo) write(Level::kInfo, str(std::forward<Args>(args)...));
}
template <typename... Args>
void warn(Args&&... args) {
  if (level() <= Level::kWarn) write(Level::kWarn, str(std::forward<Args>(args)...));
}
template <typename... Args>
void error(Args&&... args) {
  if (level() <= Level::kError) write(Level::kError, str(std::forward<Args>(args)...));
}

// Progress of one stage: "[stage] step 12/50 (24%) 1.3 s elapsed, ETA 4.1 s [extra]".
// Prints at most every `min_interval_s` seconds and always on the last step, at info level.
class Progress {
 public:
  Progress(std::string stage, long total, double min_interval_s = 1.0);
  void step(long done, const std::string& extra = "");
  double elapsed_s() const;

 private:
  std::string stage_;
  long total_;
  double min_interval_s_;
  std::chrono::steady_clock::time_point start_;
  double last_print_s_ = -1e9;
};

}  // namespace vecset::log
