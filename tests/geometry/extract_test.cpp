#include "geometry/extract.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <utility>

#include "core/error.h"
#include "expect_error.h"
#include "geometry/marching.h"

namespace {
using vecset::geometry::extract_mesh;
using vecset::geometry::ExtractOptions;
using vecset::geometry::FieldFn;
using vecset::geometry::marching_cubes;
using vecset::geometry::Mesh;
using vecset::geometry::ScalarGrid;
using vecset::geometry::Vec3;

constexpr double kPi = 3.14159265358979323846;

// Every directed edge occurs once and its reverse occurs once: closed, oriented, manifold edges.
bool watertight(const Mesh& m, int64_t* boundary_edges = nullptr) {
  std::map<std::pair<int, int>, int> directed;
  for (const auto& f : m.faces)
    for (int e = 0; e < 3; ++e) ++directed[{f[e], f[(e + 1) % 3]}];
  bool ok = true;
  int64_t open = 0;
  for (const auto& [edge, count] : directed) {
    if (count != 1) ok = false;
    auto it = directed.find({edge.second, edge.first});
    if (it == directed.end()) {
      ++open;
      ok = false;
    } else if (it->second != 1) {
      ok = false;
    }
  }
  if (boundary_edges) *boundary_edges = open;
  return ok;
}

ScalarGrid grid_of(int cells, float lo, float hi, const std::function<float(const Vec3&)>& f) {
  ScalarGrid g;
  const int64_t n = cells + 1;
  g.dims = {n, n, n};
  const float h = (hi - lo) / cells;
  g.origin = Vec3(lo, lo, lo);
  g.spacing = Vec3(h, h, h);
  g.values.resize(size_t(n * n * n));
  for (int64_t i = 0; i < n; ++i)
    for (int64_t j = 0; j < n; ++j)
      for (int64_t k = 0; k < n; ++k) g.values[g.index(i, j, k)] = f(g.origin + h * Vec3(i, j, k));
  return g;
}

float sphere_sdf(const Vec3& p, const Vec3& c, float r) {
  return r - (p - c).norm();
}

// Exact signed distance of an axis-aligned box (positive inside).
float box_sdf(const Vec3& p, const Vec3& half) {
  const Vec3 q = p.cwiseAbs() - half;
  const float outside = q.cwiseMax(0.f).norm();
  const float inside = std::min(q.maxCoeff(), 0.f);
  return -(outside + inside);
}

FieldFn batched(const std::function<float(const Vec3&)>& f, int64_t* calls = nullptr) {
  return [f, calls](const float* xyz, int64_t n, float* out) {
    if (calls) ++*calls;
    for (int64_t q = 0; q < n; ++q) out[q] = f(Vec3(xyz[3 * q], xyz[3 * q + 1], xyz[3 * q + 2]));
  };
}

TEST(UnitMarchingTable, GeneratedCasesAreConsistent) {
  EXPECT_TRUE(vecset::geometry::marching_cubes_case(0).empty());
  EXPECT_TRUE(vecset::geometry::marching_cubes_case(255).empty());
  size_t max_tris = 0;
  for (int m = 1; m < 255; ++m) {
    const auto& tris = vecset::geometry::marching_cubes_case(m);
    EXPECT_FALSE(tris.empty()) << "case " << m;
    max_tris = std::max(max_tris, tris.size());
    for (const auto& t : tris)
      for (int e : t) EXPECT_TRUE(e >= 0 && e < 12);
  }
  // Standard marching cubes needs at most 5 triangles per cell.
  EXPECT_LE(max_tris, 5u);
  // A single inside corner 0: one triangle on the x, y and z edges at corner 0 (ids 0, 4, 8),
  // facing away from the corner.
  const auto& one = vecset::geometry::marching_cubes_case(1);
  ASSERT_EQ(one.size(), 1u);
  std::array<int, 3> t = one[0];
  std::sort(t.begin(), t.end());
  EXPECT_EQ(t, (std::array<int, 3>{0, 4, 8}));
  ScalarGrid g;
  g.dims = {2, 2, 2};
  g.values = {1, -1, -1, -1, -1, -1, -1, -1};  // only (0, 0, 0) inside
  Mesh m = marching_cubes(g);
  ASSERT_EQ(m.faces.size(), 1u);
  const Vec3 n = vecset::geometry::face_normal(m, 0);
  EXPECT_GT(n.dot(Vec3(1, 1, 1).normalized()), 0.99f);
  for (const auto& v : m.vertices) EXPECT_NEAR(v.sum(), 0.5f, 1e-6f);  // midpoints of the edges
}

TEST(UnitMarching, SphereIsAccurateClosedAndOutward) {
  const Vec3 c(0.05f, -0.02f, 0.03f);
  const float r = 0.7f;
  const int cells = 64;
  ScalarGrid g = grid_of(cells, -1.f, 1.f, [&](const Vec3& p) { return sphere_sdf(p, c, r); });
  Mesh m = marching_cubes(g);
  ASSERT_GT(m.faces.size(), 1000u);
  const float h = 2.f / cells;
  float max_err = 0;
  for (const auto& v : m.vertices) max_err = std::max(max_err, std::fabs((v - c).norm() - r));
  EXPECT_LT(max_err, 0.1f * h);  // chords of a smooth SDF: error O(h^2)
  const double vol = vecset::geometry::signed_volume(m);
  EXPECT_GT(vol, 0);
  EXPECT_NEAR(vol, 4.0 / 3.0 * kPi * r * r * r, 0.005 * 4.0 / 3.0 * kPi * r * r * r);
  EXPECT_TRUE(watertight(m));
}

TEST(UnitMarching, BoxIsAccurateAndClosed) {
  const Vec3 half(0.5f, 0.3f, 0.4f);
  const int cells = 50;
  ScalarGrid g = grid_of(cells, -0.77f, 0.83f, [&](const Vec3& p) { return box_sdf(p, half); });
  Mesh m = marching_cubes(g);
  const float h = 1.6f / cells;
  float max_err = 0;
  for (const auto& v : m.vertices) max_err = std::max(max_err, std::fabs(box_sdf(v, half)));
  EXPECT_LT(max_err, 0.5f * h);
  const double exact = 8.0 * half.x() * half.y() * half.z();
  const double vol = vecset::geometry::signed_volume(m);
  EXPECT_NEAR(vol, exact, 0.02 * exact);
  EXPECT_TRUE(watertight(m));
}

TEST(UnitMarching, AmbiguousSaddlesStayWatertight) {
  // A noisy field has many ambiguous faces; the surface must still close wherever it does not
  // leave the grid.
  const int cells = 24;
  uint32_t s = 12345;
  auto rnd = [&s] {
    s = s * 1664525u + 1013904223u;
    return float(s >> 8) / float(1 << 24) - 0.5f;
  };
  ScalarGrid g = grid_of(cells, -1.f, 1.f, [&](const Vec3& p) {
    const bool border = (p.cwiseAbs().maxCoeff() > 0.99f);
    return border ? -1.f : rnd();
  });
  Mesh m = marching_cubes(g);
  ASSERT_GT(m.faces.size(), 1000u);
  EXPECT_TRUE(watertight(m));
  EXPECT_GT(vecset::geometry::signed_volume(m), 0);
}

TEST(UnitMarching, NanCellsProduceNoFaces) {
  const int cells = 32;
  ScalarGrid g = grid_of(cells, -1.f, 1.f, [](const Vec3& p) {
    if (p.x() > 0.3f) return std::numeric_limits<float>::quiet_NaN();
    return 0.6f - p.norm();
  });
  Mesh m = marching_cubes(g);
  ASSERT_FALSE(m.faces.empty());
  const float h = 2.f / cells;
  for (const auto& v : m.vertices) EXPECT_LE(v.x(), 0.3f - 0.05f * h);  // last known plane: 0.25
  int64_t open = 0;
  EXPECT_FALSE(watertight(m, &open));
  EXPECT_GT(open, 0);
}

TEST(UnitMarching, RejectsBadGrids) {
  ScalarGrid g;
  g.dims = {2, 2, 2};
  g.values.assign(7, 0.f);
  EXPECT_EQ(vecset::testing::code_of([&] { marching_cubes(g); }), vecset::ErrorCode::kShape);
}

TEST(UnitExtract, FlashLadderMatchesReference) {
  EXPECT_EQ(vecset::geometry::flash_ladder(9), (std::vector<int>{63, 126, 252, 504}));
  EXPECT_EQ(vecset::geometry::flash_ladder(8), (std::vector<int>{63, 126, 252}));
  EXPECT_THROW(vecset::geometry::flash_ladder(5), vecset::Error);
}

TEST(UnitExtract, CoarseToFineMatchesDenseWithFarFewerQueries) {
  const Vec3 c(0.1f, 0.f, -0.05f);
  auto f = [&](const Vec3& p) { return sphere_sdf(p, c, 0.6f); };
  ExtractOptions dense;
  dense.resolutions = {124};
  dense.band = 0.f;
  ExtractOptions ctf = dense;
  ctf.resolutions = {31, 62, 124};
  int64_t calls = 0;
  ctf.batch = 10000;
  auto rd = extract_mesh(batched(f), dense);
  auto rc = extract_mesh(batched(f, &calls), ctf);
  EXPECT_EQ(rd.queries, 125 * 125 * 125);
  ASSERT_EQ(rc.levels.size(), 3u);
  EXPECT_EQ(rc.levels[0].queries, 32 * 32 * 32);
  EXPECT_EQ(rc.queries, rc.levels[0].queries + rc.levels[1].queries + rc.levels[2].queries);
  EXPECT_EQ(calls, (rc.levels[0].queries + 9999) / 10000 + (rc.levels[1].queries + 9999) / 10000 +
                       (rc.levels[2].queries + 9999) / 10000);
  EXPECT_LT(rc.queries, rd.queries / 4);
  // The band holds every surface cell, so the surface is the dense one, vertex for vertex.
  EXPECT_EQ(rc.mesh.faces.size(), rd.mesh.faces.size());
  EXPECT_EQ(rc.mesh.vertices.size(), rd.mesh.vertices.size());
  EXPECT_NEAR(vecset::geometry::signed_volume(rc.mesh), vecset::geometry::signed_volume(rd.mesh),
              1e-6);
  EXPECT_TRUE(watertight(rc.mesh));
  const double exact = 4.0 / 3.0 * kPi * 0.6 * 0.6 * 0.6;
  EXPECT_NEAR(vecset::geometry::signed_volume(rc.mesh), exact, 0.003 * exact);
  float max_err = 0;
  for (const auto& v : rc.mesh.vertices) max_err = std::max(max_err, std::fabs(f(v)));
  EXPECT_LT(max_err, 0.1f * 2.01f / 124);
  EXPECT_GT(rc.marching.nan_cells, 0);  // unknown voxels away from the surface
}

TEST(UnitExtract, QueryCountsFollowTheReferenceBandAndDilation) {
  // A plane x = -0.06 on the ladder 8 -> 16 -> 32 over [-1.005, 1.005]: every mark depends on the
  // x index only, so each level queries whole index planes (17^2 or 33^2 points each).
  auto f = [](const Vec3& p) { return -0.06f - p.x(); };
  ExtractOptions opt;
  opt.resolutions = {8, 16, 32};
  opt.band = 0.f;
  auto r = extract_mesh(batched(f), opt);
  ASSERT_EQ(r.levels.size(), 3u);
  // Level 0: 9^3. Sign change at coarse x-index 3|4, dilated twice: 1..6; fine 2..12 even,
  // dilated once: 1..13 -> 13 planes.
  EXPECT_EQ(r.levels[0].queries, 9 * 9 * 9);
  EXPECT_EQ(r.levels[1].queries, 13 * 17 * 17);
  // Level 1: sign change at 7|8 (the border of the known slab does not count); last level, no
  // coarse dilation: fine 14 and 16, dilated twice: 12..18 -> 7 planes.
  EXPECT_EQ(r.levels[2].queries, 7 * 33 * 33);
  for (const auto& v : r.mesh.vertices) ASSERT_NEAR(v.x(), -0.06f, 1e-5f);

  // |value| < band marks too: level 0 marks x-index 2..5 -> dilated 0..7 -> fine 0..15;
  // level 1 marks 4..11 -> fine 8..22 -> dilated twice 6..24.
  opt.band = 0.5f;
  r = extract_mesh(batched(f), opt);
  EXPECT_EQ(r.levels[1].queries, 16 * 17 * 17);
  EXPECT_EQ(r.levels[2].queries, 19 * 33 * 33);
  EXPECT_EQ(r.queries, 9 * 9 * 9 + 16 * 17 * 17 + 19 * 33 * 33);
}

TEST(UnitExtract, RefiningOnlyWhereAskedKeepsTheWholeExtractionInsideTheMargin) {
  // A wavy sphere with a wide band (as a decoder's field: many marks near the surface) on a
  // four-level ladder, refined only at x < 0.1.
  auto f = [](const Vec3& p) {
    return 0.4f * (sphere_sdf(p, Vec3(0.05f, 0.f, 0.f), 0.62f) +
                   0.05f * std::sin(9.f * p.x()) * std::sin(7.f * p.y() + 1.f));
  };
  ExtractOptions whole;
  whole.resolutions = {15, 30, 60, 120};
  whole.band = 0.02f;
  whole.batch = 4096;
  ExtractOptions part = whole;
  const float border = 0.1f;
  part.refine_where = [&](const Vec3& p) { return p.x() < border; };
  const auto rw = extract_mesh(batched(f), whole);
  const auto rp = extract_mesh(batched(f), part);
  EXPECT_LT(rp.queries, rw.queries * 3 / 4);
  EXPECT_EQ(rp.levels[0].queries, rw.levels[0].queries);  // the first level is dense
  // h = 2.01 / (15, 30, 60, 120): 3 h_1 + h_2 at level 2, h_2 + 2 h_3 at the last, a diagonal.
  const float h1 = 2.01f / 30, h2 = 2.01f / 60, h3 = 2.01f / 120;
  EXPECT_NEAR(vecset::geometry::refine_margin(part), 3 * h1 + 2 * h2 + 2 * h3 + std::sqrt(3.f) * h3,
              1e-5f);
  const float inner = border - vecset::geometry::refine_margin(part);
  using Face = std::array<float, 9>;
  auto faces_below = [](const Mesh& m, float x) {
    std::vector<Face> out;
    for (const auto& t : m.faces) {
      Face k;
      bool in = true;
      for (int c = 0; c < 3; ++c) {
        const Vec3& v = m.vertices[t[c]];
        in = in && v.x() < x;
        for (int d = 0; d < 3; ++d) k[3 * c + d] = v[d];
      }
      if (in) out.push_back(k);
    }
    return out;
  };
  const auto a = faces_below(rw.mesh, inner), b = faces_below(rp.mesh, inner);
  ASSERT_GT(a.size(), 1000u);
  EXPECT_EQ(a, b);  // the same triangles, bit for bit and in the same order
  // Nothing past the border is queried at the last level, so no face reaches it.
  for (const auto& v : rp.mesh.vertices) ASSERT_LT(v.x(), border);
  EXPECT_GT(faces_below(rw.mesh, 2.f).size(), faces_below(rp.mesh, 2.f).size());
  // The dense first level tells a surface outside the region from no surface at all.
  EXPECT_TRUE(rp.first_level_surface);
  part.refine_where = [](const Vec3&) { return false; };
  const auto outside = extract_mesh(batched(f), part);
  EXPECT_TRUE(outside.mesh.empty());
  EXPECT_TRUE(outside.first_level_surface);
  EXPECT_FALSE(extract_mesh(batched([](const Vec3&) { return -1.f; }), part).first_level_surface);
}

TEST(UnitExtract, BoxThroughTheBandAndReferenceScale) {
  const Vec3 half(0.45f, 0.25f, 0.35f);
  auto f = [&](const Vec3& p) { return box_sdf(p, half); };
  ExtractOptions opt;
  opt.resolutions = {31, 62, 124};
  opt.band = 0.02f;
  auto r = extract_mesh(batched(f), opt);
  EXPECT_TRUE(watertight(r.mesh));
  const double exact = 8.0 * half.x() * half.y() * half.z();
  EXPECT_NEAR(vecset::geometry::signed_volume(r.mesh), exact, 0.02 * exact);
  const float h = 2.01f / 124;
  for (const auto& v : r.mesh.vertices) ASSERT_LT(std::fabs(f(v)), 0.5f * h);

  // The reference maps index v to v / 128 * 2.01 - 1.005 on this 124-cell grid.
  opt.reference_scale = true;
  auto q = extract_mesh(batched(f), opt);
  ASSERT_EQ(q.mesh.vertices.size(), r.mesh.vertices.size());
  const float s = 124.f / 128.f;
  const Vec3 lo(-1.005f, -1.005f, -1.005f);
  for (size_t i = 0; i < r.mesh.vertices.size(); i += 97)
    EXPECT_LT((q.mesh.vertices[i] - (lo + s * (r.mesh.vertices[i] - lo))).norm(), 1e-5f);
  EXPECT_NEAR(vecset::geometry::signed_volume(q.mesh), exact * s * s * s, 0.02 * exact);
}

TEST(UnitExtract, RejectsNonDoublingLadder) {
  ExtractOptions opt;
  opt.resolutions = {32, 60};
  EXPECT_EQ(vecset::testing::code_of(
                [&] { extract_mesh(batched([](const Vec3&) { return 0.f; }), opt); }),
            vecset::ErrorCode::kUsage);
}

}  // namespace
