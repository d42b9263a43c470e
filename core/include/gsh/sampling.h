#pragma once
// Turning meshes into clouds.

#include <cstddef>
#include <cstdint>

#include "gsh/cloud.h"
#include "gsh/error.h"

namespace gsh {

struct SampleParams {
  std::size_t num_points = 4096;  // points drawn from the surface
  std::uint64_t seed = 1;         // same mesh + same seed = same cloud, on every platform
};

// Area-weighted uniform sampling of a mesh's surface; normals are the triangles' normals
// (as oriented by the winding). Fails on an empty mesh, out-of-range indices, non-finite
// vertices or zero total area.
Result<Cloud> SampleSurface(const Mesh& mesh, const SampleParams& params = {});

}  // namespace gsh
