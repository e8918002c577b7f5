// Internal to the glTF reader: the part of a glTF 2.0 document that mesh reading uses, filled by
// tinygltf (gltf_tinygltf.cpp; every build has it, header-only where Debian's shared library is
// absent), then interpreted (gltf_read.cpp). Field names and defaults follow the glTF 2.0 schema.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::io::detail {

struct GltfBufferView {
  int buffer = -1;
  size_t byte_offset = 0, byte_length = 0, byte_stride = 0;  // stride 0: tightly packed
};

struct GltfAccessor {
  int buffer_view = -1;  // -1: all zeros (then sparse substitutions)
  size_t byte_offset = 0;
  int component_type = 0;  // 5120 BYTE ... 5126 FLOAT
  bool normalized = false;
  size_t count = 0;
  int components = 0;  // SCALAR 1, VEC2 2, VEC3 3, VEC4 4; 0 for matrices (unsupported)
  int sparse_count = 0;
  int sparse_indices_view = -1, sparse_values_view = -1;
  size_t sparse_indices_offset = 0, sparse_values_offset = 0;
  int sparse_indices_type = 0;
};

struct GltfPrimitive {
  std::map<std::string, int> attributes;
  int indices = -1, material = -1, mode = 4;  // 4: TRIANGLES
  bool draco = false;                         // KHR_draco_mesh_compression present
};

struct GltfMaterial {
  Eigen::Vector4f base_color{1, 1, 1, 1};
  int base_color_texture = -1;
  int tex_coord = 0;
  // KHR_texture_transform on baseColorTexture.
  bool has_transform = false;
  double offset[2] = {0, 0}, rotation = 0, scale[2] = {1, 1};
};

struct GltfImage {
  std::vector<uint8_t> bytes;  // encoded (PNG/JPEG/...); empty when not loadable
  std::string uri;             // for messages
};

struct GltfNode {
  Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
  int mesh = -1;
  std::vector<int> children;
};

struct GltfDoc {
  std::vector<std::vector<uint8_t>> buffers;
  std::vector<GltfBufferView> views;
  std::vector<GltfAccessor> accessors;
  std::vector<std::vector<GltfPrimitive>> meshes;
  std::vector<GltfMaterial> materials;
  std::vector<int> texture_sources;  // textures[i].source (-1: none)
  std::vector<GltfImage> images;
  std::vector<GltfNode> nodes;
  std::vector<std::vector<int>> scenes;
  int scene = -1;
  std::vector<std::string> extensions_required;
};

struct References;

// tinygltf: .glb or .gltf by the file's extension (external buffers and images as `refs` allows:
// from the mesh's folder, or none), or .glb bytes (nothing outside them). Throws kCorrupt naming
// `what` for a file tinygltf cannot read, kInvalidInput for one that needs a file not read.
GltfDoc load_with_tinygltf(const std::string& path, const std::string& what,
                           const References& refs);
GltfDoc load_with_tinygltf(const std::vector<uint8_t>& bytes, const std::string& what);

// Flattens the document into one mesh (rules in io/mesh_io.h).
geometry::Mesh gltf_to_mesh(const GltfDoc& doc, const std::string& what);

}  // namespace vecset::io::detail
