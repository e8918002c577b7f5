#include "geometry/fps.h"

#include <limits>

#include "core/error.h"

// Exact parity with the reference kernel needs separate multiplies and adds (no fused
// multiply-add).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#elif defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

namespace vecset::geometry {

std::vector<int64_t> farthest_point_sampling(const float* xyz, size_t count, size_t k,
                                             size_t start) {
  VECSET_CHECK(k <= count, ErrorCode::kUsage, "farthest_point_sampling: cannot select ", k,
               " points out of ", count);
  std::vector<int64_t> out;
  if (k == 0) return out;
  VECSET_CHECK(xyz != nullptr, ErrorCode::kUsage, "farthest_point_sampling: null xyz");
  VECSET_CHECK(start < count, ErrorCode::kUsage, "farthest_point_sampling: start index ", start,
               " outside [0, ", count, ")");
  out.reserve(k);

  // Structure of arrays, so that the distance update vectorises.
  std::vector<float> px(count), py(count), pz(count);
  for (size_t i = 0; i < count; ++i) {
    px[i] = xyz[3 * i];
    py[i] = xyz[3 * i + 1];
    pz[i] = xyz[3 * i + 2];
  }
  std::vector<float> dist(count, std::numeric_limits<float>::infinity());
  size_t last = start;
  out.push_back(static_cast<int64_t>(last));
  for (size_t s = 1; s < k; ++s) {
    const float cx = px[last], cy = py[last], cz = pz[last];
    float* d = dist.data();
    const float* x = px.data();
    const float* y = py.data();
    const float* z = pz.data();
    // Running minimum of the squared distance to the selected set.
    for (size_t i = 0; i < count; ++i) {
      const float dx = x[i] - cx, dy = y[i] - cy, dz = z[i] - cz;
      const float nd = (dx * dx + dy * dy) + dz * dz;
      d[i] = nd < d[i] ? nd : d[i];
    }
    // First index of the maximum.
    size_t best = 0;
    float best_d = d[0];
    for (size_t i = 1; i < count; ++i) {
      if (d[i] > best_d) {
        best_d = d[i];
        best = i;
      }
    }
    last = best;
    out.push_back(static_cast<int64_t>(last));
  }
  return out;
}

}  // namespace vecset::geometry
