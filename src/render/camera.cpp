#include "render/camera.h"

#include <Eigen/Geometry>
#include <cmath>

#include "core/error.h"

namespace vecset::render {
namespace {
constexpr float kDegToRad = 3.14159265358979323846f / 180.f;
}

Vec3 Camera::forward() const {
  return (target - eye).normalized();
}

Vec3 Camera::right() const {
  Vec3 r = forward().cross(up);
  if (r.squaredNorm() < 1e-12f) {
    // Looking straight along `up`: pick any perpendicular direction.
    r = forward().cross(std::fabs(forward().x()) < 0.9f ? Vec3(1, 0, 0) : Vec3(0, 0, 1));
  }
  return r.normalized();
}

Vec3 Camera::true_up() const {
  return right().cross(forward());
}

Ray Camera::ray(float px, float py) const {
  const float aspect = float(width) / float(height);
  const float nx = 2.f * px / float(width) - 1.f;   // -1 left .. +1 right
  const float ny = 1.f - 2.f * py / float(height);  // +1 top .. -1 bottom
  const Vec3 f = forward(), r = right(), u = true_up();
  Ray ray;
  if (orthographic) {
    ray.origin = eye + r * (nx * ortho_half * aspect) + u * (ny * ortho_half);
    ray.dir = f;
  } else {
    const float th = std::tan(0.5f * fov_deg * kDegToRad);
    ray.origin = eye;
    ray.dir = (f + r * (nx * th * aspect) + u * (ny * th)).normalized();
  }
  return ray;
}

Vec3 Camera::project(const Vec3& p) const {
  const float aspect = float(width) / float(height);
  const Vec3 f = forward(), r = right(), u = true_up();
  const Vec3 d = p - eye;
  const float z = d.dot(f);
  float nx, ny;
  if (orthographic) {
    nx = d.dot(r) / (ortho_half * aspect);
    ny = d.dot(u) / ortho_half;
  } else {
    const float th = std::tan(0.5f * fov_deg * kDegToRad);
    nx = d.dot(r) / (z * th * aspect);
    ny = d.dot(u) / (z * th);
  }
  return Vec3(0.5f * (nx + 1.f) * float(width), 0.5f * (1.f - ny) * float(height), z);
}

Camera orbit_camera(float az, float el, float distance, float fov_deg, int width, int height,
                    const Vec3& target) {
  VECSET_CHECK(width > 0 && height > 0, ErrorCode::kUsage, "camera: image size ", width, "x",
               height, " must be positive");
  VECSET_CHECK(distance > 0, ErrorCode::kUsage, "camera: distance ", distance, " must be positive");
  VECSET_CHECK(fov_deg > 0 && fov_deg < 180, ErrorCode::kUsage, "camera: fov ", fov_deg,
               " degrees must be in (0, 180)");
  Camera c;
  const float a = az * kDegToRad, e = el * kDegToRad;
  c.eye =
      target + distance * Vec3(std::cos(e) * std::sin(a), std::sin(e), std::cos(e) * std::cos(a));
  c.target = target;
  c.up = Vec3(0, 1, 0);
  c.fov_deg = fov_deg;
  c.width = width;
  c.height = height;
  return c;
}

Camera ortho_camera(float az, float el, float distance, float ortho_half, int width, int height,
                    const Vec3& target) {
  VECSET_CHECK(ortho_half > 0, ErrorCode::kUsage, "camera: orthographic half size ", ortho_half,
               " must be positive");
  Camera c = orbit_camera(az, el, distance, 45.f, width, height, target);
  c.orthographic = true;
  c.ortho_half = ortho_half;
  return c;
}

Camera benchmark_camera(float az, float el, int size) {
  return orbit_camera(az, el, kBenchDistance, kBenchFovDeg, size, size);
}

std::vector<Camera> benchmark_views(int size) {
  std::vector<Camera> views;
  for (float el : {15.f, 30.f})
    for (int k = 0; k < 8; ++k) views.push_back(benchmark_camera(45.f * k, el, size));
  return views;
}

}  // namespace vecset::render
