// The procedural toy world: shapes made of named, coloured analytic parts in families (table,
// chair, lamp, mug, car, robot, snowman, mushroom, blob), deterministic from a seed, and edits
// defined on parts (swap a primitive, resize, move, add, remove).
//
// Frame: the model frame of the VecSet models: +Y up, front facing +Z, every shape fitted so that
// its tight bounding box is centred at the origin with its largest half extent = 0.9 (the shape
// lies in [-0.9, 0.9]^3 and touches it on one axis). Seeds: by convention training uses seeds in
// [0, 1e6) and evaluation (held-out shapes, edit cases) seeds >= 1e9 (kEvalSeedBase), so held-out
// shapes never coincide with training ones.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "toy/primitives.h"

namespace vecset::toy {

constexpr uint64_t kTrainSeedEnd = 1000000;     // training seeds: [0, kTrainSeedEnd)
constexpr uint64_t kEvalSeedBase = 1000000000;  // evaluation seeds: >= kEvalSeedBase
constexpr float kFitExtent = 0.9f;

struct Part {
  std::string name;  // unique within a shape: "top", "leg_fl", "wheel_br", ...
  Primitive prim;
  Vec3 color{0.7f, 0.7f, 0.7f};  // RGB in [0, 1]
};

struct Shape {
  std::string family;
  uint64_t seed = 0;
  std::vector<Part> parts;  // parts[0] is the main body
  // The turn generate_shape gave the whole shape (degrees): Rx(tilt) * Ry(yaw) about the origin,
  // before fitting. A shape seen from the front after this turn is the object seen from azimuth
  // -yaw, elevation tilt (geometry::view_to_front). Not serialised; 0 for shapes read from JSON.
  float yaw_deg = 0.f;
  float tilt_deg = 0.f;

  // Union SDF (negative inside), see union_sdf. part_out: index of the nearest part.
  float sdf(const Vec3& p, int* part_out = nullptr, Vec3* grad = nullptr) const;
  int part_at(const Vec3& p) const;
  Vec3 normal(const Vec3& p) const;
  // Tight axis-aligned bounds of the union.
  void bounds(Vec3* lo, Vec3* hi) const;
  int find_part(const std::string& name) const;  // -1 when absent
  std::vector<Primitive> primitives() const;
};

// The family names, in the order generate_shape draws from.
const std::vector<std::string>& families();

struct WorldOptions {
  std::vector<std::string> families;  // empty: all
  float max_yaw_deg = 34.f;           // random yaw of the whole shape about +Y, uniform in +-this
  // Random tilt about +X after the yaw, uniform in [min_tilt_deg, max_tilt_deg] (degrees;
  // positive turns the top towards the front camera, as a view from above does). Drawn only when
  // the range is not empty, so that shapes of worlds without tilt keep their random streams.
  float min_tilt_deg = 0.f;
  float max_tilt_deg = 0.f;
  float fit_extent = kFitExtent;
};

// seed -> shape (family drawn from the seed unless WorldOptions restricts it to one).
Shape generate_shape(uint64_t seed, const WorldOptions& options = {});
// A shape of a given family (throws kUsage for an unknown family).
Shape generate_shape(const std::string& family, uint64_t seed, const WorldOptions& options = {});

// Centres the tight bounding box at the origin and scales uniformly so the largest half extent is
// `extent`. SDFs stay exact (sizes scale with positions).
void fit_to_frame(Shape& shape, float extent = kFitExtent);

// --- Edits ----------------------------------------------------------------------------------

enum class EditKind { kSwap, kResize, kMove, kAdd, kRemove };
const char* edit_kind_name(EditKind kind);
EditKind edit_kind_from_name(const std::string& name);

struct Edit {
  EditKind kind = EditKind::kResize;
  std::string part;                  // the part edited (the new part's name for kAdd)
  Primitive new_prim;                // kSwap, kAdd: the replacing / added primitive
  Vec3 new_color{0.7f, 0.7f, 0.7f};  // kAdd: its colour
  Vec3 scale{1, 1, 1};   // kResize: factors along the part's local axes (about its centre)
  Vec3 offset{0, 0, 0};  // kMove: world translation
};

// A closed box in any orientation: points x with |R^T (x - center)|_k <= half_k.
struct OrientedBox {
  Vec3 center{0, 0, 0};
  Mat3 rotation = Mat3::Identity();  // box axes (columns) in world coordinates
  Vec3 half{0, 0, 0};
  bool contains(const Vec3& p, float pad = 0.f) const;
  float volume() const { return 8.f * half.x() * half.y() * half.z(); }
  // Vertices (8) and triangles (12) of the closed box, wound outward.
  void mesh(std::vector<Vec3>* vertices, std::vector<Eigen::Vector3i>* faces) const;
};

struct EditResult {
  Edit edit;
  Shape target;
  std::vector<std::string> changed;  // names of the parts that differ (in source and/or target)
  OrientedBox region;                // covers every changed part in source and target, padded
  std::string description;           // "resize leg_fl by (1.4, 1.4, 1.4)"
};

struct EditOptions {
  std::vector<EditKind> kinds;    // empty: all five
  float region_margin = 0.04f;    // padding of the edit region (model frame)
  float fit_extent = kFitExtent;  // the target must stay inside [-fit_extent, fit_extent]^3
  float min_thickness = 0.03f;    // no part may become thinner than this
  int max_tries = 32;
};

// Applies an edit. Throws kUsage for an unknown part, kInvalidInput when the result would leave
// the frame or is degenerate. The region is aligned with the edited part's local axes.
EditResult apply_edit(const Shape& source, const Edit& edit, float region_margin = 0.04f,
                      float fit_extent = kFitExtent, float min_thickness = 0.03f);

// Draws a random valid, clearly visible-in-volume edit (deterministic from `seed`). The changed
// volume (symmetric difference of source and target solids) is at least a quarter of the smaller
// changed part. Throws kInvalidInput when no valid edit is found in max_tries draws.
EditResult random_edit(const Shape& source, uint64_t seed, const EditOptions& options = {});

// Monte-Carlo estimate of the volume where exactly one of source/target is solid, within `box`.
float changed_volume(const Shape& a, const Shape& b, const OrientedBox& box, int samples,
                     uint64_t seed);

// JSON (model frame). Round-trips exactly up to float printing (floats are written with 9
// significant digits, so a round trip is exact).
nlohmann::json to_json(const Primitive& prim);
Primitive primitive_from_json(const nlohmann::json& j);
nlohmann::json to_json(const Shape& shape);
Shape shape_from_json(const nlohmann::json& j);
nlohmann::json to_json(const OrientedBox& box);
OrientedBox box_from_json(const nlohmann::json& j);
nlohmann::json to_json(const Edit& edit);
Edit edit_from_json(const nlohmann::json& j);

}  // namespace vecset::toy
