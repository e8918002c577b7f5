#include "geometry/mesh.h"

#include <Eigen/Geometry>
#include <cmath>

#include "core/error.h"

namespace vecset::geometry {

Bounds bounds(const Mesh& mesh) {
  Bounds b;
  if (mesh.vertices.empty()) return b;
  b.min = b.max = mesh.vertices[0];
  for (const auto& v : mesh.vertices) {
    b.min = b.min.cwiseMin(v);
    b.max = b.max.cwiseMax(v);
  }
  return b;
}

Vec3 face_normal(const Mesh& mesh, int f) {
  const Tri& t = mesh.faces[f];
  Vec3 n =
      (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
  const float len = n.norm();
  return len > 0 ? Vec3(n / len) : Vec3(0, 0, 0);
}

float face_area(const Mesh& mesh, int f) {
  const Tri& t = mesh.faces[f];
  return 0.5f * (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                    .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]])
                    .norm();
}

float surface_area(const Mesh& mesh) {
  double a = 0;
  for (int f = 0; f < static_cast<int>(mesh.faces.size()); ++f) a += face_area(mesh, f);
  return static_cast<float>(a);
}

double signed_volume(const Mesh& mesh) {
  double v = 0;
  for (const auto& t : mesh.faces) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    v += a.dot(b.cross(c));
  }
  return v / 6.0;
}

void validate(const Mesh& mesh, const std::string& what) {
  if (mesh.vertices.empty() || mesh.faces.empty())
    fail(ErrorCode::kInvalidInput, what, ": the mesh is empty (", mesh.vertices.size(),
         " vertices, ", mesh.faces.size(), " faces)");
  for (size_t i = 0; i < mesh.vertices.size(); ++i)
    if (!mesh.vertices[i].allFinite())
      fail(ErrorCode::kInvalidInput, what, ": vertex ", i, " is not finite (NaN or Inf)");
  const int n = static_cast<int>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.faces[f][k] < 0 || mesh.faces[f][k] >= n)
        fail(ErrorCode::kInvalidInput, what, ": face ", f, " refers to vertex ", mesh.faces[f][k],
             " but the mesh has ", n, " vertices");
}

Vec3 sample_texture(const Image& im, const Vec2& uv_in) {
  // A NaN or infinite coordinate (a broken file's TEXCOORD) samples the corner (0, 0).
  const Vec2 uv = uv_in.allFinite() ? uv_in : Vec2(0, 0);
  const float u = uv.x() - std::floor(uv.x()), v = uv.y() - std::floor(uv.y());
  const float fx = u * im.width - 0.5f, fy = v * im.height - 0.5f;
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const float ax = fx - x0, ay = fy - y0;
  Vec3 c(0, 0, 0);
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int x = ((x0 + dx) % im.width + im.width) % im.width;
      const int y = ((y0 + dy) % im.height + im.height) % im.height;
      const float w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      const Vec3 p = im.channels >= 3 ? Vec3(im.at(x, y, 0), im.at(x, y, 1), im.at(x, y, 2))
                                      : Vec3::Constant(im.at(x, y, 0));
      c += w * p;
    }
  return c;
}

Vec3 surface_color(const Mesh& mesh, int f, float b1, float b2) {
  const Tri& t = mesh.faces[f];
  const float b0 = 1.f - b1 - b2;
  Vec3 base = mesh.base_color.head<3>();
  if (mesh.has_texture()) {
    const Vec2 uv = b0 * mesh.uvs[t[0]] + b1 * mesh.uvs[t[1]] + b2 * mesh.uvs[t[2]];
    return sample_texture(*mesh.texture, uv).cwiseProduct(base);
  }
  if (mesh.has_colors())
    return b0 * mesh.colors[t[0]] + b1 * mesh.colors[t[1]] + b2 * mesh.colors[t[2]];
  return base;
}

void transform(Mesh& mesh, const Eigen::Matrix3f& R, const Vec3& t, float s) {
  for (auto& v : mesh.vertices) v = s * (R * v) + t;
  if (R.determinant() * s < 0) flip_faces(mesh);
}

void flip_faces(Mesh& mesh) {
  for (auto& f : mesh.faces) std::swap(f[1], f[2]);
}

Mesh concatenated(const std::vector<Mesh>& meshes) {
  Mesh all;
  for (const auto& m : meshes) {
    const int base = static_cast<int>(all.vertices.size());
    all.vertices.insert(all.vertices.end(), m.vertices.begin(), m.vertices.end());
    for (const auto& f : m.faces) all.faces.emplace_back(f + Tri::Constant(base));
    if (m.has_colors())
      all.colors.insert(all.colors.end(), m.colors.begin(), m.colors.end());
    else
      all.colors.resize(all.vertices.size(), m.base_color.head<3>());
  }
  return all;
}

}  // namespace vecset::geometry
