// Triangle mesh with optional per-vertex colours, UVs and a baseColor texture.
#pragma once

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "core/image.h"

namespace vecset::geometry {

using Vec3 = Eigen::Vector3f;
using Vec2 = Eigen::Vector2f;
using Tri = Eigen::Vector3i;

struct Mesh {
  std::vector<Vec3> vertices;
  std::vector<Tri> faces;                  // counter-clockwise seen from outside
  std::vector<Vec3> colors;                // optional, one RGB in [0, 1] per vertex
  std::vector<Vec2> uvs;                   // optional, one per vertex (glTF convention: v down)
  std::shared_ptr<Image> texture;          // optional baseColor image (RGB or RGBA)
  Eigen::Vector4f base_color{1, 1, 1, 1};  // baseColorFactor

  bool empty() const { return faces.empty(); }
  bool has_colors() const { return !colors.empty() && colors.size() == vertices.size(); }
  bool has_texture() const { return texture && !uvs.empty() && uvs.size() == vertices.size(); }
};

struct Bounds {
  Vec3 min{0, 0, 0};
  Vec3 max{0, 0, 0};
  Vec3 center() const { return 0.5f * (min + max); }
  Vec3 extent() const { return max - min; }
};

Bounds bounds(const Mesh& mesh);
Vec3 face_normal(const Mesh& mesh, int face);  // unit (zero for degenerate faces)
float face_area(const Mesh& mesh, int face);
float surface_area(const Mesh& mesh);
// Signed volume by the divergence theorem; positive when faces wind outward.
double signed_volume(const Mesh& mesh);
// Throws kInvalidInput naming `what` for an empty mesh, NaN/Inf vertices or out-of-range indices.
void validate(const Mesh& mesh, const std::string& what);
// Bilinear lookup with repeat wrap of a texture at a glTF uv (RGB; grey broadcast).
Vec3 sample_texture(const Image& image, const Vec2& uv);
// Colour of a surface point (face, barycentrics b1, b2): texture, vertex colour or base colour.
Vec3 surface_color(const Mesh& mesh, int face, float b1, float b2);
// Applies v' = s * R v + t to every vertex.
void transform(Mesh& mesh, const Eigen::Matrix3f& R, const Vec3& t, float s = 1.f);
void flip_faces(Mesh& mesh);
// Several meshes as one (positions, faces and per-vertex colours; a mesh without colours in its
// base colour; no UVs or texture): a scene's objects seen together.
Mesh concatenated(const std::vector<Mesh>& meshes);

}  // namespace vecset::geometry
