#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <tuple>
#include <vector>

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
// million copies of one point would cost every query the whole pile).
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

// An exact k-nearest-neighbour search: a balanced kd-tree built by median splits over a copy of
// the points in tree order, queried with a sorted row of the best so far on the stack, so that a
// query allocates nothing (flann's allocated per query: 12,000 allocations for a 10,000-point cloud).
// Median splits keep the depth at log2(n / kLeaf) whatever the points' layout.
class KnnTree {
 public:
  static constexpr std::size_t kMaxRow = 65;  // OutlierParams::neighbours (at most 64) + the query itself

  explicit KnnTree(const std::vector<Eigen::Vector3f>& points) : order_(points.size()) {
    for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = i;
    Build(points, 0, order_.size());
    ordered_.reserve(order_.size());
    for (std::size_t i : order_) ordered_.push_back(points[i]);
  }

  // The points in tree order (neighbours in space are near in memory) and their input indices.
  const Eigen::Vector3f& point(std::size_t i) const { return ordered_[i]; }
  std::size_t input_index(std::size_t i) const { return order_[i]; }

  // The squared distances of the `row` points nearest to q (a point of the tree among them, at
  // 0), ascending, into out[0, row). Squared distances are summed over x, y, z in that order, in
  // float, as flann's L2_Simple does.
  void Nearest(const Eigen::Vector3f& q, std::size_t row, float* out) const {
    std::array<float, kMaxRow> best;  // the best `row` so far, ascending
    std::size_t found = 0;
    // Nodes still to visit (far sides) with their bound: bottom to top at increasing depths, so
    // at most the depth, log2(n / kLeaf) + 1 <= 18 for OutlierParams::max_points' 2^20.
    std::array<std::size_t, 64> pending;
    std::array<float, 64> bound;
    std::size_t top = 0;
    pending[top] = 0;
    bound[top++] = 0.0f;
    while (top > 0) {
      --top;
      if (found == row && bound[top] >= best[row - 1]) continue;
      std::size_t node = pending[top];
      while (nodes_[node].axis >= 0) {  // down to a leaf, the far sides pushed
        const Node& split = nodes_[node];
        const float delta = q[split.axis] - split.value;
        const std::size_t near = delta <= 0.0f ? node + 1 : split.right;
        const std::size_t far = delta <= 0.0f ? split.right : node + 1;
        pending[top] = far;
        bound[top++] = delta * delta;
        node = near;
      }
      for (std::size_t i = nodes_[node].begin; i < nodes_[node].end; ++i) {
        const float dx = q.x() - ordered_[i].x();
        const float dy = q.y() - ordered_[i].y();
        const float dz = q.z() - ordered_[i].z();
        float d = 0.0f;
        d += dx * dx;
        d += dy * dy;
        d += dz * dz;
        if (found == row && d >= best[row - 1]) continue;
        std::size_t at = found < row ? found++ : row - 1;  // insertion into the sorted row
        for (; at > 0 && best[at - 1] > d; --at) best[at] = best[at - 1];
        best[at] = d;
      }
    }
    std::copy_n(best.begin(), found, out);
  }

 private:
  static constexpr std::size_t kLeaf = 8;
  // A split node's left child follows it; `right` is the other. A leaf has axis -1 and holds
  // ordered_[begin, end).
  struct Node {
    int axis = -1;
    float value = 0.0f;
    std::size_t right = 0;
    std::size_t begin = 0;
    std::size_t end = 0;
  };

  void Build(const std::vector<Eigen::Vector3f>& points, std::size_t begin, std::size_t end) {
    const std::size_t self = nodes_.size();
    nodes_.push_back({.begin = begin, .end = end});
    if (end - begin <= kLeaf) return;
    Eigen::Vector3f lo = points[order_[begin]];
    Eigen::Vector3f hi = lo;
    for (std::size_t i = begin + 1; i < end; ++i) {
      lo = lo.cwiseMin(points[order_[i]]);
      hi = hi.cwiseMax(points[order_[i]]);
    }
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const std::size_t middle = begin + (end - begin) / 2;
    const auto first = order_.begin();
    std::nth_element(first + static_cast<std::ptrdiff_t>(begin), first + static_cast<std::ptrdiff_t>(middle),
                     first + static_cast<std::ptrdiff_t>(end),
                     [&](std::size_t a, std::size_t b) { return points[a][axis] < points[b][axis]; });
    // Left holds [begin, middle) (coordinates <= value), right [middle, end) (>= value).
    const float value = points[order_[middle]][axis];
    Build(points, begin, middle);
    const std::size_t right = nodes_.size();
    Build(points, middle, end);
    nodes_[self].axis = axis;
    nodes_[self].value = value;
    nodes_[self].right = right;
  }

  std::vector<std::size_t> order_;
  std::vector<Eigen::Vector3f> ordered_;
  std::vector<Node> nodes_;
};

}  // namespace

namespace internal {

Result<std::vector<float>> MeanNeighbourDistances(const std::vector<Eigen::Vector3f>& points, std::size_t k,
                                                  const StopCheck& stop) {
  if (k + 1 > KnnTree::kMaxRow) {
    return MakeError(ErrorCode::kInvalidArgument, "neighbours " + std::to_string(k) + " is over 64");
  }
  const std::size_t n = points.size();
  const std::size_t row = std::min(k + 1, n);  // the query itself comes back among its nearest (at distance 0)
  const KnnTree tree(points);
  constexpr std::size_t kStopEvery = 4096;
  std::array<float, KnnTree::kMaxRow> sqr_distances;
  std::vector<float> mean_distance(n);
  for (std::size_t q = 0; q < n; ++q) {
    if (stop && q > 0 && q % kStopEvery == 0) {
      if (auto ok = stop(); !ok) return std::unexpected(ok.error());
    }
    tree.Nearest(tree.point(q), row, sqr_distances.data());  // in tree order: the leaves visited stay in cache
    double sum = 0.0;
    for (std::size_t j = 0; j < row; ++j) sum += std::sqrt(static_cast<double>(sqr_distances[j]));
    mean_distance[tree.input_index(q)] = static_cast<float>(sum / static_cast<double>(k));
  }
  return mean_distance;
}

}  // namespace internal

Result<Cloud> RemoveSparseOutliers(const Cloud& cloud, const OutlierParams& params, const StopCheck& stop) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (params.distance_ratio == 0.0f) return cloud;
  for (std::size_t i = 0; i < cloud.size(); ++i) {  // a NaN would break the sorts below
    if (!cloud.points[i].allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument, "RemoveSparseOutliers: point " + std::to_string(i) +
                                                        " has a non-finite coordinate (NaN or Inf)");
    }
  }
  Cloud pool = cloud.size() > params.max_points ? RandomSubset(cloud, params.max_points, SubsetSeed(cloud)) : cloud;
  const Distinct distinct = DistinctPoints(pool);
  const std::size_t n = distinct.points.size();
  const auto k = static_cast<std::size_t>(params.neighbours);
  if (n <= k) return pool;
  const Result<std::vector<float>> mean_distance = internal::MeanNeighbourDistances(distinct.points, k, stop);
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
