#include "gsh/features.h"

#include <algorithm>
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
#include <pcl/features/normal_3d.h>
#include <pcl/features/rsd.h>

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

Result<float> EstimatePointSpacing(const Cloud& cloud, const SpacingParams& params) {
  constexpr std::string_view kStage = "EstimatePointSpacing";
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  const Result<float> max_abs = internal::CheckCloud(cloud, 1, false, kStage);
  if (!max_abs) return std::unexpected(max_abs.error());

  const std::vector<int> first = internal::FirstOccurrence(cloud);
  Cloud distinct;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (first[i] == static_cast<int>(i)) distinct.points.push_back(cloud.points[i]);
  }
  const int k = params.neighbor_rank;
  if (distinct.size() <= static_cast<std::size_t>(k)) {
    return MakeError(ErrorCode::kFailedPrecondition, std::string(kStage) + ": " + std::to_string(distinct.size()) +
                                                         " distinct points, more than " + std::to_string(k) +
                                                         " needed");
  }

  const PclCloud::Ptr pcl_cloud = internal::ToPcl(distinct);
  const internal::PclTree::Ptr tree = internal::MakeTree(pcl_cloud, /*sorted=*/true);
  std::vector<double> kth(distinct.size());
  pcl::Indices indices;
  std::vector<float> sqr_distances;
  for (std::size_t i = 0; i < distinct.size(); ++i) {
    // k + 1: the first neighbour is the point itself.
    tree->nearestKSearch(static_cast<int>(i), k + 1, indices, sqr_distances);
    // Recomputed in double: float squares of tiny spacings underflow.
    kth[i] =
        (distinct.points[static_cast<std::size_t>(indices.back())].cast<double>() - distinct.points[i].cast<double>())
            .norm();
  }
  const auto middle = kth.begin() + static_cast<std::ptrdiff_t>(kth.size() / 2);
  std::nth_element(kth.begin(), middle, kth.end());
  const float spacing = static_cast<float>(*middle);
  if (Status s = internal::CheckSpacing(spacing, *max_abs, kStage); !s) {
    return MakeError(ErrorCode::kFailedPrecondition, s.error().message);
  }
  return spacing;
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

Result<float> EstimateLocalScale(const Cloud& cloud, const SpacingParams& params) {
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  if (params.scale == LocalScale::kPointSpacing) return EstimatePointSpacing(cloud, params);
  constexpr std::string_view kStage = "EstimateLocalScale";
  const Result<float> max_abs = internal::CheckCloud(cloud, 1, false, kStage);
  if (!max_abs) return std::unexpected(max_abs.error());
  // The floor EstimatePointSpacing sets, so that both scales refuse the same tiny clouds.
  if (!internal::MoreDistinctThan(cloud, static_cast<std::size_t>(params.neighbor_rank))) {
    return MakeError(ErrorCode::kFailedPrecondition, std::string(kStage) + ": " +
                                                         std::to_string(internal::CountDistinct(cloud)) +
                                                         " distinct points, more than " +
                                                         std::to_string(params.neighbor_rank) + " needed");
  }
  const Result<float> extent = ObjectExtentOf(cloud, "EstimateObjectExtent");
  if (!extent) return extent;
  const float scale = *extent / params.extent_divisions;
  if (Status s = internal::CheckSpacing(scale, *max_abs, kStage); !s) {
    return MakeError(ErrorCode::kFailedPrecondition, s.error().message);
  }
  return scale;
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

Result<Cloud> EstimateNormals(const Cloud& cloud, float spacing, const NormalParams& params) {
  constexpr std::string_view kStage = "EstimateNormals";
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  if (Status s = CheckSurfaceInput(cloud, spacing, false, kStage); !s) return std::unexpected(s.error());

  const PclCloud::Ptr pcl_cloud = internal::ToPcl(cloud);
  const internal::PclTree::Ptr tree = internal::MakeTree(pcl_cloud, /*sorted=*/false);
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

Result<DescriptorMatrix> ComputeFpfh(const Cloud& with_normals, float spacing, const FpfhParams& params) {
  constexpr std::string_view kStage = "ComputeFpfh";
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  if (Status s = CheckSurfaceInput(with_normals, spacing, true, kStage); !s) return std::unexpected(s.error());

  const PclCloud::Ptr pcl_cloud = internal::ToPcl(with_normals);
  // Unsorted, as FPFHEstimation's own default tree: its sums do not depend on the order.
  const internal::PclTree::Ptr tree = internal::MakeTree(pcl_cloud, /*sorted=*/false);
  using Estimator = pcl::FPFHEstimation<pcl::PointNormal, pcl::PointNormal, pcl::FPFHSignature33>;
  const auto run = [&](Estimator& estimator, pcl::PointCloud<pcl::FPFHSignature33>& output) {
    estimator.setInputCloud(pcl_cloud);
    estimator.setInputNormals(pcl_cloud);
    estimator.setSearchMethod(tree);  // built once, shared by both passes
    estimator.compute(output);
  };

  const auto n = static_cast<Eigen::Index>(with_normals.size());
  pcl::PointCloud<pcl::FPFHSignature33> output;
  Estimator estimator;
  estimator.setRadiusSearch(params.SearchRadius(spacing));
  run(estimator, output);
  if (static_cast<Eigen::Index>(output.size()) != n) {
    return MakeError(ErrorCode::kInternal, std::string(kStage) + ": PCL returned a wrong number of rows");
  }
  DescriptorMatrix fpfh(n, kFpfhColumns);
  static_assert(sizeof(pcl::FPFHSignature33::histogram) == kFpfhColumns * sizeof(float));
  for (Eigen::Index i = 0; i < n; ++i) {
    std::memcpy(fpfh.row(i).data(), output[static_cast<std::size_t>(i)].histogram, sizeof(float) * kFpfhColumns);
  }

  auto sparse = std::make_shared<pcl::Indices>();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (EmptyOrNan(fpfh, i)) sparse->push_back(static_cast<int>(i));
  }
  if (!sparse->empty()) {
    Estimator fallback;
    fallback.setKSearch(std::min(params.fallback_k, static_cast<int>(n)));
    fallback.setIndices(sparse);
    run(fallback, output);
    if (output.size() != sparse->size()) {
      return MakeError(ErrorCode::kInternal, std::string(kStage) + ": PCL returned a wrong number of fallback rows");
    }
    for (std::size_t j = 0; j < sparse->size(); ++j) {
      std::memcpy(fpfh.row((*sparse)[j]).data(), output[j].histogram, sizeof(float) * kFpfhColumns);
      if (EmptyOrNan(fpfh, (*sparse)[j])) {
        return std::unexpected(CoincidentNeighbours(kStage, static_cast<std::size_t>((*sparse)[j]), "FPFH"));
      }
    }
  }
  return fpfh;
}

Result<DescriptorMatrix> ComputeRsd(const Cloud& with_normals, float spacing, const RsdParams& params) {
  constexpr std::string_view kStage = "ComputeRsd";
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  if (Status s = CheckSurfaceInput(with_normals, spacing, true, kStage); !s) return std::unexpected(s.error());

  const PclCloud::Ptr pcl_cloud = internal::ToPcl(with_normals);
  // Sorted: pcl::computeRSD takes the first neighbour to be the query point.
  const internal::PclTree::Ptr tree = internal::MakeTree(pcl_cloud, /*sorted=*/true);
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

}  // namespace gsh
