#pragma once
// The Global Structure Histogram itself (paper Sec. IV, last stage and Fig. 3).

#include <cstdint>
#include <vector>

#include "gsh/error.h"
#include "gsh/geodesic.h"

namespace gsh {

struct GshParams {
  int num_bins = 10;  // B: distance bins per type-pair row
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
Result<GshMatrix> ComputeGsh(const PairDistanceCounts& counts, const GshParams& params = {});

// From an edge-length-weighted histogram (HistogramPairDistances) whose num_bins is a multiple of
// params.num_bins: adjacent bins are summed, which keeps the bin boundaries exact.
Result<GshMatrix> ComputeGsh(const PairDistanceHistogram& histogram, const GshParams& params = {});

}  // namespace gsh
