#include "toy/primitives.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <cmath>

#include "core/error.h"
#include "toy/rng.h"

namespace {
using namespace vecset::toy;

constexpr float kPi = 3.14159265358979f;

Primitive make(PrimitiveType t) {
  Primitive p;
  p.type = t;
  p.half = Vec3(0.3f, 0.2f, 0.1f);
  p.radius = 0.25f;
  p.radius2 = 0.08f;
  p.half_height = 0.15f;
  if (t == PrimitiveType::kRoundedBox) p.radius = 0.05f;
  return p;
}

Vec3 random_point(Rng& rng, float r) {
  return Vec3(rng.uniformf(-r, r), rng.uniformf(-r, r), rng.uniformf(-r, r));
}

TEST(UnitToyPrimitives, SphereAndBoxDistancesAreExact) {
  Primitive s;
  s.type = PrimitiveType::kSphere;
  s.center = Vec3(0.1f, -0.2f, 0.3f);
  s.radius = 0.4f;
  EXPECT_NEAR(s.sdf(Vec3(0.1f, -0.2f, 0.3f)), -0.4f, 1e-6f);
  EXPECT_NEAR(s.sdf(Vec3(1.1f, -0.2f, 0.3f)), 0.6f, 1e-6f);
  EXPECT_NEAR(s.sdf(Vec3(0.1f, 0.0f, 0.3f)), -0.2f, 1e-6f);

  Primitive b;
  b.type = PrimitiveType::kBox;
  b.half = Vec3(0.5f, 0.25f, 0.125f);
  EXPECT_NEAR(b.sdf(Vec3(1.0f, 0.f, 0.f)), 0.5f, 1e-6f);    // off a face
  EXPECT_NEAR(b.sdf(Vec3(0.8f, 0.65f, 0.f)), 0.5f, 1e-6f);  // off an edge: (0.3, 0.4)
  EXPECT_NEAR(b.sdf(Vec3(0.7f, 0.45f, 0.325f)), std::sqrt(0.12f), 1e-6f);  // off a corner
  EXPECT_NEAR(b.sdf(Vec3(0.f, 0.f, 0.f)), -0.125f, 1e-6f);                 // inside: nearest face
  EXPECT_NEAR(b.sdf(Vec3(0.45f, 0.f, 0.f)), -0.05f, 1e-6f);
  EXPECT_NEAR(b.sdf(Vec3(0.5f, 0.1f, 0.1f)), 0.f, 1e-6f);  // on the surface
}

TEST(UnitToyPrimitives, OtherTypesMatchHandComputedDistances) {
  // Rounded box: outer half extents (0.5, 0.5, 0.5), rounding 0.1: corner region is a sphere of
  // radius 0.1 around (0.4, 0.4, 0.4).
  Primitive rb;
  rb.type = PrimitiveType::kRoundedBox;
  rb.half = Vec3(0.5f, 0.5f, 0.5f);
  rb.radius = 0.1f;
  EXPECT_NEAR(rb.sdf(Vec3(1.f, 0.f, 0.f)), 0.5f, 1e-6f);
  EXPECT_NEAR(rb.sdf(Vec3(0.6f, 0.6f, 0.6f)), std::sqrt(3.f) * 0.2f - 0.1f, 1e-6f);
  // Cylinder r 0.3, half height 0.2 (axis Y).
  Primitive cy;
  cy.type = PrimitiveType::kCylinder;
  cy.radius = 0.3f;
  cy.half_height = 0.2f;
  EXPECT_NEAR(cy.sdf(Vec3(0.5f, 0.f, 0.f)), 0.2f, 1e-6f);
  EXPECT_NEAR(cy.sdf(Vec3(0.f, 0.5f, 0.f)), 0.3f, 1e-6f);
  EXPECT_NEAR(cy.sdf(Vec3(0.f, 0.5f, 0.6f)), std::sqrt(0.18f), 1e-6f);  // off the rim by (0.3, 0.3)
  EXPECT_NEAR(cy.sdf(Vec3(0.f, 0.f, 0.f)), -0.2f, 1e-6f);
  // Torus R 0.5 r 0.1 (ring in XZ).
  Primitive to;
  to.type = PrimitiveType::kTorus;
  to.radius = 0.5f;
  to.radius2 = 0.1f;
  EXPECT_NEAR(to.sdf(Vec3(0.f, 0.f, 0.f)), 0.4f, 1e-6f);
  EXPECT_NEAR(to.sdf(Vec3(0.5f, 0.f, 0.f)), -0.1f, 1e-6f);
  EXPECT_NEAR(to.sdf(Vec3(0.f, 0.3f, 0.5f)), 0.2f, 1e-6f);
  // Capsule r 0.1 half segment 0.3.
  Primitive ca;
  ca.type = PrimitiveType::kCapsule;
  ca.radius = 0.1f;
  ca.half_height = 0.3f;
  EXPECT_NEAR(ca.sdf(Vec3(0.f, 0.6f, 0.f)), 0.2f, 1e-6f);
  EXPECT_NEAR(ca.sdf(Vec3(0.4f, 0.1f, 0.f)), 0.3f, 1e-6f);
  // Cone (frustum) radius 0.4 at y = -0.2, 0 at y = +0.2: the side line runs from (0.4, -0.2) to
  // (0, 0.2), normal (1, 1)/sqrt2. The point (0.3, 0.1) lies 0.2/sqrt2 outside it.
  Primitive co;
  co.type = PrimitiveType::kCone;
  co.radius = 0.4f;
  co.radius2 = 0.f;
  co.half_height = 0.2f;
  EXPECT_NEAR(co.sdf(Vec3(0.3f, 0.1f, 0.f)), 0.2f / std::sqrt(2.f), 1e-6f);
  EXPECT_NEAR(co.sdf(Vec3(0.f, -0.5f, 0.f)), 0.3f, 1e-6f);
  EXPECT_NEAR(co.sdf(Vec3(0.f, -0.1f, 0.f)), -0.1f, 1e-6f);  // nearest: the base
  // Ellipsoid: exact on the axes' surface points and for a sphere.
  Primitive el;
  el.type = PrimitiveType::kEllipsoid;
  el.half = Vec3(0.5f, 0.3f, 0.2f);
  EXPECT_NEAR(el.sdf(Vec3(0.5f, 0.f, 0.f)), 0.f, 1e-6f);
  EXPECT_NEAR(el.sdf(Vec3(0.f, 0.3f, 0.f)), 0.f, 1e-6f);
  EXPECT_NEAR(el.sdf(Vec3(0.f, 0.f, 0.4f)), 0.2f, 1e-5f);  // along an axis: exact
  EXPECT_LT(el.sdf(Vec3(0.1f, 0.1f, 0.1f)), 0.f);
  el.half = Vec3(0.3f, 0.3f, 0.3f);
  EXPECT_NEAR(el.sdf(Vec3(0.4f, 0.5f, 0.1f)), Vec3(0.4f, 0.5f, 0.1f).norm() - 0.3f, 1e-5f);
}

TEST(UnitToyPrimitives, RotationAndTranslationMoveTheSolid) {
  Primitive b;
  b.type = PrimitiveType::kBox;
  b.half = Vec3(0.5f, 0.1f, 0.1f);
  b.center = Vec3(1, 2, 3);
  b.rotation = rotation_ypr(kPi / 2, 0, 0);  // local X -> world -Z
  EXPECT_NEAR(b.sdf(Vec3(1, 2, 3 - 0.45f)), -0.05f, 1e-6f);
  EXPECT_NEAR(b.sdf(Vec3(1.45f, 2, 3)), 0.35f, 1e-6f);
  const Mat3 R = rotation_ypr(0.3f, -0.7f, 1.1f);
  EXPECT_NEAR((R * R.transpose() - Mat3::Identity()).norm(), 0.f, 1e-6f);
  EXPECT_NEAR(R.determinant(), 1.f, 1e-6f);
}

TEST(UnitToyPrimitives, GradientsMatchCentralDifferencesForEveryType) {
  Rng rng(7);
  for (int t = 0; t < kPrimitiveTypeCount; ++t) {
    Primitive p = make(static_cast<PrimitiveType>(t));
    p.center = Vec3(0.05f, -0.02f, 0.03f);
    p.rotation = rotation_ypr(0.4f, 0.9f, -0.3f);
    int checked = 0;
    for (int i = 0; i < 400; ++i) {
      const Vec3 x = random_point(rng, 0.6f);
      Vec3 g;
      const float v = p.sdf(x, &g);
      EXPECT_NEAR(v, p.sdf(x), 1e-7f);
      const double h = 1e-3;
      Vec3 num;
      for (int k = 0; k < 3; ++k) {
        Vec3 a = x, b = x;
        a[k] += h;
        b[k] -= h;
        num[k] = float((p.sdf(a) - p.sdf(b)) / (2 * h));
      }
      // Skip points near creases (medial axis, box edges) where the SDF is not differentiable.
      Vec3 num2;
      for (int k = 0; k < 3; ++k) {
        Vec3 a = x, b = x;
        a[k] += h / 2;
        b[k] -= h / 2;
        num2[k] = float((p.sdf(a) - p.sdf(b)) / h);
      }
      if ((num - num2).norm() > 1e-2f) continue;
      ++checked;
      EXPECT_NEAR((g - num).norm(), 0.f, 2e-2f)
          << primitive_type_name(p.type) << " at " << x.transpose();
      if (p.type != PrimitiveType::kEllipsoid) {
        EXPECT_NEAR(g.norm(), 1.f, 1e-4f);
      }
    }
    EXPECT_GT(checked, 300) << primitive_type_name(p.type);
  }
}

TEST(UnitToyPrimitives, SupportBoundsAndVolumeAgreeWithSampling) {
  Rng rng(11);
  for (int t = 0; t < kPrimitiveTypeCount; ++t) {
    Primitive p = make(static_cast<PrimitiveType>(t));
    p.center = Vec3(0.1f, 0.f, -0.1f);
    p.rotation = rotation_ypr(0.6f, -0.4f, 0.2f);
    Vec3 lo, hi;
    p.bounds(&lo, &hi);
    // Monte Carlo over the bounds: every inside point lies within them, the extreme inside points
    // come close to them, and the inside fraction gives the volume.
    Vec3 seen_lo = Vec3::Constant(1e9f), seen_hi = -seen_lo;
    const Vec3 pad = Vec3::Constant(0.02f);
    const Vec3 a = lo - pad, b = hi + pad;
    int inside = 0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
      const Vec3 x(rng.uniformf(a.x(), b.x()), rng.uniformf(a.y(), b.y()),
                   rng.uniformf(a.z(), b.z()));
      if (p.sdf(x) > 0.f) continue;
      ++inside;
      seen_lo = seen_lo.cwiseMin(x);
      seen_hi = seen_hi.cwiseMax(x);
    }
    const char* name = primitive_type_name(p.type);
    EXPECT_TRUE((seen_lo.array() >= lo.array() - 1e-5f).all()) << name;
    EXPECT_TRUE((seen_hi.array() <= hi.array() + 1e-5f).all()) << name;
    EXPECT_LT((seen_lo - lo).cwiseAbs().maxCoeff(), 0.03f) << name;
    EXPECT_LT((seen_hi - hi).cwiseAbs().maxCoeff(), 0.03f) << name;
    const float box = (b - a).prod();
    const float mc = box * inside / float(n);
    EXPECT_NEAR(mc, p.volume(), 0.03f * p.volume() + 3.f * box / std::sqrt(float(n))) << name;
  }
}

TEST(UnitToyPrimitives, UnionTakesTheMinAndNamesTheNearestPart) {
  Primitive a, b;
  a.type = b.type = PrimitiveType::kSphere;
  a.radius = b.radius = 0.2f;
  a.center = Vec3(-0.5f, 0, 0);
  b.center = Vec3(0.5f, 0, 0);
  const std::vector<Primitive> parts = {a, b};
  int part = -1;
  EXPECT_NEAR(union_sdf(parts, Vec3(-0.9f, 0, 0), &part), 0.2f, 1e-6f);
  EXPECT_EQ(part, 0);
  EXPECT_NEAR(union_sdf(parts, Vec3(0.45f, 0, 0), &part), -0.15f, 1e-6f);
  EXPECT_EQ(part, 1);
  EXPECT_NEAR(union_sdf(parts, Vec3(0.1f, 0, 0), &part), 0.2f, 1e-6f);
  EXPECT_EQ(part, 1);
  const Vec3 n = union_normal(parts, Vec3(0.5f, 0.3f, 0.f));
  EXPECT_NEAR((n - Vec3(0, 1, 0)).norm(), 0.f, 1e-6f);
  EXPECT_TRUE(std::isinf(union_sdf({}, Vec3::Zero(), &part)));
  EXPECT_EQ(part, -1);
}

TEST(UnitToyPrimitives, TypeNamesRoundTrip) {
  for (int t = 0; t < kPrimitiveTypeCount; ++t)
    EXPECT_EQ(static_cast<int>(
                  primitive_type_from_name(primitive_type_name(static_cast<PrimitiveType>(t)))),
              t);
  EXPECT_THROW(primitive_type_from_name("pyramid"), vecset::Error);
}

TEST(UnitToyRng, SequenceIsFixedAndDistributionsBehave) {
  // mt19937_64's 10000th output from the default seed is fixed by the standard; our Rng seeds it
  // with mix64(seed), so check the engine and the mixing separately.
  std::mt19937_64 e;
  e.discard(9999);
  EXPECT_EQ(e(), 9981545732273789042ull);
  Rng a(42), b(42), c(43);
  for (int i = 0; i < 10; ++i) {
    const uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    EXPECT_NE(x, c.next());
  }
  Rng r(5);
  double sum = 0, sum2 = 0, usum = 0;
  int counts[7] = {0};
  const int n = 100000;
  for (int i = 0; i < n; ++i) {
    const double g = r.normal();
    sum += g;
    sum2 += g * g;
    const double u = r.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    usum += u;
    counts[r.index(7)]++;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.02);
  EXPECT_NEAR(sum2 / n, 1.0, 0.02);
  EXPECT_NEAR(usum / n, 0.5, 0.01);
  for (int k = 0; k < 7; ++k) EXPECT_NEAR(counts[k], n / 7.0, 600);
}

}  // namespace
