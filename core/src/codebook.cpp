#include "gsh/codebook.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace gsh {
namespace {

using Index = Eigen::Index;

// ---- Eq. 1 kernel -------------------------------------------------------------------------------

// Both kernels below add the terms of each sum in the same order (i = 0 .. D-1, in float), so a
// distance is bitwise the same whichever computes it, on every platform (no FMA is involved).

struct DistanceSums {
  float abs_diff = 0.0f;  // sum_i |a_i - b_i|: eq. 1's numerator
  float abs_max = 0.0f;   // sum_i max(|a_i|, |b_i|): eq. 1's denominator without the offset
};

DistanceSums SumsOf(const float* a, const float* b, std::size_t n) {
  DistanceSums s;
  for (std::size_t i = 0; i < n; ++i) {
    s.abs_diff += std::abs(a[i] - b[i]);
    s.abs_max += std::max(std::abs(a[i]), std::abs(b[i]));
  }
  return s;
}

float DistanceOf(const DistanceSums& s, float offset) { return s.abs_diff / (s.abs_max + offset); }

const float* Row(const DescriptorMatrix& m, Index r) { return m.data() + r * m.cols(); }

std::size_t Cols(const DescriptorMatrix& m) { return static_cast<std::size_t>(m.cols()); }

struct Nearest {
  int label = 0;
  float distance = 0.0f;
  float abs_max = 0.0f;
};

// The centres interleaved in blocks of kBlock ([block][dimension][lane]), so that one point is
// compared with kBlock centres at once in SIMD lanes with the accumulators in registers: this
// is what makes AssignTypes fast.
class PackedCentres {
 public:
  static constexpr std::size_t kBlock = 8;

  PackedCentres(const DescriptorMatrix& centres, float offset)
      : k_(static_cast<std::size_t>(centres.rows())),
        d_(Cols(centres)),
        blocks_((k_ + kBlock - 1) / kBlock),
        offset_(offset),
        value_(blocks_ * d_ * kBlock, 0.0f),
        abs_(value_.size(), 0.0f) {
    for (std::size_t j = 0; j < k_; ++j) {
      for (std::size_t i = 0; i < d_; ++i) {
        const std::size_t at = ((j / kBlock) * d_ + i) * kBlock + j % kBlock;
        value_[at] = centres(static_cast<Index>(j), static_cast<Index>(i));
        abs_[at] = std::abs(value_[at]);
      }
    }
  }

  Nearest NearestTo(const float* x) const {
    Nearest best;
    Scan(x, [&](int label, float d, float max) {
      if (label == 0 || d < best.distance) best = {label, d, max};
    });
    return best;
  }

  // Eq. 1 distance to every centre, in label order.
  void DistancesTo(const float* x, float* out) const {
    Scan(x, [&](int label, float d, float) { out[label] = d; });
  }

  std::size_t size() const { return k_; }

 private:
  // f(label, distance, abs_max) for every centre in label order.
  template <typename F>
  void Scan(const float* x, F&& f) const {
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

  std::size_t k_;
  std::size_t d_;
  std::size_t blocks_;
  float offset_;
  std::vector<float> value_;
  std::vector<float> abs_;
};

// ---- Deterministic random numbers ---------------------------------------------------------------

// mt19937_64's stream is fixed by the standard; the std distributions are not, so the
// conversions are our own.
double UniformDouble(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::size_t UniformIndex(std::mt19937_64& rng, std::size_t n) {
  const auto i = static_cast<std::size_t>(UniformDouble(rng) * static_cast<double>(n));
  return std::min(i, n - 1);
}

// ---- Validation ---------------------------------------------------------------------------------

Status CheckFinite(const DescriptorMatrix& m, const std::string& what) {
  if (m.allFinite()) return {};
  for (Index r = 0; r < m.rows(); ++r) {
    if (!m.row(r).allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       what + " row " + std::to_string(r) + " has a non-finite value");
    }
  }
  return {};
}

Status CheckOffset(float offset) {
  if (!std::isfinite(offset) || offset <= 0.0f) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "distance offset must be finite and > 0, got " + std::to_string(offset));
  }
  return {};
}

Status CheckParams(const CodebookParams& p) {
  auto invalid = [](const std::string& message) {
    return MakeError(ErrorCode::kInvalidArgument, "codebook params: " + message);
  };
  if (p.num_types < 1) return invalid("num_types must be >= 1, got " + std::to_string(p.num_types));
  if (auto offset = CheckOffset(p.offset); !offset) return offset;
  if (p.max_iterations < 0) return invalid("max_iterations must be >= 0");
  if (p.median_iterations < 1) return invalid("median_iterations must be >= 1");
  if (!std::isfinite(p.tolerance) || p.tolerance < 0.0) return invalid("tolerance must be >= 0");
  if (p.threads < 1) return invalid("threads must be >= 1");
  return {};
}

Status CheckSamples(const DescriptorMatrix& samples) {
  if (samples.rows() == 0 || samples.cols() == 0) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "codebook training needs a non-empty sample matrix, got " +
                         std::to_string(samples.rows()) + " x " + std::to_string(samples.cols()));
  }
  if (samples.rows() > static_cast<Index>(UINT32_MAX)) {
    return MakeError(ErrorCode::kInvalidArgument, "too many samples; set max_samples");
  }
  return CheckFinite(samples, "samples");
}

// ---- Training state -----------------------------------------------------------------------------

struct Assignment {
  std::vector<int> labels;
  std::vector<float> distance;  // to the assigned centre
  std::vector<float> abs_max;   // eq. 1's denominator (without offset) for the assigned centre

  explicit Assignment(std::size_t n) : labels(n), distance(n), abs_max(n) {}
};

void AssignRange(const DescriptorMatrix& x, const PackedCentres& centres, Index begin, Index end,
                 Assignment& a) {
  for (Index p = begin; p < end; ++p) {
    const Nearest n = centres.NearestTo(Row(x, p));
    const auto i = static_cast<std::size_t>(p);
    a.labels[i] = n.label;
    a.distance[i] = n.distance;
    a.abs_max[i] = n.abs_max;
  }
}

// Rows are independent, so the result does not depend on the thread count.
void AssignAll(const DescriptorMatrix& x, const DescriptorMatrix& centres, float offset,
               int threads, Assignment& a) {
  constexpr Index kMinRowsPerThread = 4096;
  const PackedCentres packed(centres, offset);
  const Index n = x.rows();
  const Index chunks = std::min<Index>(threads, std::max<Index>(1, n / kMinRowsPerThread));
  if (chunks <= 1) {
    AssignRange(x, packed, 0, n, a);
    return;
  }
  std::vector<std::jthread> workers;
  for (Index c = 0; c < chunks; ++c) {
    workers.emplace_back(
        [&, c] { AssignRange(x, packed, n * c / chunks, n * (c + 1) / chunks, a); });
  }
}

double MeanCost(const Assignment& a) {
  double sum = 0.0;
  for (float d : a.distance) sum += d;
  return sum / static_cast<double>(a.distance.size());
}

std::vector<int> ClusterSizes(const std::vector<int>& labels, Index k) {
  std::vector<int> sizes(static_cast<std::size_t>(k), 0);
  for (int l : labels) ++sizes[static_cast<std::size_t>(l)];
  return sizes;
}

std::unexpected<Error> FewerDistinct(std::size_t distinct, Index k) {
  return MakeError(ErrorCode::kFailedPrecondition,
                   "codebook training: the samples have only " + std::to_string(distinct) +
                       " distinct rows, fewer than num_types = " + std::to_string(k));
}

// k-means++ (Arthur & Vassilvitskii 2007): each seed is drawn with probability proportional to
// the squared eq.-1 distance to the nearest seed so far, so seeds are distinct rows.
Result<DescriptorMatrix> SeedPlusPlus(const DescriptorMatrix& x, Index k, float offset,
                                      std::mt19937_64& rng) {
  const auto n = static_cast<std::size_t>(x.rows());
  DescriptorMatrix seeds(k, x.cols());
  std::vector<double> weight(n, std::numeric_limits<double>::infinity());
  std::size_t pick = UniformIndex(rng, n);
  for (Index j = 0; j < k; ++j) {
    if (j > 0) {
      const double total = std::accumulate(weight.begin(), weight.end(), 0.0);
      if (total <= 0.0) return FewerDistinct(static_cast<std::size_t>(j), k);
      const double target = UniformDouble(rng) * total;
      double cumulative = 0.0;
      pick = n;
      for (std::size_t p = 0; p < n && pick == n; ++p) {
        cumulative += weight[p];
        if (cumulative > target) pick = p;
      }
      if (pick == n) {  // rounding left the target past the last sum: take the last candidate
        pick = n - 1;
        while (weight[pick] <= 0.0) --pick;
      }
    }
    seeds.row(j) = x.row(static_cast<Index>(pick));
    for (std::size_t p = 0; p < n; ++p) {
      const double d =
          DistanceOf(SumsOf(Row(x, static_cast<Index>(p)), Row(seeds, j), Cols(x)), offset);
      weight[p] = std::min(weight[p], d * d);
    }
  }
  return seeds;
}

// An empty cluster takes the sample farthest from its centre (from a cluster that keeps at least
// one member), which also lowers the total cost.
Result<int> ReseedEmpty(const DescriptorMatrix& x, DescriptorMatrix& centres, Assignment& a) {
  std::vector<int> sizes = ClusterSizes(a.labels, centres.rows());
  int reseeded = 0;
  for (Index j = 0; j < centres.rows(); ++j) {
    if (sizes[static_cast<std::size_t>(j)] > 0) continue;
    std::size_t far = a.labels.size();
    for (std::size_t p = 0; p < a.labels.size(); ++p) {
      const bool movable = sizes[static_cast<std::size_t>(a.labels[p])] > 1 && a.distance[p] > 0;
      if (movable && (far == a.labels.size() || a.distance[p] > a.distance[far])) far = p;
    }
    if (far == a.labels.size()) {
      const auto nonempty = std::count_if(sizes.begin(), sizes.end(), [](int s) { return s > 0; });
      return FewerDistinct(static_cast<std::size_t>(nonempty), centres.rows());
    }
    const Index row = static_cast<Index>(far);
    --sizes[static_cast<std::size_t>(a.labels[far])];
    sizes[static_cast<std::size_t>(j)] = 1;
    centres.row(j) = x.row(row);
    a.labels[far] = static_cast<int>(j);
    a.distance[far] = 0.0f;
    a.abs_max[far] = SumsOf(Row(x, row), Row(x, row), Cols(x)).abs_max;
    ++reseeded;
  }
  return reseeded;
}

// Each column's values in ascending order (ties by row), sorted once per training so that every
// centre update is one linear scan per column.
struct SortedColumns {
  std::size_t rows = 0;
  std::vector<std::uint32_t> row;  // column-major: column i occupies [i * rows, (i + 1) * rows)
  std::vector<float> value;
  std::vector<char> has_negative;  // per column
};

SortedColumns SortColumns(const DescriptorMatrix& x) {
  SortedColumns s;
  s.rows = static_cast<std::size_t>(x.rows());
  s.row.resize(s.rows * Cols(x));
  s.value.resize(s.rows * Cols(x));
  s.has_negative.resize(Cols(x));
  std::vector<std::pair<float, std::uint32_t>> column(s.rows);
  for (Index i = 0; i < x.cols(); ++i) {
    for (std::size_t p = 0; p < s.rows; ++p) {
      column[p] = {x(static_cast<Index>(p), i), static_cast<std::uint32_t>(p)};
    }
    std::sort(column.begin(), column.end());
    const std::size_t base = static_cast<std::size_t>(i) * s.rows;
    for (std::size_t q = 0; q < s.rows; ++q) {
      s.value[base + q] = column[q].first;
      s.row[base + q] = column[q].second;
    }
    s.has_negative[static_cast<std::size_t>(i)] = column.front().first < 0.0f;
  }
  return s;
}

// A weighted quantile per cluster and column: the first value (ascending) at which a member's
// cumulative step weight reaches its cluster's target.
struct QuantileWeights {
  std::vector<double> step;    // per sample
  std::vector<double> target;  // per cluster
};

void WeightedQuantiles(const SortedColumns& sorted, std::size_t column, const Assignment& a,
                       const QuantileWeights& w, const std::vector<char>& active,
                       DescriptorMatrix& out) {
  const std::size_t k = active.size();
  std::vector<double> cumulative(k, 0.0);
  std::vector<char> done(active.size());
  for (std::size_t j = 0; j < k; ++j) done[j] = !active[j];
  auto remaining = static_cast<std::size_t>(std::count(done.begin(), done.end(), 0));
  const auto i = static_cast<Index>(column);
  const std::size_t base = column * sorted.rows;
  for (std::size_t q = 0; q < sorted.rows && remaining > 0; ++q) {
    const std::uint32_t p = sorted.row[base + q];
    const auto j = static_cast<std::size_t>(a.labels[p]);
    if (done[j]) continue;
    cumulative[j] += w.step[p];
    // Until the target is reached, the cluster's largest value so far (the limit if rounding
    // keeps the cumulative just below a target equal to the total).
    out(static_cast<Index>(j), i) = sorted.value[base + q];
    if (cumulative[j] >= w.target[j]) {
      done[j] = 1;
      --remaining;
    }
  }
}

// One fixed-point step towards the Jaccard median of each cluster, per coordinate. For a member x
// with eq.-1 denominator M_x = sum_i max(|x_i|, |c_i|) + offset and distance d_x, raising c_i
// (>= 0) changes d(x, c) at the rate -1/M_x while c_i < x_i and (1 - d_x)/M_x once c_i > x_i.
// The cluster cost is stationary in c_i where the steps (2 - d_x)/M_x, summed over the members
// passed, reach sum_x 1/M_x. With M_x and d_x frozen at the current centre that is a weighted
// quantile, above the median (the plain weighted median, level 1/2, ignores that a larger c_i
// also enlarges the denominator, and is biased low). Columns with negative entries fall back to
// the weighted median of the L1 numerator (weights 1/M_x).
void JaccardMedianStep(const SortedColumns& sorted, const Assignment& a, float offset,
                       const std::vector<char>& active, DescriptorMatrix& out) {
  const std::size_t n = a.labels.size();
  QuantileWeights stationary{std::vector<double>(n), std::vector<double>(active.size(), 0.0)};
  QuantileWeights median{std::vector<double>(n), std::vector<double>(active.size(), 0.0)};
  for (std::size_t p = 0; p < n; ++p) {
    const double inverse = 1.0 / (static_cast<double>(a.abs_max[p]) + offset);
    const auto j = static_cast<std::size_t>(a.labels[p]);
    stationary.step[p] = (2.0 - a.distance[p]) * inverse;
    stationary.target[j] += inverse;
    median.step[p] = inverse;
    median.target[j] += 0.5 * inverse;
  }
  for (std::size_t i = 0; i < sorted.has_negative.size(); ++i) {
    WeightedQuantiles(sorted, i, a, sorted.has_negative[i] ? median : stationary, active, out);
  }
}

void Means(const DescriptorMatrix& x, const Assignment& a, DescriptorMatrix& out) {
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(out.rows(), out.cols());
  std::vector<int> sizes = ClusterSizes(a.labels, out.rows());
  for (Index p = 0; p < x.rows(); ++p) {
    sum.row(a.labels[static_cast<std::size_t>(p)]) += x.row(p).cast<double>();
  }
  for (Index j = 0; j < out.rows(); ++j) {
    const int size = sizes[static_cast<std::size_t>(j)];
    if (size > 0) out.row(j) = (sum.row(j) / static_cast<double>(size)).cast<float>();
  }
}

// Keeps each active cluster's candidate only if it lowers that cluster's cost; a cluster whose
// candidate is rejected becomes inactive. Returns whether any centre moved.
bool AcceptIfCheaper(const DescriptorMatrix& x, const DescriptorMatrix& candidates, float offset,
                     std::vector<char>& active, DescriptorMatrix& centres, Assignment& a) {
  const auto k = static_cast<std::size_t>(centres.rows());
  const std::size_t n = a.labels.size();
  std::vector<double> current(k, 0.0);
  std::vector<double> proposed(k, 0.0);
  std::vector<DistanceSums> sums(n);
  for (std::size_t p = 0; p < n; ++p) {
    const auto j = static_cast<std::size_t>(a.labels[p]);
    if (!active[j]) continue;
    sums[p] = SumsOf(Row(x, static_cast<Index>(p)), Row(candidates, a.labels[p]), Cols(x));
    current[j] += a.distance[p];
    proposed[j] += DistanceOf(sums[p], offset);
  }
  bool moved = false;
  for (std::size_t j = 0; j < k; ++j) {
    active[j] = active[j] && proposed[j] < current[j];
    if (active[j]) centres.row(static_cast<Index>(j)) = candidates.row(static_cast<Index>(j));
    moved = moved || active[j];
  }
  for (std::size_t p = 0; p < n; ++p) {
    if (!active[static_cast<std::size_t>(a.labels[p])]) continue;
    a.distance[p] = DistanceOf(sums[p], offset);
    a.abs_max[p] = sums[p].abs_max;
  }
  return moved;
}

bool UpdateCentres(const DescriptorMatrix& x, const SortedColumns& sorted,
                   const CodebookParams& params, DescriptorMatrix& centres, Assignment& a) {
  std::vector<char> active(static_cast<std::size_t>(centres.rows()), 1);
  DescriptorMatrix candidates = centres;
  if (params.update == CentroidUpdate::kMean) {
    Means(x, a, candidates);
    return AcceptIfCheaper(x, candidates, params.offset, active, centres, a);
  }
  bool moved = false;
  for (int t = 0; t < params.median_iterations; ++t) {
    JaccardMedianStep(sorted, a, params.offset, active, candidates);
    const bool step_moved = AcceptIfCheaper(x, candidates, params.offset, active, centres, a);
    moved = moved || step_moved;
    if (!step_moved) break;
  }
  return moved;
}

Result<TrainedCodebook> Lloyd(const DescriptorMatrix& x, DescriptorMatrix centres,
                              const CodebookParams& params) {
  TrainedCodebook out;
  CodebookTrainingReport& report = out.report;
  report.samples_used = static_cast<std::size_t>(x.rows());
  Assignment a(report.samples_used);
  AssignAll(x, centres, params.offset, params.threads, a);
  auto reseeded = ReseedEmpty(x, centres, a);
  if (!reseeded) return std::unexpected(reseeded.error());
  report.reseeded_clusters += *reseeded;
  report.mean_cost.push_back(MeanCost(a));
  SortedColumns sorted;
  if (params.update == CentroidUpdate::kJaccardMedian && params.max_iterations > 0) {
    sorted = SortColumns(x);
  }
  for (int it = 0; it < params.max_iterations; ++it) {
    const bool moved = UpdateCentres(x, sorted, params, centres, a);
    const std::vector<int> before = a.labels;
    AssignAll(x, centres, params.offset, params.threads, a);
    reseeded = ReseedEmpty(x, centres, a);
    if (!reseeded) return std::unexpected(reseeded.error());
    report.reseeded_clusters += *reseeded;
    const double previous = report.mean_cost.back();
    report.mean_cost.push_back(MeanCost(a));
    ++report.iterations;
    const bool fixed_point = !moved && a.labels == before;
    const bool converged = fixed_point || previous - report.mean_cost.back() <= params.tolerance * previous;
    const auto total = static_cast<std::size_t>(params.max_iterations);
    if (params.progress) params.progress({"codebook", converged ? total : static_cast<std::size_t>(it + 1), total, "iterations"});
    if (converged) {
      report.converged = true;
      break;
    }
  }
  out.codebook = Codebook{std::move(centres), params.offset};
  return out;
}

// Rows drawn without replacement (partial Fisher-Yates), kept in their original order.
DescriptorMatrix Subsample(const DescriptorMatrix& samples, std::size_t count,
                           std::mt19937_64& rng) {
  const auto n = static_cast<std::size_t>(samples.rows());
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  for (std::size_t i = 0; i < count; ++i) {
    std::swap(order[i], order[i + UniformIndex(rng, n - i)]);
  }
  order.resize(count);
  std::sort(order.begin(), order.end());
  DescriptorMatrix out(static_cast<Index>(count), samples.cols());
  for (std::size_t i = 0; i < count; ++i) out.row(static_cast<Index>(i)) = samples.row(order[i]);
  return out;
}

bool NeedsSubsample(const DescriptorMatrix& samples, const CodebookParams& params) {
  return params.max_samples > 0 && static_cast<std::size_t>(samples.rows()) > params.max_samples;
}

}  // namespace

Result<float> PartialHistogramDistance(std::span<const float> a, std::span<const float> b,
                                       float offset) {
  if (a.size() != b.size()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "distance between descriptors of different sizes " + std::to_string(a.size()) +
                         " and " + std::to_string(b.size()));
  }
  if (auto ok = CheckOffset(offset); !ok) return std::unexpected(ok.error());
  auto finite = [](float v) { return std::isfinite(v); };
  if (!std::all_of(a.begin(), a.end(), finite) || !std::all_of(b.begin(), b.end(), finite)) {
    return MakeError(ErrorCode::kInvalidArgument, "distance of a non-finite descriptor");
  }
  return DistanceOf(SumsOf(a.data(), b.data(), a.size()), offset);
}

Result<TrainedCodebook> TrainCodebookWithReport(const DescriptorMatrix& samples,
                                                const CodebookParams& params) {
  if (auto ok = CheckParams(params); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckSamples(samples); !ok) return std::unexpected(ok.error());
  std::mt19937_64 rng(params.seed);
  const bool subsample = NeedsSubsample(samples, params);
  const DescriptorMatrix drawn =
      subsample ? Subsample(samples, params.max_samples, rng) : DescriptorMatrix();
  const DescriptorMatrix& x = subsample ? drawn : samples;
  if (x.rows() < params.num_types) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     "codebook training: " + std::to_string(x.rows()) +
                         " samples, fewer than num_types = " + std::to_string(params.num_types));
  }
  auto seeds = SeedPlusPlus(x, params.num_types, params.offset, rng);
  if (!seeds) return std::unexpected(seeds.error());
  return Lloyd(x, std::move(*seeds), params);
}

Result<Codebook> TrainCodebook(const DescriptorMatrix& samples, const CodebookParams& params) {
  auto trained = TrainCodebookWithReport(samples, params);
  if (!trained) return std::unexpected(trained.error());
  return std::move(trained->codebook);
}

Result<TrainedCodebook> RefineCodebook(const DescriptorMatrix& samples,
                                       const DescriptorMatrix& initial_centres,
                                       const CodebookParams& params) {
  if (auto ok = CheckParams(params); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckSamples(samples); !ok) return std::unexpected(ok.error());
  if (initial_centres.rows() != params.num_types || initial_centres.cols() != samples.cols()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "initial centres are " + std::to_string(initial_centres.rows()) + " x " +
                         std::to_string(initial_centres.cols()) + ", expected num_types x " +
                         std::to_string(samples.cols()));
  }
  if (auto ok = CheckFinite(initial_centres, "initial centres"); !ok) {
    return std::unexpected(ok.error());
  }
  std::mt19937_64 rng(params.seed);
  if (NeedsSubsample(samples, params)) {
    return Lloyd(Subsample(samples, params.max_samples, rng), initial_centres, params);
  }
  return Lloyd(samples, initial_centres, params);
}

Status ValidateCodebook(const Codebook& codebook) {
  if (codebook.centres.rows() < 1 || codebook.centres.cols() < 1) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "codebook must have >= 1 centre of >= 1 dimension, got " +
                         std::to_string(codebook.centres.rows()) + " x " +
                         std::to_string(codebook.centres.cols()));
  }
  if (auto ok = CheckFinite(codebook.centres, "codebook centre"); !ok) return ok;
  return CheckOffset(codebook.offset);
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
  if (auto ok = CheckFinite(descriptors, "descriptor"); !ok) return std::unexpected(ok.error());
  const PackedCentres packed(codebook.centres, codebook.offset);
  std::vector<int> labels(static_cast<std::size_t>(descriptors.rows()));
  for (Index p = 0; p < descriptors.rows(); ++p) {
    labels[static_cast<std::size_t>(p)] = packed.NearestTo(Row(descriptors, p)).label;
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
  if (auto ok = CheckFinite(descriptors, "descriptor"); !ok) return std::unexpected(ok.error());
  const PackedCentres packed(codebook.centres, codebook.offset);
  const int k = std::min(params.neighbours, codebook.NumTypes());
  TypeWeights out;
  out.num_types = codebook.NumTypes();
  out.per_point = k;
  const auto n = static_cast<std::size_t>(descriptors.rows());
  out.types.resize(n * static_cast<std::size_t>(k));
  out.weights.resize(out.types.size());
  std::vector<float> distance(packed.size());
  std::vector<int> order(packed.size());
  std::array<double, kMaxSoftNeighbours> w{};
  for (std::size_t p = 0; p < n; ++p) {
    packed.DistancesTo(Row(descriptors, static_cast<Index>(p)), distance.data());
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
