#include "gsh/codebook.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

namespace gsh {
namespace {

using Index = Eigen::Index;

// ---- Eq. 1 kernel -------------------------------------------------------------------------------

// Both kernels below add the terms of each sum in the same order (i = 0 .. D-1, in float), so a
// distance is bitwise the same whichever computes it, on every platform (no FMA is involved).

DistanceSums SumsOf(const float* a, const float* b, std::size_t n) {
  DistanceSums s;
  for (std::size_t i = 0; i < n; ++i) {
    s.abs_diff += std::abs(a[i] - b[i]);
    s.abs_max += std::max(std::abs(a[i]), std::abs(b[i]));
  }
  return s;
}

}  // namespace

DistanceSums SumPartialHistogram(std::span<const float> a, std::span<const float> b) {
  return SumsOf(a.data(), b.data(), a.size());
}

// ---- CentreSearch: the centres interleaved in blocks of kBlock ([block][dimension][lane]), so
// that one point is compared with kBlock centres at once in SIMD lanes with the accumulators in
// registers: this is what makes AssignTypes fast.

CentreSearch::CentreSearch(const Codebook& codebook)
    : k_(static_cast<std::size_t>(codebook.centres.rows())),
      d_(static_cast<std::size_t>(codebook.centres.cols())),
      blocks_((k_ + kBlock - 1) / kBlock),
      offset_(codebook.offset),
      value_(blocks_ * d_ * kBlock, 0.0f),
      abs_(value_.size(), 0.0f) {
  for (std::size_t j = 0; j < k_; ++j) {
    for (std::size_t i = 0; i < d_; ++i) {
      const std::size_t at = ((j / kBlock) * d_ + i) * kBlock + j % kBlock;
      value_[at] = codebook.centres(static_cast<Index>(j), static_cast<Index>(i));
      abs_[at] = std::abs(value_[at]);
    }
  }
}

// f(type, distance, abs_max) for every centre in type order.
template <typename F>
void CentreSearch::Scan(const float* x, F&& f) const {
  using Lanes = Eigen::Array<float, kBlock, 1>;
  for (std::size_t b = 0; b < blocks_; ++b) {
    Lanes diff = Lanes::Zero();
    Lanes max = Lanes::Zero();
    const float* value = value_.data() + b * d_ * kBlock;
    const float* abs = abs_.data() + b * d_ * kBlock;
    for (std::size_t i = 0; i < d_; ++i, value += kBlock, abs += kBlock) {
      diff += (Lanes::Constant(x[i]) - Eigen::Map<const Lanes>(value)).abs();
      max += Eigen::Map<const Lanes>(abs).max(Lanes::Constant(std::abs(x[i])));
    }
    const std::size_t lanes = std::min(kBlock, k_ - b * kBlock);
    for (std::size_t l = 0; l < lanes; ++l) f(static_cast<int>(b * kBlock + l), diff[l] / (max[l] + offset_), max[l]);
  }
}

NearestCentre CentreSearch::Nearest(std::span<const float> x) const {
  NearestCentre best;
  Scan(x.data(), [&](int type, float d, float max) {
    if (type == 0 || d < best.distance) best = {type, d, max};
  });
  return best;
}

void CentreSearch::Distances(std::span<const float> x, std::span<float> out) const {
  Scan(x.data(), [&](int type, float d, float) { out[static_cast<std::size_t>(type)] = d; });
}

// ---- Validation ---------------------------------------------------------------------------------

Status ValidateFiniteRows(const DescriptorMatrix& m, const std::string& what) {
  if (m.allFinite()) return {};
  for (Index r = 0; r < m.rows(); ++r) {
    if (!m.row(r).allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       what + " row " + std::to_string(r) + " has a non-finite value");
    }
  }
  return {};
}

Status ValidateDistanceOffset(float offset) {
  if (!std::isfinite(offset) || offset <= 0.0f) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "distance offset must be finite and > 0, got " + std::to_string(offset));
  }
  return {};
}

Result<float> PartialHistogramDistance(std::span<const float> a, std::span<const float> b,
                                       float offset) {
  if (a.size() != b.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "distance between descriptors of different sizes " + std::to_string(a.size()) +
                         " and " + std::to_string(b.size()));
  }
  if (auto ok = ValidateDistanceOffset(offset); !ok) return std::unexpected(ok.error());
  auto finite = [](float v) { return std::isfinite(v); };
  if (!std::all_of(a.begin(), a.end(), finite) || !std::all_of(b.begin(), b.end(), finite)) {
    return MakeError(ErrorCode::kInvalidArgument, "distance of a non-finite descriptor");
  }
  return PartialHistogramDistanceOf(SumsOf(a.data(), b.data(), a.size()), offset);
}

Status ValidateCodebook(const Codebook& codebook) {
  if (codebook.centres.rows() < 1 || codebook.centres.cols() < 1) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "codebook must have >= 1 centre of >= 1 dimension, got " +
                         std::to_string(codebook.centres.rows()) + " x " +
                         std::to_string(codebook.centres.cols()));
  }
  if (auto ok = ValidateFiniteRows(codebook.centres, "codebook centre"); !ok) return ok;
  return ValidateDistanceOffset(codebook.offset);
}

Result<std::vector<int>> AssignTypes(const Codebook& codebook,
                                     const DescriptorMatrix& descriptors) {
  if (auto ok = ValidateCodebook(codebook); !ok) return std::unexpected(ok.error());
  if (descriptors.cols() != codebook.centres.cols()) {
    return MakeError(ErrorCode::kInvalidArgument, "descriptors have " +
                                                      std::to_string(descriptors.cols()) +
                                                      " columns, the codebook expects " +
                                                      std::to_string(codebook.centres.cols()));
  }
  if (auto ok = ValidateFiniteRows(descriptors, "descriptor"); !ok) return std::unexpected(ok.error());
  const CentreSearch search(codebook);
  std::vector<int> labels(static_cast<std::size_t>(descriptors.rows()));
  for (Index p = 0; p < descriptors.rows(); ++p) {
    labels[static_cast<std::size_t>(p)] = search.Nearest(RowSpan(descriptors, p)).type;
  }
  return labels;
}

Status ValidateParams(const SoftAssignParams& params) {
  if (params.neighbours < 1 || params.neighbours > kMaxSoftNeighbours) {
    return MakeError(ErrorCode::kInvalidArgument, "soft assignment: neighbours must be in [1, " +
                                                      std::to_string(kMaxSoftNeighbours) + "], got " +
                                                      std::to_string(params.neighbours));
  }
  if (!std::isfinite(params.sharpness) || params.sharpness <= 0.0f || params.sharpness > 1000.0f) {
    return MakeError(ErrorCode::kInvalidArgument, "soft assignment: sharpness must be in (0, 1000], got " +
                                                      std::to_string(params.sharpness));
  }
  return {};
}

std::vector<int> NearestTypes(const TypeWeights& weights) {
  const auto k = static_cast<std::size_t>(std::max(weights.per_point, 1));
  std::vector<int> nearest;
  nearest.reserve(weights.types.size() / k);
  for (std::size_t j = 0; j < weights.types.size(); j += k) nearest.push_back(weights.types[j]);
  return nearest;
}

TypeWeights HardTypeWeights(std::span<const int> labels, int num_types) {
  TypeWeights w;
  w.num_types = num_types;
  w.per_point = 1;
  w.types.assign(labels.begin(), labels.end());
  w.weights.assign(labels.size(), static_cast<std::uint16_t>(kTypeWeightUnit));
  return w;
}

Result<TypeWeights> AssignSoftTypes(const Codebook& codebook, const DescriptorMatrix& descriptors,
                                    const SoftAssignParams& params) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (auto ok = ValidateCodebook(codebook); !ok) return std::unexpected(ok.error());
  if (descriptors.cols() != codebook.centres.cols()) {
    return MakeError(ErrorCode::kInvalidArgument, "descriptors have " + std::to_string(descriptors.cols()) +
                                                      " columns, the codebook expects " +
                                                      std::to_string(codebook.centres.cols()));
  }
  if (auto ok = ValidateFiniteRows(descriptors, "descriptor"); !ok) return std::unexpected(ok.error());
  const CentreSearch packed(codebook);
  const int k = std::min(params.neighbours, codebook.NumTypes());
  TypeWeights out;
  out.num_types = codebook.NumTypes();
  out.per_point = k;
  const auto n = static_cast<std::size_t>(descriptors.rows());
  out.types.resize(n * static_cast<std::size_t>(k));
  out.weights.resize(out.types.size());
  std::vector<float> distance(static_cast<std::size_t>(codebook.NumTypes()));
  std::vector<int> order(distance.size());
  std::array<double, kMaxSoftNeighbours> w{};
  for (std::size_t p = 0; p < n; ++p) {
    packed.Distances(RowSpan(descriptors, static_cast<Index>(p)), distance);
    std::iota(order.begin(), order.end(), 0);
    // Nearest first, ties to the lower label, so that the first type is AssignTypes' label.
    std::partial_sort(order.begin(), order.begin() + k, order.end(), [&](int a, int b) {
      return distance[a] < distance[b] || (distance[a] == distance[b] && a < b);
    });
    const double nearest = distance[order[0]];
    double sum = 0.0;
    for (int j = 0; j < k; ++j) {
      // Relative to the nearest distance, so that the weights do not depend on how spread the
      // descriptors are; a point on a centre (distance 0) takes that type alone.
      const double gap = static_cast<double>(distance[order[j]]) - nearest;
      w[j] = j == 0 ? 1.0 : nearest > 0.0 ? std::exp(-static_cast<double>(params.sharpness) * gap / nearest) : 0.0;
      sum += w[j];
    }
    // Whole units per point, summing exactly to kTypeWeightUnit; the rounding rest goes to the
    // nearest type.
    int given = 0;
    std::uint16_t* weights = out.weights.data() + p * static_cast<std::size_t>(k);
    int* types = out.types.data() + p * static_cast<std::size_t>(k);
    for (int j = k - 1; j >= 0; --j) {
      types[j] = order[j];
      if (j > 0) {
        weights[j] = static_cast<std::uint16_t>(std::floor(w[j] / sum * kTypeWeightUnit + 0.5));
        given += weights[j];
      }
    }
    weights[0] = static_cast<std::uint16_t>(kTypeWeightUnit - given);
  }
  return out;
}

Status ValidateTypeWeights(const TypeWeights& weights, std::size_t points) {
  auto invalid = [](const std::string& message) {
    return MakeError(ErrorCode::kInvalidArgument, "type weights: " + message);
  };
  if (weights.num_types < 1) return invalid("num_types must be >= 1");
  if (weights.per_point < 1 || weights.per_point > std::min(weights.num_types, kMaxSoftNeighbours)) {
    return invalid("per_point must be in [1, min(num_types, " + std::to_string(kMaxSoftNeighbours) + ")]");
  }
  const std::size_t entries = points * static_cast<std::size_t>(weights.per_point);
  if (weights.types.size() != entries || weights.weights.size() != entries) {
    return invalid(std::to_string(weights.types.size()) + " types and " + std::to_string(weights.weights.size()) +
                   " weights for " + std::to_string(points) + " points x " + std::to_string(weights.per_point));
  }
  for (std::size_t p = 0; p < points; ++p) {
    int sum = 0;
    for (std::size_t j = p * static_cast<std::size_t>(weights.per_point); j < (p + 1) * static_cast<std::size_t>(weights.per_point); ++j) {
      if (weights.types[j] < 0 || weights.types[j] >= weights.num_types) {
        return invalid("type " + std::to_string(weights.types[j]) + " outside [0, " +
                       std::to_string(weights.num_types) + ")");
      }
      sum += weights.weights[j];
    }
    if (sum != kTypeWeightUnit) {
      return invalid("point " + std::to_string(p) + "'s weights sum to " + std::to_string(sum) + ", not " +
                     std::to_string(kTypeWeightUnit));
    }
  }
  return {};
}

Result<std::vector<float>> ComputeBow(const TypeWeights& weights) {
  if (weights.per_point < 1 || weights.types.empty()) return MakeError(ErrorCode::kInvalidArgument, "BOW of no labels");
  const std::size_t points = weights.types.size() / static_cast<std::size_t>(weights.per_point);
  if (auto ok = ValidateTypeWeights(weights, points); !ok) return std::unexpected(ok.error());
  std::vector<std::uint64_t> sums(static_cast<std::size_t>(weights.num_types), 0);
  for (std::size_t j = 0; j < weights.types.size(); ++j) sums[static_cast<std::size_t>(weights.types[j])] += weights.weights[j];
  std::vector<float> bow(sums.size());
  const double total = static_cast<double>(points) * kTypeWeightUnit;
  for (std::size_t j = 0; j < sums.size(); ++j) bow[j] = static_cast<float>(static_cast<double>(sums[j]) / total);
  return bow;
}

Result<std::vector<float>> ComputeBow(std::span<const int> labels, int num_types) {
  if (num_types < 1) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "BOW needs num_types >= 1, got " + std::to_string(num_types));
  }
  if (labels.empty()) return MakeError(ErrorCode::kInvalidArgument, "BOW of no labels");
  std::vector<std::size_t> counts(static_cast<std::size_t>(num_types), 0);
  for (int l : labels) {
    if (l < 0 || l >= num_types) {
      return MakeError(ErrorCode::kInvalidArgument, "label " + std::to_string(l) + " outside [0, " +
                                                        std::to_string(num_types) + ")");
    }
    ++counts[static_cast<std::size_t>(l)];
  }
  std::vector<float> bow(counts.size());
  const auto total = static_cast<double>(labels.size());
  for (std::size_t j = 0; j < counts.size(); ++j) {
    bow[j] = static_cast<float>(static_cast<double>(counts[j]) / total);
  }
  return bow;
}

}  // namespace gsh
