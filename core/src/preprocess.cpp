#include "gsh/preprocess.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <unordered_map>

namespace gsh {
namespace {

bool AllFinite(const Cloud& cloud) {
  return std::all_of(cloud.points.begin(), cloud.points.end(), [](const auto& p) { return p.allFinite(); });
}

Cloud Subset(const Cloud& cloud, const std::vector<std::size_t>& indices) {
  Cloud out;
  out.points.reserve(indices.size());
  for (std::size_t i : indices) out.points.push_back(cloud.points[i]);
  if (cloud.HasNormals()) {
    out.normals.reserve(indices.size());
    for (std::size_t i : indices) out.normals.push_back(cloud.normals[i]);
  }
  return out;
}

// Farthest-point sampling from a random first point: O(n * k) distance updates. Stops early
// once the farthest remaining point is nearer than sqrt(stop_squared) to the chosen ones.
std::vector<std::size_t> FarthestPoints(const Cloud& cloud, const std::vector<std::size_t>& pool, std::size_t k,
                                        std::mt19937_64& rng, float stop_squared = 0.0f) {
  std::vector<float> nearest(pool.size(), std::numeric_limits<float>::infinity());
  std::vector<std::size_t> chosen;
  chosen.reserve(k);
  std::size_t current = rng() % pool.size();
  for (std::size_t step = 0; step < k; ++step) {
    chosen.push_back(pool[current]);
    const Eigen::Vector3f c = cloud.points[pool[current]];
    std::size_t best = 0;
    float best_distance = -1.0f;
    for (std::size_t j = 0; j < pool.size(); ++j) {
      nearest[j] = std::min(nearest[j], (cloud.points[pool[j]] - c).squaredNorm());
      if (nearest[j] > best_distance) {
        best_distance = nearest[j];
        best = j;
      }
    }
    if (best_distance < stop_squared) break;
    current = best;
  }
  std::sort(chosen.begin(), chosen.end());  // keep the input's order
  return chosen;
}

struct VoxelKeyHash {
  std::size_t operator()(const Eigen::Vector3i& k) const {
    return (static_cast<std::size_t>(k.x()) * 73856093u) ^ (static_cast<std::size_t>(k.y()) * 19349663u) ^
           (static_cast<std::size_t>(k.z()) * 83492791u);
  }
};

struct Voxels {
  std::vector<std::size_t> first;  // the first input point of each occupied voxel, in input order
  std::vector<std::size_t> slot;   // the voxel of each input point
};

Voxels Voxelise(const Cloud& cloud, const std::vector<std::size_t>& indices, double leaf) {
  const Eigen::Vector3f origin = cloud.points[indices.front()];
  std::unordered_map<Eigen::Vector3i, std::size_t, VoxelKeyHash> slot_of;
  slot_of.reserve(indices.size());
  Voxels voxels;
  voxels.slot.reserve(indices.size());
  for (std::size_t i : indices) {
    const Eigen::Vector3d rel = (cloud.points[i] - origin).cast<double>() / leaf;
    const Eigen::Vector3i key(static_cast<int>(std::floor(rel.x())), static_cast<int>(std::floor(rel.y())),
                              static_cast<int>(std::floor(rel.z())));
    auto [it, inserted] = slot_of.try_emplace(key, voxels.first.size());
    if (inserted) voxels.first.push_back(i);
    voxels.slot.push_back(it->second);
  }
  return voxels;
}

std::vector<std::size_t> AllIndices(std::size_t n) {
  std::vector<std::size_t> all(n);
  std::iota(all.begin(), all.end(), std::size_t{0});
  return all;
}

std::vector<std::size_t> RandomIndices(std::size_t n, std::size_t k, std::mt19937_64& rng) {
  std::vector<std::size_t> pool = AllIndices(n);
  // Partial Fisher-Yates with our own index draw (std::shuffle is not portable across libraries).
  for (std::size_t i = 0; i < k; ++i) std::swap(pool[i], pool[i + rng() % (n - i)]);
  pool.resize(k);
  std::sort(pool.begin(), pool.end());
  return pool;
}

// The voxel leaf giving about `target` occupied voxels, found by bisection (log scale) on a random
// subset, then grown until the whole cloud fits: each pass costs O(n), with n bounded.
double LeafForCount(const Cloud& cloud, std::size_t target, std::mt19937_64& rng) {
  const std::size_t probe_size = std::min<std::size_t>(cloud.size(), std::max<std::size_t>(4 * target, 20000));
  const auto probe = RandomIndices(cloud.size(), probe_size, rng);
  Eigen::Vector3f lo = cloud.points[probe.front()], hi = lo;
  for (std::size_t i : probe) {
    lo = lo.cwiseMin(cloud.points[i]);
    hi = hi.cwiseMax(cloud.points[i]);
  }
  double fits = std::max(static_cast<double>((hi - lo).maxCoeff()), 1e-30) * 2.0;
  double too_fine = fits / 4096.0;
  for (int iteration = 0; iteration < 20 && fits / too_fine > 1.02; ++iteration) {
    const double leaf = std::sqrt(fits * too_fine);
    (Voxelise(cloud, probe, leaf).first.size() <= target ? fits : too_fine) = leaf;
  }
  const auto all = AllIndices(cloud.size());
  while (Voxelise(cloud, all, fits).first.size() > target) fits *= 1.05;
  return fits;
}

Cloud VoxelCentroids(const Cloud& cloud, const Voxels& voxels) {
  const std::size_t n = voxels.first.size();
  std::vector<Eigen::Vector3d> sums(n, Eigen::Vector3d::Zero()), normal_sums(n, Eigen::Vector3d::Zero());
  std::vector<int> counts(n, 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    sums[voxels.slot[i]] += cloud.points[i].cast<double>();
    if (cloud.HasNormals()) normal_sums[voxels.slot[i]] += cloud.normals[i].cast<double>();
    ++counts[voxels.slot[i]];
  }
  Cloud out;
  for (std::size_t v = 0; v < n; ++v) {
    out.points.push_back((sums[v] / counts[v]).cast<float>());
    if (cloud.HasNormals()) {
      const double length = normal_sums[v].norm();
      // Opposite normals in one voxel cancel; keep the first point's normal then.
      out.normals.push_back(length > 1e-9 ? (normal_sums[v] / length).cast<float>()
                                          : cloud.normals[voxels.first[v]]);
    }
  }
  return out;
}

}  // namespace

Cloud RemoveNonFinite(const Cloud& cloud) {
  std::vector<std::size_t> keep;
  keep.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.points[i].allFinite()) keep.push_back(i);
  }
  Cloud out = Subset(cloud, keep);
  const bool normals_ok =
      std::all_of(out.normals.begin(), out.normals.end(), [](const auto& n) { return n.allFinite(); });
  if (!normals_ok) out.normals.clear();
  return out;
}

Cloud Centre(const Cloud& cloud) {
  if (cloud.empty()) return cloud;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : cloud.points) sum += p.cast<double>();
  const Eigen::Vector3f centroid = (sum / static_cast<double>(cloud.size())).cast<float>();
  Cloud out = cloud;
  for (auto& p : out.points) p -= centroid;
  return out;
}

Result<Cloud> ReduceToBudget(const Cloud& cloud, const BudgetParams& params, float min_distance) {
  if (!AllFinite(cloud)) return MakeError(ErrorCode::kInvalidArgument, "point budget: the cloud has non-finite points");
  if (!std::isfinite(min_distance) || min_distance < 0.0f) {
    return MakeError(ErrorCode::kInvalidArgument, "point budget: min_distance must be finite and >= 0");
  }
  const bool thin = min_distance > 0.0f && params.method == BudgetMethod::kFarthestPoint && !cloud.empty();
  if (!thin && (params.max_points == 0 || cloud.size() <= params.max_points)) return cloud;
  std::mt19937_64 rng(params.seed);
  if (params.method == BudgetMethod::kVoxelGrid) {
    const double leaf = LeafForCount(cloud, params.max_points, rng);
    return VoxelCentroids(cloud, Voxelise(cloud, AllIndices(cloud.size()), leaf));
  }
  // Farthest-point sampling over one representative point per voxel of a grid holding about
  // presample_factor x max_points voxels: bounded cost, and unlike a random presample it keeps
  // sparse thin parts.
  // Without a budget (max_points 0) the thinning alone bounds nothing: the pool is the cloud.
  const std::size_t budget = params.max_points == 0 ? cloud.size() : params.max_points;
  std::vector<std::size_t> pool = AllIndices(cloud.size());
  const std::size_t pool_size = std::max<std::size_t>(budget, budget * params.presample_factor);
  if (params.max_points != 0 && pool.size() > pool_size) {
    pool = Voxelise(cloud, pool, LeafForCount(cloud, pool_size, rng)).first;
    std::sort(pool.begin(), pool.end());
  }
  if (!thin && pool.size() <= budget) return Subset(cloud, pool);
  return Subset(cloud, FarthestPoints(cloud, pool, std::min(budget, pool.size()), rng, min_distance * min_distance));
}

}  // namespace gsh
