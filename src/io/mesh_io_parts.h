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

// The files a mesh refers to (OBJ mtllib and map_Kd, glTF buffer and image URIs that are not data
// URIs): read from the mesh's folder only (fs::resolve_reference), regular files of at most
// fs::kMaxReferencedFileBytes; or, when `follow` is false, not at all, their names listed in
// `ignored` (once each).
struct References {
  std::string dir;  // the mesh's folder ("": the working folder), set by each reader from its path
  bool follow = true;
  std::vector<std::string>* ignored = nullptr;

  // The path to read for `name` as the file writes it, relative to `sub` (the folder of the file
  // that names it, relative to `dir`), or empty: not followed (listed as ignored), or refused
  // with a warning that names `kind` ("texture", ...) and why.
  std::string resolve(const std::string& name, const std::string& what, const char* kind,
                      const std::string& sub = "") const;
  void ignore(const std::string& name) const;
};

geometry::Mesh read_gltf_file(const std::string& path, const std::string& what,
                              const References& refs = {});
// .glb bytes: nothing outside them is read.
geometry::Mesh read_gltf_memory(const std::vector<uint8_t>& bytes, const std::string& what);
geometry::Mesh read_assimp_file(const std::string& path, const std::string& what,
                                const References& refs = {});
// Readers of our own for builds without assimp (io/obj_ply_read.cpp).
geometry::Mesh read_obj_native(const std::string& path, const std::string& what,
                               const References& refs = {});
geometry::Mesh read_ply_native(const std::string& path, const std::string& what);

}  // namespace vecset::io::detail
