#include "gsh/svm_training.h"

#include <libsvm/svm.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <utility>

#include "parallel.h"
#include "random.h"
#include "svm_common.h"

namespace gsh {
namespace {

using Features = std::span<const std::vector<float>>;
using models_detail::CheckLabels;
using models_detail::CheckParams;
using models_detail::IsFinitePositive;
using models_detail::ParallelFor;
using models_detail::ProgressCounter;
using models_detail::Shuffle;
using models_detail::UsableFolds;
using models_detail::WeightVectors;


// ---- Parallel tasks -----------------------------------------------------------------------------

// The first failure in task order, so the reported error is deterministic too.
Status FirstError(const std::vector<Status>& statuses) {
  for (const Status& s : statuses) {
    if (!s) return s;
  }
  return {};
}

// Symmetric n x n chi^2 distances per block, row-major.
std::vector<std::vector<double>> BlockDistances(const KernelSpec& spec, Features x, int threads,
                                                const StageProgressFn& progress = {}) {
  const std::size_t n = x.size();
  const BlockChiSquared chi_squared(spec.block_sizes);
  const std::size_t blocks = spec.block_sizes.size();
  std::vector<std::vector<double>> d(blocks, std::vector<double>(n * n, 0.0));
  ProgressCounter rows(progress, "kernel distances", "rows", n);
  ParallelFor(n, threads, "kernel distances", {}, [&](std::size_t i) {
    std::vector<double> chi2(blocks);
    for (std::size_t j = i + 1; j < n; ++j) {
      chi_squared(x[i], x[j], chi2);
      for (std::size_t b = 0; b < blocks; ++b) d[b][i * n + j] = chi2[b];
    }
    rows.Tick();
  });
  for (std::size_t b = 0; b < blocks; ++b) {
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) d[b][j * n + i] = d[b][i * n + j];
    }
  }
  return d;
}

// Zhang et al. 2007: gamma_b = 1 / mean chi2_b over the n(n-1)/2 training pairs.
Result<std::vector<double>> MeanDistanceGammas(const std::vector<std::vector<double>>& d,
                                               std::size_t n) {
  if (n < 2) {
    return MakeError(ErrorCode::kInvalidArgument, "the default gammas need at least 2 samples");
  }
  std::vector<double> gammas;
  for (std::size_t b = 0; b < d.size(); ++b) {
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t j = i + 1; j < n; ++j) sum += d[b][i * n + j];
    }
    const double mean = sum / (static_cast<double>(n) * static_cast<double>(n - 1) / 2.0);
    if (!(mean > 0.0)) {
      return MakeError(ErrorCode::kFailedPrecondition,
                       "kernel block " + std::to_string(b) + " is the same in every sample");
    }
    gammas.push_back(1.0 / mean);
  }
  return gammas;
}

// ---- Grouped folds ------------------------------------------------------------------------------

// Groups numbered in order of first appearance.
struct GroupTable {
  std::vector<int> label;                         // per group
  std::vector<std::size_t> size;                  // samples per group
  std::vector<std::size_t> of_sample;             // group of each sample
  std::map<int, std::vector<std::size_t>> of_class;  // the groups of each label, ascending
};

Result<GroupTable> CollectGroups(std::span<const int> labels, std::span<const int> groups) {
  GroupTable t;
  std::map<int, std::size_t> index_of;
  for (std::size_t s = 0; s < labels.size(); ++s) {
    if (labels[s] < 0) return MakeError(ErrorCode::kInvalidArgument, "labels must be >= 0");
    auto [it, added] = index_of.try_emplace(groups[s], t.label.size());
    if (added) {
      t.label.push_back(labels[s]);
      t.size.push_back(0);
    } else if (t.label[it->second] != labels[s]) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "group " + std::to_string(groups[s]) + " holds two classes");
    }
    ++t.size[it->second];
    t.of_sample.push_back(it->second);
  }
  for (std::size_t g = 0; g < t.label.size(); ++g) t.of_class[t.label[g]].push_back(g);
  return t;
}

// Greedy: each of one class's groups goes to the fold with the fewest samples of that class, then
// the fewest samples overall, then the lowest index. With at least `folds` groups the first ones
// land in distinct folds, so every fold holds every class.
void DealGroups(std::span<const std::size_t> members, std::span<const std::size_t> group_size,
                std::vector<std::size_t>& fold_size, std::vector<int>& fold_of_group) {
  std::vector<std::size_t> class_size(fold_size.size(), 0);
  for (std::size_t g : members) {
    std::size_t best = 0;
    for (std::size_t f = 1; f < fold_size.size(); ++f) {
      if (std::tie(class_size[f], fold_size[f]) < std::tie(class_size[best], fold_size[best])) best = f;
    }
    fold_of_group[g] = static_cast<int>(best);
    class_size[best] += group_size[g];
    fold_size[best] += group_size[g];
  }
}

// ---- libsvm glue --------------------------------------------------------------------------------

struct LibsvmModelDeleter {
  void operator()(svm_model* m) const { svm_free_and_destroy_model(&m); }
};
using LibsvmModel = std::unique_ptr<svm_model, LibsvmModelDeleter>;

// libsvm's precomputed-kernel rows (its README, "Precomputed Kernels"): row i is
// {0: serial i + 1}, {1: K(i, 0)}, ..., {n: K(i, n - 1)}, {-1}. libsvm looks K(i, j) up as
// row_i[serial of j], so any subset of rows forms a valid sub-problem (a CV fold).
class PrecomputedKernel {
 public:
  explicit PrecomputedKernel(std::size_t n) : n_(n), nodes_(n * (n + 2)) {
    for (std::size_t i = 0; i < n_; ++i) {
      svm_node* row = Row(i);
      row[0] = {0, static_cast<double>(i + 1)};
      for (std::size_t j = 0; j < n_; ++j) row[j + 1].index = static_cast<int>(j + 1);
      row[n_ + 1] = {-1, 0.0};
    }
  }

  void Fill(const KernelSpec& spec, const std::vector<std::vector<double>>& d, int threads) {
    ParallelFor(n_, threads, "kernel matrix", {}, [&](std::size_t i) {
      std::vector<double> chi2(d.size());
      svm_node* row = Row(i);
      for (std::size_t j = 0; j < n_; ++j) {
        for (std::size_t b = 0; b < d.size(); ++b) chi2[b] = d[b][i * n_ + j];
        row[j + 1].value = CombineKernelBlocks(spec, chi2);
      }
    });
  }

  svm_node* Row(std::size_t i) { return nodes_.data() + i * (n_ + 2); }

 private:
  std::size_t n_;
  std::vector<svm_node> nodes_;
};

svm_parameter MakeParameter(double c, const SvmTrainParams& params) {
  svm_parameter p{};
  p.svm_type = C_SVC;
  p.kernel_type = PRECOMPUTED;
  p.cache_size = params.cache_mb;
  p.eps = params.tolerance;
  p.C = c;
  p.shrinking = 1;
  p.probability = 0;  // no rand(): see svm_training.h, "Probabilities"
  return p;
}

// Trains on the given rows (class-sorted, every class present) and checks that libsvm kept the
// classes in order 0..K-1, which all pair indexing below relies on.
Result<LibsvmModel> TrainRows(PrecomputedKernel& kernel, std::span<const std::size_t> rows,
                              std::span<const int> label_at, int num_classes, double c,
                              const SvmTrainParams& params) {
  std::vector<svm_node*> x;
  std::vector<double> y;
  for (std::size_t r : rows) {
    x.push_back(kernel.Row(r));
    y.push_back(static_cast<double>(label_at[r]));
  }
  svm_problem problem{static_cast<int>(rows.size()), y.data(), x.data()};
  const svm_parameter parameter = MakeParameter(c, params);
  if (const char* why = svm_check_parameter(&problem, &parameter)) {
    return MakeError(ErrorCode::kInternal, std::string("libsvm rejected its parameters: ") + why);
  }
  LibsvmModel model(svm_train(&problem, &parameter));
  if (!model) return MakeError(ErrorCode::kInternal, "libsvm returned no model");
  bool in_order = model->nr_class == num_classes;
  for (int k = 0; in_order && k < num_classes; ++k) in_order = model->label[k] == k;
  if (!in_order) return MakeError(ErrorCode::kInternal, "libsvm reordered the classes");
  return model;
}

// ---- Platt scaling ------------------------------------------------------------------------------

using Sigmoid = PlattSigmoid;

// Platt's model p = 1 / (1 + exp(a f + b)) fitted to targets t by cross-entropy.
class PlattObjective {
 public:
  PlattObjective(std::span<const double> f, std::vector<double> t) : f_(f), t_(std::move(t)) {}

  // Written to avoid overflow: log(1 + e^z) for z < 0, z + log(1 + e^-z) otherwise.
  double Value(const Sigmoid& s) const {
    double sum = 0.0;
    for (std::size_t i = 0; i < f_.size(); ++i) {
      const double z = f_[i] * s.a + s.b;
      sum += z >= 0 ? t_[i] * z + std::log1p(std::exp(-z)) : (t_[i] - 1) * z + std::log1p(std::exp(z));
    }
    return sum;
  }

  struct Direction {
    Sigmoid step;
    double descent = 0.0;  // g . step, < 0
  };

  // The Newton direction -(H + sigma I)^-1 g, or nullopt once |g| < eps in both components.
  std::optional<Direction> NewtonStep(const Sigmoid& s) const {
    constexpr double kSigma = 1e-12;  // keeps H strictly positive definite
    constexpr double kEps = 1e-5;
    double h11 = kSigma, h22 = kSigma, h21 = 0.0, g1 = 0.0, g2 = 0.0;
    for (std::size_t i = 0; i < f_.size(); ++i) {
      const double z = f_[i] * s.a + s.b;
      const double e = std::exp(-std::abs(z));
      const double p = z >= 0 ? e / (1 + e) : 1 / (1 + e);  // 1 / (1 + exp(z)), stably
      const double pq = p * (1 - p);
      h11 += f_[i] * f_[i] * pq;
      h22 += pq;
      h21 += f_[i] * pq;
      g1 += f_[i] * (t_[i] - p);
      g2 += t_[i] - p;
    }
    if (std::abs(g1) < kEps && std::abs(g2) < kEps) return std::nullopt;
    const double det = h11 * h22 - h21 * h21;
    const Sigmoid d{-(h22 * g1 - h21 * g2) / det, -(-h21 * g1 + h11 * g2) / det};
    return Direction{d, g1 * d.a + g2 * d.b};
  }

 private:
  std::span<const double> f_;
  std::vector<double> t_;
};

}  // namespace

// Lin, Lin & Weng (2007), "A note on Platt's probabilistic outputs for support vector machines",
// Algorithm 1: Newton's method with backtracking on Platt's smoothed targets
// (N+ + 1) / (N+ + 2) and 1 / (N- + 2). libsvm fits the same model the same way.
PlattSigmoid FitPlattSigmoid(std::span<const double> f, std::span<const char> positive) {
  constexpr int kMaxIterations = 100;
  constexpr double kMinStep = 1e-10;
  const double n1 = static_cast<double>(std::count(positive.begin(), positive.end(), 1));
  const double n0 = static_cast<double>(f.size()) - n1;
  std::vector<double> t(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) t[i] = positive[i] ? (n1 + 1) / (n1 + 2) : 1 / (n0 + 2);
  const PlattObjective objective(f, std::move(t));
  Sigmoid s{0.0, std::log((n0 + 1) / (n1 + 1))};
  double value = objective.Value(s);
  for (int iter = 0; iter < kMaxIterations; ++iter) {
    const auto d = objective.NewtonStep(s);
    if (!d) break;
    double step = 1.0;
    for (; step >= kMinStep; step /= 2) {
      const Sigmoid candidate{s.a + step * d->step.a, s.b + step * d->step.b};
      const double v = objective.Value(candidate);
      if (v < value + 1e-4 * step * d->descent) {  // Armijo sufficient decrease
        s = candidate;
        value = v;
        break;
      }
    }
    if (step < kMinStep) break;  // no decrease along the Newton direction: keep the best so far
  }
  return s;
}

namespace {

// ---- Cross-validation ---------------------------------------------------------------------------

std::size_t NumPairs(int k) { return static_cast<std::size_t>(k) * static_cast<std::size_t>(k - 1) / 2; }

// Samples reordered so that labels ascend (libsvm then numbers the classes 0..K-1), with their
// folds.
struct Problem {
  std::vector<std::size_t> order;  // position -> original sample
  std::vector<int> label_at;       // position -> label
  std::vector<std::size_t> fold_at;
  std::vector<std::vector<std::size_t>> test_rows;   // per fold: its positions, ascending
  std::vector<std::vector<std::size_t>> train_rows;  // per fold: the other positions, ascending
  int num_classes = 0;
};

// Held-out output of one fold model: vote labels and K(K-1)/2 decision values per test row.
struct FoldOutput {
  std::vector<int> predicted;
  std::vector<double> decisions;
};

Result<FoldOutput> RunFold(PrecomputedKernel& kernel, const Problem& problem, std::size_t fold,
                           double c, const SvmTrainParams& params) {
  auto model = TrainRows(kernel, problem.train_rows[fold], problem.label_at, problem.num_classes,
                         c, params);
  if (!model) return std::unexpected(model.error());
  const std::size_t pairs = NumPairs(problem.num_classes);
  FoldOutput out;
  out.decisions.resize(problem.test_rows[fold].size() * pairs);
  for (std::size_t t = 0; t < problem.test_rows[fold].size(); ++t) {
    // libsvm 3.24's svm_predict_values returns the one-vs-one vote winner.
    const double label = svm_predict_values(model->get(), kernel.Row(problem.test_rows[fold][t]),
                                            out.decisions.data() + t * pairs);
    out.predicted.push_back(static_cast<int>(label));
  }
  return out;
}

// Accuracy on each fold for every C at one gamma factor; out[c_index][fold].
Result<std::vector<std::vector<double>>> ScoreCs(PrecomputedKernel& kernel, const Problem& problem,
                                                 const SvmTrainParams& params, ProgressCounter& fits) {
  const std::size_t folds = problem.test_rows.size();
  const std::size_t tasks = params.c_grid.size() * folds;
  std::vector<std::vector<double>> accuracy(params.c_grid.size(), std::vector<double>(folds));
  std::vector<Status> status(tasks);
  ParallelFor(tasks, params.threads, "SVM search", {}, [&](std::size_t task) {
    const std::size_t ci = task / folds;
    const std::size_t fold = task % folds;
    auto out = RunFold(kernel, problem, fold, params.c_grid[ci], params);
    if (!out) {
      status[task] = std::unexpected(out.error());
      return;
    }
    std::size_t correct = 0;
    for (std::size_t t = 0; t < out->predicted.size(); ++t) {
      correct += out->predicted[t] == problem.label_at[problem.test_rows[fold][t]] ? 1 : 0;
    }
    accuracy[ci][fold] = static_cast<double>(correct) / static_cast<double>(out->predicted.size());
    fits.Tick();
  });
  if (auto ok = FirstError(status); !ok) return std::unexpected(ok.error());
  return accuracy;
}

// Held-out decision values of every position (row-major, K(K-1)/2 per position) at one (C, gamma).
Result<std::vector<double>> HeldOutDecisions(PrecomputedKernel& kernel, const Problem& problem,
                                             double c, const SvmTrainParams& params, ProgressCounter& fits) {
  const std::size_t folds = problem.test_rows.size();
  const std::size_t pairs = NumPairs(problem.num_classes);
  std::vector<double> decisions(problem.label_at.size() * pairs);
  std::vector<Status> status(folds);
  ParallelFor(folds, params.threads, "SVM search", {}, [&](std::size_t fold) {
    auto out = RunFold(kernel, problem, fold, c, params);
    if (!out) {
      status[fold] = std::unexpected(out.error());
      return;
    }
    for (std::size_t t = 0; t < problem.test_rows[fold].size(); ++t) {
      std::copy_n(out->decisions.begin() + static_cast<std::ptrdiff_t>(t * pairs), pairs,
                  decisions.begin() + static_cast<std::ptrdiff_t>(problem.test_rows[fold][t] * pairs));
    }
    fits.Tick();
  });
  if (auto ok = FirstError(status); !ok) return std::unexpected(ok.error());
  return decisions;
}

// Pair p = (i, j) is fitted on the held-out samples of classes i (positive: its decision value
// votes for i when > 0) and j, as libsvm's svm_binary_svc_probability does on its own folds.
void FitPairSigmoids(const Problem& problem, const std::vector<double>& decisions, SvmModel& model) {
  const std::size_t pairs = NumPairs(problem.num_classes);
  std::size_t p = 0;
  for (int i = 0; i < problem.num_classes; ++i) {
    for (int j = i + 1; j < problem.num_classes; ++j, ++p) {
      std::vector<double> f;
      std::vector<char> positive;
      for (std::size_t r = 0; r < problem.label_at.size(); ++r) {
        if (problem.label_at[r] != i && problem.label_at[r] != j) continue;
        f.push_back(decisions[r * pairs + p]);
        positive.push_back(problem.label_at[r] == i ? 1 : 0);
      }
      const Sigmoid s = FitPlattSigmoid(f, positive);
      model.prob_a.push_back(s.a);
      model.prob_b.push_back(s.b);
    }
  }
}

// ---- Training steps -----------------------------------------------------------------------------

}  // namespace

namespace models_detail {

Status CheckParams(const SvmTrainParams& params) {
  if (params.c_grid.empty() || params.gamma_factor_grid.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "the C and gamma-factor grids must not be empty");
  }
  for (double c : params.c_grid) {
    if (!IsFinitePositive(c)) return MakeError(ErrorCode::kInvalidArgument, "C must be finite and > 0");
  }
  for (double f : params.gamma_factor_grid) {
    if (!IsFinitePositive(f)) {
      return MakeError(ErrorCode::kInvalidArgument, "gamma factors must be finite and > 0");
    }
  }
  if (params.folds < 2) return MakeError(ErrorCode::kInvalidArgument, "folds must be >= 2");
  if (!IsFinitePositive(params.tolerance) || !IsFinitePositive(params.cache_mb)) {
    return MakeError(ErrorCode::kInvalidArgument, "tolerance and cache_mb must be finite and > 0");
  }
  if (params.threads < 1) return MakeError(ErrorCode::kInvalidArgument, "threads must be >= 1");
  return {};
}

// Labels 0..K-1, all present, K >= 2; returns K.
Result<int> CheckLabels(std::span<const int> labels, std::size_t n, std::size_t groups) {
  if (labels.size() != n || groups != n) {
    return MakeError(ErrorCode::kInvalidArgument, std::to_string(n) + " feature vectors but " +
                                                      std::to_string(labels.size()) + " labels and " +
                                                      std::to_string(groups) + " group ids");
  }
  // INT_MAX guards libsvm's int sample indices.
  if (n > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2)) {
    return MakeError(ErrorCode::kResourceExhausted, "too many samples for libsvm");
  }
  const int max_label = *std::max_element(labels.begin(), labels.end());
  if (*std::min_element(labels.begin(), labels.end()) < 0) {
    return MakeError(ErrorCode::kInvalidArgument, "labels must be >= 0");
  }
  std::vector<int> count(static_cast<std::size_t>(max_label) + 1, 0);
  for (int l : labels) ++count[static_cast<std::size_t>(l)];
  for (std::size_t k = 0; k < count.size(); ++k) {
    if (count[k] == 0) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "class " + std::to_string(k) + " has no samples; labels must be 0..K-1, all present");
    }
  }
  if (count.size() < 2) {
    return MakeError(ErrorCode::kFailedPrecondition, "an SVM needs at least two classes");
  }
  return static_cast<int>(count.size());
}

// Folds: params.folds, or the fewest groups of any class if that is smaller (but >= 2).
Result<int> UsableFolds(std::span<const int> labels, std::span<const int> groups, int num_classes,
                        int wanted) {
  std::vector<std::set<int>> groups_of(static_cast<std::size_t>(num_classes));
  for (std::size_t s = 0; s < labels.size(); ++s) groups_of[static_cast<std::size_t>(labels[s])].insert(groups[s]);
  int folds = wanted;
  for (std::size_t k = 0; k < groups_of.size(); ++k) {
    const int have = static_cast<int>(groups_of[k].size());
    if (have < 2) {
      return MakeError(ErrorCode::kFailedPrecondition,
                       "class " + std::to_string(k) + " has one object instance (group) only; grouped "
                       "cross-validation needs at least two per class");
    }
    folds = std::min(folds, have);
  }
  return folds;
}

}  // namespace models_detail

namespace {

Result<Problem> MakeProblem(std::span<const int> labels, std::span<const int> groups,
                            int num_classes, int folds, std::uint64_t seed) {
  auto fold_of = AssignGroupedFolds(labels, groups, folds, seed);
  if (!fold_of) return std::unexpected(fold_of.error());
  Problem p;
  p.num_classes = num_classes;
  p.order.resize(labels.size());
  std::iota(p.order.begin(), p.order.end(), std::size_t{0});
  std::stable_sort(p.order.begin(), p.order.end(),
                   [&](std::size_t a, std::size_t b) { return labels[a] < labels[b]; });
  p.test_rows.resize(static_cast<std::size_t>(folds));
  p.train_rows.resize(static_cast<std::size_t>(folds));
  for (std::size_t r = 0; r < p.order.size(); ++r) {
    p.label_at.push_back(labels[p.order[r]]);
    p.fold_at.push_back(static_cast<std::size_t>((*fold_of)[p.order[r]]));
    for (std::size_t f = 0; f < p.test_rows.size(); ++f) {
      (f == p.fold_at.back() ? p.test_rows : p.train_rows)[f].push_back(r);
    }
  }
  return p;
}

KernelSpec Scaled(const KernelSpec& base, double factor) {
  KernelSpec s = base;
  for (double& g : s.gammas) g *= factor;
  return s;
}

Result<SvmModel> ExtractModel(const svm_model& m, const Problem& problem, Features features,
                              const KernelSpec& kernel) {
  SvmModel model;
  model.num_classes = m.nr_class;
  model.labels.assign(m.label, m.label + m.nr_class);
  model.kernel = kernel;
  model.num_support_vectors.assign(m.nSV, m.nSV + m.nr_class);
  const auto l = static_cast<std::size_t>(m.l);
  for (std::size_t i = 0; i < l; ++i) {
    // Serial numbers are 1-based positions (PrecomputedKernel).
    const auto position = static_cast<std::size_t>(m.SV[i][0].value) - 1;
    if (position >= problem.order.size()) {
      return MakeError(ErrorCode::kInternal, "libsvm returned an unknown support vector");
    }
    model.support_vectors.push_back(features[problem.order[position]]);
  }
  for (int k = 0; k + 1 < m.nr_class; ++k) model.coefficients.emplace_back(m.sv_coef[k], m.sv_coef[k] + l);
  model.rho.assign(m.rho, m.rho + NumPairs(m.nr_class));
  return model;
}

// Everything the grid search reads: samples in label order with their folds, the chi^2
// distances in that order, and the kernel with its gammas before the factor.
struct TrainingSetup {
  Problem problem;
  std::vector<std::vector<double>> distances;
  KernelSpec base;
};

Result<TrainingSetup> PrepareTraining(Features features, std::span<const int> labels,
                                      std::span<const int> groups, const SvmTrainParams& params) {
  if (auto ok = CheckParams(params); !ok) return std::unexpected(ok.error());
  if (auto ok = ValidateFeatures(features); !ok) return std::unexpected(ok.error());
  if (features.size() > params.max_samples) {
    return MakeError(ErrorCode::kResourceExhausted, std::to_string(features.size()) + " samples, more than "
                                                        "max_samples = " + std::to_string(params.max_samples));
  }
  auto num_classes = CheckLabels(labels, features.size(), groups.size());
  if (!num_classes) return std::unexpected(num_classes.error());
  auto layout = ResolveKernelLayout(params.kernel, features[0].size());
  if (!layout) return std::unexpected(layout.error());
  auto folds = UsableFolds(labels, groups, *num_classes, params.folds);
  if (!folds) return std::unexpected(folds.error());
  auto problem = MakeProblem(labels, groups, *num_classes, *folds, params.seed);
  if (!problem) return std::unexpected(problem.error());
  std::vector<std::vector<float>> sorted;
  for (std::size_t i : problem->order) sorted.push_back(features[i]);
  TrainingSetup setup{std::move(*problem), BlockDistances(*layout, sorted, params.threads, params.progress), *layout};
  if (setup.base.gammas.empty()) {
    auto gammas = MeanDistanceGammas(setup.distances, features.size());
    if (!gammas) return std::unexpected(gammas.error());
    setup.base.gammas = std::move(*gammas);
  }
  return setup;
}

}  // namespace

namespace models_detail {

// The weight vectors to try: params.weight_grid normalised, or the base spec's own weights.
Result<std::vector<std::vector<double>>> WeightVectors(const KernelSpec& base, const SvmTrainParams& params) {
  if (params.weight_grid.empty()) return std::vector<std::vector<double>>{base.weights};
  std::vector<std::vector<double>> out;
  for (std::vector<double> w : params.weight_grid) {
    if (w.size() != base.weights.size()) {
      return MakeError(ErrorCode::kInvalidArgument, "weight_grid entry has " + std::to_string(w.size()) + " weights for " +
                                                        std::to_string(base.weights.size()) + " kernel blocks (one weight per block)");
    }
    double sum = 0.0;
    for (double v : w) {
      if (!std::isfinite(v) || v < 0.0) return MakeError(ErrorCode::kInvalidArgument, "weight_grid weights must be finite and >= 0");
      sum += v;
    }
    if (!(sum > 0.0)) return MakeError(ErrorCode::kInvalidArgument, "a weight_grid entry sums to 0");
    for (double& v : w) v /= sum;
    out.push_back(std::move(w));
  }
  return out;
}

}  // namespace models_detail

namespace {

KernelSpec Weighted(const KernelSpec& base, const std::vector<double>& weights, double factor) {
  KernelSpec s = Scaled(base, factor);
  s.weights = weights;
  return s;
}

// Weights major, then gamma factor, C minor; one kernel matrix per (weights, gamma factor).
Result<std::vector<GridPointScore>> SearchGrid(PrecomputedKernel& kernel, const TrainingSetup& setup,
                                               const SvmTrainParams& params, ProgressCounter& fits) {
  auto weight_vectors = WeightVectors(setup.base, params);
  if (!weight_vectors) return std::unexpected(weight_vectors.error());
  std::vector<GridPointScore> grid;
  for (const std::vector<double>& weights : *weight_vectors) {
    for (double factor : params.gamma_factor_grid) {
      kernel.Fill(Weighted(setup.base, weights, factor), setup.distances, params.threads);
      auto accuracy = ScoreCs(kernel, setup.problem, params, fits);
      if (!accuracy) return std::unexpected(accuracy.error());
      for (std::size_t ci = 0; ci < params.c_grid.size(); ++ci) {
        const auto& per_fold = (*accuracy)[ci];
        const double mean = std::accumulate(per_fold.begin(), per_fold.end(), 0.0) /
                            static_cast<double>(per_fold.size());
        grid.push_back({params.c_grid[ci], factor, weights, mean, per_fold});
      }
    }
  }
  return grid;
}

// The final model on all samples at the chosen point, with Platt sigmoids from its held-out folds,
// whose decision values (in input order) go to `held_out`.
Result<SvmModel> FitChosen(PrecomputedKernel& kernel, const TrainingSetup& setup, Features features,
                           const GridPointScore& chosen, const SvmTrainParams& params, ProgressCounter& fits,
                           std::vector<double>& held_out) {
  const KernelSpec spec = Weighted(setup.base, chosen.weights, chosen.gamma_factor);
  kernel.Fill(spec, setup.distances, params.threads);
  auto decisions = HeldOutDecisions(kernel, setup.problem, chosen.c, params, fits);
  if (!decisions) return std::unexpected(decisions.error());
  std::vector<std::size_t> all(features.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  auto trained = TrainRows(kernel, all, setup.problem.label_at, setup.problem.num_classes, chosen.c,
                           params);
  if (!trained) return std::unexpected(trained.error());
  fits.Tick();
  auto model = ExtractModel(**trained, setup.problem, features, spec);
  if (!model) return std::unexpected(model.error());
  FitPairSigmoids(setup.problem, *decisions, *model);
  const std::size_t pairs = NumPairs(setup.problem.num_classes);
  held_out.assign(decisions->size(), 0.0);
  for (std::size_t r = 0; r < setup.problem.order.size(); ++r) {
    std::copy_n(decisions->begin() + static_cast<std::ptrdiff_t>(r * pairs), pairs,
                held_out.begin() + static_cast<std::ptrdiff_t>(setup.problem.order[r] * pairs));
  }
  return model;
}

// ---- Prediction glue ----------------------------------------------------------------------------
}  // namespace

// ---- Public: kernel -----------------------------------------------------------------------------

Result<KernelSpec> ResolveKernelSpec(const KernelSpec& layout, Features features) {
  if (auto ok = ValidateFeatures(features); !ok) return std::unexpected(ok.error());
  auto spec = ResolveKernelLayout(layout, features[0].size());
  if (!spec || !spec->gammas.empty()) return spec;
  auto gammas = MeanDistanceGammas(BlockDistances(*spec, features, 1), features.size());
  if (!gammas) return std::unexpected(gammas.error());
  spec->gammas = std::move(*gammas);
  return spec;
}

// ---- Public: folds ------------------------------------------------------------------------------

Result<std::vector<int>> AssignGroupedFolds(std::span<const int> labels, std::span<const int> groups,
                                            int folds, std::uint64_t seed) {
  if (labels.empty() || labels.size() != groups.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "fold assignment needs one group per label");
  }
  if (folds < 2) return MakeError(ErrorCode::kInvalidArgument, "folds must be >= 2");
  auto table = CollectGroups(labels, groups);
  if (!table) return std::unexpected(table.error());
  const auto k = static_cast<std::size_t>(folds);
  std::mt19937_64 rng(seed);
  std::vector<std::size_t> fold_size(k, 0);
  std::vector<int> fold_of_group(table->label.size(), 0);
  for (auto& [label, members] : table->of_class) {
    if (members.size() < k) {
      return MakeError(ErrorCode::kFailedPrecondition,
                       "class " + std::to_string(label) + " has " + std::to_string(members.size()) +
                           " groups, fewer than " + std::to_string(k) + " folds");
    }
    Shuffle(members, rng);
    DealGroups(members, table->size, fold_size, fold_of_group);
  }
  std::vector<int> fold(labels.size());
  for (std::size_t s = 0; s < labels.size(); ++s) fold[s] = fold_of_group[table->of_sample[s]];
  return fold;
}

// ---- Public: training ---------------------------------------------------------------------------

// Best mean accuracy; ties to the smaller C, then the gamma factor nearest 1, then the smaller.
std::size_t ChooseGridPoint(std::span<const GridPointScore> grid) {
  const auto key = [&](std::size_t i) {
    return std::make_tuple(-grid[i].mean_accuracy, grid[i].c, std::abs(std::log(grid[i].gamma_factor)),
                           grid[i].gamma_factor);
  };
  std::size_t best = 0;
  for (std::size_t i = 1; i < grid.size(); ++i) {
    if (key(i) < key(best)) best = i;
  }
  return best;
}

Result<TrainedSvm> TrainSvmWithReport(Features features, std::span<const int> labels,
                                      std::span<const int> groups, const SvmTrainParams& params) {
  auto setup = PrepareTraining(features, labels, groups, params);
  if (!setup) return std::unexpected(setup.error());
  TrainedSvm out;
  out.report.folds = static_cast<int>(setup->problem.test_rows.size());
  out.report.fold_of_sample.resize(features.size());
  for (std::size_t r = 0; r < setup->problem.order.size(); ++r) {
    out.report.fold_of_sample[setup->problem.order[r]] = static_cast<int>(setup->problem.fold_at[r]);
  }
  out.report.base_gammas = setup->base.gammas;
  PrecomputedKernel kernel(features.size());
  // Every (weights, gamma factor, C) point is one fit per fold; the chosen one is fitted again on
  // each fold (held-out decisions for Platt) and once on everything.
  const std::size_t weight_count = params.weight_grid.empty() ? 1 : params.weight_grid.size();
  const std::size_t folds = setup->problem.test_rows.size();
  ProgressCounter fits(params.progress, "SVM search", "fits",
                       weight_count * params.gamma_factor_grid.size() * params.c_grid.size() * folds + folds + 1);
  auto grid = SearchGrid(kernel, *setup, params, fits);
  if (!grid) return std::unexpected(grid.error());
  out.report.grid = std::move(*grid);
  out.report.chosen = ChooseGridPoint(out.report.grid);
  auto model =
      FitChosen(kernel, *setup, features, out.report.grid[out.report.chosen], params, fits, out.held_out_decisions);
  if (!model) return std::unexpected(model.error());
  out.model = std::move(*model);
  return out;
}

Result<SvmModel> TrainSvm(Features features, std::span<const int> labels, std::span<const int> groups,
                          const SvmTrainParams& params) {
  auto trained = TrainSvmWithReport(features, labels, groups, params);
  if (!trained) return std::unexpected(trained.error());
  return std::move(trained->model);
}

namespace {
void DiscardLibsvmMessage(const char* /*message*/) {}
}  // namespace

void SilenceLibsvmOutput() { svm_set_print_string_function(&DiscardLibsvmMessage); }

}  // namespace gsh
