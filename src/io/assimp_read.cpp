// OBJ / PLY / STL / OFF through assimp: nodes visited with their transforms, polygons triangulated,
// identical vertices joined, UVs flipped to the glTF convention (v down).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/mesh_io_parts.h"

#ifdef VECSET_HAVE_ASSIMP
#include <assimp/MemoryIOWrapper.h>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#endif

namespace vecset::io::detail {

using geometry::Mesh;
using geometry::Vec2;
using geometry::Vec3;

#ifndef VECSET_HAVE_ASSIMP

Mesh read_assimp_file(const std::string& path, const std::string& what, const References&) {
  fail(ErrorCode::kUnsupported, what, ": cannot read ", path,
       ": this build reads only .glb, .gltf, .obj and .ply (built without assimp)");
}

#else

namespace {

std::string normal_absolute(const std::string& p) {
  std::error_code ec;
  const auto a = std::filesystem::absolute(p, ec);
  return (ec ? std::filesystem::path(p) : a).lexically_normal().string();
}

// assimp opens the mesh and, for an OBJ, its material libraries itself. Through this file system
// it opens only the mesh (read once, as a regular file) and the material libraries that the OBJ's
// mtllib lines name and that References allows: assimp's own fallbacks (<mesh>.mtl, the name's
// last part in the mesh's folder, the working folder) find nothing else, and nothing is written.
class ReferenceIO : public Assimp::IOSystem {
 public:
  ReferenceIO(const std::string& mesh, std::vector<uint8_t> bytes, const std::string& what)
      : what_(what) {
    files_[normal_absolute(mesh)] = std::move(bytes);
  }
  void allow(const std::string& path) { allowed_.insert(normal_absolute(path)); }

  bool Exists(const char* file) const override {
    const std::string p = normal_absolute(file);
    return files_.count(p) > 0 || (allowed_.count(p) > 0 && fs::exists(p));
  }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (!mode || std::string(mode).find_first_of("wa+") != std::string::npos) return nullptr;
    const std::string p = normal_absolute(file);
    auto it = files_.find(p);
    if (it == files_.end()) {
      if (!allowed_.count(p) || !fs::exists(p)) return nullptr;
      try {
        it = files_
                 .emplace(p, fs::read_bytes(p, str(what_, ": material library"),
                                            fs::kMaxReferencedFileBytes))
                 .first;
      } catch (const Error& e) {
        log::warn(e.what(), "; ignoring it");
        allowed_.erase(p);
        return nullptr;
      }
    }
    return new Assimp::MemoryIOStream(it->second.data(), it->second.size());
  }
  void Close(Assimp::IOStream* file) override { delete file; }

 private:
  std::string what_;
  std::map<std::string, std::vector<uint8_t> > files_;  // the mesh and what has been read
  std::set<std::string> allowed_;
};

// The names of an OBJ's mtllib lines, as written (the rest of the line, as assimp takes it).
std::vector<std::string> material_libraries(const std::vector<uint8_t>& obj) {
  std::vector<std::string> out;
  const std::string_view text(reinterpret_cast<const char*>(obj.data()), obj.size());
  for (size_t at = text.find("mtllib"); at != std::string_view::npos;
       at = text.find("mtllib", at + 6)) {
    size_t start = at;
    while (start > 0 && (text[start - 1] == ' ' || text[start - 1] == '\t')) --start;
    if (start > 0 && text[start - 1] != '\n' && text[start - 1] != '\r') continue;
    size_t b = at + 6;
    if (b >= text.size() || (text[b] != ' ' && text[b] != '\t')) continue;
    while (b < text.size() && (text[b] == ' ' || text[b] == '\t')) ++b;
    size_t e = b;
    while (e < text.size() && text[e] != '\n' && text[e] != '\r' && text[e] != '\0') ++e;
    std::string name(text.substr(b, e - b));
    while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back()))) name.pop_back();
    if (!name.empty() && std::find(out.begin(), out.end(), name) == out.end()) out.push_back(name);
  }
  return out;
}

struct AssimpReader {
  const aiScene* scene;
  std::string what;
  const References& refs;
  std::map<unsigned, std::shared_ptr<Image> > textures;  // by material index
  std::map<std::string, std::shared_ptr<Image> > files;  // by texture path
  std::vector<MeshPart> parts;

  std::shared_ptr<Image> material_texture(unsigned mi) {
    auto it = textures.find(mi);
    if (it != textures.end()) return it->second;
    std::shared_ptr<Image> img;
    const aiMaterial* mat = scene->mMaterials[mi];
    aiString tex;
    if (mat->GetTexture(aiTextureType_DIFFUSE, 0, &tex) == AI_SUCCESS && tex.length > 0) {
      const std::string name = tex.C_Str();
      if (const aiTexture* emb = scene->GetEmbeddedTexture(tex.C_Str())) {
        if (emb->mHeight == 0) {  // compressed (PNG/JPEG) bytes
          img = decode_image(reinterpret_cast<const uint8_t*>(emb->pcData), emb->mWidth,
                             str(what, ": embedded texture ", name));
        } else {  // raw ARGB8888 texels
          img = std::make_shared<Image>(emb->mWidth, emb->mHeight, 4);
          for (size_t i = 0; i < size_t(emb->mWidth) * emb->mHeight; ++i) {
            const aiTexel& t = emb->pcData[i];
            img->data[i * 4 + 0] = t.r / 255.f;
            img->data[i * 4 + 1] = t.g / 255.f;
            img->data[i * 4 + 2] = t.b / 255.f;
            img->data[i * 4 + 3] = t.a / 255.f;
          }
        }
      } else {
        const std::string p = refs.resolve(name, what, "texture");
        auto f = files.find(p);
        if (p.empty()) {
          // not followed, or refused with a warning
        } else if (f != files.end()) {
          img = f->second;
        } else if (fs::exists(p)) {
          try {
            const auto bytes =
                fs::read_bytes(p, str(what, ": texture"), fs::kMaxReferencedFileBytes);
            img = decode_image(bytes.data(), bytes.size(), str(what, ": texture ", p));
          } catch (const Error& e) {
            if (e.code() != ErrorCode::kInvalidInput && e.code() != ErrorCode::kNotFound) throw;
            log::warn(e.what(), "; using the material colour");
          }
          files[p] = img;
        } else {
          log::warn(what, ": texture ", p, " not found; using the material colour");
        }
      }
    }
    textures[mi] = img;
    return img;
  }

  void mesh(const aiMesh* am, const aiMatrix4x4& M) {
    MeshPart part;
    const unsigned nv = am->mNumVertices;
    part.vertices.resize(nv);
    for (unsigned i = 0; i < nv; ++i) {
      const aiVector3D v = M * am->mVertices[i];
      part.vertices[i] = Vec3(v.x, v.y, v.z);
    }
    const float det = M.Determinant();
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      int a = int(face.mIndices[0]), b = int(face.mIndices[1]), c = int(face.mIndices[2]);
      if (det < 0) std::swap(b, c);
      part.faces.emplace_back(a, b, c);
    }
    if (am->HasVertexColors(0)) {
      part.colors.resize(nv);
      for (unsigned i = 0; i < nv; ++i) {
        const aiColor4D& c = am->mColors[0][i];
        part.colors[i] = Vec3(c.r, c.g, c.b);
      }
    }
    if (am->mMaterialIndex < scene->mNumMaterials) {
      const aiMaterial* mat = scene->mMaterials[am->mMaterialIndex];
      part.texture = material_texture(am->mMaterialIndex);
      aiString name;
      mat->Get(AI_MATKEY_NAME, name);
      aiColor4D kd(1, 1, 1, 1);
      // Assimp invents a grey "DefaultMaterial" for files without materials: ignore it.
      if (!part.texture && std::string(name.C_Str()) != AI_DEFAULT_MATERIAL_NAME &&
          aiGetMaterialColor(mat, AI_MATKEY_COLOR_DIFFUSE, &kd) == AI_SUCCESS)
        part.factor = Eigen::Vector4f(kd.r, kd.g, kd.b, 1.f);
    }
    if (part.texture && am->HasTextureCoords(0)) {
      part.uvs.resize(nv);
      for (unsigned i = 0; i < nv; ++i)
        part.uvs[i] = Vec2(am->mTextureCoords[0][i].x, am->mTextureCoords[0][i].y);
    }
    parts.push_back(std::move(part));
  }

  void node(const aiNode* n, const aiMatrix4x4& parent, int depth) {
    VECSET_CHECK(depth < 256, ErrorCode::kCorrupt, what, ": node hierarchy deeper than 256");
    const aiMatrix4x4 M = parent * n->mTransformation;
    for (unsigned k = 0; k < n->mNumMeshes; ++k) {
      VECSET_CHECK(n->mMeshes[k] < scene->mNumMeshes, ErrorCode::kCorrupt, what,
                   ": node refers to a missing mesh");
      mesh(scene->mMeshes[n->mMeshes[k]], M);
    }
    for (unsigned c = 0; c < n->mNumChildren; ++c) node(n->mChildren[c], M, depth + 1);
  }
};

}  // namespace

Mesh read_assimp_file(const std::string& path, const std::string& what, const References& beside) {
  const std::string ctx = str(what, " (", path, ")");
  References refs = beside;
  refs.dir = std::filesystem::path(path).parent_path().string();
  std::vector<uint8_t> bytes = fs::read_bytes(path, what);
  const bool obj = fs::extension_lower(path) == ".obj";
  const std::vector<std::string> libraries =
      obj ? material_libraries(bytes) : std::vector<std::string>();
  auto* io = new ReferenceIO(path, std::move(bytes), ctx);  // owned by the importer
  for (const auto& name : libraries) {
    const std::string p = refs.resolve(name, ctx, "material library");
    if (!p.empty()) io->allow(p);
  }
  Assimp::Importer importer;
  importer.SetIOHandler(io);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                         aiProcess_FlipUVs | aiProcess_SortByPType | aiProcess_DropNormals;
  const aiScene* scene = importer.ReadFile(path, flags);
  if (!scene || !scene->mRootNode)
    fail(ErrorCode::kCorrupt, ctx, ": cannot read the mesh (", importer.GetErrorString(), ")");
  AssimpReader r{scene, ctx, refs, {}, {}, {}};
  r.node(scene->mRootNode, aiMatrix4x4(), 0);
  return merge_parts(std::move(r.parts), ctx);
}

#endif  // VECSET_HAVE_ASSIMP

}  // namespace vecset::io::detail
