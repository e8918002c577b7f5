// Wall-clock timing for progress reports and benchmarks.
#pragma once

#include <chrono>

namespace vecset {

using Clock = std::chrono::steady_clock;

// Seconds from `t0` to now.
inline double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace vecset
