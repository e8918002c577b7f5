#include "geometry/sample.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "geometry/primitives.h"

namespace {
using namespace vecset::geometry;

constexpr double kPi = 3.14159265358979323846;

TEST(UnitSample, SphereSamplesLieOnItWithOutwardNormals) {
  const Mesh m = make_icosphere(4);  // 5120 faces
  const SurfaceSamples s = sample_surface(m, 20000, 7);
  ASSERT_EQ(s.size(), 20000u);
  // Flat facets: points lie slightly inside the unit sphere; normals ~ positions.
  double min_dot = 1;
  for (size_t i = 0; i < s.size(); ++i) {
    EXPECT_LE(s.points[i].norm(), 1.f + 1e-5f);
    EXPECT_GT(s.points[i].norm(), 0.99f);
    EXPECT_NEAR(s.normals[i].norm(), 1.f, 1e-5f);
    min_dot = std::min<double>(min_dot, s.normals[i].dot(s.points[i].normalized()));
  }
  EXPECT_GT(min_dot, 0.995);
  // The surface area of a 4-subdivision icosphere is within 0.5% of 4 pi.
  EXPECT_NEAR(surface_area(m), 4 * kPi, 0.005 * 4 * kPi);
}

TEST(UnitSample, AreaWeightedAndUniformWithinFaces) {
  // Two triangles of areas 1 and 3 in the plane z = 0.
  Mesh m;
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}, {3, 0, 0}, {6, 0, 0}, {3, 2, 0}};
  m.faces = {{0, 1, 2}, {3, 4, 5}};
  const int n = 40000;
  const SurfaceSamples s = sample_surface(m, n, 123);
  int on_big = 0;
  double mean_b1 = 0, mean_b2 = 0;
  for (int i = 0; i < n; ++i) {
    on_big += s.face_ids[i] == 1;
    const Vec2 b = s.barycentrics[i];
    EXPECT_GE(b.x(), 0.f);
    EXPECT_GE(b.y(), 0.f);
    EXPECT_LE(b.x() + b.y(), 1.f + 1e-6f);
    mean_b1 += b.x();
    mean_b2 += b.y();
    // Barycentrics reproduce the point.
    const Tri& t = m.faces[s.face_ids[i]];
    const Vec3 p = (1 - b.x() - b.y()) * m.vertices[t[0]] + b.x() * m.vertices[t[1]] +
                   b.y() * m.vertices[t[2]];
    EXPECT_LT((p - s.points[i]).norm(), 1e-5f);
    EXPECT_TRUE(s.normals[i].isApprox(Vec3(0, 0, 1)));
  }
  // Binomial(n, 0.75): sd = sqrt(n * 0.1875) ~ 87; allow 5 sd.
  EXPECT_NEAR(on_big, 0.75 * n, 5 * 87);
  // Uniform in a triangle: E[b1] = E[b2] = 1/3, sd of the mean ~ 0.236 / sqrt(n) = 0.0012.
  EXPECT_NEAR(mean_b1 / n, 1.0 / 3, 0.006);
  EXPECT_NEAR(mean_b2 / n, 1.0 / 3, 0.006);
}

TEST(UnitSample, DeterministicWithASeed) {
  const Mesh m = make_icosphere(2);
  const SurfaceSamples a = sample_surface(m, 5000, 42), b = sample_surface(m, 5000, 42);
  const SurfaceSamples c = sample_surface(m, 5000, 43);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.face_ids, b.face_ids);
  EXPECT_NE(a.points, c.points);
  // A prefix of a longer draw equals the shorter draw (stream consumed in point order).
  const SurfaceSamples d = sample_surface(m, 100, 42);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(d.points[i], a.points[i]);
}

TEST(UnitSample, ColoursAndInterleavedLayout) {
  Mesh m = make_box(Vec3(0, 0, 0), Vec3(1, 1, 1));
  m.colors.assign(m.vertices.size(), Vec3(0.2f, 0.4f, 0.6f));
  const SurfaceSamples s = sample_surface(m, 10, 1);
  for (const auto& c : sample_colors(m, s)) EXPECT_TRUE(c.isApprox(Vec3(0.2f, 0.4f, 0.6f)));
  const std::vector<float> pn = points_with_normals(s);
  ASSERT_EQ(pn.size(), 60u);
  EXPECT_EQ(pn[6 * 3 + 1], s.points[3].y());
  EXPECT_EQ(pn[6 * 3 + 5], s.normals[3].z());
}

TEST(UnitSample, RejectsEmptyOrFlatMeshes) {
  Mesh empty;
  EXPECT_THROW(sample_surface(empty, 10, 0), vecset::Error);
  Mesh flat;
  flat.vertices = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}};
  flat.faces = {{0, 1, 2}};
  EXPECT_THROW(sample_surface(flat, 10, 0), vecset::Error);
}

}  // namespace
