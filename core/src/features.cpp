#include "gsh/features.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <numeric>
#include <optional>
#include <queue>
#include <span>
#include <string>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <pcl/features/fpfh.h>
#include <pcl/features/pfh_tools.h>
#include <pcl/features/normal_3d.h>
#include <pcl/features/rsd.h>

#include "checked_stages.h"
#include "pcl_convert.h"

namespace gsh {
namespace {

using internal::PclCloud;

// Beyond this many spacings every point sees most of the object and a stage turns O(n^2).
constexpr float kMaxRadiusFactor = 100.0f;

Status InvalidParams(std::string_view what, const std::string& why) {
  return MakeError(ErrorCode::kInvalidArgument, std::string(what) + ": " + why);
}

bool GoodFactor(float f) { return std::isfinite(f) && f > 0.0f && f <= kMaxRadiusFactor; }

// The checks every surface stage (normals, FPFH, RSD) runs on its input.
Status CheckSurfaceInput(const Cloud& cloud, float spacing, bool need_normals, std::string_view stage) {
  const Result<float> max_abs = internal::CheckCloud(cloud, kMinStagePoints, need_normals, stage);
  if (!max_abs) return std::unexpected(max_abs.error());
  if (Status s = internal::CheckSpacing(spacing, *max_abs, stage); !s) return s;
  return internal::CheckNotCollinear(cloud, stage);
}

// A surface stage called on its own (the public functions): its parameters validated, its input
// checked, and a search space of its own.
template <typename Params, typename Stage>
auto Alone(const Cloud& cloud, float spacing, const Params& params, bool need_normals, std::string_view name,
           Stage stage) -> decltype(stage(cloud, spacing, params, std::declval<internal::SearchSpace&>())) {
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  if (Status s = CheckSurfaceInput(cloud, spacing, need_normals, name); !s) return std::unexpected(s.error());
  internal::SearchSpace search(cloud);
  return stage(cloud, spacing, params, search);
}

// Per-point rules (kAwayFromCentroid, kTowardsViewpoint): true when n must be flipped.
bool PointsInwards(const Eigen::Vector3f& normal, const Eigen::Vector3f& point, const NormalParams& params,
                   const Eigen::Vector3d& centroid) {
  const Eigen::Vector3d n = normal.cast<double>();
  const Eigen::Vector3d p = point.cast<double>();
  return params.orientation == NormalOrientation::kTowardsViewpoint ? n.dot(params.viewpoint.cast<double>() - p) < 0.0
                                                                    : n.dot(p - centroid) < 0.0;
}

// The propagation_k nearest neighbours of `query` (itself excluded) among a neighbourhood,
// written to row (padded with -1); ties by index, so the graph does not depend on PCL's order.
void KeepNearest(int query, const pcl::Indices& indices, const std::vector<float>& sqr_distances,
                 std::vector<std::pair<float, int>>& scratch, std::span<int> row) {
  scratch.clear();
  for (std::size_t j = 0; j < indices.size(); ++j) {
    if (indices[j] != query) scratch.emplace_back(sqr_distances[j], indices[j]);
  }
  const std::size_t keep = std::min(scratch.size(), row.size());
  std::partial_sort(scratch.begin(), scratch.begin() + static_cast<std::ptrdiff_t>(keep), scratch.end());
  std::fill(row.begin(), row.end(), -1);
  for (std::size_t j = 0; j < keep; ++j) row[j] = scratch[j].second;
}

// Hoppe et al. 1992, Sec. 3.3: the orientation travels along a minimum spanning tree of the
// neighbour graph weighted 1 - |n_i . n_j|, so it is handed on only between nearly parallel
// normals; each graph component starts from its most confidently outward point.
void PropagateOrientation(const Cloud& cloud, const std::vector<int>& knn, int k, const Eigen::Vector3d& centroid,
                          std::vector<Eigen::Vector3f>& normals) {
  const int n = static_cast<int>(cloud.size());
  std::vector<int> offsets(static_cast<std::size_t>(n) + 1, 0);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < k; ++j) {
      const int other = knn[static_cast<std::size_t>(i * k + j)];
      if (other < 0) continue;
      ++offsets[i + 1];
      ++offsets[other + 1];
    }
  }
  for (int i = 0; i < n; ++i) offsets[i + 1] += offsets[i];
  std::vector<int> adjacency(static_cast<std::size_t>(offsets[n]));
  std::vector<int> fill(offsets.begin(), offsets.end() - 1);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < k; ++j) {
      const int other = knn[static_cast<std::size_t>(i * k + j)];
      if (other < 0) continue;
      adjacency[fill[i]++] = other;
      adjacency[fill[other]++] = i;
    }
  }

  const auto outwards = [&](int i) { return normals[i].cast<double>().dot(cloud.points[i].cast<double>() - centroid); };
  std::vector<double> confidence(cloud.size());
  for (int i = 0; i < n; ++i) confidence[i] = std::abs(outwards(i));
  std::vector<int> seeds(cloud.size());
  std::iota(seeds.begin(), seeds.end(), 0);
  std::sort(seeds.begin(), seeds.end(),
            [&](int a, int b) { return confidence[a] != confidence[b] ? confidence[a] > confidence[b] : a < b; });

  using Entry = std::tuple<float, int, int>;  // weight, vertex, parent
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> heap;
  std::vector<char> done(cloud.size(), 0);
  const auto expand = [&](int v) {
    for (int e = offsets[v]; e < offsets[v + 1]; ++e) {
      const int w = adjacency[e];
      if (!done[w]) heap.emplace(1.0f - std::abs(normals[v].dot(normals[w])), w, v);
    }
  };
  for (const int seed : seeds) {
    if (done[seed]) continue;
    if (outwards(seed) < 0.0) normals[seed] = -normals[seed];
    done[seed] = 1;
    expand(seed);
    while (!heap.empty()) {
      const auto [weight, v, parent] = heap.top();
      heap.pop();
      if (done[v]) continue;
      if (normals[v].dot(normals[parent]) < 0.0f) normals[v] = -normals[v];
      done[v] = 1;
      expand(v);
    }
  }
}

Eigen::Vector3d Centroid(const Cloud& cloud) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.points) sum += p.cast<double>();
  return sum / static_cast<double>(cloud.size());
}

// An FPFH row whose first angle histogram is empty had no neighbour to pair with (the three
// histograms each sum to 100, or all to 0).
bool EmptyOrNan(const DescriptorMatrix& m, Eigen::Index row) {
  return !m.row(row).allFinite() || m.row(row).head(11).sum() == 0.0f;
}

// Points of a neighbourhood at a non-zero distance, plus the query itself: exact duplicates
// add no information about the surface.
std::size_t DistinctCount(const std::vector<float>& sqr_distances) {
  return 1 + static_cast<std::size_t>(
                 std::count_if(sqr_distances.begin(), sqr_distances.end(), [](float d) { return d > 0.0f; }));
}

Error CoincidentNeighbours(std::string_view stage, std::size_t point, std::string_view what) {
  return Error{ErrorCode::kFailedPrecondition, std::string(stage) + ": point " + std::to_string(point) + " has no " +
                                                   std::string(what) +
                                                   ": its nearest neighbours all coincide with it (remove duplicates)"};
}

// Moves the query point to the front of its neighbour list: pcl::computeRSD measures angles
// against the first entry. Only exact duplicates can put another point there.
void QueryFirst(int query, pcl::Indices& indices, std::vector<float>& sqr_distances) {
  if (indices.empty() || indices.front() == query) return;
  const auto it = std::find(indices.begin(), indices.end(), query);
  if (it == indices.end()) return;
  const auto at = it - indices.begin();
  std::swap(indices.front(), *it);
  std::swap(sqr_distances.front(), sqr_distances[static_cast<std::size_t>(at)]);
}

// Every point's neighbours within a radius, as the tree returns them (flattened rows).
struct Neighbourhoods {
  std::vector<std::size_t> offsets;  // row i is [offsets[i], offsets[i + 1])
  std::vector<int> indices;
  std::vector<float> sqr_distances;
};

Neighbourhoods RadiusNeighbourhoods(const internal::PclTree& tree, std::size_t n, double radius) {
  Neighbourhoods out;
  out.offsets.reserve(n + 1);
  out.offsets.push_back(0);
  pcl::Indices indices;
  std::vector<float> sqr_distances;
  // Growing the rows by doubling copies them about twice and faults in fresh pages at every
  // step (a sixth of FPFH's time at 2,000 points); after the first points the total is
  // extrapolated once, with a margin, so that it is usually allocated only once.
  const std::size_t probe = std::min<std::size_t>(n, 256);
  for (std::size_t i = 0; i < n; ++i) {
    if (i == probe && probe < n) {
      const std::size_t expected = out.indices.size() / probe * n + out.indices.size() % probe * n / probe;
      out.indices.reserve(expected + expected / 4);
      out.sqr_distances.reserve(expected + expected / 4);
    }
    tree.radiusSearch(static_cast<int>(i), radius, indices, sqr_distances);
    out.indices.insert(out.indices.end(), indices.begin(), indices.end());
    out.sqr_distances.insert(out.sqr_distances.end(), sqr_distances.begin(), sqr_distances.end());
    out.offsets.push_back(out.indices.size());
  }
  return out;
}

// Drops from each neighbourhood, in place, the neighbours whose normal is more than
// max_angle_deg from the query point's (the query itself stays). The test is symmetric, so a
// pair stays in both ends' rows or in neither, as FPFH's pair features need.
void KeepFacingNeighbours(const std::vector<Eigen::Vector3f>& normals, float max_angle_deg, Neighbourhoods& hoods) {
  const float min_cosine = static_cast<float>(std::cos(static_cast<double>(max_angle_deg) * M_PI / 180.0));
  std::size_t kept = 0;
  std::size_t begin = 0;
  for (std::size_t i = 0; i + 1 < hoods.offsets.size(); ++i) {
    const std::size_t end = hoods.offsets[i + 1];
    for (std::size_t j = begin; j < end; ++j) {
      const auto q = static_cast<std::size_t>(hoods.indices[j]);
      if (q != i && normals[i].dot(normals[q]) < min_cosine) continue;
      hoods.indices[kept] = hoods.indices[j];
      hoods.sqr_distances[kept] = hoods.sqr_distances[j];
      ++kept;
    }
    begin = end;
    hoods.offsets[i + 1] = kept;
  }
  hoods.indices.resize(kept);
  hoods.sqr_distances.resize(kept);
}

// PCL's FPFH (Rusu et al. 2009; pcl/features/impl/fpfh.hpp, the whole cloud as input and
// surface) over neighbourhoods searched once, PCL's arithmetic term by term, so that the rows are
// PCL's to the bit (ComputeFpfh.MatchesPclCalledDirectly). Two things PCL does twice are done
// once: the search (PCL searches every neighbourhood again to weight the SPFHs), and the pair
// features of a pair of neighbours. pcl::computePairFeatures takes as source the point whose
// normal is the more nearly parallel to the line between them, so (p, q) and (q, p) give the
// same four numbers, bit for bit (the line's components and dot products only change sign),
// unless the two angles tie; near a tie both orders are computed. The radius search is
// symmetric (the same float squared distance both ways), so each pair is met once from each end.
// A point alone in its radius gets an all-zero row (PCL's too).
constexpr int kFpfhBins = kFpfhColumns / 3;  // FPFHEstimation's nr_bins_f1_ = f2 = f3 = 11
using SpfhRows = Eigen::Matrix<float, Eigen::Dynamic, kFpfhColumns, Eigen::RowMajor>;

// The simplified point feature histograms (SPFH): each point's pair features with every
// neighbour in its radius.
SpfhRows ComputeSpfh(const PclCloud& cloud, const Neighbourhoods& hoods) {
  constexpr int kBins = kFpfhBins;
  const float d_pi = 1.0f / (2.0f * static_cast<float>(M_PI));
  const std::size_t n = cloud.size();
  using Rows = SpfhRows;
  Rows spfh = Rows::Zero(static_cast<Eigen::Index>(n), kFpfhColumns);
  std::vector<float> increment(n);
  for (std::size_t p = 0; p < n; ++p) {
    increment[p] = 100.0f / static_cast<float>(hoods.offsets[p + 1] - hoods.offsets[p] - 1);
  }
  const auto bin = [](double position) { return std::clamp(static_cast<int>(std::floor(position)), 0, kBins - 1); };
  // Every bin of a row grows by the same increment, so the order of the additions does not
  // change the sum: a pair may be counted into q's row while p's is being filled.
  const auto add = [&](std::size_t row, float f1, float f2, float f3) {
    float* h = spfh.row(static_cast<Eigen::Index>(row)).data();
    h[bin(kBins * ((f1 + M_PI) * d_pi))] += increment[row];
    h[kBins + bin(kBins * ((f2 + 1.0) * 0.5))] += increment[row];
    h[2 * kBins + bin(kBins * ((f3 + 1.0) * 0.5))] += increment[row];
  };
  const auto features = [&](std::size_t a, std::size_t b, float& f1, float& f2, float& f3) {
    float f4 = 0.0f;
    // FPFHEstimation ignores the return value (false for coincident points, features 0).
    pcl::computePairFeatures(cloud[a].getVector4fMap(), cloud[a].getNormalVector4fMap(), cloud[b].getVector4fMap(),
                             cloud[b].getNormalVector4fMap(), f1, f2, f3, f4);
  };
  for (std::size_t p = 0; p < n; ++p) {
    const Eigen::Vector3f& at = cloud[p].getVector3fMap();
    const Eigen::Vector3f& normal = cloud[p].getNormalVector3fMap();
    for (std::size_t j = hoods.offsets[p]; j < hoods.offsets[p + 1]; ++j) {
      const auto q = static_cast<std::size_t>(hoods.indices[j]);
      if (q <= p) continue;  // itself, or met from q's end
      float f1 = 0.0f, f2 = 0.0f, f3 = 0.0f;
      features(p, q, f1, f2, f3);
      add(p, f1, f2, f3);
      const Eigen::Vector3f line = cloud[q].getVector3fMap() - at;
      const float length = line.norm();
      const float tie = length > 0.0f ? std::abs(std::abs(normal.dot(line)) -
                                                 std::abs(cloud[q].getNormalVector3fMap().dot(line))) / length
                                      : 1.0f;
      if (tie <= 1e-4f) features(q, p, f1, f2, f3);
      add(q, f1, f2, f3);
    }
  }
  return spfh;
}

// FPFH: each point's SPFH plus its neighbours', weighted by 1 / squared distance, each of the three
// histograms scaled to sum 100.
DescriptorMatrix WeightSpfh(const SpfhRows& spfh, const Neighbourhoods& hoods) {
  constexpr int kBins = kFpfhBins;
  const auto n = static_cast<std::size_t>(spfh.rows());
  DescriptorMatrix fpfh(static_cast<Eigen::Index>(n), kFpfhColumns);
  std::array<float, kFpfhColumns> histogram;
  for (std::size_t p = 0; p < n; ++p) {
    histogram.fill(0.0f);
    std::array<double, 3> sums{0.0, 0.0, 0.0};
    for (std::size_t j = hoods.offsets[p]; j < hoods.offsets[p + 1]; ++j) {
      if (hoods.sqr_distances[j] == 0) continue;  // the query itself
      const float weight = 1.0f / hoods.sqr_distances[j];
      const float* neighbour = spfh.row(hoods.indices[j]).data();
      for (int block = 0; block < 3; ++block) {
        for (int c = block * kBins; c < (block + 1) * kBins; ++c) {
          const float value = neighbour[c] * weight;
          sums[static_cast<std::size_t>(block)] += value;
          histogram[static_cast<std::size_t>(c)] += value;
        }
      }
    }
    for (double& sum : sums) {
      if (sum != 0) sum = 100.0 / sum;  // each histogram sums to 100
    }
    for (int c = 0; c < kFpfhColumns; ++c) {
      fpfh(static_cast<Eigen::Index>(p), c) =
          static_cast<float>(histogram[static_cast<std::size_t>(c)] * sums[static_cast<std::size_t>(c / kBins)]);
    }
  }
  return fpfh;
}

DescriptorMatrix FpfhFromNeighbourhoods(const PclCloud& cloud, const Neighbourhoods& hoods) {
  return WeightSpfh(ComputeSpfh(cloud, hoods), hoods);
}

}  // namespace

Status ValidateParams(const SpacingParams& params) {
  if (params.neighbor_rank < 1 || params.neighbor_rank > 64) {
    return InvalidParams("SpacingParams", "neighbor_rank must be in [1, 64]");
  }
  if (params.scale != LocalScale::kPointSpacing && params.scale != LocalScale::kObjectExtent) {
    return InvalidParams("SpacingParams", "unknown scale");
  }
  if (params.scale == LocalScale::kObjectExtent) {
    // Beyond 1000 divisions a 2048-point budget cannot reach the scale's density anyway.
    if (!std::isfinite(params.extent_divisions) || params.extent_divisions < 2.0f ||
        params.extent_divisions > 1000.0f) {
      return InvalidParams("SpacingParams", "extent_divisions must be in [2, 1000]");
    }
    if (!std::isfinite(params.resample_factor) || params.resample_factor < 0.0f || params.resample_factor > 10.0f) {
      return InvalidParams("SpacingParams", "resample_factor must be in [0, 10]");
    }
  }
  return {};
}

Status ValidateParams(const NormalParams& params) {
  if (!GoodFactor(params.radius_factor)) return InvalidParams("NormalParams", "radius_factor must be in (0, 100]");
  // The plane fit needs three points.
  if (params.min_neighbors < 3) return InvalidParams("NormalParams", "min_neighbors must be at least 3");
  if (params.fallback_k < 3) return InvalidParams("NormalParams", "fallback_k must be at least 3");
  if (params.propagation_k < 1 || params.propagation_k > 64) {
    return InvalidParams("NormalParams", "propagation_k must be in [1, 64]");
  }
  if (params.orientation != NormalOrientation::kPropagated &&
      params.orientation != NormalOrientation::kAwayFromCentroid &&
      params.orientation != NormalOrientation::kTowardsViewpoint) {
    return InvalidParams("NormalParams", "unknown orientation");
  }
  if (!params.viewpoint.allFinite()) return InvalidParams("NormalParams", "viewpoint must be finite");
  return {};
}

Status ValidateParams(const FpfhParams& params) {
  if (!GoodFactor(params.radius_factor)) return InvalidParams("FpfhParams", "radius_factor must be in (0, 100]");
  if (params.fallback_k < 2) return InvalidParams("FpfhParams", "fallback_k must be at least 2");
  if (!(params.max_normal_angle_deg >= 0.0f && params.max_normal_angle_deg <= 180.0f)) {
    return InvalidParams("FpfhParams", "max_normal_angle_deg must be in [0, 180]");
  }
  return {};
}

Status ValidateParams(const RsdParams& params) {
  if (!GoodFactor(params.radius_factor)) return InvalidParams("RsdParams", "radius_factor must be in (0, 100]");
  if (!std::isfinite(params.plane_radius_factor) || params.plane_radius_factor <= 0.0f) {
    return InvalidParams("RsdParams", "plane_radius_factor must be finite and positive");
  }
  if (params.num_subdivisions < 1 || params.num_subdivisions > 100) {
    return InvalidParams("RsdParams", "num_subdivisions must be in [1, 100]");
  }
  if (params.min_neighbors < 2) return InvalidParams("RsdParams", "min_neighbors must be at least 2");
  if (params.fallback_k < 2) return InvalidParams("RsdParams", "fallback_k must be at least 2");
  return {};
}

namespace internal {

Result<float> PointSpacingOf(const Cloud& cloud, float max_abs, const SpacingParams& params, SearchSpace* search) {
  constexpr std::string_view kStage = "EstimatePointSpacing";
  // The search space's tree serves when it holds exactly these points, all distinct.
  const bool shared = search != nullptr && search->size() == cloud.size() && !search->HasDuplicates();
  Cloud distinct;
  if (!shared) {
    const std::vector<int> first = FirstOccurrence(cloud);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (first[i] == static_cast<int>(i)) distinct.points.push_back(cloud.points[i]);
    }
  }
  const Cloud& points = shared ? cloud : distinct;
  const int k = params.neighbor_rank;
  if (points.size() <= static_cast<std::size_t>(k)) {
    return MakeError(ErrorCode::kFailedPrecondition, std::string(kStage) + ": " + std::to_string(points.size()) +
                                                         " distinct points, more than " + std::to_string(k) +
                                                         " needed");
  }

  std::optional<SearchSpace> own;
  if (!shared) own.emplace(points);
  SearchSpace& space = shared ? *search : *own;
  const PclTree::Ptr& tree = space.tree(/*sorted=*/true);
  std::vector<double> kth(points.size());
  pcl::Indices indices;
  std::vector<float> sqr_distances;
  for (std::size_t i = 0; i < points.size(); ++i) {
    // k + 1: the first neighbour is the point itself.
    tree->nearestKSearch(static_cast<int>(i), k + 1, indices, sqr_distances);
    // Recomputed in double: float squares of tiny spacings underflow.
    kth[i] = (points.points[static_cast<std::size_t>(indices.back())].cast<double>() - points.points[i].cast<double>())
                 .norm();
  }
  const auto middle = kth.begin() + static_cast<std::ptrdiff_t>(kth.size() / 2);
  std::nth_element(kth.begin(), middle, kth.end());
  const float spacing = static_cast<float>(*middle);
  if (Status s = CheckSpacing(spacing, max_abs, kStage); !s) {
    return MakeError(ErrorCode::kFailedPrecondition, s.error().message);
  }
  return spacing;
}

}  // namespace internal

Result<float> EstimatePointSpacing(const Cloud& cloud, const SpacingParams& params) {
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  const Result<float> max_abs = internal::CheckCloud(cloud, 1, false, "EstimatePointSpacing");
  if (!max_abs) return std::unexpected(max_abs.error());
  return internal::PointSpacingOf(cloud, *max_abs, params, nullptr);
}

namespace {

// EstimateObjectExtent on a checked cloud.
Result<float> ObjectExtentOf(const Cloud& cloud, std::string_view stage) {
  Eigen::Vector3d mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(internal::CentredScatter(cloud, &mean));
  // Percentile ranks; on a handful of points they are the extreme points themselves.
  const std::size_t n = cloud.size();
  const std::size_t lo_rank = n / 100, hi_rank = n - 1 - n / 100;
  std::vector<double> projection(n);
  double extent = 0.0;
  for (int axis = 0; axis < 3; ++axis) {
    const Eigen::Vector3d direction = solver.eigenvectors().col(axis);
    for (std::size_t i = 0; i < n; ++i) projection[i] = (cloud.points[i].cast<double>() - mean).dot(direction);
    const auto lo = projection.begin() + static_cast<std::ptrdiff_t>(lo_rank);
    std::nth_element(projection.begin(), lo, projection.end());
    const double low = *lo;
    const auto hi = projection.begin() + static_cast<std::ptrdiff_t>(hi_rank);
    std::nth_element(lo, hi, projection.end());
    extent = std::max(extent, *hi - low);
  }
  if (!(extent > 0.0)) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     std::string(stage) + ": the object has no extent (at least 98% of its points coincide)");
  }
  return static_cast<float>(extent);
}

}  // namespace

Result<float> EstimateObjectExtent(const Cloud& cloud) {
  constexpr std::string_view kStage = "EstimateObjectExtent";
  const Result<float> max_abs = internal::CheckCloud(cloud, 1, false, kStage);
  if (!max_abs) return std::unexpected(max_abs.error());
  return ObjectExtentOf(cloud, kStage);
}

Result<float> internal::ObjectScaleOf(const Cloud& cloud, float max_abs, const SpacingParams& params) {
  constexpr std::string_view kStage = "EstimateLocalScale";
  // The floor EstimatePointSpacing sets, so that both scales refuse the same tiny clouds.
  if (!MoreDistinctThan(cloud, static_cast<std::size_t>(params.neighbor_rank))) {
    return MakeError(ErrorCode::kFailedPrecondition, std::string(kStage) + ": " +
                                                         std::to_string(CountDistinct(cloud)) +
                                                         " distinct points, more than " +
                                                         std::to_string(params.neighbor_rank) + " needed");
  }
  const Result<float> extent = ObjectExtentOf(cloud, "EstimateObjectExtent");
  if (!extent) return extent;
  const float scale = *extent / params.extent_divisions;
  if (Status s = CheckSpacing(scale, max_abs, kStage); !s) {
    return MakeError(ErrorCode::kFailedPrecondition, s.error().message);
  }
  return scale;
}

Result<float> EstimateLocalScale(const Cloud& cloud, const SpacingParams& params) {
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  if (params.scale == LocalScale::kPointSpacing) return EstimatePointSpacing(cloud, params);
  const Result<float> max_abs = internal::CheckCloud(cloud, 1, false, "EstimateLocalScale");
  if (!max_abs) return std::unexpected(max_abs.error());
  return internal::ObjectScaleOf(cloud, *max_abs, params);
}

namespace {

// The normal of the least-squares plane through the neighbours, from their covariance about
// their own mean in double precision; nullopt when it is not finite.
std::optional<Eigen::Vector3f> CentredPlaneNormal(const Cloud& cloud, const pcl::Indices& indices) {
  if (indices.size() < 3) return std::nullopt;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int j : indices) mean += cloud.points[static_cast<std::size_t>(j)].cast<double>();
  mean /= static_cast<double>(indices.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (int j : indices) {
    const Eigen::Vector3d d = cloud.points[static_cast<std::size_t>(j)].cast<double>() - mean;
    covariance += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  if (solver.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector3f normal = solver.eigenvectors().col(0).cast<float>();  // smallest eigenvalue
  if (!normal.allFinite() || normal.squaredNorm() == 0.0f) return std::nullopt;
  return normal.normalized();
}

}  // namespace

Result<Cloud> internal::NormalsOf(const Cloud& cloud, float spacing, const NormalParams& params,
                                  SearchSpace& search) {
  constexpr std::string_view kStage = "EstimateNormals";
  const PclCloud::Ptr& pcl_cloud = search.cloud();
  const PclTree::Ptr& tree = search.tree(/*sorted=*/false);
  // PCL's own estimator (covariance + smallest eigenvector), driven per point so that sparse
  // points can switch to k nearest neighbours in the same pass.
  pcl::NormalEstimation<pcl::PointNormal, pcl::Normal> estimator;
  const double radius = params.SearchRadius(spacing);
  const int k = std::min(params.fallback_k, static_cast<int>(cloud.size()));
  const Eigen::Vector3d centroid = Centroid(cloud);

  const bool propagate = params.orientation == NormalOrientation::kPropagated;
  const int graph_k = params.propagation_k;
  std::vector<int> knn(propagate ? cloud.size() * static_cast<std::size_t>(graph_k) : 0);
  std::vector<std::pair<float, int>> scratch;

  Cloud out;
  out.points = cloud.points;
  out.normals.resize(cloud.size());
  pcl::Indices indices;
  std::vector<float> sqr_distances;
  Eigen::Vector4f plane;
  float curvature = 0.0f;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const int query = static_cast<int>(i);
    tree->radiusSearch(query, radius, indices, sqr_distances);
    if (DistinctCount(sqr_distances) < static_cast<std::size_t>(params.min_neighbors)) {
      tree->nearestKSearch(query, k, indices, sqr_distances);
      if (DistinctCount(sqr_distances) < 3) return std::unexpected(CoincidentNeighbours(kStage, i, "normal"));
    }
    if (estimator.computePointNormal(*pcl_cloud, indices, plane, curvature) && plane.head<3>().allFinite() &&
        plane.head<3>().squaredNorm() > 0.0f) {
      out.normals[i] = plane.head<3>().normalized();
    } else if (auto normal = CentredPlaneNormal(cloud, indices)) {
      // PCL's one-pass float covariance cancels to zero on tight neighbourhoods far from the
      // origin (a real capture: point 743 of colored_cloud.pcd); centred, in double, it does not.
      out.normals[i] = *normal;
    } else {
      return MakeError(ErrorCode::kFailedPrecondition, std::string(kStage) + ": the neighbours of point " +
                                                           std::to_string(i) + " define no plane");
    }
    if (propagate) {
      KeepNearest(
          query, indices, sqr_distances, scratch,
          std::span<int>(knn).subspan(i * static_cast<std::size_t>(graph_k), static_cast<std::size_t>(graph_k)));
    } else if (PointsInwards(out.normals[i], cloud.points[i], params, centroid)) {
      out.normals[i] = -out.normals[i];
    }
  }
  if (propagate) PropagateOrientation(cloud, knn, graph_k, centroid, out.normals);
  return out;
}

Result<Cloud> EstimateNormals(const Cloud& cloud, float spacing, const NormalParams& params) {
  return Alone(cloud, spacing, params, false, "EstimateNormals", internal::NormalsOf);
}

Result<DescriptorMatrix> internal::FpfhOf(const Cloud& with_normals, float spacing, const FpfhParams& params,
                                           SearchSpace& search) {
  constexpr std::string_view kStage = "ComputeFpfh";
  const PclCloud::Ptr& pcl_cloud = search.cloud();
  // Unsorted, as FPFHEstimation's own default tree: its sums do not depend on the order.
  const PclTree::Ptr& tree = search.tree(/*sorted=*/false);
  const auto n = static_cast<Eigen::Index>(with_normals.size());
  Neighbourhoods hoods = RadiusNeighbourhoods(*tree, with_normals.size(), params.SearchRadius(spacing));
  if (params.max_normal_angle_deg > 0.0f) KeepFacingNeighbours(with_normals.normals, params.max_normal_angle_deg, hoods);
  DescriptorMatrix fpfh = FpfhFromNeighbourhoods(*pcl_cloud, hoods);

  auto sparse = std::make_shared<pcl::Indices>();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (EmptyOrNan(fpfh, i)) sparse->push_back(static_cast<int>(i));
  }
  if (sparse->empty()) return fpfh;
  // Points with no neighbour in the radius: PCL's estimator over their k nearest neighbours
  // (whose SPFHs it then computes over k neighbours too).
  using Estimator = pcl::FPFHEstimation<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33>;
  Estimator fallback;
  fallback.setInputCloud(pcl_cloud);
  fallback.setInputNormals(pcl_cloud);
  fallback.setSearchMethod(tree);
  fallback.setKSearch(std::min(params.fallback_k, static_cast<int>(n)));
  fallback.setIndices(sparse);
  pcl::PointCloud<pcl::FPFHSignature33> output;
  fallback.compute(output);
  if (output.size() != sparse->size()) {
    return MakeError(ErrorCode::kInternal, std::string(kStage) + ": PCL returned a wrong number of fallback rows");
  }
  for (std::size_t j = 0; j < sparse->size(); ++j) {
    std::memcpy(fpfh.row((*sparse)[j]).data(), output[j].histogram, sizeof(float) * kFpfhColumns);
    if (EmptyOrNan(fpfh, (*sparse)[j])) {
      return std::unexpected(CoincidentNeighbours(kStage, static_cast<std::size_t>((*sparse)[j]), "FPFH"));
    }
  }
  return fpfh;
}

Result<DescriptorMatrix> ComputeFpfh(const Cloud& with_normals, float spacing, const FpfhParams& params) {
  return Alone(with_normals, spacing, params, true, "ComputeFpfh", internal::FpfhOf);
}

Result<DescriptorMatrix> internal::RsdOf(const Cloud& with_normals, float spacing, const RsdParams& params,
                                          SearchSpace& search) {
  constexpr std::string_view kStage = "ComputeRsd";
  const PclCloud::Ptr& pcl_cloud = search.cloud();
  // Sorted: pcl::computeRSD takes the first neighbour to be the query point.
  const PclTree::Ptr& tree = search.tree(/*sorted=*/true);
  const double radius = params.SearchRadius(spacing);
  const double plane_radius = params.PlaneRadius(spacing);
  const int k = std::min(params.fallback_k, static_cast<int>(with_normals.size()));

  DescriptorMatrix rsd(static_cast<Eigen::Index>(with_normals.size()), kRsdColumns);
  pcl::Indices indices;
  std::vector<float> sqr_distances;
  for (std::size_t i = 0; i < with_normals.size(); ++i) {
    const int query = static_cast<int>(i);
    double max_distance = radius;
    tree->radiusSearch(query, radius, indices, sqr_distances);
    if (DistinctCount(sqr_distances) < static_cast<std::size_t>(params.min_neighbors)) {
      tree->nearestKSearch(query, k, indices, sqr_distances);
      if (DistinctCount(sqr_distances) < 2) return std::unexpected(CoincidentNeighbours(kStage, i, "RSD"));
      // Strictly beyond the farthest neighbour: computeRSD bins distance / max_distance and
      // would index one bin past the end for a neighbour at exactly max_distance.
      max_distance = std::sqrt(static_cast<double>(sqr_distances.back())) * (1.0 + 1e-6);
    }
    QueryFirst(query, indices, sqr_distances);
    pcl::PrincipalRadiiRSD radii;
    pcl::computeRSD(*pcl_cloud, indices, sqr_distances, max_distance, params.num_subdivisions, plane_radius, radii,
                    false);
    rsd(query, 0) = radii.r_min / spacing;
    rsd(query, 1) = radii.r_max / spacing;
  }
  if (!rsd.allFinite()) return MakeError(ErrorCode::kInternal, std::string(kStage) + ": PCL returned non-finite radii");
  return rsd;
}

Result<DescriptorMatrix> ComputeRsd(const Cloud& with_normals, float spacing, const RsdParams& params) {
  return Alone(with_normals, spacing, params, true, "ComputeRsd", internal::RsdOf);
}

}  // namespace gsh
