#include "gsh/codebook_training.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "parallel.h"
#include "random.h"

namespace gsh {
namespace {

using Index = Eigen::Index;
using models_detail::ParallelFor;
using models_detail::UniformDouble;
using models_detail::UniformIndex;

// ---- Validation ---------------------------------------------------------------------------------

Status CheckParams(const CodebookParams& p) {
  auto invalid = [](const std::string& message) {
    return MakeError(ErrorCode::kInvalidArgument, "codebook params: " + message);
  };
  if (p.num_types < 1) return invalid("num_types must be >= 1, got " + std::to_string(p.num_types));
  if (auto offset = ValidateDistanceOffset(p.offset); !offset) return offset;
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
  return ValidateFiniteRows(samples, "samples");
}

// ---- Training state -----------------------------------------------------------------------------

struct Assignment {
  std::vector<int> labels;
  std::vector<float> distance;  // to the assigned centre
  std::vector<float> abs_max;   // eq. 1's denominator (without offset) for the assigned centre

  explicit Assignment(std::size_t n) : labels(n), distance(n), abs_max(n) {}
};

// Rows are independent, so the result does not depend on the thread count.
void AssignAll(const DescriptorMatrix& x, const DescriptorMatrix& centres, float offset,
               int threads, Assignment& a) {
  constexpr Index kRowsPerTask = 4096;
  const CentreSearch search(Codebook{centres, offset});
  const Index n = x.rows();
  const auto tasks = static_cast<std::size_t>((n + kRowsPerTask - 1) / kRowsPerTask);
  ParallelFor(tasks, threads, "codebook", {}, [&](std::size_t t) {
    const Index end = std::min(n, static_cast<Index>(t + 1) * kRowsPerTask);
    for (Index p = static_cast<Index>(t) * kRowsPerTask; p < end; ++p) {
      const NearestCentre nearest = search.Nearest(RowSpan(x, p));
      const auto i = static_cast<std::size_t>(p);
      a.labels[i] = nearest.type;
      a.distance[i] = nearest.distance;
      a.abs_max[i] = nearest.abs_max;
    }
  });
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
          PartialHistogramDistanceOf(SumPartialHistogram(RowSpan(x, static_cast<Index>(p)), RowSpan(seeds, j)), offset);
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
    a.abs_max[far] = SumPartialHistogram(RowSpan(x, row), RowSpan(x, row)).abs_max;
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
  s.row.resize(s.rows * static_cast<std::size_t>(x.cols()));
  s.value.resize(s.rows * static_cast<std::size_t>(x.cols()));
  s.has_negative.resize(static_cast<std::size_t>(x.cols()));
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
    sums[p] = SumPartialHistogram(RowSpan(x, static_cast<Index>(p)), RowSpan(candidates, a.labels[p]));
    current[j] += a.distance[p];
    proposed[j] += PartialHistogramDistanceOf(sums[p], offset);
  }
  bool moved = false;
  for (std::size_t j = 0; j < k; ++j) {
    active[j] = active[j] && proposed[j] < current[j];
    if (active[j]) centres.row(static_cast<Index>(j)) = candidates.row(static_cast<Index>(j));
    moved = moved || active[j];
  }
  for (std::size_t p = 0; p < n; ++p) {
    if (!active[static_cast<std::size_t>(a.labels[p])]) continue;
    a.distance[p] = PartialHistogramDistanceOf(sums[p], offset);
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
  if (auto ok = ValidateFiniteRows(initial_centres, "initial centres"); !ok) {
    return std::unexpected(ok.error());
  }
  std::mt19937_64 rng(params.seed);
  if (NeedsSubsample(samples, params)) {
    return Lloyd(Subsample(samples, params.max_samples, rng), initial_centres, params);
  }
  return Lloyd(samples, initial_centres, params);
}

}  // namespace gsh
