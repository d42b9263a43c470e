#include "gsh/client/cloud_files.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "gsh/io.h"
#include "gsh/preprocess.h"
#include "gsh/rpc.h"

namespace gsh::client {

Result<PreparedCloud> PrepareCloud(const std::filesystem::path& path, const PrepareOptions& options) {
  LoadParams load;
  load.sampling.num_points = options.mesh_points;
  load.sampling.seed = options.seed;
  if (!options.viewpoint.empty() && options.viewpoint.size() != 3) {
    return MakeError(ErrorCode::kInvalidArgument, "--viewpoint takes x y z, not " +
                                                      std::to_string(options.viewpoint.size()) + " values");
  }
  if (options.viewpoint.size() == 3 &&
      !Eigen::Vector3f(options.viewpoint[0], options.viewpoint[1], options.viewpoint[2]).allFinite()) {
    return MakeError(ErrorCode::kInvalidArgument, "--viewpoint is not finite");
  }
  if (!options.support_plane.empty() && options.support_plane.size() != 5) {
    return MakeError(ErrorCode::kInvalidArgument, "--support-plane takes a b c d distance, not " +
                                                      std::to_string(options.support_plane.size()) + " values");
  }
  if (!std::ranges::all_of(options.support_plane, [](float v) { return std::isfinite(v); })) {
    return MakeError(ErrorCode::kInvalidArgument, "--support-plane is not finite");
  }
  auto cloud = LoadCloud(path, load);
  if (!cloud) return std::unexpected(cloud.error());
  PreparedCloud out;
  out.viewpoint = options.viewpoint;
  out.support_plane = options.support_plane;
  out.points_loaded = cloud->size();
  if (options.max_points == 0 || cloud->size() <= options.max_points) {
    out.cloud = std::move(*cloud);
    return out;
  }
  BudgetParams budget;
  budget.max_points = options.max_points;
  budget.method = BudgetMethod::kVoxelGrid;
  budget.seed = options.seed;
  auto reduced = ReduceToBudget(*cloud, budget);
  if (!reduced) return MakeError(reduced.error().code, path.string() + ": " + reduced.error().message);
  out.cloud = std::move(*reduced);
  out.reduced = true;
  return out;
}

std::string ReductionWarning(const std::filesystem::path& path, const PreparedCloud& prepared,
                             std::size_t max_points) {
  if (!prepared.reduced) return "";
  return path.string() + ": " + std::to_string(prepared.points_loaded) + " points, above the server's limit of " +
         std::to_string(max_points) + "; sending " + std::to_string(prepared.cloud.size()) +
         " voxel-grid centroids instead";
}

v1::ClassifyCloudRequest MakeClassifyRequest(const Cloud& cloud, int top_k, std::string client_tag,
                                             double unknown_threshold) {
  v1::ClassifyCloudRequest request;
  rpc::CloudToProto(cloud, request.mutable_cloud());
  request.set_top_k(top_k);
  request.set_unknown_threshold(unknown_threshold);
  request.set_client_tag(std::move(client_tag));
  return request;
}

v1::ComputeDescriptorRequest MakeDescriptorRequest(const Cloud& cloud, v1::DescriptorKind kind) {
  v1::ComputeDescriptorRequest request;
  rpc::CloudToProto(cloud, request.mutable_cloud());
  request.set_kind(kind);
  return request;
}

namespace {

// The file's frame as the server needs it: where the sensor was, and the table's plane.
void AddViewpoint(const PreparedCloud& prepared, v1::Cloud* cloud) {
  for (float v : prepared.viewpoint) cloud->add_viewpoint(v);
  for (float v : prepared.support_plane) cloud->add_support_plane(v);
}

}  // namespace

v1::ClassifyCloudRequest MakeClassifyRequest(const PreparedCloud& prepared, int top_k, std::string client_tag,
                                             double unknown_threshold) {
  v1::ClassifyCloudRequest request = MakeClassifyRequest(prepared.cloud, top_k, std::move(client_tag), unknown_threshold);
  AddViewpoint(prepared, request.mutable_cloud());
  return request;
}

v1::ComputeDescriptorRequest MakeDescriptorRequest(const PreparedCloud& prepared, v1::DescriptorKind kind) {
  v1::ComputeDescriptorRequest request = MakeDescriptorRequest(prepared.cloud, kind);
  AddViewpoint(prepared, request.mutable_cloud());
  return request;
}

Result<v1::DescriptorKind> ParseKind(std::string_view name) {
  auto kind = ParseDescriptorKind(name);
  if (!kind) return std::unexpected(kind.error());
  return rpc::KindToProto(*kind);
}

std::string KindName(v1::DescriptorKind kind) {
  auto core = rpc::KindFromProto(kind);
  return core ? std::string(DescriptorKindName(*core)) : "unspecified";
}

}  // namespace gsh::client
