#pragma once
// The codebook stage (paper section IV, eq. 1; section V.C.1): local descriptors are vector-
// quantised into n_C surface types by k-means under the partial-histogram (Jaccard-like)
// distance. AssignTypes labels the points of one object; ComputeBow is the Bag-of-Words baseline.
//
// Centroid update. The paper cites the Jaccard median (Chierichetti et al. 2010): the centre that
// minimises the summed eq.-1 distance to its members. It has no closed form, so
// CentroidUpdate::kJaccardMedian (the default) takes a fixed-point step towards it per
// coordinate: with each member's denominator M_x and distance d_x frozen at the current centre,
// the cluster cost is stationary in c_i at a weighted quantile of the members' x_i (steps
// (2 - d_x)/M_x, target sum_x 1/M_x; derivation in codebook.cpp). This sits above the weighted
// median of the numerator alone, which ignores that a larger c_i also enlarges the denominator.
// kMean (the arithmetic mean) is the cheap alternative. Neither is an exact minimiser, so an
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
#include <span>
#include <vector>

#include "gsh/descriptor_matrix.h"
#include "gsh/error.h"
#include "gsh/progress.h"

namespace gsh {

// Eq. 1's offset. It keeps the distance defined (0 / offset = 0 instead of 0 / 0) between two
// all-zero rows (an empty histogram); it must stay far below a typical row's sum_i |x_i| (FPFH
// rows sum to 300, RSD radii are ~0.01-0.3 m) so that it leaves all other distances unchanged.
inline constexpr float kDefaultDistanceOffset = 1e-6f;

// Eq. 1: d(a, b) = (sum_i max - sum_i min) / (sum_i max + offset). With absolute values so that
// signed descriptors are well defined, it is computed as
//   sum_i |a_i - b_i| / (sum_i max(|a_i|, |b_i|) + offset),
// which equals eq. 1 exactly for non-negative inputs (max - min = |a_i - b_i|). Symmetric, 0 for
// a == b, in [0, 1] for non-negative inputs and [0, 2] otherwise (a and -a are far apart, not
// equal). Fails on a size mismatch, a non-finite entry or an offset that is not finite and > 0.
Result<float> PartialHistogramDistance(std::span<const float> a, std::span<const float> b,
                                       float offset = kDefaultDistanceOffset);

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
  StageProgressFn progress;
};

// n_C centres in descriptor space. Immutable once trained; shared read-only by every worker.
struct Codebook {
  DescriptorMatrix centres;  // n_C x D, row j is surface type j
  float offset = kDefaultDistanceOffset;

  int NumTypes() const { return static_cast<int>(centres.rows()); }
  int Dimension() const { return static_cast<int>(centres.cols()); }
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

// For a loaded codebook: n_C >= 1, D >= 1, finite centres, finite offset > 0.
Status ValidateCodebook(const Codebook& codebook);

// The surface type of each row: its nearest centre under eq. 1, ties to the lowest index.
// Fails on an invalid codebook, a column-count mismatch or a non-finite row.
Result<std::vector<int>> AssignTypes(const Codebook& codebook, const DescriptorMatrix& descriptors);

// Bag-of-Words (section IV): the distribution of labels over num_types types, summing to 1.
// Fails on num_types < 1, no labels or a label outside [0, num_types).
Result<std::vector<float>> ComputeBow(std::span<const int> labels, int num_types);

// ---- Soft assignment of surface types ----------------------------------------------------------
//
// Hard assignment gives a point on the border between two types to one of them, and a small shift
// of its descriptor (a partial neighbourhood at a view's rim, another sampling) to the other.
// Soft assignment (after van Gemert et al. 2010's kernel codebook, restricted to the nearest few
// centres) spreads each point over its `neighbours` nearest types: the j-th nearest at eq.-1
// distance d_j weighs exp(-sharpness (d_j - d_1) / d_1), normalised per point. A pair of points
// then adds w_a * w_b to type pair (a, b) (geodesic.h), and BOW sums the weights.

inline constexpr int kMaxSoftNeighbours = 8;
// Weights are whole units, kTypeWeightUnit per point, so that pair counts stay exact integers.
inline constexpr int kTypeWeightUnit = 256;

// The defaults are new models' (README "Results": +2.8 / +3.7 / -0.6 points for GSH in
// protocols (a) / (b) / (c), sharpness 2 of 2, 5 and 15 tried); a bundle without these fields is
// hard, as it was made.
struct SoftAssignParams {
  int neighbours = 3;      // types per point, [1, kMaxSoftNeighbours]; 1 = hard (the paper)
  float sharpness = 2.0f;  // (0, 1000]: larger is closer to hard assignment
};

// Per point, per_point (type, weight) entries, nearest type first; each point's weights sum to
// kTypeWeightUnit. types[p * per_point] is AssignTypes' label for point p.
struct TypeWeights {
  int num_types = 0;
  int per_point = 1;
  std::vector<int> types;              // points x per_point
  std::vector<std::uint16_t> weights;  // points x per_point
};

Status ValidateParams(const SoftAssignParams& params);

// Checks sizes for `points` points, types in range and every point's sum.
Status ValidateTypeWeights(const TypeWeights& weights, std::size_t points);

// Hard labels as weights (one type per point, full weight).
TypeWeights HardTypeWeights(std::span<const int> labels, int num_types);

// Each point's nearest type (its first, largest-weighted one): the labels of hard assignment.
std::vector<int> NearestTypes(const TypeWeights& weights);

// per_point = min(neighbours, n_C). neighbours = 1 gives exactly AssignTypes' labels. Fails as
// AssignTypes, or on invalid params.
Result<TypeWeights> AssignSoftTypes(const Codebook& codebook, const DescriptorMatrix& descriptors,
                                    const SoftAssignParams& params);

// BOW of weighted labels: each type's share of the total weight. Equals ComputeBow(labels) for
// hard weights.
Result<std::vector<float>> ComputeBow(const TypeWeights& weights);

}  // namespace gsh
