#pragma once
// Pre-processing helpers applied to a cloud before the pipeline.

#include <cstddef>
#include <cstdint>

#include "gsh/cloud.h"
#include "gsh/error.h"

namespace gsh {

// Drops every point with a non-finite coordinate (and its normal). If a kept point has a
// non-finite normal, all normals are dropped: a partial normal set is never returned.
Cloud RemoveNonFinite(const Cloud& cloud);

// Translates the cloud so that its centroid is at the origin.
Cloud Centre(const Cloud& cloud);

enum class BudgetMethod {
  kFarthestPoint,  // farthest-point sampling: even coverage, keeps thin parts
  kVoxelGrid,      // voxel-grid centroids, leaf size searched so the result fits the budget
};

struct BudgetParams {
  std::size_t max_points = 2048;  // 0 = no budget
  BudgetMethod method = BudgetMethod::kFarthestPoint;
  // Farthest-point sampling first draws this many times max_points at random, so its cost is
  // bounded whatever the input size.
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
Result<Cloud> ReduceToBudget(const Cloud& cloud, const BudgetParams& params = {}, float min_distance = 0.0f);

}  // namespace gsh
