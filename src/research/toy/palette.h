// Part colours of the toy world (its families and its edits draw them the same way).
#pragma once

#include <cmath>

#include "toy/rng.h"
#include "toy/world.h"

namespace vecset::toy {

// HSV in [0, 1] (hue wrapped) to RGB.
inline Vec3 hsv(float h, float s, float v) {
  h = h - std::floor(h);
  const float c = v * s, x = c * (1.f - std::abs(std::fmod(h * 6.f, 2.f) - 1.f)), m = v - c;
  const int k = static_cast<int>(h * 6.f) % 6;
  Vec3 rgb;
  switch (k) {
    case 0:
      rgb = Vec3(c, x, 0);
      break;
    case 1:
      rgb = Vec3(x, c, 0);
      break;
    case 2:
      rgb = Vec3(0, c, x);
      break;
    case 3:
      rgb = Vec3(0, x, c);
      break;
    case 4:
      rgb = Vec3(x, 0, c);
      break;
    default:
      rgb = Vec3(c, 0, x);
      break;
  }
  return rgb.array() + m;
}

// Distinct colours for the part groups of one shape: hues spread by the golden ratio.
class Palette {
 public:
  explicit Palette(Rng& rng) : rng_(rng), hue_(static_cast<float>(rng.uniform())) {}
  Vec3 next() {
    hue_ += 0.618034f;
    return hsv(hue_, rng_.uniformf(0.45, 0.8), rng_.uniformf(0.6, 0.95));
  }

 private:
  Rng& rng_;
  float hue_;
};

}  // namespace vecset::toy
