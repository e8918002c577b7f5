// The toy world's edit regions and edits (toy/world.h): oriented boxes and random_edit.
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "core/error.h"
#include "toy/palette.h"
#include "toy/rng.h"
#include "toy/world.h"

namespace vecset::toy {

// --- Boxes ---

bool OrientedBox::contains(const Vec3& p, float pad) const {
  const Vec3 q = rotation.transpose() * (p - center);
  return (q.cwiseAbs() - half).maxCoeff() <= pad;
}

void OrientedBox::mesh(std::vector<Vec3>* vertices, std::vector<Eigen::Vector3i>* faces) const {
  vertices->clear();
  for (int i = 0; i < 8; ++i) {
    const Vec3 s((i & 1) ? 1.f : -1.f, (i & 2) ? 1.f : -1.f, (i & 4) ? 1.f : -1.f);
    vertices->push_back(center + rotation * s.cwiseProduct(half));
  }
  *faces = {{0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}, {0, 1, 5}, {0, 5, 4},
            {2, 6, 7}, {2, 7, 3}, {0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}};
}

// --- Edits ---

const char* edit_kind_name(EditKind kind) {
  switch (kind) {
    case EditKind::kSwap:
      return "swap";
    case EditKind::kResize:
      return "resize";
    case EditKind::kMove:
      return "move";
    case EditKind::kAdd:
      return "add";
    case EditKind::kRemove:
      return "remove";
  }
  return "?";
}

EditKind edit_kind_from_name(const std::string& name) {
  for (EditKind k :
       {EditKind::kSwap, EditKind::kResize, EditKind::kMove, EditKind::kAdd, EditKind::kRemove})
    if (name == edit_kind_name(k)) return k;
  fail(ErrorCode::kUsage, "unknown edit kind '", name,
       "' (expected swap, resize, move, add or remove)");
}

namespace {

// A primitive of `type` filling the local box `h` of `like` (same centre and axes).
Primitive fill_box(PrimitiveType type, const Primitive& like, const Vec3& h) {
  const float radial = 0.5f * (h.x() + h.z());
  Primitive p = like;
  p.type = type;
  switch (type) {
    case PrimitiveType::kBox:
    case PrimitiveType::kEllipsoid:
      p.half = h;
      break;
    case PrimitiveType::kRoundedBox:
      p.half = h;
      p.radius = 0.35f * h.minCoeff();
      break;
    case PrimitiveType::kSphere:
      p.radius = std::cbrt(h.x() * h.y() * h.z());
      break;
    case PrimitiveType::kCylinder:
      p.radius = radial;
      p.half_height = h.y();
      break;
    case PrimitiveType::kCone:
      p.radius = radial;
      p.radius2 = 0.25f * radial;
      p.half_height = h.y();
      break;
    case PrimitiveType::kCapsule:
      p.radius = radial;
      p.half_height = std::max(h.y() - radial, 0.f);
      break;
    case PrimitiveType::kTorus:
      p.radius2 = std::min(h.y(), 0.45f * radial);
      p.radius = radial - p.radius2;
      break;
  }
  return p;
}

Primitive resized(const Primitive& src, const Vec3& s) {
  Primitive p = src;
  const float radial = 0.5f * (s.x() + s.z());
  switch (p.type) {
    case PrimitiveType::kBox:
    case PrimitiveType::kEllipsoid:
      p.half = p.half.cwiseProduct(s);
      break;
    case PrimitiveType::kRoundedBox:
      p.half = p.half.cwiseProduct(s);
      p.radius *= s.minCoeff();
      break;
    case PrimitiveType::kSphere:
      p.radius *= (s.x() + s.y() + s.z()) / 3.f;
      break;
    case PrimitiveType::kCylinder:
    case PrimitiveType::kCone:
    case PrimitiveType::kCapsule:
      p.radius *= radial;
      p.radius2 *= radial;
      p.half_height *= s.y();
      break;
    case PrimitiveType::kTorus:
      p.radius *= radial;
      p.radius2 *= 0.5f * (radial + s.y());
      break;
  }
  return p;
}

// Rotation whose local +Y is `dir` (unit).
Mat3 frame_from_y(const Vec3& dir) {
  const Vec3 helper = std::abs(dir.y()) < 0.9f ? Vec3(0, 1, 0) : Vec3(1, 0, 0);
  const Vec3 x = helper.cross(dir).normalized();
  const Vec3 z = x.cross(dir);
  Mat3 R;
  R.col(0) = x;
  R.col(1) = dir;
  R.col(2) = z;
  return R;
}

// Extent of the solids along the box axes of R: [lo, hi] per axis.
void extend_interval(const Primitive& p, const Mat3& R, Vec3* lo, Vec3* hi) {
  for (int k = 0; k < 3; ++k) {
    const Vec3 a = R.col(k);
    (*hi)[k] = std::max((*hi)[k], p.support(a));
    (*lo)[k] = std::min((*lo)[k], -p.support(-a));
  }
}

std::string fmt3(const Vec3& v) {
  return str("(", std::round(v.x() * 1000) / 1000, ", ", std::round(v.y() * 1000) / 1000, ", ",
             std::round(v.z() * 1000) / 1000, ")");
}

}  // namespace

EditResult apply_edit(const Shape& source, const Edit& edit, float region_margin, float fit_extent,
                      float min_thickness) {
  EditResult r;
  r.edit = edit;
  r.target = source;
  const int idx = source.find_part(edit.part);
  const Primitive* before = nullptr;
  const Primitive* after = nullptr;
  switch (edit.kind) {
    case EditKind::kSwap:
      VECSET_CHECK(idx >= 0, ErrorCode::kUsage, "edit: no part named '", edit.part, "'");
      r.target.parts[idx].prim = edit.new_prim;
      r.description =
          str("swap ", edit.part, " from ", primitive_type_name(source.parts[idx].prim.type),
              " to ", primitive_type_name(edit.new_prim.type));
      break;
    case EditKind::kResize:
      VECSET_CHECK(idx >= 0, ErrorCode::kUsage, "edit: no part named '", edit.part, "'");
      VECSET_CHECK((edit.scale.array() > 0.f).all(), ErrorCode::kInvalidInput,
                   "edit: resize factors must be positive");
      r.target.parts[idx].prim = resized(source.parts[idx].prim, edit.scale);
      r.description = str("resize ", edit.part, " by ", fmt3(edit.scale));
      break;
    case EditKind::kMove:
      VECSET_CHECK(idx >= 0, ErrorCode::kUsage, "edit: no part named '", edit.part, "'");
      r.target.parts[idx].prim.center += edit.offset;
      r.description = str("move ", edit.part, " by ", fmt3(edit.offset));
      break;
    case EditKind::kAdd:
      VECSET_CHECK(idx < 0, ErrorCode::kUsage, "edit: a part named '", edit.part,
                   "' already exists");
      VECSET_CHECK(!edit.part.empty(), ErrorCode::kUsage, "edit: the added part needs a name");
      r.target.parts.push_back(Part{edit.part, edit.new_prim, edit.new_color});
      r.description = str("add ", primitive_type_name(edit.new_prim.type), " ", edit.part);
      break;
    case EditKind::kRemove:
      VECSET_CHECK(idx >= 0, ErrorCode::kUsage, "edit: no part named '", edit.part, "'");
      VECSET_CHECK(source.parts.size() >= 2, ErrorCode::kInvalidInput,
                   "edit: cannot remove the only part of a shape");
      r.target.parts.erase(r.target.parts.begin() + idx);
      r.description = str("remove ", edit.part);
      break;
  }
  if (idx >= 0) before = &source.parts[idx].prim;
  const int tidx = r.target.find_part(edit.part);
  if (tidx >= 0) after = &r.target.parts[tidx].prim;
  r.changed = {edit.part};

  if (after) {
    VECSET_CHECK(after->min_thickness() >= min_thickness, ErrorCode::kInvalidInput, "edit '",
                 r.description, "': part becomes thinner than ", min_thickness);
  }
  Vec3 lo, hi;
  r.target.bounds(&lo, &hi);
  const float reach = std::max(hi.maxCoeff(), -lo.minCoeff());
  VECSET_CHECK(reach <= fit_extent + 1e-4f, ErrorCode::kInvalidInput, "edit '", r.description,
               "': the target leaves the frame [-", fit_extent, ", ", fit_extent, "]^3 (reaches ",
               reach, ")");

  const Mat3 R = before ? before->rotation : after->rotation;
  Vec3 blo = Vec3::Constant(std::numeric_limits<float>::infinity()), bhi = -blo;
  if (before) extend_interval(*before, R, &blo, &bhi);
  if (after) extend_interval(*after, R, &blo, &bhi);
  r.region.rotation = R;
  r.region.center = R * (0.5f * (blo + bhi));
  r.region.half = 0.5f * (bhi - blo) + Vec3::Constant(region_margin);
  return r;
}

float changed_volume(const Shape& a, const Shape& b, const OrientedBox& box, int samples,
                     uint64_t seed) {
  Rng rng(seed);
  int diff = 0;
  for (int i = 0; i < samples; ++i) {
    const Vec3 u(rng.uniformf(-1, 1), rng.uniformf(-1, 1), rng.uniformf(-1, 1));
    const Vec3 p = box.center + box.rotation * u.cwiseProduct(box.half);
    if ((a.sdf(p) < 0.f) != (b.sdf(p) < 0.f)) ++diff;
  }
  return box.volume() * static_cast<float>(diff) / static_cast<float>(std::max(samples, 1));
}

EditResult random_edit(const Shape& source, uint64_t seed, const EditOptions& opt) {
  VECSET_CHECK(!source.parts.empty(), ErrorCode::kInvalidInput,
               "random_edit: the shape has no parts");
  std::vector<EditKind> kinds = opt.kinds;
  if (kinds.empty())
    kinds = {EditKind::kSwap, EditKind::kResize, EditKind::kMove, EditKind::kAdd,
             EditKind::kRemove};
  Rng rng(seed);
  const int n = static_cast<int>(source.parts.size());
  std::string last_reason = "no draws";
  for (int attempt = 0; attempt < opt.max_tries; ++attempt) {
    Edit e;
    e.kind = kinds[rng.index(static_cast<int>(kinds.size()))];
    const int pi = rng.index(n);
    const Part& part = source.parts[pi];
    e.part = part.name;
    switch (e.kind) {
      case EditKind::kSwap: {
        PrimitiveType t = part.prim.type;
        while (t == part.prim.type) t = static_cast<PrimitiveType>(rng.index(kPrimitiveTypeCount));
        e.new_prim = fill_box(t, part.prim, part.prim.local_half_extents());
        break;
      }
      case EditKind::kResize: {
        const float f = rng.chance(0.5) ? rng.uniformf(1.3, 1.6) : rng.uniformf(0.5, 0.75);
        if (rng.chance(0.5)) {
          e.scale = Vec3::Constant(f);
        } else {
          e.scale = Vec3::Ones();
          e.scale[rng.index(3)] = f;
        }
        break;
      }
      case EditKind::kMove: {
        Vec3 d = Vec3::Zero();
        d[rng.index(3)] = rng.sign();
        e.offset = d * rng.uniformf(0.08, 0.2);
        break;
      }
      case EditKind::kAdd: {
        static const Vec3 dirs[5] = {{0, 1, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 0, 1}, {0, 0, -1}};
        const Vec3 dir = dirs[rng.index(5)];
        // Surface point of the anchor along dir through its centre (march inward from its support).
        const Primitive& a = part.prim;
        float t = a.support(dir) - a.center.dot(dir);
        const float t0 = t;
        while (t > 0.f && a.sdf(a.center + t * dir) > 0.f) t -= 0.005f;
        if (t <= 0.f) t = t0;
        const Vec3 anchor = a.center + t * dir;
        const auto type = rng.pick<PrimitiveType>(
            {PrimitiveType::kSphere, PrimitiveType::kBox, PrimitiveType::kCylinder,
             PrimitiveType::kCone, PrimitiveType::kCapsule, PrimitiveType::kRoundedBox});
        const float s = rng.uniformf(0.06, 0.14);
        Primitive like;
        like.rotation = frame_from_y(dir);
        const Vec3 h(s * rng.uniformf(0.5, 1.0), s, s * rng.uniformf(0.5, 1.0));
        e.new_prim = fill_box(type, like, h);
        const float reach = e.new_prim.local_half_extents().y();
        e.new_prim.center = anchor + dir * (reach * 0.7f);
        std::string name = "extra";
        for (int k = 1; source.find_part(name) >= 0; ++k) name = "extra_" + std::to_string(k);
        e.part = name;
        Palette pal(rng);
        e.new_color = pal.next();
        break;
      }
      case EditKind::kRemove:
        if (n < 3 || pi == 0) {
          last_reason = "remove needs a non-main part of a shape with >= 3 parts";
          continue;
        }
        break;
    }
    EditResult r;
    try {
      r = apply_edit(source, e, opt.region_margin, opt.fit_extent, opt.min_thickness);
    } catch (const Error& err) {
      last_reason = err.what();
      continue;
    }
    // The change must be substantial: at least a quarter of the (smaller) changed part's volume.
    float ref = std::numeric_limits<float>::infinity();
    const int si = source.find_part(e.part), ti = r.target.find_part(e.part);
    if (si >= 0) ref = std::min(ref, source.parts[si].prim.volume());
    if (ti >= 0) ref = std::min(ref, r.target.parts[ti].prim.volume());
    const float dv =
        changed_volume(source, r.target, r.region, 4000, mix_seed(seed, 1000 + attempt));
    if (dv < 0.25f * ref) {
      last_reason = str("edit '", r.description, "' changes too little volume");
      continue;
    }
    return r;
  }
  fail(ErrorCode::kInvalidInput, "random_edit: no valid edit for shape ", source.family, " seed ",
       source.seed, " in ", opt.max_tries, " draws (last: ", last_reason, ")");
}

}  // namespace vecset::toy
