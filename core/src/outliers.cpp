#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <tuple>
#include <vector>

#include <flann/flann.hpp>

#include "gsh/preprocess.h"
#include "pcl_convert.h"

namespace gsh {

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

namespace {

// The distinct points of a cloud (exact coordinates) and, for each point, its distinct point's
// index: the kd-tree then never meets a pile of identical points, which no split divides (a
// million copies of one point cost a flann search its whole pile per query).
struct Distinct {
  std::vector<Eigen::Vector3f> points;
  std::vector<std::size_t> of_point;
};

Distinct DistinctPoints(const Cloud& cloud) {
  const std::size_t n = cloud.size();
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  const auto less = [&](std::size_t a, std::size_t b) {
    const Eigen::Vector3f& p = cloud.points[a];
    const Eigen::Vector3f& q = cloud.points[b];
    return std::tie(p.x(), p.y(), p.z()) < std::tie(q.x(), q.y(), q.z());
  };
  std::sort(order.begin(), order.end(), less);
  Distinct out;
  out.of_point.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (k == 0 || cloud.points[order[k]] != cloud.points[order[k - 1]]) out.points.push_back(cloud.points[order[k]]);
    out.of_point[order[k]] = out.points.size() - 1;
  }
  return out;
}

// The subset's seed: a hash of every coordinate (FNV-1a over their bits), so that the subset
// follows from the cloud itself. With a fixed (public) seed a cloud could be built around the
// subset, every chosen point at one spot; here moving a point changes which points are chosen.
std::uint64_t SubsetSeed(const Cloud& cloud) {
  std::uint64_t hash = 0xcbf29ce484222325ULL;
  for (const Eigen::Vector3f& p : cloud.points) {
    for (int axis = 0; axis < 3; ++axis) {
      hash ^= std::bit_cast<std::uint32_t>(p[axis]);
      hash *= 0x100000001b3ULL;
    }
  }
  return hash;
}

// Each point's mean distance to its k nearest other points: one kd-tree, batched searches of
// kStopEvery queries into preallocated rows (a query-by-query search allocates per query).
Result<std::vector<float>> MeanNeighbourDistances(const std::vector<Eigen::Vector3f>& points, std::size_t k,
                                                  const StopCheck& stop) {
  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
  const std::size_t n = points.size();
  // flann reads the rows and does not write them.
  float* data = const_cast<float*>(points.front().data());
  flann::Index<flann::L2_Simple<float>> index(flann::Matrix<float>(data, n, 3), flann::KDTreeSingleIndexParams(15));
  index.buildIndex();
  flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED, 0.0f, false);
  search.cores = 1;
  constexpr std::size_t kStopEvery = 4096;
  const std::size_t row = k + 1;  // the query itself comes back among its nearest (at distance 0)
  std::vector<std::size_t> indices(std::min(n, kStopEvery) * row);
  std::vector<float> sqr_distances(indices.size());
  std::vector<float> mean_distance(n);
  for (std::size_t begin = 0; begin < n; begin += kStopEvery) {
    if (stop && begin > 0) {
      if (auto ok = stop(); !ok) return std::unexpected(ok.error());
    }
    const std::size_t count = std::min(kStopEvery, n - begin);
    flann::Matrix<float> queries(data + 3 * begin, count, 3);
    flann::Matrix<std::size_t> found(indices.data(), count, row);
    flann::Matrix<float> distances(sqr_distances.data(), count, row);
    index.knnSearch(queries, found, distances, row, search);
    for (std::size_t q = 0; q < count; ++q) {
      double sum = 0.0;
      for (std::size_t j = 0; j < row; ++j) sum += std::sqrt(static_cast<double>(distances[q][j]));
      mean_distance[begin + q] = static_cast<float>(sum / static_cast<double>(k));
    }
  }
  return mean_distance;
}

}  // namespace

Result<Cloud> RemoveSparseOutliers(const Cloud& cloud, const OutlierParams& params, const StopCheck& stop) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (params.distance_ratio == 0.0f) return cloud;
  Cloud pool = cloud.size() > params.max_points ? RandomSubset(cloud, params.max_points, SubsetSeed(cloud)) : cloud;
  const Distinct distinct = DistinctPoints(pool);
  const std::size_t n = distinct.points.size();
  const auto k = static_cast<std::size_t>(params.neighbours);
  if (n <= k) return pool;
  const Result<std::vector<float>> mean_distance = MeanNeighbourDistances(distinct.points, k, stop);
  if (!mean_distance) return std::unexpected(mean_distance.error());
  std::vector<float> sorted = *mean_distance;
  const auto middle = sorted.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(sorted.begin(), middle, sorted.end());
  const float limit = params.distance_ratio * *middle;
  if (!(limit > 0.0f)) return pool;
  std::vector<std::size_t> kept;
  kept.reserve(pool.size());
  for (std::size_t i = 0; i < pool.size(); ++i) {
    if ((*mean_distance)[distinct.of_point[i]] <= limit) kept.push_back(i);
  }
  if (kept.size() == pool.size()) return pool;
  return SelectPoints<std::size_t>(pool, kept);
}

}  // namespace gsh
