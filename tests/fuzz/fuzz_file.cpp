// A file parser of gsh_io on arbitrary bytes: the input is written to a scratch file with the
// format's extension and read back through the public loaders. Built once per format family
// (GSH_FUZZ_FORMAT_<name>, see CMakeLists.txt). A loader must answer an error or a cloud of finite
// points; a mesh's triangles must index its vertices; LoadMesh and IsMeshFile must agree.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include <pcl/console/print.h>

#include "fuzz_support.h"
#include "gsh/io.h"

namespace {

#if defined(GSH_FUZZ_FORMAT_pcd)
constexpr std::array<std::string_view, 1> kExtensions = {".pcd"};
#elif defined(GSH_FUZZ_FORMAT_ply)
constexpr std::array<std::string_view, 1> kExtensions = {".ply"};
#elif defined(GSH_FUZZ_FORMAT_obj)
constexpr std::array<std::string_view, 1> kExtensions = {".obj"};
#elif defined(GSH_FUZZ_FORMAT_off)
constexpr std::array<std::string_view, 1> kExtensions = {".off"};
#elif defined(GSH_FUZZ_FORMAT_stl)
constexpr std::array<std::string_view, 1> kExtensions = {".stl"};
#elif defined(GSH_FUZZ_FORMAT_xyz)
constexpr std::array<std::string_view, 2> kExtensions = {".xyz", ".xyzn"};  // .txt .pts .asc: same reader
#else
#error "define one GSH_FUZZ_FORMAT_<name>"
#endif

void CheckMesh(const gsh::Mesh& mesh) {
  if (mesh.triangles.empty()) gsh::fuzz::Fail("LoadMesh: a mesh without triangles returned as success");
  const auto n = static_cast<int>(mesh.vertices.size());
  for (const auto& t : mesh.triangles) {
    for (int index : t) {
      if (index < 0 || index >= n) {
        gsh::fuzz::Fail("LoadMesh: a triangle refers to vertex " + std::to_string(index) + " of " + std::to_string(n));
      }
    }
  }
}

void FuzzOne(const gsh::fuzz::fs::path& path) {
  gsh::LoadParams params;
  params.sampling.num_points = 256;  // the sampler's cost is not what is fuzzed here
  auto cloud = gsh::LoadCloud(path, params);
  gsh::fuzz::Report("LoadCloud", cloud.has_value(),
                    cloud ? std::to_string(cloud->size()) + " points" + (cloud->HasNormals() ? " with normals" : "")
                          : cloud.error().message);
  if (cloud) gsh::fuzz::CheckCloud(*cloud, "LoadCloud");
  const gsh::FileKind kind = gsh::FileKindFromPath(path);
  if (kind == gsh::FileKind::kXyz || kind == gsh::FileKind::kXyzn || kind == gsh::FileKind::kPcd) {
    return;
  }
  auto mesh = gsh::LoadMesh(path);
  gsh::fuzz::Report("LoadMesh", mesh.has_value(),
                    mesh ? std::to_string(mesh->triangles.size()) + " triangles" : mesh.error().message);
  if (mesh) CheckMesh(*mesh);
  auto is_mesh = gsh::IsMeshFile(path);
  if (mesh && !(is_mesh && *is_mesh)) gsh::fuzz::Fail("LoadMesh succeeded where IsMeshFile says no mesh");
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);  // PCL reports every bad header on stderr
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  for (std::string_view ext : kExtensions) {
    const auto path = gsh::fuzz::ScratchDir() / ("input" + std::string(ext));
    gsh::fuzz::WriteFile(path, data, size);
    FuzzOne(path);
  }
  return 0;
}
