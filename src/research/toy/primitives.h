// Analytic signed distance functions of the toy world's primitives.
//
// Sign convention: NEGATIVE INSIDE, positive outside, zero on the surface (the usual SDF
// convention). The VecSet models' decoded field is the opposite (positive inside, see
// docs/triposg-spec.md §3.6): use model_field(sdf) = -sdf when making training targets.
//
// Every primitive lives in its own local frame, centred at the origin, with its axis of symmetry
// along local +Y; `rotation` maps local to world (world = center + rotation * local). All SDFs are
// exact Euclidean distances except the ellipsoid, whose value is a first-order approximation
// (exact zero set, exact sign, accurate near the surface, within a few per cent of the distance
// elsewhere). Gradients are analytic for every type (for the ellipsoid, of its approximation).
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace vecset::toy {

using Vec3 = Eigen::Vector3f;
using Mat3 = Eigen::Matrix3f;

enum class PrimitiveType {
  kBox,         // half: half extents
  kRoundedBox,  // half: outer half extents; radius: edge rounding (<= min(half))
  kSphere,      // radius
  kEllipsoid,   // half: semi-axes
  kCylinder,    // radius, half_height (axis local Y, capped)
  kCone,     // radius (bottom, y = -half_height), radius2 (top, y = +half_height): a capped frustum
  kTorus,    // radius (major, ring in the local XZ plane), radius2 (minor, tube)
  kCapsule,  // radius, half_height (half length of the core segment along local Y)
};
constexpr int kPrimitiveTypeCount = 8;

const char* primitive_type_name(PrimitiveType type);
// Throws kUsage for an unknown name.
PrimitiveType primitive_type_from_name(const std::string& name);

// Rotation from yaw (about +Y), pitch (about +X) and roll (about +Z), in radians, applied as
// R = Ry(yaw) * Rx(pitch) * Rz(roll): roll first, then pitch, then yaw.
Mat3 rotation_ypr(float yaw, float pitch, float roll);

struct Primitive {
  PrimitiveType type = PrimitiveType::kSphere;
  Vec3 center{0, 0, 0};
  Mat3 rotation = Mat3::Identity();  // local -> world, orthonormal
  Vec3 half{0.1f, 0.1f, 0.1f};
  float radius = 0.1f;
  float radius2 = 0.05f;
  float half_height = 0.1f;

  // Signed distance at a world point (negative inside).
  float sdf(const Vec3& p) const;
  // Same, and the world-space gradient (unit length for exact SDFs away from the medial axis).
  float sdf(const Vec3& p, Vec3* grad) const;
  // Support function: max over the solid of dir . x (dir need not be unit).
  float support(const Vec3& dir) const;
  // Tight axis-aligned bounds (from the support function).
  void bounds(Vec3* lo, Vec3* hi) const;
  // Half extents of the solid along its local axes (its local bounding box).
  Vec3 local_half_extents() const;
  // Volume of the solid (exact).
  float volume() const;
  // Applies x -> s * x + t to the solid (scales every size by s, s > 0).
  void transform(float s, const Vec3& t);
  // Applies x -> R x (rotates about the world origin).
  void rotate(const Mat3& R);
  // Smallest thickness of the solid (for validity checks of edits).
  float min_thickness() const;
};

// Signed distance in local coordinates (no transform); gradient optional (may be null).
float local_sdf(const Primitive& prim, const Vec3& q, Vec3* grad);

// A hard union of parts (min of the parts' SDFs). part_out gets the index of the part with the
// smallest SDF at p (the part whose surface is nearest from outside, or which is entered deepest
// from inside). Inside the union the min is a lower bound of the depth, not the exact distance to
// the union's boundary; outside it is exact. Returns +inf for no parts.
float union_sdf(const std::vector<Primitive>& parts, const Vec3& p, int* part_out = nullptr,
                Vec3* grad = nullptr);

// Surface normal of the union at p (normalised gradient of the nearest part).
Vec3 union_normal(const std::vector<Primitive>& parts, const Vec3& p);

}  // namespace vecset::toy
