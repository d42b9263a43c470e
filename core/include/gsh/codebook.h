#pragma once
// The codebook stage (paper section IV, eq. 1; section V.C.1): local descriptors are vector-
// quantised into n_C surface types by k-means under the partial-histogram (Jaccard-like)
// distance. AssignTypes labels the points of one object; ComputeBow is the Bag-of-Words baseline.
// This header serves a trained codebook; k-means, which makes one, is in the training library
// (gsh/codebook_training.h).

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "gsh/descriptor_matrix.h"
#include "gsh/error.h"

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

// n_C centres in descriptor space. Immutable once trained; shared read-only by every worker.
struct Codebook {
  DescriptorMatrix centres;  // n_C x D, row j is surface type j
  float offset = kDefaultDistanceOffset;

  int NumTypes() const { return static_cast<int>(centres.rows()); }
  int Dimension() const { return static_cast<int>(centres.cols()); }
};

// For a loaded codebook: n_C >= 1, D >= 1, finite centres, finite offset > 0.
Status ValidateCodebook(const Codebook& codebook);

// ---- For trainers (k-means, gsh/codebook_training.h) -------------------------------------------
// The eq.-1 arithmetic of AssignTypes, so that training and serving compute every distance the
// same way, bit for bit (terms summed in order i = 0 .. D-1, in float).

// Eq. 1's two sums for a and b of equal length, unchecked.
struct DistanceSums {
  float abs_diff = 0.0f;  // sum_i |a_i - b_i|: eq. 1's numerator
  float abs_max = 0.0f;   // sum_i max(|a_i|, |b_i|): eq. 1's denominator without the offset
};
DistanceSums SumPartialHistogram(std::span<const float> a, std::span<const float> b);
inline float PartialHistogramDistanceOf(const DistanceSums& s, float offset) { return s.abs_diff / (s.abs_max + offset); }

// Finite and > 0 (eq. 1's offset).
Status ValidateDistanceOffset(float offset);

// Every entry finite; the error names `what` and the first bad row.
Status ValidateFiniteRows(const DescriptorMatrix& m, const std::string& what);

struct NearestCentre {
  int type = 0;           // the nearest centre, ties to the lowest index
  float distance = 0.0f;  // its eq.-1 distance
  float abs_max = 0.0f;   // DistanceSums::abs_max against it
};

// A codebook's centres interleaved for the nearest-centre search (kBlock centres per SIMD pass),
// built once per set of centres from a valid codebook. Read-only once built: share it between
// threads. Queries have the codebook's dimension and finite entries (unchecked).
class CentreSearch {
 public:
  explicit CentreSearch(const Codebook& codebook);
  NearestCentre Nearest(std::span<const float> x) const;
  void Distances(std::span<const float> x, std::span<float> out) const;  // n_C entries, type order

 private:
  static constexpr std::size_t kBlock = 8;
  template <typename F>
  void Scan(const float* x, F&& f) const;

  std::size_t k_;
  std::size_t d_;
  std::size_t blocks_;
  float offset_;
  std::vector<float> value_;
  std::vector<float> abs_;
};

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
