#include "toy/mesher.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <utility>

namespace {
using namespace vecset::toy;
using vecset::geometry::Mesh;

constexpr double kPi = 3.14159265358979;

Shape single(const Primitive& p) {
  Shape s;
  s.family = "test";
  s.parts.push_back(Part{"only", p, Vec3(0.2f, 0.4f, 0.6f)});
  return s;
}

// Every undirected edge is used by exactly two faces, once in each direction (closed, oriented).
bool closed_and_oriented(const Mesh& m) {
  std::map<std::pair<int, int>, int> directed;
  for (const auto& f : m.faces)
    for (int k = 0; k < 3; ++k) directed[{f[k], f[(k + 1) % 3]}]++;
  for (const auto& [e, n] : directed) {
    if (n != 1) return false;
    auto it = directed.find({e.second, e.first});
    if (it == directed.end() || it->second != 1) return false;
  }
  return true;
}

TEST(UnitToyMesher, SphereMeshIsClosedOnTheSurfaceWithTheRightVolume) {
  Primitive p;
  p.type = PrimitiveType::kSphere;
  p.radius = 0.6f;
  p.center = Vec3(0.05f, -0.03f, 0.02f);
  const Shape s = single(p);
  std::vector<int> parts;
  MeshOptions mo;
  mo.resolution = 48;
  const Mesh m = mesh_shape(s, mo, &parts);
  ASSERT_FALSE(m.empty());
  EXPECT_TRUE(closed_and_oriented(m));
  for (const auto& v : m.vertices) EXPECT_NEAR(s.sdf(v), 0.f, 1e-5f);
  const double vol = vecset::geometry::signed_volume(m);
  EXPECT_NEAR(vol, 4.0 / 3.0 * kPi * 0.216, 0.01 * 4.0 / 3.0 * kPi * 0.216);
  ASSERT_EQ(parts.size(), m.vertices.size());
  ASSERT_TRUE(m.has_colors());
  EXPECT_EQ(m.colors[0], Vec3(0.2f, 0.4f, 0.6f));
}

TEST(UnitToyMesher, BoxKeepsSharpEdgesAndCorners) {
  Primitive p;
  p.type = PrimitiveType::kBox;
  p.half = Vec3(0.5f, 0.3f, 0.4f);
  p.rotation = rotation_ypr(0.3f, 0.f, 0.f);
  const Shape s = single(p);
  MeshOptions mo;
  mo.resolution = 40;
  const Mesh m = mesh_shape(s, mo);
  EXPECT_TRUE(closed_and_oriented(m));
  EXPECT_NEAR(vecset::geometry::signed_volume(m), 8 * 0.5 * 0.3 * 0.4, 0.005);
  // Each of the 8 corners has a mesh vertex within a small fraction of a cell.
  for (int c = 0; c < 8; ++c) {
    const Vec3 local((c & 1) ? 0.5f : -0.5f, (c & 2) ? 0.3f : -0.3f, (c & 4) ? 0.4f : -0.4f);
    const Vec3 corner = p.rotation * local;
    float best = 1e9f;
    for (const auto& v : m.vertices) best = std::min(best, (v - corner).norm());
    EXPECT_LT(best, 0.01f) << "corner " << c;
  }
  // Without the quadric fit the corners are cut off.
  mo.sharp = false;
  const Mesh blunt = mesh_shape(s, mo);
  float worst = 0.f;
  for (int c = 0; c < 8; ++c) {
    const Vec3 corner =
        p.rotation * Vec3((c & 1) ? 0.5f : -0.5f, (c & 2) ? 0.3f : -0.3f, (c & 4) ? 0.4f : -0.4f);
    float best = 1e9f;
    for (const auto& v : blunt.vertices) best = std::min(best, (v - corner).norm());
    worst = std::max(worst, best);
  }
  EXPECT_GT(worst, 0.01f);
}

TEST(UnitToyMesher, ShapesMeshDeterministicallyWithPartLabels) {
  const Shape s = generate_shape("table", 4);
  std::vector<int> pa, pb;
  const Mesh a = mesh_shape(s, {}, &pa), b = mesh_shape(s, {}, &pb);
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  EXPECT_EQ(a.faces.size(), b.faces.size());
  for (size_t i = 0; i < a.vertices.size(); ++i) ASSERT_EQ(a.vertices[i], b.vertices[i]);
  EXPECT_EQ(pa, pb);
  std::vector<int> count(s.parts.size(), 0);
  for (int p : pa) count[p]++;
  for (size_t i = 0; i < count.size(); ++i) EXPECT_GT(count[i], 0) << s.parts[i].name;
  for (size_t v = 0; v < a.vertices.size(); ++v) EXPECT_EQ(a.colors[v], s.parts[pa[v]].color);
  EXPECT_GT(vecset::geometry::signed_volume(a), 0.0);
}

TEST(UnitToyMesher, ProjectionLandsOnTheZeroSet) {
  const Shape s = generate_shape("robot", 2);
  Vec3 p(0.3f, 0.2f, 0.1f);
  EXPECT_TRUE(project_to_surface(s, p));
  EXPECT_NEAR(s.sdf(p), 0.f, 1e-6f);
}

}  // namespace
