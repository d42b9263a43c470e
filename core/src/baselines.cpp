#include "gsh/baselines.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <utility>

#include <pcl/features/vfh.h>
#include <pcl/octree/octree_search.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include "gsh/features.h"
#include "gsh/names.h"
#include "checked_stages.h"
#include "pcl_convert.h"

namespace gsh {
namespace {

using internal::G;
using internal::Prefix;

constexpr NameTable<DescriptorKind, 5> kKindNames{{
    {DescriptorKind::kGsh, "gsh"},
    {DescriptorKind::kBow, "bow"},
    {DescriptorKind::kVfh, "vfh"},
    {DescriptorKind::kEsf, "esf"},
    {DescriptorKind::kGfpfh, "gfpfh"},
}};

// The cloud moved to its centroid and divided by its largest distance from it (in double), so
// that PCL's absolute epsilons and float squared distances see the same numbers at any scale.
struct Normalised {
  Cloud cloud;
  Eigen::Vector3d centroid;
  double radius = 0.0;
};

Normalised NormaliseWith(const Cloud& cloud, const internal::ObjectGeometry& geometry, bool normals) {
  Normalised out;
  out.centroid = geometry.centroid;
  out.radius = geometry.radius;
  out.cloud.points.reserve(cloud.size());
  for (const auto& p : cloud.points) out.cloud.points.push_back(((p.cast<double>() - out.centroid) / out.radius).cast<float>());
  if (normals) out.cloud.normals = cloud.normals;
  return out;
}

Status CheckOutput(std::span<const float> histogram, std::string_view stage) {
  double sum = 0.0;
  for (float v : histogram) {
    if (!std::isfinite(v) || v < 0.0f) {
      return MakeError(ErrorCode::kInternal, Prefix(stage) + "a non-finite or negative bin came out");
    }
    sum += v;
  }
  if (!(sum > 0.0)) return MakeError(ErrorCode::kInternal, Prefix(stage) + "an all-zero histogram came out");
  return {};
}

// ---- VFH -------------------------------------------------------------------------------------

// Block sizes of pcl::VFHSignature308 (vfh.h: nr_bins_f_ = {45, 45, 45, 45}, nr_bins_vp_ = 128).
constexpr std::array<int, 5> kVfhBlocks{45, 45, 45, 45, 128};
static_assert(45 * 4 + 128 == kVfhSize && kVfhSize == pcl::VFHSignature308::descriptorSize());
static_assert(kEsfSize == pcl::ESFSignature640::descriptorSize() && kGfpfhSize == pcl::GFPFHSignature16::descriptorSize());

// Each block to sum 1 / blocks: PCL's normalize_bins gives ~100 per block, but with n - 1 in the
// denominator for the first four and n for the last.
Result<std::vector<float>> EqualBlocks(const float* histogram) {
  std::vector<float> out(histogram, histogram + kVfhSize);
  if (auto ok = CheckOutput(out, "VFH"); !ok) return std::unexpected(ok.error());
  std::size_t begin = 0;
  for (int size : kVfhBlocks) {
    const auto block = std::span(out).subspan(begin, static_cast<std::size_t>(size));
    double sum = 0.0;
    for (float v : block) sum += v;
    if (!(sum > 0.0)) return MakeError(ErrorCode::kInternal, "VFH: PCL returned an empty histogram block");
    const double scale = 1.0 / (static_cast<double>(kVfhBlocks.size()) * sum);
    for (float& v : block) v = static_cast<float>(v * scale);
    begin += block.size();
  }
  return out;
}

// ---- ESF -------------------------------------------------------------------------------------
// Wohlkinger & Vincze 2011: D2 (distance), D3 (square root of the area) and A3
// (angle) of random point triples, each split by how the lines between the points run through
// a voxelisation of the cloud (in, out, mixed), plus the in/out ratio of the mixed lines. Our
// own code with PCL 1.13's constants (features/impl/esf.hpp), so that the output has PCL's
// layout and statistics, but a per-call seeded generator instead of srand(time)/rand().

constexpr int kEsfBins = 64;
constexpr int kEsfGrid = 64;                   // voxels along each axis (PCL: GRIDSIZE)
constexpr double kEsfHalfGrid = kEsfGrid / 2;  // the normalised cloud is scaled to this radius
static_assert(kEsfSize == 10 * kEsfBins);

// PCL's triangle test in the grid frame: squared area above 1e-3 voxel^4 (area ~0.03 voxel^2,
// ~3e-5 radius^2), which keeps the angles well defined.
constexpr double kMinSquaredArea = 1e-3;

// PCL's line classes (lci): at most one voxel missed is in, at most 7 voxels hit is out.
constexpr int kMaxMissedInLine = 1;
constexpr int kMaxHitOutLine = 7;
// ...and its triangle classes over the three lines together: out up to 3 x 7 voxels hit, in
// with fewer than 4 missed.
constexpr int kMaxHitOutTriangle = 21;
constexpr int kMaxMissedInTriangle = 3;

enum Region : std::uint8_t { kIn = 0, kOut = 1, kMixed = 2 };

// The output's 10 blocks of kEsfBins, in PCL's order; each first block is followed by its out
// and mixed variants (block + Region).
constexpr int kA3 = 0, kD3 = 3, kD2 = 6, kRatio = 9;

// PCL's weight per block (esf.hpp, including the extra 0.5 on the D2-in and ratio blocks): the
// descriptor is then normalised to sum 1, so these set the blocks' shares.
constexpr std::array<double, 10> kBlockWeights{0.5, 0.5, 0.5, 0.5, 0.5, 1.0, 0.5, 2.0, 2.0, 1.0};

using Cell = std::array<int, 3>;

// The cloud in grid units (radius kEsfHalfGrid) with each point's voxel, and the voxels within
// one voxel (26-neighbourhood) of a point marked occupied (PCL: voxelize9).
struct EsfGrid {
  std::vector<Eigen::Vector3d> points;
  std::vector<Cell> cells;
  // One bit per voxel, x-major: word x * kEsfGrid + y, bit z (32 KB, so it stays in L1 cache).
  std::vector<std::uint64_t> occupied;
  static_assert(kEsfGrid == 64);

  int Occupied(int voxel) const {
    return static_cast<int>((occupied[static_cast<std::size_t>(voxel >> 6)] >> (voxel & 63)) & 1u);
  }
};

// Clamped, so a coordinate rounded to just past the radius still lands in the grid.
int VoxelIndex(double grid_coordinate) {
  return std::clamp(static_cast<int>(std::floor(grid_coordinate + kEsfHalfGrid)), 0, kEsfGrid - 1);
}

EsfGrid Voxelise(const Cloud& normalised) {
  EsfGrid grid;
  grid.points.reserve(normalised.size());
  grid.cells.reserve(normalised.size());
  grid.occupied.assign(static_cast<std::size_t>(kEsfGrid) * kEsfGrid, 0);
  for (const auto& p : normalised.points) {
    const Eigen::Vector3d q = p.cast<double>() * kEsfHalfGrid;
    const Cell cell{VoxelIndex(q.x()), VoxelIndex(q.y()), VoxelIndex(q.z())};
    grid.points.push_back(q);
    grid.cells.push_back(cell);
    for (int x = std::max(cell[0] - 1, 0); x <= std::min(cell[0] + 1, kEsfGrid - 1); ++x) {
      for (int y = std::max(cell[1] - 1, 0); y <= std::min(cell[1] + 1, kEsfGrid - 1); ++y) {
        for (int z = std::max(cell[2] - 1, 0); z <= std::min(cell[2] + 1, kEsfGrid - 1); ++z) {
          grid.occupied[static_cast<std::size_t>(x * kEsfGrid + y)] |= std::uint64_t{1} << z;
        }
      }
    }
  }
  return grid;
}

struct LineVoxels {
  int visited = 0;
  int occupied = 0;
};

// The digital line from cell a towards cell b: L = max_k |b_k - a_k| steps, the voxel after t
// steps being a + round(t (b - a) / L) (halves rounded towards a), for t = 0 .. L - 1 (b itself
// excluded, and a alone when a == b, as PCL's lci counts). The rounding is kept incrementally
// (Bresenham): offset_k = floor((2 t |d_k| + L - 1) / 2L), with remainder_k its numerator
// modulo 2L; an axis with |d_k| = L steps every time. Every voxel lies in the box spanned by a
// and b, hence inside the grid.
LineVoxels TraceLine(const EsfGrid& grid, const Cell& a, const Cell& b) {
  constexpr std::array<int, 3> kStride{kEsfGrid * kEsfGrid, kEsfGrid, 1};
  std::array<int, 3> length{}, stride{};
  int major = 0;
  for (int k = 0; k < 3; ++k) {
    length[k] = std::abs(b[k] - a[k]);
    stride[k] = b[k] < a[k] ? -kStride[k] : kStride[k];
    if (length[k] > length[major]) major = k;
  }
  const int steps = length[major];
  int voxel = a[0] * kStride[0] + a[1] * kStride[1] + a[2];
  if (steps == 0) return {1, grid.Occupied(voxel)};
  const int u = (major + 1) % 3, v = (major + 2) % 3, period = 2 * steps;
  const int step_major = stride[major], step_u = stride[u], step_v = stride[v];
  const int rise_u = 2 * length[u], rise_v = 2 * length[v];
  int remainder_u = steps - 1, remainder_v = steps - 1, occupied = 0;
  for (int t = 0; t < steps; ++t) {
    occupied += grid.Occupied(voxel);
    // Selects, not branches: the carries are unpredictable.
    remainder_u += rise_u;
    remainder_v += rise_v;
    const bool carry_u = remainder_u >= period, carry_v = remainder_v >= period;
    remainder_u -= carry_u ? period : 0;
    remainder_v -= carry_v ? period : 0;
    voxel += step_major + (carry_u ? step_u : 0) + (carry_v ? step_v : 0);
  }
  return {steps, occupied};
}

Region ClassifyLine(const LineVoxels& line) {
  if (line.occupied >= line.visited - kMaxMissedInLine) return kIn;
  if (line.occupied <= kMaxHitOutLine) return kOut;
  return kMixed;
}

Region ClassifyTriangle(int visited, int occupied) {
  if (occupied <= kMaxHitOutTriangle) return kOut;
  if (visited - occupied <= kMaxMissedInTriangle) return kIn;
  return kMixed;
}

// Fraction (of its full range) to bin, rounded to the nearest as PCL does.
int Bin(double fraction) {
  return std::clamp(static_cast<int>(fraction * (kEsfBins - 1) + 0.5), 0, kEsfBins - 1);
}

// The angle between two lines (not rays), in [0, pi/2], as a fraction of pi/2: PCL bins
// acos(|cos|), so an obtuse angle counts as its supplement.
double FoldedAngle(double cosine) {
  return std::acos(std::min(std::abs(cosine), 1.0)) / (0.5 * std::numbers::pi);
}

// Uniform in [0, n) by reduction modulo n: the bias is below n / 2^64 (< 2^-33 for int-sized
// clouds), and unlike std::uniform_int_distribution the sequence is the same with every
// standard library (mt19937_64's output is fixed by the standard).
std::size_t Below(std::mt19937_64& rng, std::size_t n) { return static_cast<std::size_t>(rng() % n); }

// Three distinct indices, uniform over ordered triples: the second and third are drawn from
// the indices left and shifted past the ones taken.
static_assert(kMinStagePoints >= 3, "DistinctTriple needs n >= 3");
std::array<std::size_t, 3> DistinctTriple(std::mt19937_64& rng, std::size_t n) {
  const std::size_t i = Below(rng, n);
  std::size_t j = Below(rng, n - 1);
  if (j >= i) ++j;
  std::size_t k = Below(rng, n - 2);
  if (k >= std::min(i, j)) ++k;
  if (k >= std::max(i, j)) ++k;
  return {i, j, k};
}

// The shape functions' samples. A3 and the ratio are binned at once; D2 and D3 wait for their
// maximum over all samples, which is their full range (PCL normalises by it, not by 2 radii).
struct EsfSamples {
  std::array<std::array<double, kEsfBins>, 10> blocks{};
  std::vector<double> d2, d3;
  std::vector<Region> d2_region, d3_region;
};

// One triple (p1, p2, p3); nothing is added when it spans no triangle (it is drawn again).
void AddTriple(const EsfGrid& grid, const std::array<std::size_t, 3>& index, EsfSamples& samples) {
  const Eigen::Vector3d& p1 = grid.points[index[0]];
  const Eigen::Vector3d &p2 = grid.points[index[1]], &p3 = grid.points[index[2]];
  const Eigen::Vector3d e12 = p2 - p1, e13 = p3 - p1, e23 = p3 - p2;
  const double squared_area = 0.25 * e12.cross(e13).squaredNorm();
  if (!(squared_area > kMinSquaredArea)) return;
  const double l12 = e12.norm(), l13 = e13.norm(), l23 = e23.norm();  // > 0: the area bounds them

  const Cell &c1 = grid.cells[index[0]], &c2 = grid.cells[index[1]], &c3 = grid.cells[index[2]];
  const std::array<LineVoxels, 3> lines{TraceLine(grid, c1, c2), TraceLine(grid, c1, c3), TraceLine(grid, c2, c3)};
  const std::array<double, 3> lengths{l12, l13, l23};
  int visited = 0, occupied = 0;
  for (int e = 0; e < 3; ++e) {
    const Region region = ClassifyLine(lines[e]);
    samples.d2.push_back(lengths[e]);
    samples.d2_region.push_back(region);
    if (region == kMixed) {
      samples.blocks[kRatio][Bin(static_cast<double>(lines[e].occupied) / lines[e].visited)] += 1.0;
    }
    visited += lines[e].visited;
    occupied += lines[e].occupied;
  }
  const Region region = ClassifyTriangle(visited, occupied);
  samples.d3.push_back(std::sqrt(std::sqrt(squared_area)));
  samples.d3_region.push_back(region);
  // Each vertex's angle weighted by the voxel length of the opposite line (PCL: / GRIDSIZE_H).
  auto& a3 = samples.blocks[kA3 + region];
  a3[Bin(FoldedAngle(e12.dot(e13) / (l12 * l13)))] += lines[2].visited / kEsfHalfGrid;
  a3[Bin(FoldedAngle(e12.dot(e23) / (l12 * l23)))] += lines[1].visited / kEsfHalfGrid;
  a3[Bin(FoldedAngle(e13.dot(e23) / (l13 * l23)))] += lines[0].visited / kEsfHalfGrid;
}

// params.triples triangles from at most triples / min_triangle_fraction draws.
Result<EsfSamples> SampleTriangles(const EsfGrid& grid, const EsfParams& params) {
  const auto wanted = static_cast<std::size_t>(params.triples);
  const auto max_draws = static_cast<std::size_t>(std::ceil(params.triples / params.min_triangle_fraction));
  EsfSamples samples;
  samples.d2.reserve(3 * wanted);
  samples.d2_region.reserve(3 * wanted);
  samples.d3.reserve(wanted);
  samples.d3_region.reserve(wanted);
  std::mt19937_64 rng(params.seed);
  std::size_t draws = 0;
  for (; draws < max_draws && samples.d3.size() < wanted; ++draws) {
    AddTriple(grid, DistinctTriple(rng, grid.points.size()), samples);
  }
  if (samples.d3.size() < wanted) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     "ESF: only " + std::to_string(samples.d3.size()) + " of " + std::to_string(draws) +
                         " random point triples span a triangle (" + G(100.0 * params.min_triangle_fraction) +
                         "% needed): the points are nearly collinear or mostly duplicates");
  }
  return samples;
}

void BinByMaximum(const std::vector<double>& values, const std::vector<Region>& regions, int block,
                  EsfSamples& samples) {
  const double max_value = *std::max_element(values.begin(), values.end());  // > 0: every triangle has area
  for (std::size_t s = 0; s < values.size(); ++s) samples.blocks[block + regions[s]][Bin(values[s] / max_value)] += 1.0;
}

std::vector<float> AssembleEsf(EsfSamples& samples) {
  BinByMaximum(samples.d2, samples.d2_region, kD2, samples);
  BinByMaximum(samples.d3, samples.d3_region, kD3, samples);
  double total = 0.0;
  for (std::size_t b = 0; b < samples.blocks.size(); ++b) {
    for (double v : samples.blocks[b]) total += kBlockWeights[b] * v;
  }
  std::vector<float> histogram;
  histogram.reserve(kEsfSize);
  for (std::size_t b = 0; b < samples.blocks.size(); ++b) {
    for (double v : samples.blocks[b]) histogram.push_back(static_cast<float>(kBlockWeights[b] * v / total));
  }
  return histogram;
}

// ---- GFPFH -----------------------------------------------------------------------------------

using LabelledCloud = pcl::PointCloud<pcl::PointXYZL>;
using LabelOctree = pcl::octree::OctreePointCloudSearch<pcl::PointXYZL>;

// The class transitions of every ray, sparse: PCL's dense (n+1)(n+2)/2 vector per ray with its
// zeros left out, as (flat index, count) with indices ascending, rays one after another.
struct Rays {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> entries;
  std::vector<std::size_t> ends;  // ray r is entries[ends[r-1] .. ends[r])
};

// PCL's flattening of the upper triangle transitions[m][n], m <= n <= classes (row by row).
std::uint32_t FlatTransition(std::uint32_t m, std::uint32_t n, std::uint32_t classes) {
  return m * (classes + 1) - m * (m - 1) / 2 + (n - m);
}

// Buffers reused from ray to ray (allocation dominated the run time otherwise).
struct RayScratch {
  LabelOctree::AlignedPointTVector cells;
  pcl::Indices indices;
  std::vector<std::uint32_t> counts, flat;
};

// GFPFHEstimation::getDominantLabel: the most frequent label, ties to the lowest; 0 when empty.
std::uint32_t DominantLabel(const LabelledCloud& cloud, RayScratch& scratch) {
  if (scratch.indices.empty()) return 0;
  std::fill(scratch.counts.begin(), scratch.counts.end(), 0u);
  for (int index : scratch.indices) ++scratch.counts[cloud[static_cast<std::size_t>(index)].label];
  return static_cast<std::uint32_t>(std::max_element(scratch.counts.begin(), scratch.counts.end()) -
                                    scratch.counts.begin());
}

// One ray of GFPFHEstimation::computeFeature and its row of computeTransitionHistograms.
void AddRay(LabelOctree& octree, const LabelledCloud& cloud, const Eigen::Vector3f& origin, const Eigen::Vector3f& end,
            std::uint32_t classes, RayScratch& scratch, Rays& rays) {
  scratch.cells.clear();
  scratch.flat.clear();
  octree.getApproxIntersectedVoxelCentersBySegment(origin, end, scratch.cells, 0.5f);
  std::uint32_t previous = 0;
  for (std::size_t k = 0; k < scratch.cells.size(); ++k) {
    scratch.indices.clear();
    octree.voxelSearch(scratch.cells[k], scratch.indices);
    const std::uint32_t label = DominantLabel(cloud, scratch);
    if (k > 0) scratch.flat.push_back(FlatTransition(std::min(previous, label), std::max(previous, label), classes));
    previous = label;
  }
  std::sort(scratch.flat.begin(), scratch.flat.end());
  const std::size_t begin = rays.entries.size();
  for (std::uint32_t index : scratch.flat) {
    if (rays.entries.size() == begin || rays.entries.back().first != index) rays.entries.emplace_back(index, 0u);
    ++rays.entries.back().second;
  }
  rays.ends.push_back(rays.entries.size());
}

// Classes shifted by one: label 0 is PCL's empty leaf (GFPFHEstimation::emptyLabel).
std::shared_ptr<LabelledCloud> ToLabelled(const Cloud& normalised, std::span<const int> labels) {
  auto out = std::make_shared<LabelledCloud>();
  out->reserve(normalised.size());
  for (std::size_t i = 0; i < normalised.size(); ++i) {
    pcl::PointXYZL q;
    q.getVector3fMap() = normalised.points[i];
    q.label = static_cast<std::uint32_t>(labels[i]) + 1;
    out->push_back(q);
  }
  return out;
}

// The leaf is a fraction of the normalised diameter (2). The box is set from the points rather
// than grown from the first point inserted, so the grid does not depend on point order.
std::unique_ptr<LabelOctree> MakeOctree(const std::shared_ptr<LabelledCloud>& cloud, const GfpfhParams& params) {
  Eigen::Vector3f lo = (*cloud)[0].getVector3fMap(), hi = lo;
  for (const auto& p : *cloud) {
    lo = lo.cwiseMin(p.getVector3fMap());
    hi = hi.cwiseMax(p.getVector3fMap());
  }
  const double leaf = 2.0 / static_cast<double>(params.cells_across);
  auto octree = std::make_unique<LabelOctree>(leaf);
  octree->setInputCloud(cloud);
  const Eigen::Vector3d box_lo = lo.cast<double>();
  const Eigen::Vector3d box_hi = hi.cast<double>() + Eigen::Vector3d::Constant(1e-3 * leaf);  // max is exclusive
  octree->defineBoundingBox(box_lo.x(), box_lo.y(), box_lo.z(), box_hi.x(), box_hi.y(), box_hi.z());
  octree->addPointsFromInputCloud();
  return octree;
}

// A ray between every pair of occupied leaves, in PCL's order.
Rays TraceAllRays(LabelOctree& octree, const LabelledCloud& cloud, const LabelOctree::AlignedPointTVector& occupied,
                  std::uint32_t classes) {
  RayScratch scratch;
  scratch.counts.resize(classes + 1);
  Rays rays;
  rays.ends.reserve(occupied.size() * (occupied.size() - 1) / 2);
  for (std::size_t i = 0; i < occupied.size(); ++i) {
    for (std::size_t j = i + 1; j < occupied.size(); ++j) {
      AddRay(octree, cloud, occupied[i].getVector3fMap(), occupied[j].getVector3fMap(), classes, scratch, rays);
    }
  }
  return rays;
}

// computeMeanHistogram + computeHIKDistance: the same float operations in the same order (the
// dense version only adds exact zeros in between), so the values equal PCL's bit for bit.
std::vector<float> SimilaritiesToMean(const Rays& rays, std::size_t dense_size) {
  std::vector<float> mean(dense_size, 0.0f);
  for (const auto& [index, count] : rays.entries) mean[index] += static_cast<float>(count);
  for (float& m : mean) m /= static_cast<float>(rays.ends.size());
  std::vector<float> similarities;
  similarities.reserve(rays.ends.size());
  std::size_t begin = 0;
  for (std::size_t end : rays.ends) {
    float sum = 0.0f;
    for (std::size_t e = begin; e < end; ++e) {
      sum += std::min(static_cast<float>(rays.entries[e].second), mean[rays.entries[e].first]);
    }
    similarities.push_back(sum / static_cast<float>(dense_size));
    begin = end;
  }
  return similarities;
}

// computeDistanceHistogram, normalised; with equal similarities (PCL: 0 / 0, then an
// out-of-range index) every ray goes to the first bin, the limit of PCL's (d - min) / range.
std::vector<float> SimilarityHistogram(const std::vector<float>& similarities) {
  const auto [min_it, max_it] = std::minmax_element(similarities.begin(), similarities.end());
  const float min_value = *min_it, range = *max_it - *min_it;
  std::vector<float> histogram(kGfpfhSize, 0.0f);
  for (float s : similarities) {
    int bin = 0;
    if (range > 0.0f) {
      bin = std::min(kGfpfhSize - 1, static_cast<int>(std::floor(static_cast<float>(kGfpfhSize) * (s - min_value) / range)));
    }
    histogram[static_cast<std::size_t>(bin)] += 1.0f;
  }
  for (float& h : histogram) h /= static_cast<float>(similarities.size());
  return histogram;
}

Status CheckLabels(std::size_t points, std::span<const int> labels, int num_classes) {
  if (num_classes < 1 || num_classes > kMaxGfpfhClasses) {
    return MakeError(ErrorCode::kInvalidArgument, "GFPFH: num_classes " + std::to_string(num_classes) +
                                                      " is outside [1, " + std::to_string(kMaxGfpfhClasses) + "]");
  }
  if (labels.size() != points) {
    return MakeError(ErrorCode::kInvalidArgument, "GFPFH: " + std::to_string(labels.size()) + " labels for " +
                                                      std::to_string(points) + " points");
  }
  for (std::size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] < 0 || labels[i] >= num_classes) {
      return MakeError(ErrorCode::kInvalidArgument, "GFPFH: label " + std::to_string(labels[i]) + " of point " +
                                                        std::to_string(i) + " is outside [0, " +
                                                        std::to_string(num_classes) + ")");
    }
  }
  return {};
}

}  // namespace

std::string_view DescriptorKindName(DescriptorKind kind) { return NameIn(kKindNames, kind); }

std::string DescriptorKindNames(std::span<const DescriptorKind> kinds, char separator) {
  std::string out;
  for (DescriptorKind kind : kinds) {
    if (!out.empty()) out += separator;
    out += DescriptorKindName(kind);
  }
  return out;
}

Result<DescriptorKind> ParseDescriptorKind(std::string_view name) { return ParseIn(kKindNames, name, "descriptor"); }

Status ValidateParams(const VfhParams& params) {
  if (!params.viewpoint.allFinite()) return MakeError(ErrorCode::kInvalidArgument, "VFH: the viewpoint is not finite");
  return {};
}

Status ValidateParams(const EsfParams& params) {
  if (params.triples < 100 || params.triples > 1000000) {
    return MakeError(ErrorCode::kInvalidArgument, "ESF: triples must be in [100, 1e6]");
  }
  // At least 0.01: the draws stay within 100 x triples.
  if (!(params.min_triangle_fraction >= 0.01 && params.min_triangle_fraction <= 1.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "ESF: min_triangle_fraction must be in [0.01, 1]");
  }
  return {};
}

Status ValidateParams(const GfpfhParams& params) {
  // Below 4 the leaf (half the radius or more) could hold the whole cloud.
  if (!(params.cells_across >= 4.0f && params.cells_across <= 256.0f)) {
    return MakeError(ErrorCode::kInvalidArgument, "GFPFH: cells_across must be in [4, 256]");
  }
  if (params.max_occupied_cells < 2) return MakeError(ErrorCode::kInvalidArgument, "GFPFH: max_occupied_cells must be >= 2");
  return {};
}

Result<std::vector<float>> ComputeVfh(const Cloud& with_normals, const VfhParams& params) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  const auto geometry = internal::CheckObjectCloud(with_normals, true, "VFH", kMinRadiusToCoordinate);
  if (!geometry) return std::unexpected(geometry.error());
  return internal::VfhOf(with_normals, *geometry, params);
}

Result<std::vector<float>> internal::VfhOf(const Cloud& with_normals, const ObjectGeometry& geometry,
                                           const VfhParams& params) {
  const Normalised normalised = NormaliseWith(with_normals, geometry, true);
  const Normalised* frame = &normalised;
  // VFH uses only the unit direction from the centroid to the viewpoint (vfh.hpp: d_vp_p).
  const Eigen::Vector3d towards_viewpoint = params.viewpoint.cast<double>() - frame->centroid;
  if (!(towards_viewpoint.norm() > 1e-3 * frame->radius)) {
    return MakeError(ErrorCode::kFailedPrecondition, "VFH: the viewpoint is at the cloud's centroid");
  }
  const Eigen::Vector3f viewpoint = towards_viewpoint.normalized().cast<float>();

  const auto cloud = internal::ToPcl(frame->cloud);
  pcl::VFHEstimation<pcl::PointNormal, pcl::PointNormal, pcl::VFHSignature308> vfh;
  vfh.setInputCloud(cloud);
  vfh.setInputNormals(cloud);
  vfh.setViewPoint(viewpoint.x(), viewpoint.y(), viewpoint.z());
  vfh.setNormalizeBins(true);
  vfh.setFillSizeComponent(true);
  vfh.setNormalizeDistance(true);
  pcl::PointCloud<pcl::VFHSignature308> out;
  vfh.compute(out);
  if (out.size() != 1) return MakeError(ErrorCode::kInternal, "VFH: PCL returned no signature");
  return EqualBlocks(out[0].histogram);
}

Result<std::vector<float>> ComputeEsf(const Cloud& cloud, const EsfParams& params) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  const auto geometry = internal::CheckObjectCloud(cloud, false, "ESF", kMinRadiusToCoordinate);
  if (!geometry) return std::unexpected(geometry.error());
  return internal::EsfOf(cloud, *geometry, params);
}

Result<std::vector<float>> internal::EsfOf(const Cloud& cloud, const ObjectGeometry& geometry,
                                           const EsfParams& params) {
  const Normalised normalised = NormaliseWith(cloud, geometry, false);
  const Normalised* frame = &normalised;
  const EsfGrid grid = Voxelise(frame->cloud);
  auto samples = SampleTriangles(grid, params);
  if (!samples) return std::unexpected(samples.error());
  std::vector<float> histogram = AssembleEsf(*samples);
  if (auto ok = CheckOutput(histogram, "ESF"); !ok) return std::unexpected(ok.error());
  return histogram;
}

Result<std::vector<float>> ComputeGfpfh(const Cloud& cloud, std::span<const int> labels, int num_classes,
                                        const GfpfhParams& params) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckLabels(cloud.size(), labels, num_classes); !ok) return std::unexpected(ok.error());
  const auto geometry = internal::CheckObjectCloud(cloud, false, "GFPFH", kMinRadiusToCoordinate);
  if (!geometry) return std::unexpected(geometry.error());
  return internal::GfpfhOf(cloud, *geometry, labels, num_classes, params);
}

Result<std::vector<float>> internal::GfpfhOf(const Cloud& cloud, const ObjectGeometry& geometry,
                                             std::span<const int> labels, int num_classes, const GfpfhParams& params) {
  const Normalised frame = NormaliseWith(cloud, geometry, false);
  const auto labelled = ToLabelled(frame.cloud, labels);
  const auto octree = MakeOctree(labelled, params);
  LabelOctree::AlignedPointTVector occupied;
  octree->getOccupiedVoxelCenters(occupied);
  if (occupied.size() < 2) return MakeError(ErrorCode::kFailedPrecondition, "GFPFH: fewer than 2 occupied octree cells");
  if (occupied.size() > params.max_occupied_cells) {
    return MakeError(ErrorCode::kResourceExhausted, "GFPFH: " + std::to_string(occupied.size()) +
                                                        " occupied octree cells exceed max_occupied_cells " +
                                                        std::to_string(params.max_occupied_cells));
  }
  const auto classes = static_cast<std::uint32_t>(num_classes);
  const Rays rays = TraceAllRays(*octree, *labelled, occupied, classes);
  std::vector<float> histogram = SimilarityHistogram(SimilaritiesToMean(rays, (classes + 2) * (classes + 1) / 2));
  if (auto ok = CheckOutput(histogram, "GFPFH"); !ok) return std::unexpected(ok.error());
  return histogram;
}

}  // namespace gsh
