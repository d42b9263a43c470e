#pragma once
// All-pairs geodesic distances between labelled surface points, accumulated per pair of point
// types (paper Sec. IV, third stage: "the distribution of distances along the surface between
// each combination of two point classes"). The paper runs Floyd-Warshall; it also notes that a
// lower-complexity method may replace it, and here multi-source bit-parallel BFS does (Then et
// al., "The More the Merrier", VLDB 2015). The results are exact: the same counts as
// Floyd-Warshall, which is kept below as the test oracle.

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "gsh/codebook.h"
#include "gsh/error.h"
#include "gsh/surface_graph.h"

namespace gsh {

// Unordered type pairs (a <= b) in the order of the paper's Fig. 3: 1-1, 1-2, ..., 1-n, 2-2,
// 2-3, ..., n-n. Types are 0-based here; preconditions (0 <= a, b < num_types) are the caller's.
constexpr int NumTypePairs(int num_types) { return num_types * (num_types + 1) / 2; }

constexpr int TypePairIndex(int a, int b, int num_types) {
  if (a > b) std::swap(a, b);
  return a * num_types - a * (a - 1) / 2 + (b - a);
}

// Inverse of TypePairIndex: {a, b} with a <= b.
constexpr std::pair<int, int> TypePairFromIndex(int index, int num_types) {
  int a = 0;
  while (index >= num_types - a) {
    index -= num_types - a;
    ++a;
  }
  return {a, a + index};
}

// The binning rule shared by every stage that turns distances into B bins over
// [0, max_distance]: bin k holds [k, k + 1) * max_distance / B, and the last bin also holds
// max_distance itself. Works for hop counts too (DistanceBin(hops, max_hops, B)).
inline int DistanceBin(double distance, double max_distance, int num_bins) {
  if (!(max_distance > 0.0)) return 0;
  const double scaled = distance * num_bins / max_distance;
  if (!(scaled > 0.0)) return 0;
  return scaled >= num_bins ? num_bins - 1 : static_cast<int>(scaled);
}

// Which build of the search runs. Every kernel gives the same counts; the choice exists so
// that tests and benchmarks can exercise each one.
enum class GeodesicKernel {
  kAuto,      // the fastest the CPU supports
  kBaseline,  // the compiler's baseline ISA (x86-64: SSE2, software popcount)
  kPopcnt,    // x86-64 with POPCNT
  kAvx2,      // x86-64 with AVX2 and POPCNT
};

struct GeodesicParams {
  // Larger graphs fail with kResourceExhausted. Time grows as V^2 (on the benchmark mesh about
  // 5 ms for 2000 vertices, 110 ms for 10000), memory as about 220 bytes per vertex.
  int max_vertices = 50000;
  // Renumbers vertices breadth-first from a peripheral vertex before the search, so that
  // neighbours' bitsets share cache lines and batches sweep the surface. Tuning only: the
  // counts are the same either way.
  bool reorder_for_locality = true;
  // A kernel the CPU cannot run fails with kUnimplemented.
  GeodesicKernel kernel = GeodesicKernel::kAuto;
};

// Exact hop-count distance table: counts[TypePairIndex(a, b) * (max_hops + 1) + h] is the
// number of unordered pairs of distinct vertices {u, v}, one of type a and one of type b, whose
// shortest path has h edges. Column 0 is always zero (a vertex is not paired with itself).
struct PairDistanceCounts {
  int num_types = 0;
  int max_hops = 0;                    // the graph's diameter in hops (0 for a single vertex)
  std::vector<std::uint64_t> counts;  // NumTypePairs(num_types) rows x (max_hops + 1), row-major
  int num_vertices = 0;               // the graph's vertex count
  std::uint64_t pair_weight = 1;      // what one pair adds in all: 1, or kTypeWeightUnit^2 (soft)

  int num_columns() const { return max_hops + 1; }
  std::span<const std::uint64_t> Row(int type_pair) const {
    return std::span<const std::uint64_t>(counts).subspan(
        static_cast<std::size_t>(type_pair) * static_cast<std::size_t>(num_columns()),
        static_cast<std::size_t>(num_columns()));
  }
};

// Hop-count geodesic distances between every unordered pair of distinct vertices, counted per
// type pair; a later stage rebins them to B bins with DistanceBin(h, max_hops, B). labels holds
// one type in [0, num_types) per vertex; types without members simply give zero rows. Memory
// O(V + E + table); no V x V matrix. A single vertex gives an all-zero table with max_hops 0.
// Errors: kInvalidArgument for an empty or malformed graph (ValidateGraph), num_types outside
// [1, 4096], a labels size other than num_vertices() or a label out of range, or max_vertices
// < 1; kFailedPrecondition if the graph is disconnected (the surface stage joins components
// first); kResourceExhausted above params.max_vertices or for a table beyond 2^27 counts;
// kUnimplemented for a kernel this CPU cannot run.
Result<PairDistanceCounts> CountPairHopDistances(const SurfaceGraph& graph, std::span<const int> labels,
                                                 int num_types, const GeodesicParams& params = {});

struct WeightedGeodesicParams {
  // B: bins over [0, max_distance] (DistanceBin). Summing groups of 2^k adjacent bins gives the
  // num_bins / 2^k histogram bit for bit (the bin rule scales by powers of two exactly); for
  // other divisors only a distance within double rounding of a boundary could differ.
  int num_bins = 64;
  // Larger graphs fail with kResourceExhausted: one Dijkstra per vertex, about 0.4 s for 2000
  // vertices on the benchmark mesh and growing as V^2 log V.
  int max_vertices = 10000;
  // > 0: bins over [0, fixed_range] in the graph's length unit, longer paths in the last bin
  // (GshDistanceRange::kExtent; the pipeline sets it), and max_distance reports this range.
  double fixed_range = 0.0;
};

// Edge-length-weighted histogram: counts[TypePairIndex(a, b) * num_bins + k] is the number of
// unordered pairs of distinct vertices of types a and b whose shortest-path length falls in
// bin k = DistanceBin(d, max_distance, num_bins).
struct PairDistanceHistogram {
  int num_types = 0;
  int num_bins = 0;
  double max_distance = 0.0;           // the graph's weighted diameter
  std::vector<std::uint64_t> counts;  // NumTypePairs(num_types) rows x num_bins, row-major
};

// Weighted variant of CountPairHopDistances over graph.lengths, one Dijkstra per vertex with
// double-precision path sums. To be exact with respect to the final bin boundaries, the exact
// diameter is found first (eccentricity bounding, Takes & Kosters 2011: usually a handful of
// Dijkstra runs, at worst one per vertex), and each pair is then binned once, from its
// lower-numbered end, against the true boundaries; no approximate fine histogram is rebinned.
// Errors as CountPairHopDistances (without the kernel), plus kInvalidArgument when a graph of
// two or more vertices has no lengths, or num_bins < 1.
Result<PairDistanceHistogram> HistogramPairDistances(const SurfaceGraph& graph, std::span<const int> labels,
                                                     int num_types, const WeightedGeodesicParams& params = {});

// Soft type weights (codebook.h): a pair {u, v} adds w_u[a] * w_v[b] to type pair (a, b), over
// every combination of the two points' types, so every count is in units of
// kTypeWeightUnit^2 and the table sums to kTypeWeightUnit^2 x n(n-1)/2 (the GSH normalisations
// divide it out). One BFS (or Dijkstra) per vertex instead of the bitset search: about 10x the
// hard path's time. Hard weights (HardTypeWeights) give kTypeWeightUnit^2 x the hard counts.
// Errors as the label versions, plus kInvalidArgument for malformed weights.
Result<PairDistanceCounts> CountPairHopDistances(const SurfaceGraph& graph, const TypeWeights& weights,
                                                 const GeodesicParams& params = {});
Result<PairDistanceHistogram> HistogramPairDistances(const SurfaceGraph& graph, const TypeWeights& weights,
                                                     const WeightedGeodesicParams& params = {});

struct EuclideanPairParams {
  int num_bins = 64;  // B: bins over [0, range] (DistanceBin)
  // > 0: bins over [0, fixed_range] in the points' unit, longer pairs in the last bin (the
  // pipeline's GshDistanceRange::kExtent); 0: over the largest pair distance (kDiameter).
  double fixed_range = 0.0;
  // Larger clouds fail with kResourceExhausted: n(n-1)/2 distances, each adding its partner's
  // few type weights (about 0.3 s for 10000 points with 3 types per point).
  int max_points = 50000;
};

// Straight-line variant (a GSH whose pair distances are Euclidean, not along the surface; no
// triangulation): counts[TypePairIndex(a, b) * num_bins + k] sums w_u[a] * w_v[b] over the
// unordered pairs of distinct points {u, v} whose distance falls in bin k, so counts are in units
// of kTypeWeightUnit^2 like the soft versions above; max_distance is the range binned over.
// Errors: kInvalidArgument for no points, a non-finite coordinate, malformed weights (or not one
// row per point), num_bins < 1 or a negative or non-finite fixed_range; kResourceExhausted above
// max_points or for a table beyond 2^27 counts.
Result<PairDistanceHistogram> HistogramEuclideanDistances(std::span<const Eigen::Vector3f> points,
                                                          const TypeWeights& weights,
                                                          const EuclideanPairParams& params = {});

// Reference implementations (the paper's Floyd-Warshall), kept as test oracles and benchmark
// baselines only: O(V^2) memory, O(V^3) time; refuse more than 8192 vertices
// (kResourceExhausted). Same results and errors as the functions above.
Result<PairDistanceCounts> FloydWarshallCounts(const SurfaceGraph& graph, std::span<const int> labels,
                                               int num_types);
Result<PairDistanceHistogram> FloydWarshallHistogram(const SurfaceGraph& graph, std::span<const int> labels,
                                                     int num_types, int num_bins);

}  // namespace gsh
