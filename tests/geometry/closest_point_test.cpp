#include "geometry/closest_point.h"

#include <gtest/gtest.h>

#include <random>

#include "geometry/primitives.h"

namespace {
using namespace vecset::geometry;

TEST(UnitClosestPoint, TriangleRegions) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  Vec2 bc;
  // Face interior: projection.
  EXPECT_TRUE(
      closest_point_on_triangle(Vec3(0.2f, 0.3f, 2), a, b, c, &bc).isApprox(Vec3(0.2f, 0.3f, 0)));
  EXPECT_TRUE(bc.isApprox(Vec2(0.2f, 0.3f)));
  // Vertex regions.
  EXPECT_EQ(closest_point_on_triangle(Vec3(-1, -1, 0.5f), a, b, c, &bc), a);
  EXPECT_EQ(closest_point_on_triangle(Vec3(2, -0.5f, 0), a, b, c, &bc), b);
  EXPECT_TRUE(bc.isApprox(Vec2(1, 0)));
  // Edge b-c: the point (1, 1, 0) projects to its midpoint.
  EXPECT_TRUE(closest_point_on_triangle(Vec3(1, 1, 0), a, b, c, &bc).isApprox(Vec3(0.5f, 0.5f, 0)));
  EXPECT_TRUE(bc.isApprox(Vec2(0.5f, 0.5f)));
  // Edge a-b.
  EXPECT_TRUE(
      closest_point_on_triangle(Vec3(0.7f, -3, 1), a, b, c, &bc).isApprox(Vec3(0.7f, 0, 0)));
}

TEST(UnitClosestPoint, BoxDistancesAreAnalytic) {
  const SurfaceLocator loc(make_box(Vec3(-1, -1, -1), Vec3(1, 1, 1)));
  EXPECT_NEAR(loc.closest(Vec3(3, 0.2f, -0.4f)).distance, 2.f, 1e-6f);
  EXPECT_NEAR(loc.closest(Vec3(0.5f, 0, 0)).distance, 0.5f, 1e-6f);  // inside: to the +x face
  EXPECT_NEAR(loc.closest(Vec3(2, 2, 2)).distance, std::sqrt(3.f), 1e-6f);
  const ClosestPoint cp = loc.closest(Vec3(0.1f, 5, 0.2f));
  EXPECT_TRUE(cp.point.isApprox(Vec3(0.1f, 1, 0.2f)));
}

TEST(UnitClosestPoint, BvhMatchesBruteForceAndBarycentricsReproduceThePoint) {
  const Mesh m = make_icosphere(3);
  const SurfaceLocator loc(m);
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> u(-1.6f, 1.6f);
  std::vector<Vec3> pts(400);
  for (auto& p : pts) p = Vec3(u(rng), u(rng), u(rng));
  const auto res = loc.closest(pts);
  const auto dist = loc.distances(pts);
  for (size_t i = 0; i < pts.size(); ++i) {
    float best = 1e9f;
    for (size_t f = 0; f < m.faces.size(); ++f) {
      Vec2 bc;
      const Tri& t = m.faces[f];
      const Vec3 q = closest_point_on_triangle(pts[i], m.vertices[t[0]], m.vertices[t[1]],
                                               m.vertices[t[2]], &bc);
      best = std::min(best, (q - pts[i]).norm());
    }
    EXPECT_FLOAT_EQ(res[i].distance, best);
    EXPECT_EQ(dist[i], res[i].distance);
    // Near the unit sphere's distance | |p| - 1 | (the facets sit at most 0.3% inside).
    EXPECT_NEAR(res[i].distance, std::abs(pts[i].norm() - 1.f), 0.01f);
    const Tri& t = m.faces[res[i].face];
    const Vec2 b = res[i].barycentrics;
    const Vec3 q = (1 - b.x() - b.y()) * m.vertices[t[0]] + b.x() * m.vertices[t[1]] +
                   b.y() * m.vertices[t[2]];
    EXPECT_LT((q - res[i].point).norm(), 1e-5f);
  }
}

// Embree's point query (where the build has it) and our BVH give the same answer, ties included:
// a grid of points over a triangulated grid meets shared vertices and edges, where several faces
// are at the very same distance and the lowest face index must win in both.
TEST(UnitClosestPoint, EmbreeAndOwnBvhAgreeExactlyTiesIncluded) {
  Mesh m;
  const int n = 12;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) m.vertices.emplace_back(float(x) / n, float(y) / n, 0.f);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const int a = y * (n + 1) + x;
      m.faces.push_back(Tri(a, a + 1, a + n + 2));
      m.faces.push_back(Tri(a, a + n + 2, a + n + 1));
    }
  const Mesh sphere = make_icosphere(3);
  for (const Mesh* mesh : std::vector<const Mesh*>{&m, &sphere}) {
    const SurfaceLocator with(*mesh), without(*mesh, false);
    EXPECT_FALSE(without.uses_embree());
    std::vector<Vec3> pts;
    for (int i = -4; i <= 2 * n + 4; ++i)
      for (int j = -4; j <= 2 * n + 4; ++j)
        pts.emplace_back(float(i) / (2 * n), float(j) / (2 * n), float((i + j) % 3) * 0.1f);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(-1.5f, 1.5f);
    for (int k = 0; k < 500; ++k) pts.emplace_back(u(rng), u(rng), u(rng));
    const auto a = with.closest(pts), b = without.closest(pts);
    for (size_t i = 0; i < pts.size(); ++i) {
      EXPECT_EQ(a[i].distance, b[i].distance) << i;
      EXPECT_EQ(a[i].face, b[i].face) << i;
      EXPECT_EQ(a[i].barycentrics, b[i].barycentrics) << i;
    }
  }
}

}  // namespace
