#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "gsh/preprocess.h"
#include "pcl_convert.h"

namespace gsh {

constexpr std::uint64_t kSubsetSeed = 1;

Status ValidateParams(const OutlierParams& params) {
  if (!(params.distance_ratio == 0.0f || (params.distance_ratio >= 1.5f && params.distance_ratio <= 100.0f))) {
    return MakeError(ErrorCode::kInvalidArgument, "outliers.distance_ratio " + internal::G(params.distance_ratio) +
                                                      " is not 0 (off) or in [1.5, 100]");
  }
  if (params.neighbours < 1 || params.neighbours > 64) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "outliers.neighbours " + std::to_string(params.neighbours) + " is not in [1, 64]");
  }
  if (params.max_points < 64 || params.max_points > (std::size_t{1} << 20)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "outliers.max_points " + std::to_string(params.max_points) + " is not in [64, 1048576]");
  }
  return {};
}

Result<Cloud> RemoveSparseOutliers(const Cloud& cloud, const OutlierParams& params, const StopCheck& stop) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (params.distance_ratio == 0.0f) return cloud;
  Cloud pool = RandomSubset(cloud, params.max_points, kSubsetSeed);
  const std::size_t n = pool.size();
  const auto k = static_cast<std::size_t>(params.neighbours);
  if (n <= k) return pool;
  const internal::PclCloud::Ptr pcl_cloud = internal::ToPcl(pool);
  const internal::PclTree::Ptr tree = internal::MakeTree(pcl_cloud, false);
  std::vector<float> mean_distance(n);
  pcl::Indices indices;
  std::vector<float> sqr_distances;
  constexpr std::size_t kStopEvery = 4096;
  for (std::size_t i = 0; i < n; ++i) {
    if (stop && i % kStopEvery == kStopEvery - 1) {
      if (auto ok = stop(); !ok) return std::unexpected(ok.error());
    }
    // k + 1: the query itself comes back among its nearest points (at distance 0).
    tree->nearestKSearch(static_cast<int>(i), static_cast<int>(k + 1), indices, sqr_distances);
    double sum = 0.0;
    for (float d : sqr_distances) sum += std::sqrt(static_cast<double>(d));
    mean_distance[i] = static_cast<float>(sum / static_cast<double>(k));
  }
  std::vector<float> sorted = mean_distance;
  const auto middle = sorted.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(sorted.begin(), middle, sorted.end());
  const float limit = params.distance_ratio * *middle;
  if (!(limit > 0.0f)) return pool;
  std::vector<std::size_t> kept;
  kept.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (mean_distance[i] <= limit) kept.push_back(i);
  }
  if (kept.size() == n) return pool;
  return SelectPoints<std::size_t>(pool, kept);
}

}  // namespace gsh
