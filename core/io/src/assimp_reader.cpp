// OBJ, OFF and STL through assimp. One Importer per call: assimp importers are not thread-safe.
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "formats.h"

namespace gsh::io_detail {

Result<Geometry> ReadMeshAssimp(const std::filesystem::path& path) {
  Assimp::Importer importer;
  // Drop what we never use so assimp does not spend time on it.
  importer.SetPropertyInteger(AI_CONFIG_PP_RVC_FLAGS, aiComponent_COLORS | aiComponent_TEXCOORDS |
                                                          aiComponent_TANGENTS_AND_BITANGENTS |
                                                          aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
                                                          aiComponent_TEXTURES | aiComponent_LIGHTS |
                                                          aiComponent_CAMERAS | aiComponent_MATERIALS);
  // Validation runs before the other steps and must stay: without it, faces with bad index lists
  // reach aiProcess_Triangulate, whose ai_assert aborts the process in Debian's build.
  const unsigned flags = aiProcess_ValidateDataStructure | aiProcess_Triangulate | aiProcess_PreTransformVertices |
                         aiProcess_RemoveComponent;
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(path.string(), flags);
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": cannot be parsed (" + e.what() + ")");
  }
  if (scene == nullptr) {
    return MakeError(ErrorCode::kDataLoss,
                     Describe(path) + ": cannot be parsed (" + importer.GetErrorString() + ")");
  }
  Geometry out;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* mesh = scene->mMeshes[m];
    const auto base = static_cast<std::int64_t>(out.vertices.points.size());
    for (unsigned v = 0; v < mesh->mNumVertices; ++v) {
      const aiVector3D& p = mesh->mVertices[v];
      out.vertices.points.emplace_back(p.x, p.y, p.z);
    }
    for (unsigned f = 0; f < mesh->mNumFaces; ++f) {
      const aiFace& face = mesh->mFaces[f];
      if (face.mNumIndices != 3 || face.mIndices == nullptr) continue;  // points and lines carry no surface
      std::array<int, 3> tri{};
      for (int k = 0; k < 3; ++k) {
        const unsigned index = face.mIndices[k];
        if (index >= mesh->mNumVertices) {
          return MakeError(ErrorCode::kDataLoss, Describe(path) + ": a face refers to vertex " +
                                                     std::to_string(index) + " of " +
                                                     std::to_string(mesh->mNumVertices));
        }
        tri[static_cast<std::size_t>(k)] = static_cast<int>(base + index);
      }
      out.triangles.push_back(tri);
    }
  }
  if (out.vertices.points.empty()) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no vertices");
  }
  return out;
}

}  // namespace gsh::io_detail
