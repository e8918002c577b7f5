// Mesh files: glTF 2.0 (.glb, .gltf), OBJ, PLY (and STL/OFF) in; .glb, .ply and .obj out.
//
// Reading flattens a whole file into one geometry::Mesh in the file's own frame (glTF: +Y up,
// metres, no re-centring):
//   * glTF (parsed by tinygltf, which every build has): every node of the default scene (or of all
//   root
//     nodes when there is no scene) is visited with its accumulated transform (matrix or T*R*S);
//     every triangle primitive of every mesh instance is appended (mode TRIANGLES, TRIANGLE_STRIP
//     and TRIANGLE_FAN; points and lines are skipped with a warning). Indexed and non-indexed
//     primitives, sparse accessors, float and normalized integer attributes are read. Per
//     primitive: TEXCOORD_n (the set named by the material's baseColorTexture.texCoord,
//     KHR_texture_transform applied), COLOR_0 (VEC3/VEC4; float, normalized ubyte or ushort),
//     baseColorFactor and the baseColor image (PNG/JPEG, embedded or external, decoded with stb). A
//     node with a mirroring transform (negative determinant) has its faces flipped so that they
//     stay counter-clockwise seen from outside.
//   * OBJ/PLY/STL/OFF through assimp (when built with it): node transforms applied, polygons
//     triangulated, identical vertices joined, UVs flipped to the glTF convention (v down),
//     vertex colours and the diffuse texture of OBJ materials (map_Kd) read. Without assimp,
//     OBJ and PLY are read by readers of our own (same rules; PLY ascii and binary, OBJ with
//     mtllib Kd/map_Kd); STL/OFF then need assimp.
//
// Colours when parts are merged (one Mesh holds one texture or one colour per vertex):
//   1. No part is textured: when every part has the same baseColorFactor and no vertex colours,
//      Mesh::base_color is that factor; otherwise every vertex gets colour = factor.rgb x COLOR_0
//      (COLOR_0 = 1 when absent) and base_color is white.
//   2. Every part uses the same image with the same factor: that texture, its UVs and the factor.
//   3. Parts use different images or factors: the images are packed into one atlas (skyline
//      packing by stb_rect_pack, 2 texels of wrap-around padding per tile, so that bilinear
//      repeat-wrap lookups at UVs in a tile give the same colour as in the original image), each
//      tile multiplied by its part's factor; untextured parts get a small tile of their factor
//      colour; UVs are remapped into the atlas and base_color is white. Exact for every UV inside
//      [k, k+1] of one integer period per part.
//   4. When an atlas cannot represent a part (UVs spanning several texture repeats, or vertex
//      colours mixed with textured parts), every part is baked to per-vertex colours instead (the
//      texture sampled at each vertex, times factor and COLOR_0); a warning says so.
// Vertex colours of a textured part are kept in Mesh::colors only in case 2 (they multiply the
// texture in glTF; geometry::surface_color ignores them when a texture is present).
//
// Errors: kNotFound for a missing file, kCorrupt for an unreadable or inconsistent file,
// kInvalidInput for an empty mesh or non-finite vertices (geometry::validate), kUnsupported for an
// unknown extension, a format this build was compiled without, or Draco/meshopt compression.
#pragma once

#include <Eigen/Core>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::io {

// The files a mesh refers to: an OBJ's mtllib and the map_Kd of its materials, a glTF's buffers
// and images whose URI is not a data URI. They are read from the mesh's own folder only (an
// absolute path, or '..' out of that folder, is refused: an error for a glTF buffer, a warning
// and the file skipped for the optional material libraries and textures), and only as regular
// files of at most fs::kMaxReferencedFileBytes. The mesh file itself must be a regular file.
struct MeshReadOptions {
  // Off (a server's uploads): none of them is read, the mesh is read without them, and
  // `ignored` (when given) gets their names as the file writes them.
  bool external_references = true;
  std::vector<std::string>* ignored = nullptr;
};

// Reads a mesh by extension (.glb, .gltf, .obj, .ply, .stl, .off). `what` names the input in
// error messages (e.g. "--mesh"). The result has passed geometry::validate.
geometry::Mesh read_mesh(const std::string& path, const std::string& what = "mesh",
                         const MeshReadOptions& options = {});

// Parses a .glb held in memory (no external resources).
geometry::Mesh read_glb_bytes(const std::vector<uint8_t>& bytes, const std::string& what = "glb");

struct GlbWriteOptions {
  bool texture = true;  // write UVs and the texture as an embedded PNG when the mesh has them
  bool colors = true;   // otherwise write COLOR_0 (float RGB) when the mesh has vertex colours
  std::string generator = "vecset";
  // When not null: written as asset.extras.vecset_toy_world, the mark of a toy-world object (its
  // family and seed) or of an edit of one (see toy_world_mark).
  nlohmann::json toy_world;
};

// Encodes a mesh as glTF 2.0 binary: one node, one triangle primitive with POSITION (float VEC3,
// min/max), uint32 indices and one material. With a texture (and options.texture): TEXCOORD_0 and
// a PNG baseColorTexture with baseColorFactor = mesh.base_color. Else with colours: COLOR_0 and a
// white factor. Else baseColorFactor = mesh.base_color. Metallic 0, roughness 1, double-sided off.
std::vector<uint8_t> encode_glb(const geometry::Mesh& mesh, const GlbWriteOptions& options = {});
// Several meshes as the primitives of one glTF mesh, each with its own material (and texture,
// shared between parts that use the same image): what a part holds is written exactly as
// encode_glb would write it alone. Reading the file back merges the parts (see above).
std::vector<uint8_t> encode_glb_parts(const std::vector<const geometry::Mesh*>& parts,
                                      const GlbWriteOptions& options = {});
void write_glb_parts(const std::string& path, const std::vector<const geometry::Mesh*>& parts,
                     const GlbWriteOptions& options = {});
// A scene of several objects: one root node per GlbNode (its name, its local matrix written as
// "matrix" unless it is the identity) with one mesh of the node's parts, written as
// encode_glb_parts writes parts (materials numbered over all nodes' parts in order).
struct GlbNode {
  std::string name;
  std::vector<const geometry::Mesh*> parts;
  Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();  // node frame -> scene frame
};
std::vector<uint8_t> encode_glb_scene(const std::vector<GlbNode>& nodes,
                                      const GlbWriteOptions& options = {});
void write_glb_scene(const std::string& path, const std::vector<GlbNode>& nodes,
                     const GlbWriteOptions& options = {});
// Writes encode_glb(mesh) atomically.
void write_glb(const std::string& path, const geometry::Mesh& mesh,
               const GlbWriteOptions& options = {});
// Binary little-endian PLY: x y z [red green blue as uchar] and triangle faces (faces omitted when
// the mesh has none, i.e. a point cloud). Written atomically.
void write_ply(const std::string& path, const geometry::Mesh& mesh);
// Wavefront OBJ with v [r g b], vt (v flipped back to OBJ's v-up) and f. Written atomically; the
// texture is not written.
void write_obj(const std::string& path, const geometry::Mesh& mesh);
// Dispatches by extension: .glb, .ply or .obj.
void write_mesh(const std::string& path, const geometry::Mesh& mesh);

// The toy-world mark of a glTF file (.glb, .gltf): its asset.extras.vecset_toy_world, or null when
// it has none, is not glTF or cannot be read. Only the GLB header and its JSON chunk are read. The
// mark decides whether a toy model's notice is given, never whether the file is read.
nlohmann::json toy_world_mark(const std::string& path);

// What this build can read: glTF always; OBJ/PLY/STL/OFF only with assimp.
bool gltf_supported();
bool assimp_supported();

}  // namespace vecset::io
