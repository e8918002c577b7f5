// A glTF 2.0 scene of several objects, kept as read, for editing some of its objects and writing
// the rest back unchanged.
//
// Reading (.glb or .gltf, through the same tinygltf reader and the same rules as io/mesh_io.h:
// external buffers and images from the file's own folder only) keeps the document: its JSON as
// written and the bytes of every buffer and image. mesh_nodes() lists the objects: every node of
// the default scene (scene 0 when none is named; every root node when the file has no scene) that
// has a mesh, depth first, with its world matrix, the product of its ancestors' local matrices and
// its own (node matrix, or translation * rotation * scale). node_mesh() reads one object as
// read_mesh would read a file that held only that node: every triangle primitive of its mesh
// merged, with its vertex colours, UVs and baseColor texture.
//
// Writing (always glTF binary) changes only what a replacement needs. A replaced node gets a new
// mesh, appended after the existing ones: one triangle primitive with POSITION (float, min/max),
// uint32 indices and, as encode_glb writes them, TEXCOORD_0 and an embedded PNG texture (new
// image, sampler and texture) or COLOR_0; its data is appended to buffer 0 (the BIN chunk) in new
// bufferViews and accessors. Its material: the one of the node's first triangle primitive when the
// replacement has neither colours nor a texture and that material is untextured with the
// replacement's base_color as its baseColorFactor; otherwise a new one (baseColorFactor =
// base_color, white with vertex colours; metallic 0, roughness 1). The node's `mesh` points at the
// new mesh; its name, transform, children, extensions and extras are kept, and so is every other
// object of the document: nodes, meshes (the replaced node's old mesh too, which other nodes may
// share), materials, textures, samplers, images, accessors, bufferViews, buffers, scenes,
// extensions, with the same indices, the same JSON values and the same bytes. The replacement is
// given in the node's local frame (node_mesh(node, false) is the mesh it replaces).
//
// What the output cannot keep as it is: buffer 0 becomes the BIN chunk (a .gltf's first buffer
// file or data URI is embedded there, same bytes); other buffers and images that are files of
// their own become data URIs (same bytes), so that the .glb holds everything it needs.
//
// Limits (kUnsupported when a replaced node has them): skins, morph targets (primitive targets or
// weights), Draco-compressed primitives. Only the default scene is listed; a node of another
// scene cannot be replaced (kUsage), and a replaced node that several scenes share changes in all
// of them. A replacement's texture is written as a new PNG image, even when it is the node's
// original one.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::io {

struct SceneNode {
  int node = -1;  // index in the document's nodes
  std::string name;
  Eigen::Matrix4d world = Eigen::Matrix4d::Identity();  // node frame -> scene frame
  int mesh = -1;                                        // index in the document's meshes
};

class GltfScene {
 public:
  // Reads a .glb or .gltf. kNotFound for a missing file, kCorrupt for one that is not readable
  // glTF 2.0 or whose default scene's node graph is cyclic, reaches a node twice or refers to
  // nodes or meshes that do not exist (all naming the file), kUnsupported for another extension;
  // a buffer that cannot be read as io/mesh_io.h allows is kInvalidInput.
  static GltfScene read(const std::string& path);

  GltfScene(GltfScene&&) noexcept;
  GltfScene& operator=(GltfScene&&) noexcept;
  ~GltfScene();

  const std::string& path() const;

  // The nodes of the default scene that have a mesh, depth first (children in their order).
  std::vector<SceneNode> mesh_nodes() const;

  // The mesh of a node of mesh_nodes(), in the node's frame or (world) in the scene's frame; faces
  // flipped where the world matrix mirrors. kUsage for another node; the reader's errors for its
  // primitives; kInvalidInput when it has no triangle.
  geometry::Mesh node_mesh(int node, bool world = false) const;

  // The document as .glb with the meshes of the given nodes (of mesh_nodes()) replaced, each given
  // in its node's frame. kUsage for a node that is not listed, kInvalidInput for an invalid mesh,
  // kUnsupported for a node with a skin, morph targets or Draco compression.
  std::vector<uint8_t> write_glb_with(const std::map<int, geometry::Mesh>& replacements) const;
  // Same, written atomically to `path` (never over the file that was read: kUsage).
  void write_with(const std::string& path, const std::map<int, geometry::Mesh>& replacements) const;

 private:
  struct Impl;
  explicit GltfScene(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vecset::io
