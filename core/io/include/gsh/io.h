#pragma once
// Reading clouds and meshes from files. Every error names the file and what is wrong.
//
// Formats, chosen by extension (case-insensitive):
//   .pcd                     own reader (ascii, binary, binary_compressed; organised clouds lose NaN points)
//   .ply                     PCL (points or mesh, ascii or binary)
//   .off                     own reader (ascii; [ST][C][N][4][n]OFF; polygons as triangle fans)
//   .obj                     own reader (`f a`, `a/b`, `a//c`, `a/b/c`, negative indices; polygons as fans)
//   .stl                     own reader (ascii or binary)
//   .xyz .txt .pts .asc      plain text, one point per line: x y z, extra columns ignored
//   .xyzn                    plain text: x y z nx ny nz
// Meshes become clouds by area-weighted uniform surface sampling (SampleSurface).

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string_view>

#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/sampling.h"

namespace gsh {

enum class FileKind { kUnknown, kPcd, kPly, kObj, kOff, kStl, kXyz, kXyzn };

// The kind of file by its extension; kUnknown when not supported.
FileKind FileKindFromPath(const std::filesystem::path& path);
// True for the extensions LoadCloud accepts.
bool IsSupportedFile(const std::filesystem::path& path);
// The supported extensions, for messages and directory scans.
std::span<const std::string_view> SupportedExtensions();

// Reads a mesh file (.obj .off .stl, or .ply with faces).
Result<Mesh> LoadMesh(const std::filesystem::path& path);

struct LoadParams {
  SampleParams sampling;  // used when the file is a mesh
};

// Reads any supported file as a cloud: a point file as it is (non-finite points dropped),
// a mesh by surface sampling. Fails when no finite point remains.
Result<Cloud> LoadCloud(const std::filesystem::path& path, const LoadParams& params = {});

// True when the file holds a mesh (faces) rather than bare points.
Result<bool> IsMeshFile(const std::filesystem::path& path);

}  // namespace gsh
