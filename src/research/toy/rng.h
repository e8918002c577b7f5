// Deterministic random numbers for the toy world. std::mt19937_64's output sequence is fixed by
// the C++ standard, but the standard distributions (uniform_real_distribution, normal_distribution,
// ...) are implementation-defined; every distribution here is written out so that a seed gives the
// same shapes and samples with any standard library.
#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>

namespace vecset::toy {

// SplitMix64 finaliser: decorrelates neighbouring seeds and combines a seed with a stream id.
inline uint64_t mix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
inline uint64_t mix_seed(uint64_t a, uint64_t b) {
  return mix64(mix64(a) ^ (b * 0xD6E8FEB86659FD93ull));
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(mix64(seed)) {}

  uint64_t next() { return engine_(); }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  float uniformf(double lo, double hi) { return static_cast<float>(uniform(lo, hi)); }
  // Uniform integer in [0, n) by multiply-shift (bias below 2^-64 * n).
  int index(int n) {
    return static_cast<int>((static_cast<unsigned __int128>(next()) * static_cast<uint64_t>(n)) >>
                            64);
  }
  bool chance(double p) { return uniform() < p; }
  // One of `items`, uniformly.
  template <typename T>
  T pick(std::initializer_list<T> items) {
    return *(items.begin() + index(static_cast<int>(items.size())));
  }
  // Standard normal by Box-Muller (both values of a pair are used).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(6.283185307179586 * u2);
    has_spare_ = true;
    return r * std::cos(6.283185307179586 * u2);
  }
  // -1 or +1.
  float sign() { return (next() >> 63) ? 1.f : -1.f; }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace vecset::toy
