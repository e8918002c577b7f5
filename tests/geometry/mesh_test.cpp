// Unit: mesh helpers of geometry/mesh.h.
#include "geometry/mesh.h"

#include <gtest/gtest.h>

namespace {
using namespace vecset::geometry;

TEST(UnitMesh, ConcatenatedMeshesKeepEveryFaceAndColourWithItsOwnVertices) {
  Mesh a;
  a.vertices = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  a.faces = {Tri(0, 1, 2)};
  a.colors = {Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)};
  Mesh b;  // no colours: its base colour
  b.vertices = {Vec3(5, 0, 0), Vec3(6, 0, 0), Vec3(5, 1, 0), Vec3(6, 1, 0)};
  b.faces = {Tri(0, 1, 2), Tri(1, 3, 2)};
  b.base_color = {0.25f, 0.5f, 0.75f, 1.f};
  const Mesh c = concatenated({a, b});
  ASSERT_EQ(c.vertices.size(), 7u);
  ASSERT_EQ(c.faces.size(), 3u);
  EXPECT_EQ(c.faces[0], Tri(0, 1, 2));
  EXPECT_EQ(c.faces[1], Tri(3, 4, 5));
  EXPECT_EQ(c.faces[2], Tri(4, 6, 5));
  EXPECT_EQ(c.vertices[6], Vec3(6, 1, 0));
  ASSERT_TRUE(c.has_colors());
  EXPECT_EQ(c.colors[1], Vec3(0, 1, 0));
  EXPECT_EQ(c.colors[5], Vec3(0.25f, 0.5f, 0.75f));
  EXPECT_TRUE(concatenated({}).empty());
}

}  // namespace
