#include "geometry/fps.h"

#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/error.h"

// Exact parity with the reference kernel needs separate multiplies and adds (no fused
// multiply-add).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#elif defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

namespace vecset::geometry {

namespace {

#if defined(__SSE2__)
// 4 lanes at a time: running minimum and its maximum in one pass, then the first index holding
// that maximum (= first-occurrence argmax). Padding lanes hold -inf and never win.
void fps_loop(std::vector<float>& px, std::vector<float>& py, std::vector<float>& pz, size_t count,
              size_t k, size_t start, std::vector<int64_t>& out) {
  const size_t n4 = (count + 3) / 4 * 4;
  px.resize(n4, 0.f);
  py.resize(n4, 0.f);
  pz.resize(n4, 0.f);
  std::vector<float> dist(n4, std::numeric_limits<float>::infinity());
  for (size_t i = count; i < n4; ++i) dist[i] = -std::numeric_limits<float>::infinity();
  float* d = dist.data();
  size_t last = start;
  for (size_t s = 1; s < k; ++s) {
    const __m128 cx = _mm_set1_ps(px[last]), cy = _mm_set1_ps(py[last]), cz = _mm_set1_ps(pz[last]);
    __m128 vmax = _mm_set1_ps(-std::numeric_limits<float>::infinity());
    for (size_t i = 0; i < n4; i += 4) {
      const __m128 dx = _mm_sub_ps(_mm_loadu_ps(px.data() + i), cx);
      const __m128 dy = _mm_sub_ps(_mm_loadu_ps(py.data() + i), cy);
      const __m128 dz = _mm_sub_ps(_mm_loadu_ps(pz.data() + i), cz);
      const __m128 nd =
          _mm_add_ps(_mm_add_ps(_mm_mul_ps(dx, dx), _mm_mul_ps(dy, dy)), _mm_mul_ps(dz, dz));
      const __m128 m = _mm_min_ps(nd, _mm_loadu_ps(d + i));
      _mm_storeu_ps(d + i, m);
      vmax = _mm_max_ps(vmax, m);
    }
    float lanes[4];
    _mm_storeu_ps(lanes, vmax);
    float mx = lanes[0];
    for (int j = 1; j < 4; ++j) mx = lanes[j] > mx ? lanes[j] : mx;
    const __m128 vm = _mm_set1_ps(mx);
    size_t best = 0;
    for (size_t i = 0; i < n4; i += 4) {
      const int mask = _mm_movemask_ps(_mm_cmpeq_ps(_mm_loadu_ps(d + i), vm));
      if (mask) {
        best = i + static_cast<size_t>(__builtin_ctz(static_cast<unsigned>(mask)));
        break;
      }
    }
    last = best;
    out.push_back(static_cast<int64_t>(last));
  }
}
#else
void fps_loop(std::vector<float>& px, std::vector<float>& py, std::vector<float>& pz, size_t count,
              size_t k, size_t start, std::vector<int64_t>& out) {
  std::vector<float> dist(count, std::numeric_limits<float>::infinity());
  float* d = dist.data();
  size_t last = start;
  for (size_t s = 1; s < k; ++s) {
    const float cx = px[last], cy = py[last], cz = pz[last];
    for (size_t i = 0; i < count; ++i) {  // running minimum of the squared distance
      const float dx = px[i] - cx, dy = py[i] - cy, dz = pz[i] - cz;
      const float nd = (dx * dx + dy * dy) + dz * dz;
      d[i] = nd < d[i] ? nd : d[i];
    }
    size_t best = 0;  // first index of the maximum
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
}
#endif

}  // namespace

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
  out.push_back(static_cast<int64_t>(start));
  fps_loop(px, py, pz, count, k, start, out);
  return out;
}

}  // namespace vecset::geometry
