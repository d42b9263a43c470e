#pragma once
// Pre-processing helpers applied to a cloud before the pipeline.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "gsh/cloud.h"
#include "gsh/error.h"

namespace gsh {

// Drops every point with a non-finite coordinate (and its normal). If a kept point has a
// non-finite normal, all normals are dropped: a partial normal set is never returned.
Cloud RemoveNonFinite(const Cloud& cloud);

// Translates the cloud so that its centroid is at the origin.
Cloud Centre(const Cloud& cloud);

// The points at `indices` (and their normals, when the cloud has them), in that order. Indices
// must be in range (the callers' own searches give them).
template <typename Index>
Cloud SelectPoints(const Cloud& cloud, std::span<const Index> indices) {
  Cloud out;
  out.points.reserve(indices.size());
  for (Index i : indices) out.points.push_back(cloud.points[static_cast<std::size_t>(i)]);
  if (cloud.HasNormals()) {
    out.normals.reserve(indices.size());
    for (Index i : indices) out.normals.push_back(cloud.normals[static_cast<std::size_t>(i)]);
  }
  return out;
}

// The plane an object stands on, as a client's segmentation found it (PCL's tabletop pipelines
// give its coefficients): normal . x + offset = 0, the normal non-zero and not necessarily of unit
// length, and the distance (in the cloud's units) within which a point is the table's.
struct SupportPlane {
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  float offset = 0.0f;
  float distance = 0.0f;
};

// The cloud without its support plane, in input order and with normals kept. The points within
// `distance` of the plane go, and so do those beyond it, on the side away from `sensor`: a rim of
// table left by a segmentation costs the default recipe 10 points at a tenth of the view (README
// "The table under the object"). From the geometry alone a rim cannot be told from an object's
// own flat faces, so the plane comes from the caller. Fails with kInvalidArgument, and a message
// naming the problem, on these: a zero or non-finite normal; a non-finite offset; a negative or
// non-finite distance; a sensor within `distance` of the plane (no side to keep); or no point left.
Result<Cloud> RemoveSupportPlane(const Cloud& cloud, const SupportPlane& plane,
                                 const Eigen::Vector3f& sensor = Eigen::Vector3f::Zero());

// A uniform random subset of max_points of the cloud's points (normals kept), in input order;
// the cloud itself when it has no more. The same on every platform for a given seed.
Cloud RandomSubset(const Cloud& cloud, std::size_t max_points, std::uint64_t seed);

enum class BudgetMethod {
  kFarthestPoint,  // farthest-point sampling: even coverage, keeps thin parts
  kVoxelGrid,      // voxel-grid centroids, leaf size searched so the result fits the budget
};

struct BudgetParams {
  std::size_t max_points = 2048;  // 0 = no budget
  BudgetMethod method = BudgetMethod::kFarthestPoint;
  // Farthest-point sampling runs over one point per voxel of a grid of about this many times
  // max_points voxels, so its cost is bounded whatever the input size.
  std::size_t presample_factor = 8;
  std::uint64_t seed = 1;
};

// Reduces the cloud to at most max_points points; a smaller cloud is returned unchanged.
// Deterministic for a given seed. Fails on non-finite input.
//
// With min_distance > 0 (kFarthestPoint only) the cloud is also thinned to that spacing:
// farthest-point sampling stops once every remaining point lies within min_distance of a chosen
// one, whatever the input's size, so a dense and a sparse sampling of one surface come out at
// the same density (the max_points cap still applies).
//
// Cost, whatever the distribution of the points: one pass for the bounding box, at most
// kMaxGridPasses voxel passes over all points (64-bit voxel keys, leaves no finer than the
// box / 2^20), then farthest-point sampling over at most presample_factor x max_points voxel
// representatives. A grid that still holds too many voxels after the last pass (a clump that
// never thins) gives a random choice of its representatives instead. `stop` is asked before
// every pass and every 64 farthest points.
inline constexpr int kMaxGridPasses = 4;
Result<Cloud> ReduceToBudget(const Cloud& cloud, const BudgetParams& params = {}, float min_distance = 0.0f,
                             const StopCheck& stop = {});

// Sparse outliers: flying pixels at a depth camera's silhouettes (a pixel that mixes the
// object's depth with the background's, left with the object by segmentation) and stray points.
// They lie far from their neighbours compared with the object's surface, and the object-extent
// thinning would give each of them as much weight as a patch of surface, so they go first.
struct OutlierParams {
  // A point is dropped when its mean distance to its `neighbours` nearest points exceeds this
  // many times the cloud's median of that mean: a region about ratio^2 times sparser than the
  // typical surface. 0 turns the stage off (bundles made before it); else in [1.5, 100].
  float distance_ratio = 3.0f;
  int neighbours = 8;  // in [1, 64]
  // Larger clouds are first reduced to a random subset of this many points (a random subset
  // keeps the ratios of densities; the point budget thins it afterwards): bounded work. The
  // subset is seeded by a hash of the cloud's coordinates: the same cloud gives the same subset,
  // and no cloud can be built around it.
  std::size_t max_points = 16384;  // in [64, 1048576]
};

Status ValidateParams(const OutlierParams& params);

// The cloud without its sparse outliers (normals kept with their points), in input order; the
// cloud itself when the stage is off or it has at most `neighbours` distinct points (which the
// stages after refuse). Exact copies of a point count as one point: the distances are between
// distinct points, and a copy shares its point's verdict. Fails on bad params and, when on,
// on a non-finite coordinate (kInvalidArgument).
Result<Cloud> RemoveSparseOutliers(const Cloud& cloud, const OutlierParams& params = {}, const StopCheck& stop = {});

namespace internal {
// The random sample of an n-point cloud from which the budget stage first estimates its voxel
// leaf: drawn from the bundle's (public) seed, so an attacker can know it. Exposed for the
// adversarial benchmark and tests, which build clouds around it.
std::size_t BudgetProbeSize(std::size_t n, std::size_t target);
std::vector<std::size_t> BudgetProbe(std::size_t n, const BudgetParams& params);

// Each of `points`' mean distance to its k (at most 64) nearest others, exactly (a kd-tree);
// the points must be distinct and more than k. Exposed for the brute-force test.
Result<std::vector<float>> MeanNeighbourDistances(const std::vector<Eigen::Vector3f>& points, std::size_t k,
                                                  const StopCheck& stop = {});
}  // namespace internal

}  // namespace gsh
