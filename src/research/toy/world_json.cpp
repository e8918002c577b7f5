// The toy world's JSON form (toy/world.h): primitives, shapes, boxes and edits, read back with
// the field named on error (kCorrupt): a value of another type, or a number that does not fit
// its field, is refused before it is converted.
#include <nlohmann/json.hpp>

#include <string>

#include "core/error.h"
#include "core/json_field.h"
#include "toy/world.h"

namespace vecset::toy {

// --- JSON ---

namespace {
nlohmann::json vec_json(const Vec3& v) {
  return {v.x(), v.y(), v.z()};
}
constexpr const char* kWhat = "toy json";
float num(const nlohmann::json& v, const char* field) {
  return detail::json_number<float>(v, field, kWhat);
}
std::string text(const nlohmann::json& v, const char* field) {
  VECSET_CHECK(v.is_string(), ErrorCode::kCorrupt, kWhat, ": field '", field,
               "' must be a string, got ", v.dump());
  return v.get<std::string>();
}
Vec3 json_vec(const nlohmann::json& j, const char* field) {
  VECSET_CHECK(j.is_array() && j.size() == 3, ErrorCode::kCorrupt, "toy json: field '", field,
               "' must be an array of 3 numbers");
  return Vec3(num(j[0], field), num(j[1], field), num(j[2], field));
}
const nlohmann::json& req(const nlohmann::json& j, const char* field) {
  VECSET_CHECK(j.is_object() && j.contains(field), ErrorCode::kCorrupt, "toy json: missing field '",
               field, "'");
  return j.at(field);
}
nlohmann::json mat_json(const Mat3& R) {
  nlohmann::json a = nlohmann::json::array();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a.push_back(R(r, c));
  return a;
}
Mat3 json_mat(const nlohmann::json& j, const char* field) {
  VECSET_CHECK(j.is_array() && j.size() == 9, ErrorCode::kCorrupt, "toy json: field '", field,
               "' must be 9 numbers (row-major 3x3)");
  Mat3 R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = num(j[r * 3 + c], field);
  return R;
}
}  // namespace

nlohmann::json to_json(const Primitive& p) {
  return {{"type", primitive_type_name(p.type)},
          {"center", vec_json(p.center)},
          {"rotation", mat_json(p.rotation)},
          {"half", vec_json(p.half)},
          {"radius", p.radius},
          {"radius2", p.radius2},
          {"half_height", p.half_height}};
}

Primitive primitive_from_json(const nlohmann::json& j) {
  Primitive p;
  p.type = primitive_type_from_name(text(req(j, "type"), "type"));
  p.center = json_vec(req(j, "center"), "center");
  p.rotation = json_mat(req(j, "rotation"), "rotation");
  p.half = json_vec(req(j, "half"), "half");
  p.radius = num(req(j, "radius"), "radius");
  p.radius2 = num(req(j, "radius2"), "radius2");
  p.half_height = num(req(j, "half_height"), "half_height");
  return p;
}

nlohmann::json to_json(const Shape& s) {
  nlohmann::json parts = nlohmann::json::array();
  for (const auto& p : s.parts)
    parts.push_back(
        {{"name", p.name}, {"color", vec_json(p.color)}, {"primitive", to_json(p.prim)}});
  return {{"family", s.family}, {"seed", s.seed}, {"parts", parts}};
}

Shape shape_from_json(const nlohmann::json& j) {
  Shape s;
  s.family = text(req(j, "family"), "family");
  s.seed = detail::json_number<uint64_t>(req(j, "seed"), "seed", kWhat);
  const auto& parts = req(j, "parts");
  VECSET_CHECK(parts.is_array(), ErrorCode::kCorrupt, kWhat, ": field 'parts' must be an array");
  for (const auto& p : parts)
    s.parts.push_back(Part{text(req(p, "name"), "name"), primitive_from_json(req(p, "primitive")),
                           json_vec(req(p, "color"), "color")});
  return s;
}

nlohmann::json to_json(const OrientedBox& b) {
  return {{"center", vec_json(b.center)},
          {"rotation", mat_json(b.rotation)},
          {"half", vec_json(b.half)}};
}

OrientedBox box_from_json(const nlohmann::json& j) {
  OrientedBox b;
  b.center = json_vec(req(j, "center"), "center");
  b.rotation = json_mat(req(j, "rotation"), "rotation");
  b.half = json_vec(req(j, "half"), "half");
  return b;
}

nlohmann::json to_json(const Edit& e) {
  nlohmann::json j = {{"kind", edit_kind_name(e.kind)}, {"part", e.part}};
  if (e.kind == EditKind::kSwap || e.kind == EditKind::kAdd) j["primitive"] = to_json(e.new_prim);
  if (e.kind == EditKind::kAdd) j["color"] = vec_json(e.new_color);
  if (e.kind == EditKind::kResize) j["scale"] = vec_json(e.scale);
  if (e.kind == EditKind::kMove) j["offset"] = vec_json(e.offset);
  return j;
}

Edit edit_from_json(const nlohmann::json& j) {
  Edit e;
  e.kind = edit_kind_from_name(text(req(j, "kind"), "kind"));
  e.part = text(req(j, "part"), "part");
  if (e.kind == EditKind::kSwap || e.kind == EditKind::kAdd)
    e.new_prim = primitive_from_json(req(j, "primitive"));
  if (e.kind == EditKind::kAdd) e.new_color = json_vec(req(j, "color"), "color");
  if (e.kind == EditKind::kResize) e.scale = json_vec(req(j, "scale"), "scale");
  if (e.kind == EditKind::kMove) e.offset = json_vec(req(j, "offset"), "offset");
  return e;
}

}  // namespace vecset::toy
