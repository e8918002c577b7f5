// OBJ / PLY / STL / OFF through assimp: nodes visited with their transforms, polygons triangulated,
// identical vertices joined, UVs flipped to the glTF convention (v down).
#include <cmath>
#include <filesystem>
#include <map>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/mesh_io_parts.h"

#ifdef VECSET_HAVE_ASSIMP
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/Importer.hpp>
#endif

namespace vecset::io::detail {

using geometry::Mesh;
using geometry::Vec2;
using geometry::Vec3;

#ifndef VECSET_HAVE_ASSIMP

Mesh read_assimp_file(const std::string& path, const std::string& what) {
  fail(ErrorCode::kUnsupported, what, ": cannot read ", path,
       ": this build reads only .glb, .gltf, .obj and .ply (built without assimp)");
}

#else

namespace {

struct AssimpReader {
  const aiScene* scene;
  std::string what;
  std::string dir;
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
        std::string p = name;
        for (auto& ch : p)
          if (ch == '\\') ch = '/';
        if (!std::filesystem::path(p).is_absolute()) p = fs::join(dir, p);
        auto f = files.find(p);
        if (f != files.end()) {
          img = f->second;
        } else if (fs::exists(p)) {
          img = std::make_shared<Image>(read_image(p, str(what, ": texture")));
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

Mesh read_assimp_file(const std::string& path, const std::string& what) {
  Assimp::Importer importer;
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                         aiProcess_FlipUVs | aiProcess_SortByPType | aiProcess_DropNormals;
  const aiScene* scene = importer.ReadFile(path, flags);
  const std::string ctx = str(what, " (", path, ")");
  if (!scene || !scene->mRootNode)
    fail(ErrorCode::kCorrupt, ctx, ": cannot read the mesh (", importer.GetErrorString(), ")");
  AssimpReader r{scene, ctx, std::filesystem::path(path).parent_path().string(), {}, {}, {}};
  r.node(scene->mRootNode, aiMatrix4x4(), 0);
  return merge_parts(std::move(r.parts), ctx);
}

#endif  // VECSET_HAVE_ASSIMP

}  // namespace vecset::io::detail
