#include "gsh/global_structure.h"

#include <cmath>
#include <string>

namespace gsh {
namespace {

Status CheckBins(int num_bins) {
  if (num_bins < 1 || num_bins > 1000) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "num_bins must be in [1, 1000], got " + std::to_string(num_bins));
  }
  return {};
}

// Accumulates pair counts per (row, bin) in double (exact up to 2^53 pairs), then divides each
// row by its pair count (paper Sec. IV, normalisation (1)).
class GshBuilder {
 public:
  GshBuilder(int num_types, int num_bins, GshNormalization normalization)
      : rows_(NumTypePairs(num_types)), cols_(num_bins), normalization_(normalization),
        sums_(static_cast<std::size_t>(rows_ * cols_), 0.0), totals_(static_cast<std::size_t>(rows_), 0) {}

  void Add(int row, int bin, std::uint64_t n) {
    sums_[static_cast<std::size_t>(row * cols_ + bin)] += static_cast<double>(n);
    totals_[static_cast<std::size_t>(row)] += n;
  }

  GshMatrix Finish() const {
    GshMatrix gsh{rows_, cols_, std::vector<float>(sums_.size(), 0.0f), totals_};
    double all = 0.0;
    for (std::uint64_t t : totals_) all += static_cast<double>(t);
    for (int r = 0; r < rows_; ++r) {
      const double total =
          normalization_ == GshNormalization::kJoint ? all : static_cast<double>(totals_[static_cast<std::size_t>(r)]);
      if (total == 0.0) continue;
      for (int c = 0; c < cols_; ++c) {
        const auto i = static_cast<std::size_t>(r * cols_ + c);
        gsh.values[i] = static_cast<float>(sums_[i] / total);
      }
    }
    return gsh;
  }

 private:
  int rows_;
  int cols_;
  GshNormalization normalization_;
  std::vector<double> sums_;
  std::vector<std::uint64_t> totals_;
};

}  // namespace

Status ValidateParams(const GshParams& params) {
  if (auto ok = CheckBins(params.num_bins); !ok) return ok;
  if (params.normalization != GshNormalization::kPerRow && params.normalization != GshNormalization::kJoint) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown GSH normalisation");
  }
  if (params.range != GshDistanceRange::kDiameter && params.range != GshDistanceRange::kExtent) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown GSH distance range");
  }
  if (params.distance != GshDistance::kSurface && params.distance != GshDistance::kEuclidean) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown GSH distance");
  }
  if (!std::isfinite(params.range_extents) || params.range_extents <= 0.0f || params.range_extents > 100.0f) {
    return MakeError(ErrorCode::kInvalidArgument, "gsh.range_extents must be in (0, 100]");
  }
  return {};
}

Result<GshMatrix> ComputeGsh(const PairDistanceCounts& counts, const GshParams& params, double fixed_range) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (!std::isfinite(fixed_range) || fixed_range < 0.0) {
    return MakeError(ErrorCode::kInvalidArgument, "the fixed distance range must be finite and >= 0");
  }
  if (counts.num_types < 1 || counts.max_hops < 1 ||
      counts.counts.size() != static_cast<std::size_t>(NumTypePairs(counts.num_types) * counts.num_columns())) {
    return MakeError(ErrorCode::kFailedPrecondition, "the distance table is empty (fewer than two connected points)");
  }
  const double range = fixed_range > 0.0 ? fixed_range : static_cast<double>(counts.max_hops);
  GshBuilder builder(counts.num_types, params.num_bins, params.normalization);
  for (int r = 0; r < NumTypePairs(counts.num_types); ++r) {
    const auto row = counts.Row(r);
    for (int h = 1; h <= counts.max_hops; ++h) {
      builder.Add(r, DistanceBin(h, range, params.num_bins), row[static_cast<std::size_t>(h)]);
    }
  }
  return builder.Finish();
}

Result<GshMatrix> ComputeGsh(const PairDistanceHistogram& histogram, const GshParams& params) {
  if (auto ok = ValidateParams(params); !ok) return std::unexpected(ok.error());
  if (histogram.num_types < 1 || histogram.num_bins < 1 ||
      histogram.counts.size() != static_cast<std::size_t>(NumTypePairs(histogram.num_types) * histogram.num_bins)) {
    return MakeError(ErrorCode::kFailedPrecondition, "the distance histogram is empty");
  }
  if (histogram.num_bins % params.num_bins != 0) {
    return MakeError(ErrorCode::kInvalidArgument, std::to_string(params.num_bins) +
                                                      " bins do not divide the histogram's " +
                                                      std::to_string(histogram.num_bins));
  }
  const int group = histogram.num_bins / params.num_bins;
  GshBuilder builder(histogram.num_types, params.num_bins, params.normalization);
  for (int r = 0; r < NumTypePairs(histogram.num_types); ++r) {
    for (int k = 0; k < histogram.num_bins; ++k) {
      builder.Add(r, k / group, histogram.counts[static_cast<std::size_t>(r * histogram.num_bins + k)]);
    }
  }
  return builder.Finish();
}

}  // namespace gsh
