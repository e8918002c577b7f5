// Coordinate frames and similarity transforms between them.
//
// Conventions (right-handed, angles in radians):
//   * TripoSG canonical frame: +Y up, object front facing +Z (the conditioning camera sits on
//     +Z), geometry inside the decode box [-1.005, 1.005]^3 (kDecodeHalfExtent).
//   * Edit3D-Bench / VecSet-Edit meshes are stored in glTF's frame (+Y up, front +Z) normalised to
//     about [-0.5, 0.5]^3; VecSet-Edit multiplies them by kBenchScale = 2 before encoding and
//     divides the decoded mesh by 2 (bench_to_canonical / its inverse).
//   * Cameras look at the origin. camera_direction(azimuth, elevation) is the unit vector from
//     the origin to the camera: (sin(az) cos(el), sin(el), cos(az) cos(el)). Azimuth 0, elevation
//     0 is the front view: camera on +Z looking towards -Z. Positive azimuth moves the camera
//     from +Z towards +X (a turn about +Y); positive elevation raises it towards +Y (looking
//     down). The camera's up vector is the image of +Y under the same turn. This matches the
//     benchmark's renders (its Blender azimuth list {0, 45, ..., 315} - 90 in Blender's Z-up frame
//     is azimuth {0, 45, ..., 315} here) and the camera fit of the example data (elevation 15).
//   * view_to_front(az, el) = Rx(el) * Ry(-az) rotates an object so that what the camera at
//     (az, el) saw becomes the front view (camera at (0, 0)); front_to_view is its inverse
//     Ry(az) * Rx(-el).
//   * VecSet-Edit's own --azimuth/--elevation arguments do not follow view_to_front: it builds
//     source = Ry(-az) * Rx(-el) * mesh (other order, opposite elevation sign) and edits in
//     reference = Ry(az) * source = Rx(-el) * mesh (the azimuth cancels); the decoded edit is
//     multiplied by Ry(-az). vecset_edit_source_rotation / vecset_edit_reference_rotation
//     reproduce those matrices for parity runs; with az = el = 0 (its defaults) all are identity.
#pragma once

#include <Eigen/Core>

#include "geometry/mesh.h"

namespace vecset::geometry {

constexpr float kDecodeHalfExtent = 1.005f;  // TripoSG decode box half size
constexpr float kBenchScale = 2.0f;          // VecSet-Edit --scale: bench [-0.5,0.5]^3 -> [-1,1]^3
constexpr float kDefaultNormalizeHalfSize = 0.95f;  // auto normalisation target in the +-1 frame

// x' = scale * R x + t. Composition and inverse are exact up to float rounding.
struct Similarity {
  float scale = 1.f;
  Eigen::Matrix3f rotation = Eigen::Matrix3f::Identity();
  Vec3 translation = Vec3::Zero();

  Vec3 apply(const Vec3& x) const { return scale * (rotation * x) + translation; }
  // Directions (normals): rotated only.
  Vec3 apply_direction(const Vec3& d) const { return rotation * d; }
  Similarity inverse() const;
  // (this * other)(x) = this(other(x)).
  Similarity operator*(const Similarity& other) const;
  // 4x4 homogeneous matrix.
  Eigen::Matrix4f matrix() const;
};

Similarity identity_transform();
Similarity scaling(float s);
Similarity rotation_transform(const Eigen::Matrix3f& R);

// Rotation matrices about the axes (right-handed, counter-clockwise looking down the axis).
Eigen::Matrix3f rotation_x(float angle);
Eigen::Matrix3f rotation_y(float angle);
Eigen::Matrix3f rotation_z(float angle);

Vec3 camera_direction(float azimuth, float elevation);
// Camera position at `radius` from the origin (the benchmark uses radius 1.8).
Vec3 camera_position(float azimuth, float elevation, float radius);
Eigen::Matrix3f view_to_front(float azimuth, float elevation);
Eigen::Matrix3f front_to_view(float azimuth, float elevation);
Eigen::Matrix3f vecset_edit_source_rotation(float azimuth, float elevation);
Eigen::Matrix3f vecset_edit_reference_rotation(float elevation);

// The benchmark's x2: bench mesh -> TripoSG frame (inverse: x0.5).
Similarity bench_to_canonical();
// Centres the bounding box at the origin and scales its largest extent to 2 * half_size (so the
// mesh fits [-half_size, half_size]^3). The inverse maps results back to the input frame. A mesh
// of zero extent is only translated.
Similarity normalize_bounds(const Bounds& b, float half_size = kDefaultNormalizeHalfSize);
Similarity normalize_mesh(const Mesh& mesh, float half_size = kDefaultNormalizeHalfSize);

// Applies the transform to every vertex (faces flipped when it mirrors).
void apply(Mesh& mesh, const Similarity& T);
Mesh transformed(const Mesh& mesh, const Similarity& T);

}  // namespace vecset::geometry
