#pragma once
// Turning a file into a cloud the server accepts: meshes sampled, non-finite points dropped
// (the server rejects them rather than dropping them), and clouds above the server's point limit
// reduced instead of rejected.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gsh/baselines.h"
#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/views.h"
#include "gsh/v1/gsh.pb.h"

namespace gsh::client {

struct PrepareOptions {
  // Surface samples of a mesh file: as many as the trainer takes of a mesh (kDenseViewSamples),
  // so that a query and a training sample of one object reach the pipeline alike.
  std::size_t mesh_points = kDenseViewSamples;
  std::uint64_t seed = 1;          // surface sampling and reduction: the same file sends the same cloud
  std::size_t max_points = 0;      // the server's limit (GetModelInfo limits.max_points); 0 = none
  // Where the sensor was, in the file's frame (x y z), or empty: the file is in the sensor frame.
  // Sent as Cloud.viewpoint with the cloud as it is; the server moves the cloud into the sensor
  // frame, which only VFH notices (see Cloud.viewpoint in gsh.proto).
  std::vector<float> viewpoint;
  // The plane the object stands on, a b c d distance in the file's frame, or empty. Sent as
  // Cloud.support_plane; the server drops the plane's points and those beyond it.
  std::vector<float> support_plane;
};

struct PreparedCloud {
  Cloud cloud;                    // in the file's frame
  std::vector<float> viewpoint;   // PrepareOptions::viewpoint, checked: empty or x y z, finite
  std::vector<float> support_plane;  // PrepareOptions::support_plane, checked: empty or 5 finite values
  std::size_t points_loaded = 0;  // finite points read (or sampled) before any reduction
  bool reduced = false;           // the cloud was above max_points and was reduced to fit
};

// LoadCloud (which drops non-finite points and samples meshes), then a voxel-grid reduction to at
// most max_points when needed: voxel centroids keep the shape, and cost O(n) on a large scan.
// The loader's errors, each naming the file.
Result<PreparedCloud> PrepareCloud(const std::filesystem::path& path, const PrepareOptions& options);

// The warning shown when a cloud was reduced; "" when it was not.
std::string ReductionWarning(const std::filesystem::path& path, const PreparedCloud& prepared,
                             std::size_t max_points);

// unknown_threshold: 0 = the model's (see ClassifyCloudRequest).
v1::ClassifyCloudRequest MakeClassifyRequest(const Cloud& cloud, int top_k, std::string client_tag = "",
                                             double unknown_threshold = 0.0);
v1::ComputeDescriptorRequest MakeDescriptorRequest(const Cloud& cloud, v1::DescriptorKind kind);
// The same for a prepared file: its cloud and its viewpoint.
v1::ClassifyCloudRequest MakeClassifyRequest(const PreparedCloud& prepared, int top_k, std::string client_tag = "",
                                             double unknown_threshold = 0.0);
v1::ComputeDescriptorRequest MakeDescriptorRequest(const PreparedCloud& prepared, v1::DescriptorKind kind);

// "gsh", "bow", "vfh", "esf", "gfpfh" (as in gsh/baselines.h) to the proto enum; kInvalidArgument
// on any other name.
Result<v1::DescriptorKind> ParseKind(std::string_view name);
// The inverse, for output; "unspecified" for DESCRIPTOR_KIND_UNSPECIFIED or an unknown value.
std::string KindName(v1::DescriptorKind kind);

}  // namespace gsh::client
