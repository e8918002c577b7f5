#include "geometry/frame.h"

#include <cmath>

#include "core/error.h"

namespace vecset::geometry {

Similarity Similarity::inverse() const {
  VECSET_CHECK(scale != 0.f && std::isfinite(scale), ErrorCode::kInvalidInput,
               "cannot invert a similarity transform with scale ", scale);
  Similarity inv;
  // The rotation is orthonormal: its inverse is its transpose.
  inv.rotation = rotation.transpose();
  inv.scale = 1.f / scale;
  inv.translation = -(inv.rotation * translation) / scale;
  return inv;
}

Similarity Similarity::operator*(const Similarity& o) const {
  Similarity r;
  r.scale = scale * o.scale;
  r.rotation = rotation * o.rotation;
  r.translation = scale * (rotation * o.translation) + translation;
  return r;
}

Eigen::Matrix4f Similarity::matrix() const {
  Eigen::Matrix4f M = Eigen::Matrix4f::Identity();
  M.topLeftCorner<3, 3>() = scale * rotation;
  M.topRightCorner<3, 1>() = translation;
  return M;
}

Similarity identity_transform() {
  return Similarity{};
}

Similarity scaling(float s) {
  Similarity T;
  T.scale = s;
  return T;
}

Similarity rotation_transform(const Eigen::Matrix3f& R) {
  Similarity T;
  T.rotation = R;
  return T;
}

Eigen::Matrix3f rotation_x(float a) {
  const float c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3f R;
  R << 1, 0, 0, 0, c, -s, 0, s, c;
  return R;
}

Eigen::Matrix3f rotation_y(float a) {
  const float c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3f R;
  R << c, 0, s, 0, 1, 0, -s, 0, c;
  return R;
}

Eigen::Matrix3f rotation_z(float a) {
  const float c = std::cos(a), s = std::sin(a);
  Eigen::Matrix3f R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return R;
}

Vec3 camera_direction(float az, float el) {
  return Vec3(std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el));
}

Vec3 camera_position(float az, float el, float radius) {
  return radius * camera_direction(az, el);
}

Eigen::Matrix3f view_to_front(float az, float el) {
  return rotation_x(el) * rotation_y(-az);
}

Eigen::Matrix3f front_to_view(float az, float el) {
  return rotation_y(az) * rotation_x(-el);
}

Eigen::Matrix3f vecset_edit_source_rotation(float az, float el) {
  return rotation_y(-az) * rotation_x(-el);
}

Eigen::Matrix3f vecset_edit_reference_rotation(float el) {
  return rotation_x(-el);
}

Similarity bench_to_canonical() {
  return scaling(kBenchScale);
}

Similarity normalize_bounds(const Bounds& b, float half_size) {
  VECSET_CHECK(half_size > 0.f && std::isfinite(half_size), ErrorCode::kUsage,
               "normalisation half size must be positive, got ", half_size);
  VECSET_CHECK(b.min.allFinite() && b.max.allFinite(), ErrorCode::kInvalidInput,
               "cannot normalise a mesh with non-finite bounds");
  const float extent = b.extent().maxCoeff();
  Similarity T;
  T.scale = extent > 0.f ? 2.f * half_size / extent : 1.f;
  T.translation = -T.scale * b.center();
  return T;
}

Similarity normalize_mesh(const Mesh& mesh, float half_size) {
  VECSET_CHECK(!mesh.vertices.empty(), ErrorCode::kInvalidInput, "cannot normalise an empty mesh");
  return normalize_bounds(bounds(mesh), half_size);
}

void apply(Mesh& mesh, const Similarity& T) {
  transform(mesh, T.rotation, T.translation, T.scale);
}

Mesh transformed(const Mesh& mesh, const Similarity& T) {
  Mesh out = mesh;
  apply(out, T);
  return out;
}

}  // namespace vecset::geometry
