// The toy world's shapes: primitives, the families that compose them, and the Shape queries
// (toy/world.h).
#include "toy/world.h"

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "core/error.h"
#include "toy/palette.h"
#include "toy/rng.h"

namespace vecset::toy {

namespace {

constexpr float kPi = 3.14159265358979f;
float deg(float d) {
  return d * kPi / 180.f;
}

Primitive box(const Vec3& c, const Vec3& half, const Mat3& R = Mat3::Identity()) {
  Primitive p;
  p.type = PrimitiveType::kBox;
  p.center = c;
  p.half = half;
  p.rotation = R;
  return p;
}
Primitive rounded_box(const Vec3& c, const Vec3& half, float round,
                      const Mat3& R = Mat3::Identity()) {
  Primitive p = box(c, half, R);
  p.type = PrimitiveType::kRoundedBox;
  p.radius = std::min(round, 0.95f * half.minCoeff());
  return p;
}
Primitive sphere(const Vec3& c, float r) {
  Primitive p;
  p.type = PrimitiveType::kSphere;
  p.center = c;
  p.radius = r;
  return p;
}
Primitive ellipsoid(const Vec3& c, const Vec3& radii, const Mat3& R = Mat3::Identity()) {
  Primitive p = box(c, radii, R);
  p.type = PrimitiveType::kEllipsoid;
  return p;
}
Primitive cylinder(const Vec3& c, float r, float hh, const Mat3& R = Mat3::Identity()) {
  Primitive p;
  p.type = PrimitiveType::kCylinder;
  p.center = c;
  p.radius = r;
  p.half_height = hh;
  p.rotation = R;
  return p;
}
Primitive cone(const Vec3& c, float r_bottom, float r_top, float hh,
               const Mat3& R = Mat3::Identity()) {
  Primitive p = cylinder(c, r_bottom, hh, R);
  p.type = PrimitiveType::kCone;
  p.radius2 = r_top;
  return p;
}
Primitive torus(const Vec3& c, float major, float minor, const Mat3& R = Mat3::Identity()) {
  Primitive p;
  p.type = PrimitiveType::kTorus;
  p.center = c;
  p.radius = major;
  p.radius2 = minor;
  p.rotation = R;
  return p;
}
Primitive capsule(const Vec3& c, float r, float hh, const Mat3& R = Mat3::Identity()) {
  Primitive p = cylinder(c, r, hh, R);
  p.type = PrimitiveType::kCapsule;
  return p;
}

// A bar (leg, pole, arm) of the given type along local Y: half width w, half length hl.
Primitive bar(PrimitiveType type, const Vec3& c, float w, float hl,
              const Mat3& R = Mat3::Identity()) {
  switch (type) {
    case PrimitiveType::kCylinder:
      return cylinder(c, w, hl, R);
    case PrimitiveType::kCapsule:
      return capsule(c, w, std::max(hl - w, 0.f), R);
    case PrimitiveType::kRoundedBox:
      return rounded_box(c, Vec3(w, hl, w), 0.4f * w, R);
    default:
      return box(c, Vec3(w, hl, w), R);
  }
}

struct Builder {
  Shape shape;
  void add(const std::string& name, const Primitive& p, const Vec3& color) {
    shape.parts.push_back(Part{name, p, color});
  }
};

// --- Families (natural units: about 1 = the object's size; fitting rescales) ---

void make_table(Rng& rng, Builder& b) {
  Palette pal(rng);
  const float W = rng.uniformf(0.9, 1.6), H = rng.uniformf(0.45, 0.9), t = rng.uniformf(0.04, 0.09);
  const bool round = rng.chance(0.3);
  const float D = round ? W : W * rng.uniformf(0.45, 0.9);
  const Vec3 top_c(0, H + t / 2, 0);
  const Vec3 c_top = pal.next(), c_leg = pal.next();
  if (round)
    b.add("top", cylinder(top_c, W / 2, t / 2), c_top);
  else if (rng.chance(0.3))
    b.add("top", rounded_box(top_c, Vec3(W / 2, t / 2, D / 2), t * 0.4f), c_top);
  else
    b.add("top", box(top_c, Vec3(W / 2, t / 2, D / 2)), c_top);
  const auto leg_type = rng.pick<PrimitiveType>(
      {PrimitiveType::kBox, PrimitiveType::kCylinder, PrimitiveType::kRoundedBox});
  const float lw = rng.uniformf(0.03, 0.07), inset = rng.uniformf(0.02, 0.12);
  float lx, lz;
  if (round) {
    const float rr = W / 2 * rng.uniformf(0.45, 0.7);
    lx = lz = rr / std::sqrt(2.f);
  } else {
    lx = W / 2 - inset - lw;
    lz = D / 2 - inset - lw;
  }
  const float hl = (H + t / 2) / 2;
  const char* names[4] = {"leg_fl", "leg_fr", "leg_bl", "leg_br"};
  const float sx[4] = {-1, 1, -1, 1}, sz[4] = {1, 1, -1, -1};
  for (int i = 0; i < 4; ++i)
    b.add(names[i], bar(leg_type, Vec3(sx[i] * lx, hl, sz[i] * lz), lw, hl), c_leg);
}

void make_chair(Rng& rng, Builder& b) {
  Palette pal(rng);
  const float W = rng.uniformf(0.45, 0.7), D = W * rng.uniformf(0.85, 1.15);
  const float H = rng.uniformf(0.4, 0.55), t = rng.uniformf(0.04, 0.08);
  const Vec3 c_seat = pal.next(), c_back = rng.chance(0.5) ? c_seat : pal.next(),
             c_leg = pal.next();
  const Vec3 seat_c(0, H + t / 2, 0);
  if (rng.chance(0.4))
    b.add("seat", rounded_box(seat_c, Vec3(W / 2, t / 2, D / 2), t * 0.45f), c_seat);
  else
    b.add("seat", box(seat_c, Vec3(W / 2, t / 2, D / 2)), c_seat);
  const float Hb = rng.uniformf(0.35, 0.7), tb = rng.uniformf(0.03, 0.06);
  const float lean = deg(rng.uniformf(0, 12));
  const Mat3 Rb = rotation_ypr(0, -lean, 0);
  const Vec3 pivot(0, H + t, -D / 2 + tb / 2);
  const Vec3 back_c = pivot + Rb * Vec3(0, Hb / 2 - 0.01f, 0);
  const Vec3 back_half(W / 2 * rng.uniformf(0.85, 1.0), Hb / 2, tb / 2);
  if (rng.chance(0.4))
    b.add("back", rounded_box(back_c, back_half, tb * 0.45f, Rb), c_back);
  else
    b.add("back", box(back_c, back_half, Rb), c_back);
  const auto leg_type = rng.pick<PrimitiveType>({PrimitiveType::kBox, PrimitiveType::kCylinder});
  const float lw = rng.uniformf(0.022, 0.045), inset = rng.uniformf(0.0, 0.04);
  const float lx = W / 2 - lw - inset, lz = D / 2 - lw - inset, hl = (H + t / 2) / 2;
  const char* names[4] = {"leg_fl", "leg_fr", "leg_bl", "leg_br"};
  const float sx[4] = {-1, 1, -1, 1}, sz[4] = {1, 1, -1, -1};
  for (int i = 0; i < 4; ++i)
    b.add(names[i], bar(leg_type, Vec3(sx[i] * lx, hl, sz[i] * lz), lw, hl), c_leg);
}

void make_lamp(Rng& rng, Builder& b) {
  Palette pal(rng);
  const Vec3 c_base = pal.next(), c_pole = pal.next(), c_shade = pal.next();
  const float br = rng.uniformf(0.18, 0.32), bh = rng.uniformf(0.02, 0.05);
  if (rng.chance(0.7))
    b.add("base", cylinder(Vec3(0, bh, 0), br, bh), c_base);
  else
    b.add("base", rounded_box(Vec3(0, bh, 0), Vec3(br, bh, br), bh * 0.5f), c_base);
  const float pr = rng.uniformf(0.018, 0.035), L = rng.uniformf(0.6, 1.1);
  const auto pole_type =
      rng.pick<PrimitiveType>({PrimitiveType::kCylinder, PrimitiveType::kCapsule});
  b.add("pole", bar(pole_type, Vec3(0, 2 * bh + L / 2, 0), pr, L / 2 + 0.01f), c_pole);
  const Vec3 top(0, 2 * bh + L, 0);
  const int kind = rng.index(3);
  if (kind == 0) {
    const float r0 = rng.uniformf(0.18, 0.35), hh = rng.uniformf(0.1, 0.2);
    b.add("shade", cone(top, r0, r0 * rng.uniformf(0.3, 0.7), hh), c_shade);
  } else if (kind == 1) {
    b.add("shade", sphere(top, rng.uniformf(0.12, 0.22)), c_shade);
  } else {
    b.add("shade", cylinder(top, rng.uniformf(0.14, 0.28), rng.uniformf(0.08, 0.16)), c_shade);
  }
}

void make_mug(Rng& rng, Builder& b) {
  Palette pal(rng);
  const Vec3 c_body = pal.next(), c_handle = pal.next();
  const float r = rng.uniformf(0.28, 0.42), hh = rng.uniformf(0.28, 0.5);
  float r_top = r;
  if (rng.chance(0.35)) {
    r_top = r * rng.uniformf(1.05, 1.25);
    b.add("body", cone(Vec3(0, hh, 0), r, r_top, hh), c_body);
  } else {
    b.add("body", cylinder(Vec3(0, hh, 0), r, hh), c_body);
  }
  const float R = hh * rng.uniformf(0.45, 0.7), rt = rng.uniformf(0.03, 0.06);
  const float side = rng.sign();
  const float y = hh * rng.uniformf(0.85, 1.15);
  const float rim = r + (r_top - r) * (y / (2 * hh));
  b.add("handle", torus(Vec3(side * (rim + R * 0.45f), y, 0), R, rt, rotation_ypr(0, kPi / 2, 0)),
        c_handle);
}

void make_car(Rng& rng, Builder& b) {
  Palette pal(rng);
  const Vec3 c_body = pal.next(), c_cabin = rng.chance(0.5) ? c_body : pal.next(),
             c_wheel = pal.next();
  const float L = rng.uniformf(1.2, 1.8), W = rng.uniformf(0.55, 0.85),
              Hb = rng.uniformf(0.22, 0.36);
  const float wr = rng.uniformf(0.14, 0.22), ww = rng.uniformf(0.05, 0.09);
  const float bottom = wr * rng.uniformf(0.6, 1.0);
  const Vec3 body_half(W / 2, Hb / 2, L / 2);
  b.add("body",
        rounded_box(Vec3(0, bottom + Hb / 2, 0), body_half, Hb / 2 * rng.uniformf(0.2, 0.6)),
        c_body);
  const float Hc = rng.uniformf(0.18, 0.32);
  const Vec3 cabin_half(W / 2 * rng.uniformf(0.75, 0.95), Hc / 2, L / 2 * rng.uniformf(0.35, 0.6));
  const Vec3 cabin_c(0, bottom + Hb + Hc / 2 - 0.02f, L * rng.uniformf(-0.15, 0.1));
  if (rng.chance(0.6))
    b.add("cabin", rounded_box(cabin_c, cabin_half, Hc / 2 * rng.uniformf(0.2, 0.7)), c_cabin);
  else
    b.add("cabin", box(cabin_c, cabin_half), c_cabin);
  const Mat3 axis_x = rotation_ypr(0, 0, kPi / 2);
  const float wz = L / 2 * rng.uniformf(0.55, 0.75), wx = W / 2 - ww * 0.3f;
  const char* names[4] = {"wheel_fl", "wheel_fr", "wheel_bl", "wheel_br"};
  const float sx[4] = {-1, 1, -1, 1}, sz[4] = {1, 1, -1, -1};
  for (int i = 0; i < 4; ++i)
    b.add(names[i], cylinder(Vec3(sx[i] * wx, wr, sz[i] * wz), wr, ww, axis_x), c_wheel);
}

void make_robot(Rng& rng, Builder& b) {
  Palette pal(rng);
  const Vec3 c_torso = pal.next(), c_head = pal.next(), c_limb = pal.next();
  const Vec3 c_leg = rng.chance(0.5) ? c_limb : pal.next();
  const float Ll = rng.uniformf(0.35, 0.6), lw = rng.uniformf(0.05, 0.09);
  const float tw = rng.uniformf(0.2, 0.32), th = rng.uniformf(0.22, 0.35),
              td = rng.uniformf(0.12, 0.2);
  const Vec3 torso_c(0, Ll + th - 0.02f, 0);
  if (rng.chance(0.4))
    b.add("torso", rounded_box(torso_c, Vec3(tw, th, td), 0.4f * td), c_torso);
  else
    b.add("torso", box(torso_c, Vec3(tw, th, td)), c_torso);
  const float top = torso_c.y() + th;
  const int head_kind = rng.index(3);
  const float hr = rng.uniformf(0.1, 0.17);
  if (head_kind == 0)
    b.add("head", sphere(Vec3(0, top + hr * 0.85f, 0), hr), c_head);
  else if (head_kind == 1)
    b.add("head",
          box(Vec3(0, top + hr * 0.9f, 0), Vec3(hr, hr * rng.uniformf(0.8, 1.1), hr * 0.9f)),
          c_head);
  else
    b.add("head", ellipsoid(Vec3(0, top + hr * 0.85f, 0), Vec3(hr * 1.2f, hr, hr)), c_head);
  const auto arm_type = rng.pick<PrimitiveType>(
      {PrimitiveType::kCapsule, PrimitiveType::kBox, PrimitiveType::kCylinder});
  const float ar = rng.uniformf(0.035, 0.06), ahl = rng.uniformf(0.18, 0.3);
  const float spread = deg(rng.uniformf(0, 25));
  for (int s = 0; s < 2; ++s) {
    const float side = s == 0 ? -1.f : 1.f;
    const Mat3 R = rotation_ypr(0, 0, -side * spread);  // hands outward
    const Vec3 shoulder(side * (tw + ar * 0.8f), top - ar, 0);
    b.add(s == 0 ? "arm_l" : "arm_r", bar(arm_type, shoulder + R * Vec3(0, -ahl, 0), ar, ahl, R),
          c_limb);
  }
  const auto leg_type = rng.pick<PrimitiveType>(
      {PrimitiveType::kBox, PrimitiveType::kCapsule, PrimitiveType::kCylinder});
  const float lx = tw * rng.uniformf(0.4, 0.65);
  for (int s = 0; s < 2; ++s) {
    const float side = s == 0 ? -1.f : 1.f;
    b.add(s == 0 ? "leg_l" : "leg_r", bar(leg_type, Vec3(side * lx, Ll / 2, 0), lw, Ll / 2), c_leg);
  }
}

void make_snowman(Rng& rng, Builder& b) {
  Palette pal(rng);
  const Vec3 c_body = pal.next(), c_head = rng.chance(0.5) ? c_body : pal.next();
  const float r0 = rng.uniformf(0.3, 0.4), r1 = r0 * rng.uniformf(0.62, 0.8),
              r2 = r1 * rng.uniformf(0.6, 0.8);
  const float y0 = r0, y1 = y0 + (r0 + r1) * rng.uniformf(0.75, 0.85),
              y2 = y1 + (r1 + r2) * rng.uniformf(0.75, 0.85);
  b.add("bottom", sphere(Vec3(0, y0, 0), r0), c_body);
  b.add("middle", sphere(Vec3(0, y1, 0), r1), c_body);
  b.add("head", sphere(Vec3(0, y2, 0), r2), c_head);
  const float nh = r2 * rng.uniformf(0.25, 0.45);
  b.add("nose",
        cone(Vec3(0, y2, r2 * 0.85f + nh), r2 * rng.uniformf(0.12, 0.2), r2 * 0.03f, nh,
             rotation_ypr(0, kPi / 2, 0)),
        pal.next());
  if (rng.chance(0.75)) {
    const float hh = r2 * rng.uniformf(0.3, 0.5);
    b.add("hat", cylinder(Vec3(0, y2 + r2 * 0.8f + hh, 0), r2 * rng.uniformf(0.5, 0.8), hh),
          pal.next());
  }
}

void make_mushroom(Rng& rng, Builder& b) {
  Palette pal(rng);
  const Vec3 c_stem = pal.next(), c_cap = pal.next();
  const float sr = rng.uniformf(0.07, 0.16), shh = rng.uniformf(0.15, 0.32);
  const int stem_kind = rng.index(3);
  if (stem_kind == 0)
    b.add("stem", cylinder(Vec3(0, shh, 0), sr, shh), c_stem);
  else if (stem_kind == 1)
    b.add("stem", capsule(Vec3(0, shh, 0), sr, std::max(shh - sr, 0.01f)), c_stem);
  else
    b.add("stem", cone(Vec3(0, shh, 0), sr * 1.3f, sr * 0.8f, shh), c_stem);
  const float cr = rng.uniformf(0.25, 0.45), ch = rng.uniformf(0.1, 0.25);
  const Vec3 cap_c(0, 2 * shh + ch * 0.3f, 0);
  const int cap_kind = rng.index(3);
  if (cap_kind == 0)
    b.add("cap", ellipsoid(cap_c, Vec3(cr, ch, cr)), c_cap);
  else if (cap_kind == 1)
    b.add("cap", cone(cap_c, cr, cr * rng.uniformf(0.05, 0.3), ch), c_cap);
  else
    b.add("cap", cylinder(cap_c, cr, ch * 0.5f), c_cap);
  if (rng.chance(0.4))
    b.add(
        "ring",
        torus(Vec3(0, 2 * shh * rng.uniformf(0.55, 0.8), 0), sr * 1.05f, rng.uniformf(0.015, 0.03)),
        pal.next());
}

void make_blob(Rng& rng, Builder& b) {
  Palette pal(rng);
  const int n = 2 + rng.index(5);
  for (int i = 0; i < n; ++i) {
    const auto type = static_cast<PrimitiveType>(rng.index(kPrimitiveTypeCount));
    const Mat3 R = rotation_ypr(rng.uniformf(-kPi, kPi), rng.uniformf(-kPi / 2, kPi / 2),
                                rng.uniformf(-kPi, kPi));
    const float s = rng.uniformf(0.12, 0.32);
    Vec3 c(0, 0, 0);
    if (i > 0) {
      const Part& anchor = b.shape.parts[rng.index(i)];
      Vec3 d(static_cast<float>(rng.normal()), static_cast<float>(rng.normal()),
             static_cast<float>(rng.normal()));
      d.normalize();
      c = anchor.prim.center +
          d * (anchor.prim.support(d) - anchor.prim.center.dot(d) + s * rng.uniformf(0.0, 0.6));
    }
    Primitive p;
    const Vec3 h(s * rng.uniformf(0.5, 1.0), s * rng.uniformf(0.5, 1.0),
                 s * rng.uniformf(0.5, 1.0));
    switch (type) {
      case PrimitiveType::kBox:
        p = box(c, h, R);
        break;
      case PrimitiveType::kRoundedBox:
        p = rounded_box(c, h, 0.3f * h.minCoeff(), R);
        break;
      case PrimitiveType::kSphere:
        p = sphere(c, s);
        break;
      case PrimitiveType::kEllipsoid:
        p = ellipsoid(c, h, R);
        break;
      case PrimitiveType::kCylinder:
        p = cylinder(c, h.x(), h.y(), R);
        break;
      case PrimitiveType::kCone:
        p = cone(c, h.x(), h.x() * rng.uniformf(0.0, 0.7), h.y(), R);
        break;
      case PrimitiveType::kTorus:
        p = torus(c, s * 0.7f, s * rng.uniformf(0.15, 0.3), R);
        break;
      case PrimitiveType::kCapsule:
        p = capsule(c, h.x() * 0.6f, h.y(), R);
        break;
    }
    b.add("part_" + std::to_string(i), p, pal.next());
  }
}

struct FamilyEntry {
  const char* name;
  void (*make)(Rng&, Builder&);
};
const FamilyEntry kFamilies[] = {
    {"table", make_table},     {"chair", make_chair},       {"lamp", make_lamp},
    {"mug", make_mug},         {"car", make_car},           {"robot", make_robot},
    {"snowman", make_snowman}, {"mushroom", make_mushroom}, {"blob", make_blob},
};

const FamilyEntry& family_entry(const std::string& name) {
  for (const auto& f : kFamilies)
    if (name == f.name) return f;
  std::string all;
  for (const auto& f : kFamilies) all += std::string(all.empty() ? "" : ", ") + f.name;
  fail(ErrorCode::kUsage, "unknown toy family '", name, "' (expected one of: ", all, ")");
}

Shape build(const FamilyEntry& fam, uint64_t seed, Rng& rng, const WorldOptions& opt) {
  Builder b;
  b.shape.family = fam.name;
  b.shape.seed = seed;
  fam.make(rng, b);
  const float yaw_deg = rng.uniformf(-opt.max_yaw_deg, opt.max_yaw_deg);
  float tilt_deg = 0.f;
  if (opt.max_tilt_deg > opt.min_tilt_deg)
    tilt_deg = rng.uniformf(opt.min_tilt_deg, opt.max_tilt_deg);
  Mat3 R = rotation_ypr(deg(yaw_deg), 0, 0);
  // rotation_ypr(0, pitch, 0) is Rx(pitch): +Y turns towards +Z for a positive pitch.
  if (tilt_deg != 0.f) R = rotation_ypr(0, deg(tilt_deg), 0) * R;
  for (auto& p : b.shape.parts) p.prim.rotate(R);
  b.shape.yaw_deg = yaw_deg;
  b.shape.tilt_deg = tilt_deg;
  fit_to_frame(b.shape, opt.fit_extent);
  return b.shape;
}

}  // namespace

// --- Shape ---

float Shape::sdf(const Vec3& p, int* part_out, Vec3* grad) const {
  float best = std::numeric_limits<float>::infinity();
  int best_i = -1;
  for (size_t i = 0; i < parts.size(); ++i) {
    const float v = parts[i].prim.sdf(p);
    if (v < best) {
      best = v;
      best_i = static_cast<int>(i);
    }
  }
  if (part_out) *part_out = best_i;
  if (grad) {
    if (best_i >= 0)
      parts[best_i].prim.sdf(p, grad);
    else
      *grad = Vec3(0, 1, 0);
  }
  return best;
}

int Shape::part_at(const Vec3& p) const {
  int i = -1;
  sdf(p, &i);
  return i;
}

Vec3 Shape::normal(const Vec3& p) const {
  Vec3 g;
  sdf(p, nullptr, &g);
  const float n = g.norm();
  return n > 1e-12f ? Vec3(g / n) : Vec3(0, 1, 0);
}

void Shape::bounds(Vec3* lo, Vec3* hi) const {
  *lo = Vec3::Constant(std::numeric_limits<float>::infinity());
  *hi = -*lo;
  for (const auto& p : parts) {
    Vec3 a, b;
    p.prim.bounds(&a, &b);
    *lo = lo->cwiseMin(a);
    *hi = hi->cwiseMax(b);
  }
}

int Shape::find_part(const std::string& name) const {
  for (size_t i = 0; i < parts.size(); ++i)
    if (parts[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<Primitive> Shape::primitives() const {
  std::vector<Primitive> out;
  for (const auto& p : parts) out.push_back(p.prim);
  return out;
}

const std::vector<std::string>& families() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const auto& f : kFamilies) n.push_back(f.name);
    return n;
  }();
  return names;
}

Shape generate_shape(uint64_t seed, const WorldOptions& options) {
  Rng rng(seed);
  const auto& names = options.families.empty() ? families() : options.families;
  const std::string& fam = names[rng.index(static_cast<int>(names.size()))];
  return build(family_entry(fam), seed, rng, options);
}

Shape generate_shape(const std::string& family, uint64_t seed, const WorldOptions& options) {
  const FamilyEntry& fam = family_entry(family);
  Rng rng(seed);
  rng.next();  // keep the stream aligned with generate_shape(seed), which draws the family first
  return build(fam, seed, rng, options);
}

void fit_to_frame(Shape& shape, float extent) {
  VECSET_CHECK(!shape.parts.empty(), ErrorCode::kInvalidInput,
               "fit_to_frame: the shape has no parts");
  Vec3 lo, hi;
  shape.bounds(&lo, &hi);
  const Vec3 c = 0.5f * (lo + hi);
  const float half = 0.5f * (hi - lo).maxCoeff();
  VECSET_CHECK(half > 0.f && std::isfinite(half), ErrorCode::kInvalidInput,
               "fit_to_frame: degenerate bounds");
  const float s = extent / half;
  for (auto& p : shape.parts) p.prim.transform(s, -s * c);
}

}  // namespace vecset::toy
