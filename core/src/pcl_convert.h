#pragma once
// Private to core/src (never installed, never included by a public header): gsh::Cloud to PCL
// and the input checks every PCL-backed stage shares. PCL misbehaves on the inputs these reject
// (NaN propagates, exact duplicates break GP3's "my nearest neighbour is me", squared
// distances overflow or underflow float), so each stage runs them before converting.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <memory>
#include <numeric>
#include <string>
#include <string_view>
#include <vector>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <Eigen/Eigenvalues>

#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/features.h"
#include "gsh/text.h"

namespace gsh::internal {

using PclCloud = pcl::PointCloud<pcl::PointNormal>;
using PclTree = pcl::search::KdTree<pcl::PointNormal>;

// %g formatting for messages (GCC 12 has no <format>).
inline std::string G(double value) { return FormatNumber("%g", value); }

inline std::string Prefix(std::string_view stage) { return stage.empty() ? std::string() : std::string(stage) + ": "; }

// One PointNormal per point (normals zero when the cloud has none), so a single PCL cloud
// serves as points, normals and search surface, and one tree type serves every stage.
inline PclCloud::Ptr ToPcl(const Cloud& cloud) {
  auto out = std::make_shared<PclCloud>();
  out->resize(cloud.size());
  const bool normals = cloud.HasNormals();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    pcl::PointNormal& p = (*out)[i];
    p.getVector3fMap() = cloud.points[i];
    p.getNormalVector3fMap() = normals ? cloud.normals[i] : Eigen::Vector3f::Zero();
    p.curvature = 0.0f;
  }
  out->is_dense = true;  // CheckCloud has rejected non-finite points
  return out;
}

// sorted = neighbours come back nearest first (RSD, GP3 and the spacing rely on it).
inline PclTree::Ptr MakeTree(const PclCloud::ConstPtr& cloud, bool sorted) {
  auto tree = std::make_shared<PclTree>(sorted);
  tree->setInputCloud(cloud);
  return tree;
}

// Checks size, finiteness and magnitude (and normals when asked); returns the largest
// |coordinate| for CheckSpacing.
inline Result<float> CheckCloud(const Cloud& cloud, std::size_t min_points, bool need_normals, std::string_view stage) {
  if (cloud.empty()) return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "the cloud is empty");
  if (cloud.size() < min_points) {
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + std::to_string(cloud.size()) +
                                                         " points, at least " + std::to_string(min_points) + " needed");
  }
  if (cloud.size() > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2)) {
    return MakeError(ErrorCode::kResourceExhausted,
                     Prefix(stage) + std::to_string(cloud.size()) + " points do not fit PCL's int indices");
  }
  float max_abs = 0.0f;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.points[i];
    if (!p.allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "point " + std::to_string(i) +
                                                        " has a non-finite coordinate (NaN or Inf)");
    }
    max_abs = std::max(max_abs, p.cwiseAbs().maxCoeff());
  }
  if (max_abs > kMaxCoordinate) {
    return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "a coordinate of magnitude " + G(max_abs) +
                                                      " exceeds " + G(kMaxCoordinate) +
                                                      ": squared distances would overflow float");
  }
  if (!need_normals) return max_abs;
  if (!cloud.HasNormals()) {
    return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "the cloud has no normals (one per point needed)");
  }
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& n = cloud.normals[i];
    if (!n.allFinite() || std::abs(n.norm() - 1.0f) > 1e-3f) {
      return MakeError(ErrorCode::kInvalidArgument,
                       Prefix(stage) + "normal " + std::to_string(i) + " is not a finite unit vector");
    }
  }
  return max_abs;
}

inline Status CheckSpacing(float spacing, float max_abs_coordinate, std::string_view stage) {
  if (!std::isfinite(spacing) || spacing < kMinSpacing) {
    return MakeError(ErrorCode::kInvalidArgument,
                     Prefix(stage) + "spacing " + G(spacing) + " is not a finite value of at least " + G(kMinSpacing));
  }
  if (spacing < kMinSpacingToCoordinate * max_abs_coordinate) {
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + "spacing " + G(spacing) +
                                                         " is below float resolution at coordinates of " +
                                                         G(max_abs_coordinate) + "; centre the cloud first");
  }
  return {};
}

// The scatter matrix of a non-empty cloud about its centroid, in double (a float covariance
// would lose the small principal variances to cancellation); the centroid in *mean.
inline Eigen::Matrix3d CentredScatter(const Cloud& cloud, Eigen::Vector3d* mean_out = nullptr) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.points) mean += p.cast<double>();
  mean /= static_cast<double>(cloud.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& p : cloud.points) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    covariance.noalias() += d * d.transpose();
  }
  if (mean_out != nullptr) *mean_out = mean;
  return covariance;
}

// Principal variances of the whole cloud.
inline Status CheckNotCollinear(const Cloud& cloud, std::string_view stage) {
  const Eigen::Matrix3d covariance = CentredScatter(cloud);
  const Eigen::Vector3d variances =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance, Eigen::EigenvaluesOnly).eigenvalues();  // ascending
  if (!(variances[2] > 0.0))
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + "all points are identical");
  // A 1e-5 ratio of spreads is a line at float precision (float noise alone gives ~1e-7).
  if (variances[1] <= 1e-10 * variances[2]) {
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + "the points are collinear");
  }
  return {};
}

// The checks every object-level stage needs, in one pass over the input: at least kMinStagePoints
// points, finite and bounded coordinates (CheckCloud), not all identical, a radius (largest
// distance from the centroid) above kMinSpacing and float resolution, not collinear.
struct ObjectGeometry {
  float max_abs = 0.0f;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

// The degeneracy checks of a cloud whose largest |coordinate| is known.
inline Result<ObjectGeometry> GeometryWithMaxAbs(const Cloud& cloud, float max_abs, std::string_view stage,
                                                 float min_radius_to_coordinate) {
  ObjectGeometry out;
  out.max_abs = max_abs;
  for (const auto& p : cloud.points) out.centroid += p.cast<double>();
  out.centroid /= static_cast<double>(cloud.size());
  for (const auto& p : cloud.points) out.radius = std::max(out.radius, (p.cast<double>() - out.centroid).norm());
  if (out.radius == 0.0) return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + "all points are identical");
  if (out.radius < kMinSpacing) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     Prefix(stage) + "the cloud's radius " + G(out.radius) + " is below " + G(kMinSpacing));
  }
  if (out.radius < min_radius_to_coordinate * out.max_abs) {
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + "the cloud's radius " + G(out.radius) +
                                                         " is below float resolution at coordinates of " +
                                                         G(out.max_abs) + "; centre the cloud first");
  }
  if (auto line = CheckNotCollinear(cloud, stage); !line) return std::unexpected(line.error());
  return out;
}

// CheckObjectCloud's degeneracy checks alone, for a subset of a cloud that passed all of them
// (a subset keeps finiteness and magnitude, not its geometry).
inline Result<ObjectGeometry> CheckObjectGeometry(const Cloud& cloud, std::string_view stage,
                                                  float min_radius_to_coordinate) {
  if (cloud.size() < kMinStagePoints) {
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(stage) + std::to_string(cloud.size()) +
                                                         " points, at least " + std::to_string(kMinStagePoints) +
                                                         " needed");
  }
  float max_abs = 0.0f;
  for (const auto& p : cloud.points) max_abs = std::max(max_abs, p.cwiseAbs().maxCoeff());
  return GeometryWithMaxAbs(cloud, max_abs, stage, min_radius_to_coordinate);
}

// One pass for the magnitude (CheckCloud's), then the degeneracy checks.
inline Result<ObjectGeometry> CheckObjectCloud(const Cloud& cloud, bool need_normals, std::string_view stage,
                                               float min_radius_to_coordinate) {
  const auto max_abs = CheckCloud(cloud, kMinStagePoints, need_normals, stage);
  if (!max_abs) return std::unexpected(max_abs.error());
  return GeometryWithMaxAbs(cloud, *max_abs, stage, min_radius_to_coordinate);
}

// Whether the cloud has more than `count` distinct points, stopping at the (count + 1)-th: O(n x
// count), without FirstOccurrence's sort (which costs O(n log n) on a million points).
inline bool MoreDistinctThan(const Cloud& cloud, std::size_t count) {
  std::vector<Eigen::Vector3f> seen;
  for (const Eigen::Vector3f& p : cloud.points) {
    if (std::find(seen.begin(), seen.end(), p) != seen.end()) continue;
    seen.push_back(p);
    if (seen.size() > count) return true;
  }
  return false;
}

// The number of distinct points (for messages; O(n log n)).
inline std::size_t CountDistinct(const Cloud& cloud);

// For each point, the lowest index of a point with exactly the same coordinates (itself when
// it is the first). O(n log n).
inline std::vector<int> FirstOccurrence(const Cloud& cloud) {
  const auto& pts = cloud.points;
  std::vector<int> order(pts.size());
  std::iota(order.begin(), order.end(), 0);
  const auto less = [&](int a, int b) {
    const Eigen::Vector3f& p = pts[a];
    const Eigen::Vector3f& q = pts[b];
    if (p.x() != q.x()) return p.x() < q.x();
    if (p.y() != q.y()) return p.y() < q.y();
    if (p.z() != q.z()) return p.z() < q.z();
    return a < b;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<int> first(pts.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    const bool same = i > 0 && pts[order[i]] == pts[order[i - 1]];
    first[order[i]] = same ? first[order[i - 1]] : order[i];
  }
  return first;
}

inline std::size_t CountDistinct(const Cloud& cloud) {
  const std::vector<int> first = FirstOccurrence(cloud);
  std::size_t distinct = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) distinct += first[i] == static_cast<int>(i) ? 1 : 0;
  return distinct;
}

// One PCL cloud and one kd-tree over a request's points, built once and shared by the stages
// that search them (spacing, normals, FPFH or RSD, GP3), so that a request converts and indexes
// its points once. The tree indexes positions only: normals written later (SetNormals) leave it
// valid. Not thread-safe (one request, one thread).
class SearchSpace {
 public:
  explicit SearchSpace(const Cloud& cloud)
      : cloud_(ToPcl(cloud)), first_(FirstOccurrence(cloud)) {
    tree_ = MakeTree(cloud_, sorted_);
    for (std::size_t i = 0; i < first_.size(); ++i) duplicates_ += first_[i] == static_cast<int>(i) ? 0 : 1;
  }

  std::size_t size() const { return cloud_->size(); }
  const PclCloud::Ptr& cloud() const { return cloud_; }
  // sorted = neighbours nearest first (RSD, GP3 and the spacing rely on it); unsorted is what
  // PCL's normal and FPFH estimators use by default, and the same tree answers both.
  const PclTree::Ptr& tree(bool sorted) {
    if (sorted != sorted_) tree_->setSortedResults(sorted_ = sorted);
    return tree_;
  }
  // For each point, the lowest index of a point at exactly the same place (FirstOccurrence).
  const std::vector<int>& first() const { return first_; }
  bool HasDuplicates() const { return duplicates_ > 0; }

  void SetNormals(const std::vector<Eigen::Vector3f>& normals) {
    for (std::size_t i = 0; i < cloud_->size() && i < normals.size(); ++i) {
      (*cloud_)[i].getNormalVector3fMap() = normals[i];
    }
  }

 private:
  PclCloud::Ptr cloud_;
  std::vector<int> first_;
  std::size_t duplicates_ = 0;
  bool sorted_ = true;
  PclTree::Ptr tree_;
};

}  // namespace gsh::internal
