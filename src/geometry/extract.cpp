#include "geometry/extract.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <utility>

#include "core/clock.h"
#include "core/error.h"
#include "core/log.h"

namespace vecset::geometry {
namespace {

// Streams points to the field in batches and scatters the answers into a grid.
class Querier {
 public:
  Querier(const FieldFn& field, ScalarGrid& grid, int64_t batch)
      : field_(field), grid_(grid), batch_(batch) {
    xyz_.reserve(size_t(batch) * 3);
    idx_.reserve(size_t(batch));
    out_.resize(size_t(batch));
  }
  void add(int64_t i, int64_t j, int64_t k) {
    const Vec3 p = grid_.point(i, j, k);
    xyz_.insert(xyz_.end(), {p.x(), p.y(), p.z()});
    idx_.push_back(grid_.index(i, j, k));
    if (static_cast<int64_t>(idx_.size()) == batch_) flush();
  }
  void flush() {
    const int64_t n = static_cast<int64_t>(idx_.size());
    if (n == 0) return;
    const auto t0 = Clock::now();
    field_(xyz_.data(), n, out_.data());
    seconds += seconds_since(t0);
    for (int64_t q = 0; q < n; ++q) grid_.values[idx_[q]] = out_[q];
    queries += n;
    xyz_.clear();
    idx_.clear();
  }
  int64_t queries = 0;
  double seconds = 0;

 private:
  const FieldFn& field_;
  ScalarGrid& grid_;
  int64_t batch_;
  std::vector<float> xyz_;
  std::vector<int64_t> idx_;
  std::vector<float> out_;
};

ScalarGrid empty_grid(int cells, float bmin, float bmax) {
  ScalarGrid g;
  const int64_t n = int64_t(cells) + 1;
  g.dims = {n, n, n};
  const float h = (bmax - bmin) / float(cells);
  g.origin = Vec3(bmin, bmin, bmin);
  g.spacing = Vec3(h, h, h);
  g.values.assign(size_t(n * n * n), std::numeric_limits<float>::quiet_NaN());
  return g;
}

// In-place 3x3x3 box dilation (a voxel is set when any voxel within Chebyshev distance 1 is set),
// as three separable passes over contiguous runs. Out-of-range voxels count as unset.
void dilate(std::vector<uint8_t>& m, int64_t n, std::vector<uint8_t>& tmp) {
  tmp.resize(m.size());
  const int64_t plane = n * n;
  auto or3 = [](uint8_t* dst, const uint8_t* a, const uint8_t* b, const uint8_t* c, int64_t len) {
    for (int64_t q = 0; q < len; ++q) dst[q] = a[q] | b[q] | c[q];
  };
  // Along i (stride n * n): whole planes.
  for (int64_t i = 0; i < n; ++i) {
    const uint8_t* mid = m.data() + i * plane;
    or3(tmp.data() + i * plane, mid, i > 0 ? mid - plane : mid, i + 1 < n ? mid + plane : mid,
        plane);
  }
  // Along j (stride n): whole rows.
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < n; ++j) {
      const uint8_t* mid = tmp.data() + i * plane + j * n;
      or3(m.data() + i * plane + j * n, mid, j > 0 ? mid - n : mid, j + 1 < n ? mid + n : mid, n);
    }
  // Along k (stride 1).
  for (int64_t r = 0; r < plane; ++r) {
    const uint8_t* src = m.data() + r * n;
    uint8_t* dst = tmp.data() + r * n;
    if (n == 1) {
      dst[0] = src[0];
      continue;
    }
    dst[0] = src[0] | src[1];
    for (int64_t k = 1; k + 1 < n; ++k) dst[k] = src[k - 1] | src[k] | src[k + 1];
    dst[n - 1] = src[n - 2] | src[n - 1];
  }
  m.swap(tmp);
}

int sign_of(float v) {
  return (v > 0) - (v < 0);
}

// Near-surface mark of a grid (spec §4.1 step 3a), relative to iso.
std::vector<uint8_t> near_surface(const ScalarGrid& g, float iso, float band) {
  const int64_t n = g.dims[0];
  std::vector<uint8_t> mark(g.values.size(), 0);
  const float* v = g.values.data();
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < n; ++j)
      for (int64_t k = 0; k < n; ++k) {
        const int64_t idx = g.index(i, j, k);
        const float c = v[idx];
        if (std::isnan(c)) continue;
        const float d = c - iso;
        if (std::fabs(d) < band) {
          mark[idx] = 1;
          continue;
        }
        const int s = sign_of(d);
        const int64_t nb[6] = {i > 0 ? idx - n * n : idx, i + 1 < n ? idx + n * n : idx,
                               j > 0 ? idx - n : idx,     j + 1 < n ? idx + n : idx,
                               k > 0 ? idx - 1 : idx,     k + 1 < n ? idx + 1 : idx};
        for (int q = 0; q < 6; ++q) {
          const float w = v[nb[q]];
          if (!std::isnan(w) && sign_of(w - iso) != s) {
            mark[idx] = 1;
            break;
          }
        }
      }
  return mark;
}

int next_pow2(int x) {
  int p = 1;
  while (p < x) p <<= 1;
  return p;
}

}  // namespace

float refine_margin(const ExtractOptions& o) {
  const auto& res = o.resolutions;
  const int levels = static_cast<int>(res.size());
  auto h = [&](int l) { return (o.bound_max - o.bound_min) / float(res[size_t(l)]); };
  float m = 0;
  // Level 1's marks come from the dense level 0, the same everywhere; from level 2 on, a level's
  // marks read the partial level below it.
  for (int l = 2; l < levels; ++l) {
    const bool last = l + 1 == levels;
    m += h(l - 1) * (last ? 1.f : 3.f) + h(l) * (last ? 2.f : 1.f);
  }
  return m + std::sqrt(3.f) * h(levels - 1);
}

std::vector<int> flash_ladder(int depth) {
  VECSET_CHECK(depth >= 6, ErrorCode::kUsage, "flash_ladder: octree depth ", depth,
               " is below 6 (the ladder starts at 63 cells)");
  std::vector<int> r;
  for (int k = 0; k <= depth - 6; ++k) r.push_back(63 << k);
  return r;
}

ScalarGrid sample_dense(const FieldFn& field, int cells, float bmin, float bmax, int64_t batch,
                        int64_t* queries) {
  VECSET_CHECK(cells >= 1, ErrorCode::kUsage, "sample_dense: cells must be >= 1, got ", cells);
  VECSET_CHECK(bmax > bmin, ErrorCode::kUsage, "sample_dense: empty box [", bmin, ", ", bmax, "]");
  VECSET_CHECK(batch >= 1, ErrorCode::kUsage, "sample_dense: batch must be >= 1, got ", batch);
  ScalarGrid g = empty_grid(cells, bmin, bmax);
  Querier q(field, g, batch);
  const int64_t n = g.dims[0];
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < n; ++j)
      for (int64_t k = 0; k < n; ++k) q.add(i, j, k);
  q.flush();
  if (queries) *queries = q.queries;
  return g;
}

ExtractResult extract_mesh(const FieldFn& field, const ExtractOptions& opt) {
  const auto& res = opt.resolutions;
  VECSET_CHECK(!res.empty(), ErrorCode::kUsage, "extract_mesh: the resolution ladder is empty");
  VECSET_CHECK(res[0] >= 2, ErrorCode::kUsage, "extract_mesh: first resolution ", res[0],
               " is below 2 cells");
  for (size_t l = 1; l < res.size(); ++l)
    VECSET_CHECK(res[l] == 2 * res[l - 1], ErrorCode::kUsage, "extract_mesh: resolution ", res[l],
                 " at level ", l, " must be twice the previous one (", res[l - 1], ")");
  VECSET_CHECK(opt.bound_max > opt.bound_min, ErrorCode::kUsage, "extract_mesh: empty box [",
               opt.bound_min, ", ", opt.bound_max, "]");
  VECSET_CHECK(opt.batch >= 1, ErrorCode::kUsage, "extract_mesh: batch must be >= 1, got ",
               opt.batch);

  ExtractResult out;
  const auto t_all = Clock::now();
  log::Progress progress("extract", static_cast<long>(res.size()) + 1, 0.0);

  // Level 0: dense.
  auto t0 = Clock::now();
  ScalarGrid grid = empty_grid(res[0], opt.bound_min, opt.bound_max);
  {
    Querier q(field, grid, opt.batch);
    const int64_t n = grid.dims[0];
    for (int64_t i = 0; i < n; ++i)
      for (int64_t j = 0; j < n; ++j)
        for (int64_t k = 0; k < n; ++k) q.add(i, j, k);
    q.flush();
    out.queries += q.queries;
    out.query_seconds += q.seconds;
    out.levels.push_back({res[0], q.queries, seconds_since(t0)});
  }
  progress.step(1, str(res[0], " cells, ", out.levels.back().queries, " queries"));
  std::vector<uint8_t> first_marks = near_surface(grid, opt.iso, opt.band);
  out.first_level_surface =
      std::find(first_marks.begin(), first_marks.end(), uint8_t{1}) != first_marks.end();

  std::vector<uint8_t> tmp;
  for (size_t l = 1; l < res.size(); ++l) {
    t0 = Clock::now();
    const bool last = l + 1 == res.size();
    const int64_t nc = grid.dims[0];
    std::vector<uint8_t> mc =
        l == 1 ? std::move(first_marks) : near_surface(grid, opt.iso, opt.band);
    if (!last) {
      dilate(mc, nc, tmp);
      dilate(mc, nc, tmp);
    }
    ScalarGrid fine = empty_grid(res[l], opt.bound_min, opt.bound_max);
    const int64_t nf = fine.dims[0];
    std::vector<uint8_t> mf(size_t(nf * nf * nf), 0);
    for (int64_t i = 0; i < nc; ++i)
      for (int64_t j = 0; j < nc; ++j)
        for (int64_t k = 0; k < nc; ++k)
          if (mc[grid.index(i, j, k)]) mf[fine.index(2 * i, 2 * j, 2 * k)] = 1;
    std::vector<uint8_t>().swap(mc);
    dilate(mf, nf, tmp);
    if (last) dilate(mf, nf, tmp);
    {
      ScalarGrid().values.swap(grid.values);  // release the coarse grid
      Querier q(field, fine, opt.batch);
      const auto& where = opt.refine_where;
      for (int64_t i = 0; i < nf; ++i)
        for (int64_t j = 0; j < nf; ++j)
          for (int64_t k = 0; k < nf; ++k)
            if (mf[fine.index(i, j, k)] && (!where || where(fine.point(i, j, k)))) q.add(i, j, k);
      q.flush();
      out.queries += q.queries;
      out.query_seconds += q.seconds;
      out.levels.push_back({res[l], q.queries, seconds_since(t0)});
    }
    grid = std::move(fine);
    progress.step(static_cast<long>(l) + 1,
                  str(res[l], " cells, ", out.levels.back().queries, " queries"));
  }
  std::vector<uint8_t>().swap(tmp);

  t0 = Clock::now();
  out.mesh = marching_cubes(grid, opt.iso, &out.marching);
  out.marching_seconds = seconds_since(t0);
  if (opt.reference_scale) {
    const int cells = res.back();
    const float s = float(cells) / float(next_pow2(cells));
    const Vec3 lo(opt.bound_min, opt.bound_min, opt.bound_min);
    for (auto& v : out.mesh.vertices) v = lo + s * (v - lo);
  }
  out.seconds = seconds_since(t_all);
  progress.step(static_cast<long>(res.size()) + 1,
                str(out.mesh.vertices.size(), " vertices, ", out.mesh.faces.size(), " faces, ",
                    out.queries, " queries"));
  return out;
}

}  // namespace vecset::geometry
