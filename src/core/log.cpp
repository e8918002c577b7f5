#include "core/log.h"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace vecset::log {
namespace {
std::atomic<int> g_level{static_cast<int>(Level::kInfo)};
std::mutex g_mutex;
Sink g_sink;  // guarded by g_mutex
const char* tag(Level l) {
  switch (l) {
    case Level::kDebug:
      return "debug";
    case Level::kInfo:
      return "info";
    case Level::kWarn:
      return "warn";
    case Level::kError:
      return "error";
    default:
      return "";
  }
}
}  // namespace

void set_level(Level l) {
  g_level = static_cast<int>(l);
}
Level level() {
  return static_cast<Level>(g_level.load());
}

void set_sink(Sink sink) {
  std::lock_guard<std::mutex> lock(g_mutex);
  g_sink = std::move(sink);
}

void write(Level l, const std::string& message) {
  std::lock_guard<std::mutex> lock(g_mutex);
  if (g_sink) {
    g_sink(l, message);
    return;
  }
  std::fprintf(stderr, "vecset %s: %s\n", tag(l), message.c_str());
  std::fflush(stderr);
}

Progress::Progress(std::string stage, long total, double min_interval_s)
    : stage_(std::move(stage)),
      total_(total),
      min_interval_s_(min_interval_s),
      start_(std::chrono::steady_clock::now()) {}

double Progress::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::step(long done, const std::string& extra) {
  const double t = elapsed_s();
  const bool last = done >= total_;
  if (!last && t - last_print_s_ < min_interval_s_) return;
  last_print_s_ = t;
  const double frac = total_ > 0 ? static_cast<double>(done) / total_ : 1.0;
  const double eta = frac > 0 ? t / frac - t : 0.0;
  char buf[160];
  std::snprintf(buf, sizeof(buf), "[%s] %ld/%ld (%.0f%%) %.1f s elapsed, ETA %.1f s",
                stage_.c_str(), done, total_, 100.0 * frac, t, eta);
  info(buf, extra.empty() ? "" : " ", extra);
}

}  // namespace vecset::log
