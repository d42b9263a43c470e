#include "gsh/preprocess.h"

#include <algorithm>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <string>

#include "gsh/text.h"

namespace gsh {
namespace {

// Farthest-point sampling from a random first point: O(n * k) distance updates. Stops early
// once the farthest remaining point is nearer than sqrt(stop_squared) to the chosen ones.
Result<std::vector<std::size_t>> FarthestPoints(const Cloud& cloud, const std::vector<std::size_t>& pool,
                                                std::size_t k, std::mt19937_64& rng, float stop_squared,
                                                const StopCheck& stop) {
  constexpr std::size_t kStopEvery = 64;
  std::vector<float> nearest(pool.size(), std::numeric_limits<float>::infinity());
  std::vector<std::size_t> chosen;
  chosen.reserve(k);
  std::size_t current = rng() % pool.size();
  for (std::size_t step = 0; step < k; ++step) {
    if (stop && step % kStopEvery == kStopEvery - 1) {
      if (auto ok = stop(); !ok) return std::unexpected(ok.error());
    }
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

struct Box {
  Eigen::Vector3f lo = Eigen::Vector3f::Zero();
  Eigen::Vector3f hi = Eigen::Vector3f::Zero();
  double Extent() const { return (hi.cast<double>() - lo.cast<double>()).maxCoeff(); }  // no float overflow
};

// One pass: the bounding box of every point; fails on a non-finite coordinate.
Result<Box> BoundsOf(const Cloud& cloud) {
  Box box{cloud.points.front(), cloud.points.front()};
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud.points[i];
    if (!p.allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "point budget: point " + std::to_string(i) + " has a non-finite coordinate");
    }
    box.lo = box.lo.cwiseMin(p);
    box.hi = box.hi.cwiseMax(p);
  }
  return box;
}

// Voxel keys are 3 x 21 bits, so a leaf is never finer than the box / 2^20 (coordinates then
// fit, with room for rounding).
constexpr double kFinestLeafFraction = 0x1.0p-20;

struct Voxels {
  std::vector<std::size_t> first;  // the first input point of each occupied voxel, in input order
  std::vector<std::uint32_t> slot;  // the voxel of each point of `indices` (when asked for)
  std::size_t visited = 0;          // points looked at: all, unless the pass gave up early
  bool complete = true;             // false: more than the table's limit, pass abandoned
};

// An open-addressing set of 64-bit voxel keys, sized once and reused, so that a pass is one hash
// probe per point and no allocation. A pass that finds more than max_voxels voxels stops there
// (complete = false): its grid is far too fine, and what it saw says by how much.
class VoxelTable {
 public:
  explicit VoxelTable(std::size_t max_voxels) : max_voxels_(max_voxels) {
    std::size_t capacity = 16;
    while (capacity < 2 * (max_voxels + 1)) capacity *= 2;
    keys_.resize(capacity);
    slots_.resize(capacity);
    mask_ = capacity - 1;
  }

  Voxels Voxelise(const Cloud& cloud, const std::vector<std::size_t>* indices, const Box& box, double leaf,
                  bool with_slots) {
    std::fill(keys_.begin(), keys_.end(), kEmpty);
    Voxels voxels;
    const std::size_t n = indices ? indices->size() : cloud.size();
    if (with_slots) voxels.slot.reserve(n);
    const Eigen::Vector3d lo = box.lo.cast<double>();
    const double inverse = 1.0 / leaf;
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t i = indices ? (*indices)[j] : j;
      const Eigen::Vector3d rel = (cloud.points[i].cast<double>() - lo) * inverse;
      std::uint64_t key = 0;
      for (int axis = 0; axis < 3; ++axis) {
        const double cell = std::clamp(std::floor(rel[axis]), 0.0, static_cast<double>(kAxisMask));
        key = (key << 21) | static_cast<std::uint64_t>(cell);
      }
      std::size_t at = Mix(key) & mask_;
      while (keys_[at] != kEmpty && keys_[at] != key) at = (at + 1) & mask_;
      if (keys_[at] == kEmpty) {
        if (voxels.first.size() == max_voxels_) {
          voxels.visited = j;
          voxels.complete = false;
          return voxels;
        }
        keys_[at] = key;
        slots_[at] = static_cast<std::uint32_t>(voxels.first.size());
        voxels.first.push_back(i);
      }
      if (with_slots) voxels.slot.push_back(slots_[at]);
    }
    voxels.visited = n;
    return voxels;
  }

 private:
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // never a key: keys use 63 bits
  static constexpr std::uint64_t kAxisMask = (std::uint64_t{1} << 21) - 1;

  // splitmix64's finaliser: lattice keys spread over the whole table.
  static std::uint64_t Mix(std::uint64_t x) {
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
  }

  std::size_t max_voxels_;
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> slots_;
  std::size_t mask_ = 0;
};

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

// A first guess at the leaf giving about `target` voxels: bisection (log scale) on a random probe
// of fixed size, so its cost does not grow with the cloud. Only a guess: the probe may be
// unrepresentative (by chance, or built to be), and the full passes below correct it.
double ProbeLeaf(const Cloud& cloud, const Box& box, std::size_t target, std::mt19937_64& rng, VoxelTable& table) {
  const auto probe = RandomIndices(cloud.size(), internal::BudgetProbeSize(cloud.size(), target), rng);
  const double finest = box.Extent() * kFinestLeafFraction;
  double fits = box.Extent() * 2.0;
  double too_fine = std::max(fits / 4096.0, finest);
  for (int iteration = 0; iteration < 20 && fits / too_fine > 1.02; ++iteration) {
    const double leaf = std::sqrt(fits * too_fine);
    (table.Voxelise(cloud, &probe, box, leaf, false).first.size() <= target ? fits : too_fine) = leaf;
  }
  return fits;
}

// A voxel grid over every point with at most `target` occupied voxels, in at most
// kMaxGridPasses passes. A pass gives up once it has seen kGiveUpFactor x target voxels, so a
// far too fine guess costs a fraction of a pass; the leaf then grows by what the pass saw,
// extrapolated to the whole cloud. When no pass fits, a random `target` of the points.
constexpr std::size_t kGiveUpFactor = 8;

Result<Voxels> GridForCount(const Cloud& cloud, const Box& box, std::size_t target, bool with_slots,
                            std::mt19937_64& rng, const StopCheck& stop) {
  VoxelTable table(std::min(cloud.size(), kGiveUpFactor * target));
  double leaf = std::max(ProbeLeaf(cloud, box, target, rng, table), box.Extent() * kFinestLeafFraction);
  for (int pass = 0; pass < kMaxGridPasses; ++pass) {
    if (stop) {
      if (auto ok = stop(); !ok) return std::unexpected(ok.error());
    }
    Voxels voxels = table.Voxelise(cloud, nullptr, box, leaf, with_slots);
    if (voxels.complete && voxels.first.size() <= target) return voxels;
    // A surface's voxel count falls with the square of the leaf; grow at least 1.25x a pass.
    const double seen = static_cast<double>(voxels.first.size()) * static_cast<double>(cloud.size()) /
                        static_cast<double>(std::max<std::size_t>(voxels.visited, 1));
    leaf *= std::clamp(1.05 * std::sqrt(seen / static_cast<double>(target)), 1.25, 16.0);
  }
  // No grid fitted (a clump that never thins): a random `target` of the points, each its own
  // voxel, in input order.
  Voxels random;
  random.first = RandomIndices(cloud.size(), target, rng);
  if (with_slots) {
    random.slot.assign(cloud.size(), std::numeric_limits<std::uint32_t>::max());
    for (std::size_t v = 0; v < random.first.size(); ++v) random.slot[random.first[v]] = static_cast<std::uint32_t>(v);
  }
  return random;
}

// Points whose slot is the uint32 maximum (a voxel the fallback dropped) are skipped.
Cloud VoxelCentroids(const Cloud& cloud, const Voxels& voxels) {
  const std::size_t n = voxels.first.size();
  std::vector<Eigen::Vector3d> sums(n, Eigen::Vector3d::Zero()), normal_sums(n, Eigen::Vector3d::Zero());
  std::vector<int> counts(n, 0);
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const std::uint32_t slot = voxels.slot[i];
    if (slot == std::numeric_limits<std::uint32_t>::max()) continue;
    sums[slot] += cloud.points[i].cast<double>();
    if (cloud.HasNormals()) normal_sums[slot] += cloud.normals[i].cast<double>();
    ++counts[slot];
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

namespace internal {

std::size_t BudgetProbeSize(std::size_t n, std::size_t target) {
  return std::min<std::size_t>(n, std::max<std::size_t>(4 * target, 20000));
}

std::vector<std::size_t> BudgetProbe(std::size_t n, const BudgetParams& params) {
  std::mt19937_64 rng(params.seed);
  const std::size_t target = params.method == BudgetMethod::kVoxelGrid
                                 ? params.max_points
                                 : std::max(params.max_points, params.max_points * params.presample_factor);
  return RandomIndices(n, BudgetProbeSize(n, target), rng);
}

}  // namespace internal

Cloud RemoveNonFinite(const Cloud& cloud) {
  std::vector<std::size_t> keep;
  keep.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.points[i].allFinite()) keep.push_back(i);
  }
  Cloud out = SelectPoints<std::size_t>(cloud, keep);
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

Result<Cloud> RemoveSupportPlane(const Cloud& cloud, const SupportPlane& plane, const Eigen::Vector3f& sensor) {
  const auto refuse = [](const std::string& what) {
    return MakeError(ErrorCode::kInvalidArgument, "support_plane: " + what);
  };
  const double length = plane.normal.cast<double>().norm();
  if (!plane.normal.allFinite() || !(length > 0.0)) {
    return refuse("the normal (a, b, c) must be finite and non-zero");
  }
  if (!std::isfinite(plane.offset)) return refuse("the offset d is not finite");
  if (!std::isfinite(plane.distance) || plane.distance < 0.0f) {
    return refuse("the distance " + FormatNumber("%g", plane.distance) + " is not finite and >= 0");
  }
  const Eigen::Vector3d unit = plane.normal.cast<double>() / length;
  const double offset = static_cast<double>(plane.offset) / length;
  const double side = unit.dot(sensor.cast<double>()) + offset;  // the sensor's signed distance
  if (!(std::abs(side) > plane.distance)) {
    return refuse("the sensor lies within the distance of the plane (" + FormatNumber("%g", side) +
                  "), so it has no side to keep");
  }
  const double sign = side > 0.0 ? 1.0 : -1.0;
  std::vector<std::size_t> keep;
  keep.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (sign * (unit.dot(cloud.points[i].cast<double>()) + offset) > plane.distance) keep.push_back(i);
  }
  if (keep.empty()) {
    return refuse("none of the " + std::to_string(cloud.size()) +
                  " points lies more than the distance from the plane on the sensor's side");
  }
  return SelectPoints<std::size_t>(cloud, keep);
}

Cloud RandomSubset(const Cloud& cloud, std::size_t max_points, std::uint64_t seed) {
  if (cloud.size() <= max_points) return cloud;
  std::mt19937_64 rng(seed);
  return SelectPoints<std::size_t>(cloud, RandomIndices(cloud.size(), max_points, rng));
}

Result<Cloud> ReduceToBudget(const Cloud& cloud, const BudgetParams& params, float min_distance,
                             const StopCheck& stop) {
  if (!std::isfinite(min_distance) || min_distance < 0.0f) {
    return MakeError(ErrorCode::kInvalidArgument, "point budget: min_distance must be finite and >= 0");
  }
  if (cloud.empty()) return cloud;
  auto box = BoundsOf(cloud);
  if (!box) return std::unexpected(box.error());
  const bool thin = min_distance > 0.0f && params.method == BudgetMethod::kFarthestPoint;
  if (!thin && (params.max_points == 0 || cloud.size() <= params.max_points)) return cloud;
  std::mt19937_64 rng(params.seed);
  if (params.method == BudgetMethod::kVoxelGrid) {
    auto voxels = GridForCount(cloud, *box, params.max_points, true, rng, stop);
    if (!voxels) return std::unexpected(voxels.error());
    return VoxelCentroids(cloud, *voxels);
  }
  // Farthest-point sampling over one representative point per voxel of a grid holding about
  // presample_factor x max_points voxels: bounded cost, and unlike a random presample it keeps
  // sparse thin parts.
  // Without a budget (max_points 0) the thinning alone bounds nothing: the pool is the cloud.
  const std::size_t budget = params.max_points == 0 ? cloud.size() : params.max_points;
  std::vector<std::size_t> pool;
  const std::size_t pool_size = std::max<std::size_t>(budget, budget * params.presample_factor);
  if (params.max_points != 0 && cloud.size() > pool_size) {
    auto voxels = GridForCount(cloud, *box, pool_size, false, rng, stop);
    if (!voxels) return std::unexpected(voxels.error());
    pool = std::move(voxels->first);
    std::sort(pool.begin(), pool.end());
  } else {
    pool = AllIndices(cloud.size());
  }
  if (!thin && pool.size() <= budget) return SelectPoints<std::size_t>(cloud, pool);
  auto chosen = FarthestPoints(cloud, pool, std::min(budget, pool.size()), rng, min_distance * min_distance, stop);
  if (!chosen) return std::unexpected(chosen.error());
  return SelectPoints<std::size_t>(cloud, *chosen);
}

}  // namespace gsh
