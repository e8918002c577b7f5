#include "geometry/frame.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>

#include "geometry/primitives.h"

namespace {
using namespace vecset::geometry;

constexpr float kPi = 3.14159265358979f;

TEST(UnitFrame, RotationsAreRightHanded) {
  // Counter-clockwise looking down the axis: x -> y about z, y -> z about x, z -> x about y.
  EXPECT_TRUE((rotation_z(kPi / 2) * Vec3(1, 0, 0)).isApprox(Vec3(0, 1, 0), 1e-6f));
  EXPECT_TRUE((rotation_x(kPi / 2) * Vec3(0, 1, 0)).isApprox(Vec3(0, 0, 1), 1e-6f));
  EXPECT_TRUE((rotation_y(kPi / 2) * Vec3(0, 0, 1)).isApprox(Vec3(1, 0, 0), 1e-6f));
}

TEST(UnitFrame, CameraDirectionConvention) {
  EXPECT_TRUE(camera_direction(0, 0).isApprox(Vec3(0, 0, 1)));               // front: +Z
  EXPECT_TRUE(camera_direction(kPi / 2, 0).isApprox(Vec3(1, 0, 0)));         // azimuth 90: +X
  EXPECT_TRUE(camera_direction(0, kPi / 2).isApprox(Vec3(0, 1, 0), 1e-6f));  // top
  const float el = 15.f * kPi / 180.f;
  const Vec3 c = camera_position(0, el, 1.8f);
  EXPECT_NEAR(c.norm(), 1.8f, 1e-6f);
  EXPECT_NEAR(c.y(), 1.8f * std::sin(el), 1e-6f);
  EXPECT_GT(c.z(), 0.f);
}

TEST(UnitFrame, ViewToFrontBringsTheCameraToPlusZWithUpKept) {
  for (float az : {0.f, 0.7f, -2.1f, 3.0f})
    for (float el : {0.f, 0.26f, -0.5f, 1.2f}) {
      const Eigen::Matrix3f R = view_to_front(az, el);
      EXPECT_TRUE((R * camera_direction(az, el)).isApprox(Vec3(0, 0, 1), 1e-5f)) << az << " " << el;
      // The camera's up vector (d/d(el) of the direction) maps to +Y.
      const Vec3 up = front_to_view(az, el) * Vec3(0, 1, 0);
      EXPECT_NEAR(up.dot(camera_direction(az, el)), 0.f, 1e-6f);
      EXPECT_TRUE((R * up).isApprox(Vec3(0, 1, 0), 1e-5f));
      EXPECT_TRUE((R * front_to_view(az, el)).isApprox(Eigen::Matrix3f::Identity(), 1e-6f));
      EXPECT_NEAR(R.determinant(), 1.f, 1e-6f);
    }
}

TEST(UnitFrame, VecsetEditRotationsMatchItsFormulas) {
  const float az = 0.4f, el = 0.3f;
  // source = Ry(-az) Rx(-el); reference = Ry(az) * source = Rx(-el).
  EXPECT_TRUE((rotation_y(az) * vecset_edit_source_rotation(az, el))
                  .isApprox(vecset_edit_reference_rotation(el), 1e-6f));
  EXPECT_TRUE(vecset_edit_source_rotation(0, 0).isApprox(Eigen::Matrix3f::Identity()));
}

TEST(UnitFrame, NormalizeFitsTheBoxAndInvertsExactly) {
  Mesh m = make_box(Vec3(-3, 1, 2), Vec3(5, 2, 2.5f));  // extent 8 x 1 x 0.5
  const Similarity T = normalize_mesh(m, 0.95f);
  EXPECT_FLOAT_EQ(T.scale, 2 * 0.95f / 8);
  const Mesh n = transformed(m, T);
  const Bounds b = bounds(n);
  EXPECT_NEAR(b.min.x(), -0.95f, 1e-6f);
  EXPECT_NEAR(b.max.x(), 0.95f, 1e-6f);
  EXPECT_TRUE(b.center().isZero(1e-6f));
  const Mesh back = transformed(n, T.inverse());
  for (size_t i = 0; i < m.vertices.size(); ++i)
    EXPECT_LT((back.vertices[i] - m.vertices[i]).cwiseAbs().maxCoeff(), 1e-6f * 5);
  EXPECT_EQ(back.faces, m.faces);  // no mirroring, winding unchanged
}

TEST(UnitFrame, SimilarityCompositionAndInverseRoundTrip) {
  Similarity A;
  A.scale = 1.7f;
  A.rotation = rotation_y(0.3f) * rotation_x(-1.1f);
  A.translation = Vec3(0.2f, -0.4f, 0.9f);
  Similarity B = bench_to_canonical() * rotation_transform(view_to_front(0.5f, 0.2f));
  const Similarity AB = A * B;
  const Similarity I = AB.inverse() * AB;
  const Vec3 pts[] = {{0.5f, -0.3f, 0.1f}, {-0.49f, 0.5f, 0.44f}, {0, 0, 0}};
  for (const Vec3& p : pts) {
    EXPECT_TRUE(AB.apply(p).isApprox(A.apply(B.apply(p)), 1e-6f));
    EXPECT_LT((AB.inverse().apply(AB.apply(p)) - p).norm(), 1e-6f);
    EXPECT_LT((I.apply(p) - p).norm(), 1e-6f);
    EXPECT_TRUE((AB.matrix() * p.homogeneous()).head<3>().isApprox(AB.apply(p), 1e-6f));
  }
  EXPECT_FLOAT_EQ(bench_to_canonical().apply(Vec3(0.5f, -0.5f, 0.25f)).x(), 1.f);
  EXPECT_FLOAT_EQ(bench_to_canonical().inverse().scale, 0.5f);
}

TEST(UnitFrame, MirroringTransformKeepsOutwardWinding) {
  Mesh m = make_icosphere(1);
  Similarity T;
  T.rotation = Eigen::Vector3f(-1, 1, 1).asDiagonal();
  apply(m, T);
  EXPECT_GT(signed_volume(m), 0.0);
}

}  // namespace
