#include "render/renderer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "render/camera.h"
#include "render/raycast.h"

namespace {
using vecset::geometry::Mesh;
using vecset::geometry::Tri;
using vecset::geometry::Vec3;
using namespace vecset::render;

constexpr float kPi = 3.14159265358979323846f;

// Axis-aligned box, faces wound outward.
Mesh box(const Vec3& lo, const Vec3& hi) {
  Mesh m;
  for (int c = 0; c < 8; ++c)
    m.vertices.emplace_back(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(),
                            c & 4 ? hi.z() : lo.z());
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.faces.emplace_back(f[0], f[1], f[2]);
    m.faces.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

// Latitude-longitude sphere, faces wound outward.
Mesh uv_sphere(const Vec3& c, float r, int rings, int segments) {
  Mesh m;
  for (int i = 0; i <= rings; ++i) {
    const float th = kPi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const float ph = 2 * kPi * j / segments;
      m.vertices.push_back(
          c + r * Vec3(std::sin(th) * std::cos(ph), std::cos(th), std::sin(th) * std::sin(ph)));
    }
  }
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const int a = i * segments + j, b = i * segments + (j + 1) % segments;
      const int d = a + segments, e = b + segments;
      if (i > 0) m.faces.emplace_back(a, b, d);
      if (i + 1 < rings) m.faces.emplace_back(b, e, d);
    }
  return m;
}

double mask_sum(const RenderResult& r) {
  double s = 0;
  for (float v : r.mask.data) s += v;
  return s;
}

TEST(UnitCamera, OrbitConventionMatchesTheBenchmark) {
  const Camera front = orbit_camera(0, 0, 2.f, 40, 64, 64);
  EXPECT_LT((front.eye - Vec3(0, 0, 2)).norm(), 1e-6f);
  const Camera right = orbit_camera(90, 0, 2.f, 40, 64, 64);
  EXPECT_LT((right.eye - Vec3(2, 0, 0)).norm(), 1e-6f);
  const Camera up = orbit_camera(0, 30, 2.f, 40, 64, 64);
  EXPECT_NEAR(up.eye.y(), 1.f, 1e-6f);
  EXPECT_NEAR(up.eye.z(), std::sqrt(3.f), 1e-6f);
  // Bench: camera at (cos e cos a, cos e sin a, sin e) in Blender's Z-up frame, which holds a glTF
  // point (x, y, z) at (x, -z, y); bench azimuth a corresponds to ours a + 90.
  for (float a_bench : {-90.f, -45.f, 0.f, 45.f, 120.f}) {
    const float a = a_bench * kPi / 180, e = 15 * kPi / 180;
    const Vec3 blender(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
    const Vec3 gltf(blender.x(), blender.z(), -blender.y());
    const Camera c = benchmark_camera(a_bench + 90.f, 15.f);
    EXPECT_LT((c.eye - kBenchDistance * gltf).norm(), 1e-5f) << a_bench;
  }
  // +X appears on the right in the front view; world up is image up.
  const Vec3 p = front.project(Vec3(0.5f, 0.2f, 0));
  EXPECT_GT(p.x(), 32.f);
  EXPECT_LT(p.y(), 32.f);
  EXPECT_NEAR(p.z(), 2.f, 1e-6f);
}

TEST(UnitCamera, RaysAndProjectionAreInverse) {
  for (bool ortho : {false, true}) {
    Camera c =
        ortho ? ortho_camera(30, 20, 2.f, 0.7f, 80, 60) : orbit_camera(30, 20, 2.f, 50, 80, 60);
    for (float px : {0.5f, 17.25f, 79.5f})
      for (float py : {0.5f, 33.f, 59.5f}) {
        const Ray r = c.ray(px, py);
        EXPECT_NEAR(r.dir.norm(), 1.f, 1e-5f);
        const Vec3 q = c.project(r.origin + 1.3f * r.dir);
        EXPECT_NEAR(q.x(), px, 1e-3f);
        EXPECT_NEAR(q.y(), py, 1e-3f);
        EXPECT_NEAR(q.z(), c.depth_along(r, 1.3f), 1e-5f);
      }
  }
  // Vertical field of view: the top edge of the image is fov/2 above the axis.
  Camera c = orbit_camera(0, 0, 1.f, 60, 100, 100);
  const Ray top = c.ray(50, 0);
  EXPECT_NEAR(std::acos(top.dir.dot(c.forward())) * 180 / kPi, 30.f, 1e-3f);
}

TEST(UnitCamera, SixteenBenchmarkViews) {
  const auto v = benchmark_views(64);
  ASSERT_EQ(v.size(), 16u);
  for (int i = 0; i < 16; ++i) {
    const float el = i < 8 ? 15.f : 30.f, az = 45.f * (i % 8);
    const Camera c = benchmark_camera(az, el, 64);
    EXPECT_LT((v[i].eye - c.eye).norm(), 1e-6f);
    EXPECT_NEAR(v[i].eye.norm(), 1.8f, 1e-5f);
    EXPECT_FLOAT_EQ(v[i].fov_deg, 49.13f);
  }
}

TEST(UnitRender, OrthoCubeCoversTheExpectedSquare) {
  const Mesh cube = box(Vec3(-0.5f, -0.5f, -0.5f), Vec3(0.5f, 0.5f, 0.5f));
  // 200 px over [-1, 1]: the cube's front face covers pixels 50..149 on both axes.
  const Camera cam = ortho_camera(0, 0, 3.f, 1.f, 200, 200);
  for (Backend b : {Backend::kBvh, Backend::kAuto}) {
    RenderOptions opt;
    opt.backend = b;
    const RenderResult r = render(cube, cam, opt);
    for (int y = 0; y < 200; ++y)
      for (int x = 0; x < 200; ++x) {
        const bool inside = x >= 50 && x < 150 && y >= 50 && y < 150;
        ASSERT_EQ(r.mask.at(x, y, 0), inside ? 1.f : 0.f) << x << "," << y;
        if (inside) {
          ASSERT_NEAR(r.depth[size_t(y) * 200 + x], 2.5f, 1e-5f);
          // The front face is +Z: normal (0, 0, 1) encodes to (0.5, 0.5, 1).
          ASSERT_NEAR(r.normal.at(x, y, 2), 1.f, 1e-5f);
          ASSERT_NEAR(r.normal.at(x, y, 0), 0.5f, 1e-5f);
        }
      }
  }
  // Supersampled: an edge through the middle of pixel column 150 gives half coverage.
  const Mesh wide = box(Vec3(-0.5f, -0.5f, -0.5f), Vec3(0.505f, 0.5f, 0.5f));
  RenderOptions ss;
  ss.supersample = 4;
  const RenderResult r = render(wide, cam, ss);
  EXPECT_FLOAT_EQ(r.mask.at(150, 100, 0), 0.5f);
  EXPECT_FLOAT_EQ(r.mask.at(149, 100, 0), 1.f);
  EXPECT_FLOAT_EQ(r.mask.at(151, 100, 0), 0.f);
}

TEST(UnitRender, DepthOfAPlaneAtKnownDistance) {
  Mesh plane;
  plane.vertices = {Vec3(-5, -5, 0.3f), Vec3(5, -5, 0.3f), Vec3(5, 5, 0.3f), Vec3(-5, 5, 0.3f)};
  plane.faces = {Tri(0, 1, 2), Tri(0, 2, 3)};
  const Camera cam = orbit_camera(0, 0, 2.f, 60, 64, 48);
  const RenderResult r = render(plane, cam);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x) {
      ASSERT_NEAR(r.depth[size_t(y) * 64 + x], 1.7f, 1e-5f);
      ASSERT_GE(r.face_id[size_t(y) * 64 + x], 0);
    }
  // An oblique view of the same plane: every pixel against the ray-plane solution.
  const Camera tilted = orbit_camera(40, 0, 2.f, 60, 64, 48);
  const RenderResult t = render(plane, tilted);
  for (int y = 0; y < 48; y += 7)
    for (int x = 0; x < 64; x += 7) {
      const Ray ray = tilted.ray(x + 0.5f, y + 0.5f);
      const float s = (0.3f - ray.origin.z()) / ray.dir.z();
      ASSERT_NEAR(t.depth[size_t(y) * 64 + x], tilted.depth_along(ray, s), 1e-4f);
    }
}

TEST(UnitRender, SphereNormalsAndProjectedDiscArea) {
  const float R = 0.5f, d = 2.f, fov = 40.f;
  const Mesh s = uv_sphere(Vec3(0, 0, 0), R, 96, 192);
  const int W = 256;
  const Camera cam = orbit_camera(0, 0, d, fov, W, W);
  RenderOptions opt;
  opt.supersample = 4;
  const RenderResult r = render(s, cam, opt);
  // Analytic silhouette: a circle of angular radius asin(R / d).
  const float rad_px = std::tan(std::asin(R / d)) / std::tan(0.5f * fov * kPi / 180) * 0.5f * W;
  const double disc = kPi * rad_px * rad_px;
  EXPECT_NEAR(mask_sum(r), disc, 0.005 * disc);
  // Normal pass: the unit vector from the centre to the visible surface point.
  int checked = 0;
  for (int y = 0; y < W; y += 3)
    for (int x = 0; x < W; x += 3) {
      const size_t pix = size_t(y) * W + x;
      if (r.face_id[pix] < 0 || r.mask.at(x, y, 0) < 1.f) continue;
      const Ray ray = cam.ray(x + 0.5f, y + 0.5f);
      const float t = r.depth[pix] / ray.dir.dot(cam.forward());
      const Vec3 expect = (ray.origin + t * ray.dir).normalized();
      const Vec3 got(2 * r.normal.at(x, y, 0) - 1, 2 * r.normal.at(x, y, 1) - 1,
                     2 * r.normal.at(x, y, 2) - 1);
      ASSERT_GT(got.normalized().dot(expect), 0.998f) << x << "," << y;
      ++checked;
    }
  EXPECT_GT(checked, 1000);
  // Centre pixel: facing the camera (+Z), at depth d - R.
  EXPECT_NEAR(r.normal.at(W / 2, W / 2, 2), 1.f, 2e-3f);
  EXPECT_NEAR(r.depth[size_t(W / 2) * W + W / 2], d - R, 2e-3f);
}

TEST(UnitRender, AzimuthMovesAnOffCentreBox) {
  // A small box on +X: right of centre from the front, centred and nearer from azimuth 90.
  const Mesh b = box(Vec3(0.3f, -0.05f, -0.05f), Vec3(0.4f, 0.05f, 0.05f));
  const auto views = render_views(b, {benchmark_camera(0, 0, 128), benchmark_camera(90, 0, 128)});
  ASSERT_EQ(views.size(), 2u);
  auto centroid_x = [](const RenderResult& r) {
    double sx = 0, n = 0;
    for (int y = 0; y < r.height; ++y)
      for (int x = 0; x < r.width; ++x) {
        sx += r.mask.at(x, y, 0) * (x + 0.5);
        n += r.mask.at(x, y, 0);
      }
    return sx / n;
  };
  EXPECT_GT(centroid_x(views[0]), 64 + 10);
  EXPECT_NEAR(centroid_x(views[1]), 64, 1.0);
  EXPECT_NEAR(views[1].depth[64 * 128 + 64], 1.8f - 0.4f, 1e-4f);
}

TEST(UnitRender, ShadedColourUsesBaseColourAndHeadlight) {
  Mesh plane;
  plane.vertices = {Vec3(-1, -1, 0), Vec3(1, -1, 0), Vec3(1, 1, 0), Vec3(-1, 1, 0)};
  plane.faces = {Tri(0, 1, 2), Tri(0, 2, 3)};
  plane.base_color = Eigen::Vector4f(0.8f, 0.4f, 0.2f, 1.f);
  RenderOptions opt;
  opt.ambient = 0.3f;
  opt.diffuse = 0.7f;
  const Camera cam = ortho_camera(0, 60, 2.f, 0.5f, 16, 16);  // light 60 degrees off the normal
  const RenderResult r = render(plane, cam, opt);
  const float k = 0.3f + 0.7f * 0.5f;
  EXPECT_NEAR(r.color.at(8, 8, 0), 0.8f * k, 1e-4f);
  EXPECT_NEAR(r.color.at(8, 8, 1), 0.4f * k, 1e-4f);
  EXPECT_NEAR(r.color.at(8, 8, 3), 1.f, 0);
  opt.shading = false;
  EXPECT_NEAR(render(plane, cam, opt).color.at(8, 8, 2), 0.2f, 1e-6f);
}

TEST(UnitRayCaster, EmbreeAndOwnBvhAgree) {
  if (!RayCaster::embree_available()) GTEST_SKIP() << "built without Embree";
  Mesh m = uv_sphere(Vec3(0.1f, 0, 0), 0.4f, 40, 80);
  const Mesh b = box(Vec3(-0.6f, -0.2f, -0.1f), Vec3(-0.2f, 0.3f, 0.5f));
  const int off = static_cast<int>(m.vertices.size());
  m.vertices.insert(m.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (const auto& f : b.faces) m.faces.emplace_back(f + Tri(off, off, off));
  const RayCaster e(m, Backend::kEmbree), o(m, Backend::kBvh);
  EXPECT_EQ(e.backend(), Backend::kEmbree);
  EXPECT_EQ(o.backend(), Backend::kBvh);
  const Camera cam = orbit_camera(25, 20, 1.8f, 50, 96, 96);
  const RenderResult re = render(e, m, cam), ro = render(o, m, cam);
  int same = 0, n = 0;
  for (size_t i = 0; i < re.face_id.size(); ++i) {
    ++n;
    same += re.face_id[i] == ro.face_id[i];
    if (re.face_id[i] >= 0 && re.face_id[i] == ro.face_id[i]) {
      ASSERT_NEAR(re.depth[i], ro.depth[i], 1e-4f);
    }
  }
  EXPECT_GE(same, n - 5);  // ties on shared edges may go either way
  // occluded() agrees with intersect().
  const Vec3 org(0, 0, 2), dir(0, 0, -1);
  EXPECT_TRUE(e.occluded(org, dir, 0, 10));
  EXPECT_TRUE(o.occluded(org, dir, 0, 10));
  EXPECT_FALSE(e.occluded(org, dir, 0, 1.4f));
  EXPECT_FALSE(o.occluded(org, dir, 0, 1.4f));
}

TEST(UnitRender, RejectsBadOptions) {
  const Mesh cube = box(Vec3(-0.5f, -0.5f, -0.5f), Vec3(0.5f, 0.5f, 0.5f));
  RenderOptions opt;
  opt.supersample = 0;
  EXPECT_THROW(render(cube, benchmark_camera(0, 15, 8), opt), vecset::Error);
  EXPECT_THROW(parse_pass("albedo"), vecset::Error);
  EXPECT_EQ(parse_pass("depth"), Pass::kDepth);
  EXPECT_THROW(orbit_camera(0, 0, -1.f, 40, 8, 8), vecset::Error);
  Mesh empty;
  EXPECT_THROW(RayCaster{empty}, vecset::Error);
}

}  // namespace
