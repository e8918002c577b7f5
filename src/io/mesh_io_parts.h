// Internal to the mesh readers: one part per glTF primitive instance or assimp mesh, and the merge
// of parts into one geometry::Mesh (rules in io/mesh_io.h).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::io::detail {

struct MeshPart {
  std::vector<geometry::Vec3> vertices;
  std::vector<geometry::Tri> faces;
  std::vector<geometry::Vec3> colors;  // empty, or one per vertex (COLOR_0)
  std::vector<geometry::Vec2> uvs;     // empty, or one per vertex (glTF convention, v down)
  std::shared_ptr<Image> texture;      // baseColor image, shared between parts using it
  Eigen::Vector4f factor{1, 1, 1, 1};  // baseColorFactor
};

geometry::Mesh merge_parts(std::vector<MeshPart> parts, const std::string& what);

// Decodes PNG/JPEG/... bytes (core's decode_image), shared between the parts that use them.
std::shared_ptr<Image> decode_image(const uint8_t* data, size_t size, const std::string& what);

geometry::Mesh read_gltf_file(const std::string& path, const std::string& what);
geometry::Mesh read_gltf_memory(const std::vector<uint8_t>& bytes, const std::string& what);
geometry::Mesh read_assimp_file(const std::string& path, const std::string& what);
// Readers of our own for builds without assimp (io/obj_ply_read.cpp).
geometry::Mesh read_obj_native(const std::string& path, const std::string& what);
geometry::Mesh read_ply_native(const std::string& path, const std::string& what);

}  // namespace vecset::io::detail
