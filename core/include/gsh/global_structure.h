#pragma once
// The Global Structure Histogram itself (paper Sec. IV, last stage and Fig. 3).

#include <cstdint>
#include <vector>

#include "gsh/error.h"
#include "gsh/geodesic.h"

namespace gsh {

// How the pair counts become the matrix's values.
enum class GshNormalization {
  // Each row divided by its pair count (the paper's normalisation (1)): every present type pair
  // weighs the same, one seen at 3 points as much as one covering the object.
  kPerRow = 0,
  // The whole matrix divided by the number of point pairs: rows weighted by how often their
  // type pair occurs, so a type a view hides or a rim adds moves the matrix only by its share.
  kJoint = 1,
  // (Tried and dropped: dividing by the point count with the pairs beyond the range left out,
  // so that short-range values would not grow when the rest of the object is hidden: protocol
  // (c) fell to 0.264-0.272 from joint's 0.377, README "Results".)
};

// What the distances are divided by before binning.
enum class GshDistanceRange {
  // The object's own largest geodesic distance: a view's cap and the complete object's far side
  // are both stretched to [0, 1], so the same distance falls into different bins.
  kDiameter = 0,
  // A fixed length, range_extents object extents, longer distances in the last bin: the same
  // surface path gives the same bin in a complete object and in a view that keeps it. Needs
  // the object-extent scale (the pipeline passes the length in hops or units).
  kExtent = 1,
};

// What the pair distances are measured along.
enum class GshDistance {
  // Shortest paths along the triangulated surface (the paper): hop counts, or edge lengths with
  // PipelineParams::weighted_geodesics.
  kSurface = 0,
  // Straight lines between the points (HistogramEuclideanDistances), no triangulation. For a pair
  // a view keeps it is the same length as in the complete object, whatever the view's cut or the
  // triangulation's holes do to the surface path: GSH alone +3.5 to +5.7 points in protocol (c),
  // GSH + ESF level (README "Ablation", checks).
  kEuclidean = 1,
};

struct GshParams {
  int num_bins = 10;  // B: distance bins per type-pair row
  // New models: joint and extent (measured on psb-dev's protocols, README "Results"); a bundle
  // without these fields reads as kPerRow and kDiameter, as it was made.
  GshNormalization normalization = GshNormalization::kJoint;
  GshDistanceRange range = GshDistanceRange::kExtent;
  float range_extents = 1.5f;  // kExtent: bins over [0, range_extents x the object's extent]
  GshDistance distance = GshDistance::kSurface;  // a bundle without the field: the surface, as made
};

// Rows are the unordered type pairs in Fig. 3's order (1-1, 1-2, ..., n-n), columns the B
// distance bins. Distances are divided by the object's largest geodesic distance, so bin k holds
// [k, k+1) * max / B (DistanceBin). Each row is divided by its pair count and sums to 1; a row
// whose type pair has no point pairs (a type absent from this object) is all zero.
struct GshMatrix {
  int rows = 0;
  int cols = 0;
  std::vector<float> values;               // rows x cols, row-major
  std::vector<std::uint64_t> pair_counts;  // point pairs behind each row
};

// From exact hop counts (CountPairHopDistances). The paper normalises by "the maximum distance
// between points in the graph"; we use the object's measured hop diameter rather than the point
// count (its upper bound), so that the histogram does not depend on the sampling density.
// fixed_range > 0 (kExtent, set by the pipeline): hops are binned over [0, fixed_range] instead,
// longer ones in the last bin. (Leaving longer pairs out instead measured the same on psb-dev.)
Result<GshMatrix> ComputeGsh(const PairDistanceCounts& counts, const GshParams& params = {}, double fixed_range = 0.0);

// From an edge-length-weighted histogram (HistogramPairDistances) whose num_bins is a multiple of
// params.num_bins: adjacent bins are summed, which keeps the bin boundaries exact. (The fixed
// range is applied when the histogram is made: WeightedGeodesicParams.)
Result<GshMatrix> ComputeGsh(const PairDistanceHistogram& histogram, const GshParams& params = {});

// Checks the parameters (bins in [1, 1000], known enums, a finite positive range).
Status ValidateParams(const GshParams& params);

}  // namespace gsh
