#pragma once
// Private to gsh_io: one reader per library, all returning gsh types.

#include <filesystem>
#include <string>

#include "gsh/cloud.h"
#include "gsh/error.h"

namespace gsh::io_detail {

std::string Describe(const std::filesystem::path& path);
Status CheckReadable(const std::filesystem::path& path);

// What a mesh-capable format holds: vertices (with normals when the file has them) and triangles,
// possibly none (a file of bare points).
struct Geometry {
  Cloud vertices;
  std::vector<std::array<int, 3>> triangles;
};

// The counts of a PLY or OFF header against the bytes that follow it (declared_counts.cpp).
Status CheckPlyCounts(const std::filesystem::path& path);
Status CheckOffCounts(const std::filesystem::path& path);

Result<Cloud> ReadXyz(const std::filesystem::path& path, bool with_normals);
Result<Cloud> ReadPcd(const std::filesystem::path& path);                // own reader, PCL blob
Result<Geometry> ReadPly(const std::filesystem::path& path);             // PCL
Result<Geometry> ReadMeshAssimp(const std::filesystem::path& path);      // assimp: OBJ, OFF, STL

}  // namespace gsh::io_detail
