#include "toy/primitives.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"

namespace vecset::toy {

namespace {

constexpr float kPi = 3.14159265358979f;
constexpr const char* kTypeNames[kPrimitiveTypeCount] = {
    "box", "rounded_box", "sphere", "ellipsoid", "cylinder", "cone", "torus", "capsule"};

float sgn(float x) {
  return x < 0.f ? -1.f : 1.f;
}

// 2-D signed distance to the rectangle |x| <= hx, |y| <= hy and its gradient.
float rect_sdf(float x, float y, float hx, float hy, float* gx, float* gy) {
  const float qx = std::abs(x) - hx, qy = std::abs(y) - hy;
  const float ox = std::max(qx, 0.f), oy = std::max(qy, 0.f);
  const float outside = std::sqrt(ox * ox + oy * oy);
  if (outside > 0.f) {
    if (gx) {
      *gx = sgn(x) * ox / outside;
      *gy = sgn(y) * oy / outside;
    }
    return outside;
  }
  if (gx) {
    if (qx > qy) {
      *gx = sgn(x);
      *gy = 0.f;
    } else {
      *gx = 0.f;
      *gy = sgn(y);
    }
  }
  return std::max(qx, qy);
}

// Closest point on segment a-b to q in 2-D; returns the squared distance.
float seg_dist2(float qx, float qy, float ax, float ay, float bx, float by, float* cx, float* cy) {
  const float ex = bx - ax, ey = by - ay;
  const float len2 = ex * ex + ey * ey;
  float t = len2 > 0.f ? ((qx - ax) * ex + (qy - ay) * ey) / len2 : 0.f;
  t = std::clamp(t, 0.f, 1.f);
  *cx = ax + t * ex;
  *cy = ay + t * ey;
  const float dx = qx - *cx, dy = qy - *cy;
  return dx * dx + dy * dy;
}

// Signed distance to the solid of revolution of the trapezoid with radius r0 at y = -h and r1 at
// y = +h, in the (rho, y) half-plane (rho >= 0). Exact: the closest boundary point of a point with
// rho >= 0 lies on the bottom cap, the slanted side or the top cap.
float frustum_profile_sdf(float rho, float y, float r0, float r1, float h, float* grho, float* gy) {
  float best = std::numeric_limits<float>::max(), bx = 0, by = 0;
  int best_seg = 0;
  const float segs[3][4] = {{0, -h, r0, -h}, {r0, -h, r1, h}, {r1, h, 0, h}};
  for (int s = 0; s < 3; ++s) {
    float cx, cy;
    const float d2 = seg_dist2(rho, y, segs[s][0], segs[s][1], segs[s][2], segs[s][3], &cx, &cy);
    if (d2 < best) {
      best = d2;
      bx = cx;
      by = cy;
      best_seg = s;
    }
  }
  const float t = (y + h) / (2.f * h);
  const bool inside = std::abs(y) <= h && rho <= r0 + (r1 - r0) * t;
  const float s = inside ? -1.f : 1.f;
  const float dist = std::sqrt(best);
  if (grho) {
    if (dist > 1e-12f) {
      *grho = s * (rho - bx) / dist;
      *gy = s * (y - by) / dist;
    } else if (best_seg == 0) {
      *grho = 0.f;
      *gy = -1.f;
    } else if (best_seg == 2) {
      *grho = 0.f;
      *gy = 1.f;
    } else {  // outward normal of the side (2h, -(r1 - r0)) normalised
      const float nx = 2.f * h, ny = -(r1 - r0), nl = std::sqrt(nx * nx + ny * ny);
      *grho = nx / nl;
      *gy = ny / nl;
    }
  }
  return s * dist;
}

// Lifts a (rho, y) gradient to 3-D.
Vec3 lift(const Vec3& q, float rho, float grho, float gy) {
  if (rho < 1e-12f) return Vec3(grho, gy, 0.f);
  return Vec3(grho * q.x() / rho, gy, grho * q.z() / rho);
}

}  // namespace

const char* primitive_type_name(PrimitiveType type) {
  return kTypeNames[static_cast<int>(type)];
}

PrimitiveType primitive_type_from_name(const std::string& name) {
  for (int i = 0; i < kPrimitiveTypeCount; ++i)
    if (name == kTypeNames[i]) return static_cast<PrimitiveType>(i);
  fail(ErrorCode::kUsage, "unknown primitive type '", name,
       "' (expected box, rounded_box, sphere, ellipsoid, cylinder, cone, torus or capsule)");
}

Mat3 rotation_ypr(float yaw, float pitch, float roll) {
  const float cy = std::cos(yaw), sy = std::sin(yaw);
  const float cp = std::cos(pitch), sp = std::sin(pitch);
  const float cr = std::cos(roll), sr = std::sin(roll);
  Mat3 ry, rx, rz;
  ry << cy, 0, sy, 0, 1, 0, -sy, 0, cy;
  rx << 1, 0, 0, 0, cp, -sp, 0, sp, cp;
  rz << cr, -sr, 0, sr, cr, 0, 0, 0, 1;
  return ry * rx * rz;
}

float local_sdf(const Primitive& pr, const Vec3& q, Vec3* grad) {
  switch (pr.type) {
    case PrimitiveType::kBox:
    case PrimitiveType::kRoundedBox: {
      const float r = pr.type == PrimitiveType::kRoundedBox ? pr.radius : 0.f;
      const Vec3 h = pr.half.array() - r;
      const Vec3 d = q.cwiseAbs() - h;
      const Vec3 o = d.cwiseMax(0.f);
      const float outside = o.norm();
      float v;
      if (outside > 0.f) {
        v = outside;
        if (grad)
          *grad = Vec3(sgn(q.x()) * o.x(), sgn(q.y()) * o.y(), sgn(q.z()) * o.z()) / outside;
      } else {
        int k = 0;
        v = d.maxCoeff(&k);
        if (grad) {
          *grad = Vec3::Zero();
          (*grad)[k] = sgn(q[k]);
        }
      }
      return v - r;
    }
    case PrimitiveType::kSphere: {
      const float n = q.norm();
      if (grad) *grad = n > 1e-12f ? Vec3(q / n) : Vec3(0, 1, 0);
      return n - pr.radius;
    }
    case PrimitiveType::kEllipsoid: {
      // d = k0 (k0 - 1) / k1 with k0 = |q / r|, k1 = |q / r^2|: zero exactly on the ellipsoid and
      // with unit gradient there.
      const Vec3 r = pr.half;
      const Vec3 w = q.cwiseQuotient(r.cwiseProduct(r));  // q / r^2
      const float k0 = q.cwiseQuotient(r).norm();
      const float k1 = w.norm();
      if (k1 < 1e-12f) {
        if (grad) *grad = Vec3(0, 1, 0);
        return -r.minCoeff();
      }
      const float v = k0 * (k0 - 1.f) / k1;
      if (grad) {
        const Vec3 dk0 = w / std::max(k0, 1e-12f);
        const Vec3 dk1 = w.cwiseQuotient(r.cwiseProduct(r)) / k1;
        *grad = ((2.f * k0 - 1.f) * dk0 * k1 - k0 * (k0 - 1.f) * dk1) / (k1 * k1);
      }
      return v;
    }
    case PrimitiveType::kCylinder: {
      const float rho = std::sqrt(q.x() * q.x() + q.z() * q.z());
      float grho = 0.f, gy = 0.f;
      const float v = rect_sdf(rho, q.y(), pr.radius, pr.half_height, grad ? &grho : nullptr, &gy);
      if (grad) *grad = lift(q, rho, grho, gy);
      return v;
    }
    case PrimitiveType::kCone: {
      const float rho = std::sqrt(q.x() * q.x() + q.z() * q.z());
      float grho = 0.f, gy = 0.f;
      const float v = frustum_profile_sdf(rho, q.y(), pr.radius, pr.radius2, pr.half_height,
                                          grad ? &grho : nullptr, &gy);
      if (grad) *grad = lift(q, rho, grho, gy);
      return v;
    }
    case PrimitiveType::kTorus: {
      const float rho = std::sqrt(q.x() * q.x() + q.z() * q.z());
      const float a = rho - pr.radius, b = q.y();
      const float n = std::sqrt(a * a + b * b);
      if (grad) *grad = n > 1e-12f ? lift(q, rho, a / n, b / n) : Vec3(0, 1, 0);
      return n - pr.radius2;
    }
    case PrimitiveType::kCapsule: {
      const Vec3 c(0.f, std::clamp(q.y(), -pr.half_height, pr.half_height), 0.f);
      const Vec3 d = q - c;
      const float n = d.norm();
      if (grad) *grad = n > 1e-12f ? Vec3(d / n) : Vec3(1, 0, 0);
      return n - pr.radius;
    }
  }
  return std::numeric_limits<float>::infinity();
}

float Primitive::sdf(const Vec3& p) const {
  return local_sdf(*this, rotation.transpose() * (p - center), nullptr);
}

float Primitive::sdf(const Vec3& p, Vec3* grad) const {
  Vec3 g;
  const float v = local_sdf(*this, rotation.transpose() * (p - center), grad ? &g : nullptr);
  if (grad) *grad = rotation * g;
  return v;
}

float Primitive::support(const Vec3& dir) const {
  const Vec3 e = rotation.transpose() * dir;
  const float len = e.norm();
  const float s = std::sqrt(e.x() * e.x() + e.z() * e.z());
  float local = 0.f;
  switch (type) {
    case PrimitiveType::kBox:
      local = half.cwiseProduct(e.cwiseAbs()).sum();
      break;
    case PrimitiveType::kRoundedBox:
      local = (half.array() - radius).matrix().cwiseProduct(e.cwiseAbs()).sum() + radius * len;
      break;
    case PrimitiveType::kSphere:
      local = radius * len;
      break;
    case PrimitiveType::kEllipsoid:
      local = half.cwiseProduct(e).norm();
      break;
    case PrimitiveType::kCylinder:
      local = half_height * std::abs(e.y()) + radius * s;
      break;
    case PrimitiveType::kCone:
      local = std::max(-half_height * e.y() + radius * s, half_height * e.y() + radius2 * s);
      break;
    case PrimitiveType::kTorus:
      local = radius * s + radius2 * len;
      break;
    case PrimitiveType::kCapsule:
      local = half_height * std::abs(e.y()) + radius * len;
      break;
  }
  return center.dot(dir) + local;
}

void Primitive::bounds(Vec3* lo, Vec3* hi) const {
  for (int k = 0; k < 3; ++k) {
    Vec3 e = Vec3::Zero();
    e[k] = 1.f;
    (*hi)[k] = support(e);
    (*lo)[k] = -support(-e);
  }
}

Vec3 Primitive::local_half_extents() const {
  switch (type) {
    case PrimitiveType::kBox:
    case PrimitiveType::kRoundedBox:
    case PrimitiveType::kEllipsoid:
      return half;
    case PrimitiveType::kSphere:
      return Vec3(radius, radius, radius);
    case PrimitiveType::kCylinder:
      return Vec3(radius, half_height, radius);
    case PrimitiveType::kCone: {
      const float r = std::max(radius, radius2);
      return Vec3(r, half_height, r);
    }
    case PrimitiveType::kTorus:
      return Vec3(radius + radius2, radius2, radius + radius2);
    case PrimitiveType::kCapsule:
      return Vec3(radius, half_height + radius, radius);
  }
  return Vec3::Zero();
}

float Primitive::volume() const {
  switch (type) {
    case PrimitiveType::kBox:
      return 8.f * half.x() * half.y() * half.z();
    case PrimitiveType::kRoundedBox: {
      // Minkowski sum of the inner box (a, b, c) and a ball of the rounding radius.
      const float r = radius;
      const float a = 2.f * (half.x() - r), b = 2.f * (half.y() - r), c = 2.f * (half.z() - r);
      return a * b * c + 2.f * r * (a * b + b * c + c * a) + kPi * r * r * (a + b + c) +
             4.f / 3.f * kPi * r * r * r;
    }
    case PrimitiveType::kSphere:
      return 4.f / 3.f * kPi * radius * radius * radius;
    case PrimitiveType::kEllipsoid:
      return 4.f / 3.f * kPi * half.x() * half.y() * half.z();
    case PrimitiveType::kCylinder:
      return kPi * radius * radius * 2.f * half_height;
    case PrimitiveType::kCone:
      return kPi * 2.f * half_height / 3.f *
             (radius * radius + radius * radius2 + radius2 * radius2);
    case PrimitiveType::kTorus:
      return 2.f * kPi * kPi * radius * radius2 * radius2;
    case PrimitiveType::kCapsule:
      return kPi * radius * radius * 2.f * half_height + 4.f / 3.f * kPi * radius * radius * radius;
  }
  return 0.f;
}

void Primitive::transform(float s, const Vec3& t) {
  center = s * center + t;
  half *= s;
  radius *= s;
  radius2 *= s;
  half_height *= s;
}

void Primitive::rotate(const Mat3& R) {
  center = R * center;
  rotation = R * rotation;
}

float Primitive::min_thickness() const {
  switch (type) {
    case PrimitiveType::kBox:
    case PrimitiveType::kRoundedBox:
    case PrimitiveType::kEllipsoid:
      return 2.f * half.minCoeff();
    case PrimitiveType::kSphere:
    case PrimitiveType::kCapsule:
      return 2.f * radius;
    case PrimitiveType::kCylinder:
      return 2.f * std::min(radius, half_height);
    case PrimitiveType::kCone:
      return 2.f * std::min(half_height, std::max(radius, radius2));
    case PrimitiveType::kTorus:
      return 2.f * radius2;
  }
  return 0.f;
}

float union_sdf(const std::vector<Primitive>& parts, const Vec3& p, int* part_out, Vec3* grad) {
  float best = std::numeric_limits<float>::infinity();
  int best_i = -1;
  for (size_t i = 0; i < parts.size(); ++i) {
    const float v = parts[i].sdf(p);
    if (v < best) {
      best = v;
      best_i = static_cast<int>(i);
    }
  }
  if (part_out) *part_out = best_i;
  if (grad) {
    if (best_i >= 0)
      parts[best_i].sdf(p, grad);
    else
      *grad = Vec3(0, 1, 0);
  }
  return best;
}

Vec3 union_normal(const std::vector<Primitive>& parts, const Vec3& p) {
  Vec3 g;
  union_sdf(parts, p, nullptr, &g);
  const float n = g.norm();
  return n > 1e-12f ? Vec3(g / n) : Vec3(0, 1, 0);
}

}  // namespace vecset::toy
