#pragma once
// Training the codebook of gsh/codebook.h (paper section IV, eq. 1; section V.C.1): k-means++
// seeds, then Lloyd iterations under the partial-histogram distance. Part of the training
// library (gsh_training): the server links none of it.
//
// Centroid update. The paper cites the Jaccard median (Chierichetti et al. 2010): the centre that
// minimises the summed eq.-1 distance to its members. It has no closed form, so
// CentroidUpdate::kJaccardMedian (the default) takes a fixed-point step towards it per
// coordinate: with each member's denominator M_x and distance d_x frozen at the current centre,
// the cluster cost is stationary in c_i at a weighted quantile of the members' x_i (steps
// (2 - d_x)/M_x, target sum_x 1/M_x; derivation in codebook_training.cpp). This sits above the
// weighted median of the numerator alone, which ignores that a larger c_i also enlarges the
// denominator. kMean (the arithmetic mean) is the cheap alternative. Neither is an exact minimiser, so an
// update is kept only if it lowers its cluster's cost: with this guard Lloyd's monotone descent
// holds for this non-Euclidean distance (the tests check it).
//
// Measured on FPFH of 24 PSB meshes (48,000 x 33; mean final cost over seeds 1-3; tolerance 1e-5):
//                                n_C = 7            n_C = 30
//   kJaccardMedian (default)     0.2844             0.2194
//   weighted median (level 1/2)  0.2916             0.2237
//   kMean, guarded               0.3008 (+5.8 %)    0.2292 (+4.5 %)
//   kMean, unguarded             0.3017             0.2318
//     (its cost rose in 68 of 150 iterations for n_C = 7, 84 of 150 for n_C = 30)
//   kJaccardMedian, unguarded    cost rose in 2 of 150 iterations (0 for n_C = 30)
// Three steps per update instead of one gave the same cost at twice the time; hence
// median_iterations = 1. On synthetic FPFH-like data kJaccardMedian also ends 1-4 % below kMean.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "gsh/codebook.h"
#include "gsh/descriptor_matrix.h"
#include "gsh/error.h"
#include "gsh/progress.h"

namespace gsh {

enum class CentroidUpdate {
  kJaccardMedian,  // coordinate-wise fixed-point step towards the Jaccard median (see above)
  kMean,           // arithmetic mean: cheaper, higher final cost
};

struct CodebookParams {
  int num_types = 7;                      // n_C, the number of surface types (paper Fig. 3: 7)
  float offset = kDefaultDistanceOffset;  // eq. 1's offset, stored in the codebook
  CentroidUpdate update = CentroidUpdate::kJaccardMedian;  // see the top of this file
  int median_iterations = 1;         // fixed-point steps per update (kJaccardMedian only), >= 1
  int max_iterations = 100;          // Lloyd iterations; 0 returns the k-means++ seeds
  double tolerance = 1e-5;           // stop when the mean cost falls by less than this fraction
  std::size_t max_samples = 100000;  // rows drawn without replacement for training; 0 = all
  std::uint64_t seed = 1;  // same samples + same params = bitwise same codebook everywhere
  int threads = 1;         // threads for the assignment step; 1 = none started
  // Called after each Lloyd iteration ("codebook", iterations of max_iterations; done jumps to
  // the total when it converges). Empty = not called.
  StageProgressFn progress = {};
};

struct CodebookTrainingReport {
  std::size_t samples_used = 0;  // rows after max_samples subsampling
  int iterations = 0;            // centroid updates performed
  bool converged = false;        // stopped by tolerance (or a fixed point), not max_iterations
  int reseeded_clusters = 0;     // empty clusters re-seeded from the farthest point
  // Mean distance of a sample to its centre: [0] for the seeds, then one entry per iteration.
  // Non-increasing (up to summation rounding).
  std::vector<double> mean_cost;
};

struct TrainedCodebook {
  Codebook codebook;
  CodebookTrainingReport report;
};

// k-means++ seeding (D^2 sampling under eq. 1), then Lloyd iterations under eq. 1. Empty clusters
// are re-seeded from the sample farthest from its centre. Errors: kInvalidArgument for bad params,
// an empty matrix or a non-finite sample; kFailedPrecondition when the (subsampled) samples have
// fewer than num_types distinct rows.
Result<TrainedCodebook> TrainCodebookWithReport(const DescriptorMatrix& samples,
                                                const CodebookParams& params = {});
Result<Codebook> TrainCodebook(const DescriptorMatrix& samples, const CodebookParams& params = {});

// Lloyd iterations from the given centres (num_types x D) instead of k-means++ seeds.
Result<TrainedCodebook> RefineCodebook(const DescriptorMatrix& samples,
                                       const DescriptorMatrix& initial_centres,
                                       const CodebookParams& params = {});

}  // namespace gsh
