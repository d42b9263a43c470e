#include "gsh/linear_svm.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <random>
#include <string>
#include <utility>

#include "parallel.h"
#include "svm_common.h"

namespace gsh {
namespace {

using Features = std::span<const std::vector<float>>;
using RowMatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using models_detail::IsFinitePositive;
using models_detail::ParallelFor;
using models_detail::ProgressCounter;

std::unexpected<Error> Invalid(const std::string& why) { return MakeError(ErrorCode::kInvalidArgument, why); }

// ---- Inputs -------------------------------------------------------------------------------------

Status CheckParams(const SvmTrainParams& params, const LinearSvmParams& linear) {
  if (auto ok = models_detail::CheckParams(params); !ok) return ok;
  if (linear.landmarks < 1) return Invalid("the linear SVM needs at least one landmark");
  if (!IsFinitePositive(linear.tolerance)) return Invalid("linear SVM tolerance must be > 0");
  if (linear.max_epochs < 1) return Invalid("linear SVM max_epochs must be >= 1");
  return {};
}

// Block sizes (default: one block) and the weight vectors to try, each normalised to sum 1; the
// given gammas checked (or none).
struct Layout {
  KernelSpec spec;
  std::vector<std::vector<double>> weight_grid;
};

Result<Layout> ResolveLayout(const SvmTrainParams& params, std::size_t dim) {
  auto spec = ResolveKernelLayout(params.kernel, dim);
  if (!spec) return std::unexpected(spec.error());
  auto grid = models_detail::WeightVectors(*spec, params);
  if (!grid) return std::unexpected(grid.error());
  return Layout{std::move(*spec), std::move(*grid)};
}

// ---- Landmarks and distances --------------------------------------------------------------------

// m samples drawn by the seed (every sample when n <= m), ordered by class then index, so that
// the model's support vectors come grouped by class as SvmModel's layout asks.
std::vector<std::size_t> ChooseLandmarks(std::span<const int> labels, std::size_t m, std::uint64_t seed) {
  std::vector<std::size_t> order(labels.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  if (order.size() > m) {
    std::mt19937_64 rng(seed ^ 0x6c616e646d61726bULL);  // "landmark"
    for (std::size_t i = 0; i < m; ++i) {
      std::uniform_int_distribution<std::size_t> pick(i, order.size() - 1);
      std::swap(order[i], order[pick(rng)]);
    }
    order.resize(m);
  }
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return std::make_pair(labels[a], a) < std::make_pair(labels[b], b); });
  return order;
}

// Per block, the n x m chi^2 distances of every sample to every landmark, in row chunks on the
// worker threads.
Result<std::vector<Eigen::MatrixXf>> LandmarkDistances(Features features, const std::vector<std::vector<float>>& landmarks,
                                                       const std::vector<int>& block_sizes, int threads,
                                                       const StageProgressFn& progress) {
  constexpr std::size_t kChunk = 128;
  const std::size_t n = features.size();
  const auto m = static_cast<Eigen::Index>(landmarks.size());
  std::vector<Eigen::MatrixXf> d(block_sizes.size(), Eigen::MatrixXf(static_cast<Eigen::Index>(n), m));
  const std::size_t chunks = (n + kChunk - 1) / kChunk;
  std::vector<Status> status(chunks);
  const StageProgressFn rows = [&](const StageProgress& p) {
    if (progress) progress({"kernel distances", std::min(n, p.done * kChunk), n, "rows"});
  };
  ParallelFor(chunks, threads, "kernel distances", rows, [&](std::size_t c) {
    const std::size_t start = c * kChunk;
    const std::size_t count = std::min(kChunk, n - start);
    auto part = ChiSquaredBlockDistances(block_sizes, features.subspan(start, count), landmarks);
    if (!part) {
      status[c] = std::unexpected(part.error());
      return;
    }
    for (std::size_t b = 0; b < d.size(); ++b) {
      d[b].middleRows(static_cast<Eigen::Index>(start), static_cast<Eigen::Index>(count)) = (*part)[b];
    }
  });
  for (const Status& s : status) {
    if (!s) return std::unexpected(s.error());
  }
  return d;
}

// 1 / the mean chi^2_b over the sample-landmark pairs, a landmark's pair with itself left out.
Result<std::vector<double>> BaseGammas(const std::vector<Eigen::MatrixXf>& d, std::size_t self_pairs) {
  std::vector<double> gammas;
  for (std::size_t b = 0; b < d.size(); ++b) {
    const double pairs = static_cast<double>(d[b].size()) - static_cast<double>(self_pairs);
    const double mean = pairs > 0 ? d[b].cast<double>().sum() / pairs : 0.0;
    if (!(mean > 0.0) || !std::isfinite(mean)) {
      return MakeError(ErrorCode::kFailedPrecondition,
                       "kernel block " + std::to_string(b) + " has the same values in every sample");
    }
    gammas.push_back(1.0 / mean);
  }
  return gammas;
}

// ---- Nystrom features ---------------------------------------------------------------------------

KernelSpec SpecAt(const std::vector<int>& block_sizes, const std::vector<double>& weights,
                  const std::vector<double>& base_gammas, double factor) {
  KernelSpec spec{block_sizes, weights, base_gammas};
  for (double& g : spec.gammas) g *= factor;
  return spec;
}

// K(x_i, l_j) = sum_b w_b exp(-gamma_b chi2_b) of the listed rows, from the stored distances.
RowMatrixF KernelRows(const std::vector<Eigen::MatrixXf>& d, std::span<const std::size_t> rows, const KernelSpec& spec) {
  const Eigen::Index m = d[0].cols();
  RowMatrixF k = RowMatrixF::Zero(static_cast<Eigen::Index>(rows.size()), m);
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const auto i = static_cast<Eigen::Index>(rows[r]);
    for (Eigen::Index j = 0; j < m; ++j) {
      double v = 0.0;
      for (std::size_t b = 0; b < d.size(); ++b) v += spec.weights[b] * std::exp(-spec.gammas[b] * d[b](i, j));
      k(static_cast<Eigen::Index>(r), j) = static_cast<float>(v);
    }
  }
  return k;
}

// T = U_r diag(lambda_r)^-1/2 of K_LL (m x r), over the eigenvalues above 1e-6 of the largest.
Result<Eigen::MatrixXd> NystromTransform(const std::vector<Eigen::MatrixXf>& d, std::span<const std::size_t> landmark_rows,
                                         const KernelSpec& spec) {
  Eigen::MatrixXd kll = KernelRows(d, landmark_rows, spec).cast<double>();
  kll = 0.5 * (kll + kll.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(kll);
  if (eigen.info() != Eigen::Success) return MakeError(ErrorCode::kInternal, "Nystrom: eigendecomposition failed");
  const Eigen::VectorXd& lambda = eigen.eigenvalues();  // ascending
  const double floor = 1e-6 * lambda.maxCoeff();  // kernel values are floats
  std::vector<Eigen::Index> kept;
  for (Eigen::Index i = lambda.size() - 1; i >= 0; --i) {
    if (lambda(i) > floor && lambda(i) > 0.0) kept.push_back(i);
  }
  if (kept.empty()) return MakeError(ErrorCode::kFailedPrecondition, "Nystrom: the landmarks' kernel matrix is zero");
  Eigen::MatrixXd t(kll.rows(), static_cast<Eigen::Index>(kept.size()));
  for (std::size_t c = 0; c < kept.size(); ++c) {
    t.col(static_cast<Eigen::Index>(c)) = eigen.eigenvectors().col(kept[c]) / std::sqrt(lambda(kept[c]));
  }
  return t;
}

// phi(x_i) = T^T k_L(x_i) for the listed rows, |rows| x r, in row chunks on the worker threads.
RowMatrixF NystromFeatures(const std::vector<Eigen::MatrixXf>& d, std::span<const std::size_t> rows, const KernelSpec& spec,
                           const Eigen::MatrixXd& t, int threads) {
  constexpr std::size_t kChunk = 256;
  const Eigen::MatrixXf tf = t.cast<float>();
  RowMatrixF phi(static_cast<Eigen::Index>(rows.size()), tf.cols());
  const std::size_t chunks = (rows.size() + kChunk - 1) / kChunk;
  ParallelFor(chunks, threads, "features", {}, [&](std::size_t c) {
    const std::size_t start = c * kChunk;
    const std::size_t count = std::min(kChunk, rows.size() - start);
    const RowMatrixF k = KernelRows(d, rows.subspan(start, count), spec);
    phi.middleRows(static_cast<Eigen::Index>(start), static_cast<Eigen::Index>(count)).noalias() = k * tf;
  });
  return phi;
}

// ---- One machine: L2-regularised squared-hinge SVM, dual coordinate descent ---------------------

double Dot(const RowMatrixF& x, Eigen::Index row, const std::vector<double>& w) {
  const float* xi = x.row(row).data();
  double sum = w.back();  // the bias feature, 1
  for (std::size_t j = 0; j + 1 < w.size(); ++j) sum += static_cast<double>(xi[j]) * w[j];
  return sum;
}

// A machine's state over its training rows: dual variables alpha and w = sum_i alpha_i y_i x_i
// (bias last). Kept from one C to the next larger one: alpha stays feasible (alpha >= 0), so the
// solver starts near the answer.
struct Machine {
  std::vector<double> alpha;
  std::vector<double> w;
};

// Hsieh et al. (2008), Algorithm 3 with liblinear's shrinking: a variable at its bound (alpha = 0)
// whose gradient exceeds the last pass's largest projected gradient is left out of the passes
// until the active ones have converged; then every variable is checked once more.
void Solve(const RowMatrixF& x, std::span<const std::size_t> rows, std::span<const char> positive, double c,
           const LinearSvmParams& linear, std::mt19937_64& rng, Machine& machine) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const std::size_t n = rows.size();
  const double diag = 0.5 / c;
  std::vector<double> qd(n);
  for (std::size_t i = 0; i < n; ++i) qd[i] = x.row(static_cast<Eigen::Index>(rows[i])).cast<double>().squaredNorm() + 1.0 + diag;
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::size_t active = n;
  double pg_max_old = kInf;  // (no upper bound on alpha: only the lower one shrinks)
  for (int epoch = 0; epoch < linear.max_epochs; ++epoch) {
    for (std::size_t i = 0; i + 1 < active; ++i) {
      std::uniform_int_distribution<std::size_t> pick(i, active - 1);
      std::swap(order[i], order[pick(rng)]);
    }
    double pg_max = -kInf, pg_min = kInf;
    for (std::size_t s = 0; s < active; ++s) {
      const std::size_t i = order[s];
      const auto row = static_cast<Eigen::Index>(rows[i]);
      const double y = positive[i] ? 1.0 : -1.0;
      double& a = machine.alpha[i];
      const double g = y * Dot(x, row, machine.w) - 1.0 + diag * a;
      double pg = g;
      if (a == 0.0) {
        if (g > pg_max_old) {  // at its bound and pushed further: shrink
          --active;
          std::swap(order[s], order[active]);
          --s;
          continue;
        }
        pg = std::min(g, 0.0);
      }
      pg_max = std::max(pg_max, pg);
      pg_min = std::min(pg_min, pg);
      if (std::abs(pg) <= 1e-12) continue;
      const double next = std::max(a - g / qd[i], 0.0);
      const double step = (next - a) * y;
      a = next;
      const float* xi = x.row(row).data();
      for (std::size_t j = 0; j + 1 < machine.w.size(); ++j) machine.w[j] += step * static_cast<double>(xi[j]);
      machine.w.back() += step;
    }
    if (pg_max - pg_min <= linear.tolerance) {
      if (active == n) break;
      active = n;  // converged on the active set: check every variable once more
      pg_max_old = kInf;
      continue;
    }
    pg_max_old = pg_max <= 0.0 ? kInf : pg_max;
  }
}

// Every class against the rest on `train` rows, for each C of `cs` (ascending), decision values of
// `test` rows: out[ci][t * K + c].
std::vector<std::vector<double>> OneVsRestDecisions(const RowMatrixF& x, std::span<const int> labels,
                                                    std::span<const std::size_t> train, std::span<const std::size_t> test,
                                                    int num_classes, std::span<const double> cs, const LinearSvmParams& linear,
                                                    std::uint64_t seed, std::vector<Machine>* final_machines = nullptr) {
  const auto k = static_cast<std::size_t>(num_classes);
  std::vector<std::vector<double>> out(cs.size(), std::vector<double>(test.size() * k));
  std::vector<Machine> machines(k);
  for (std::size_t c = 0; c < k; ++c) {
    std::vector<char> positive(train.size());
    for (std::size_t i = 0; i < train.size(); ++i) positive[i] = labels[train[i]] == static_cast<int>(c) ? 1 : 0;
    Machine& m = machines[c];
    m.alpha.assign(train.size(), 0.0);
    m.w.assign(static_cast<std::size_t>(x.cols()) + 1, 0.0);
    std::mt19937_64 rng(seed * 1000003ULL + c);
    for (std::size_t ci = 0; ci < cs.size(); ++ci) {
      Solve(x, train, positive, cs[ci], linear, rng, m);
      for (std::size_t t = 0; t < test.size(); ++t) out[ci][t * k + c] = Dot(x, static_cast<Eigen::Index>(test[t]), m.w);
    }
  }
  if (final_machines != nullptr) *final_machines = std::move(machines);
  return out;
}

std::size_t ArgMax(const double* f, std::size_t k) { return static_cast<std::size_t>(std::max_element(f, f + k) - f); }

// ---- Search -------------------------------------------------------------------------------------

// Whole objects of each class, drawn by the seed, until the class has its share of `cap` samples
// (and at least `folds` objects); every sample when cap is 0 or not below n.
std::vector<std::size_t> SearchSubset(std::span<const int> labels, std::span<const int> groups, int num_classes,
                                      std::size_t cap, int folds, std::uint64_t seed) {
  std::vector<std::size_t> all(labels.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  if (cap == 0 || cap >= labels.size()) return all;
  std::vector<std::map<int, std::vector<std::size_t>>> members(static_cast<std::size_t>(num_classes));
  for (std::size_t i = 0; i < labels.size(); ++i) members[static_cast<std::size_t>(labels[i])][groups[i]].push_back(i);
  std::mt19937_64 rng(seed ^ 0x7365617263680000ULL);  // "search"
  std::vector<std::size_t> subset;
  for (const auto& of_class : members) {
    std::vector<const std::vector<std::size_t>*> objects;
    std::size_t class_size = 0;
    for (const auto& [group, rows] : of_class) {
      objects.push_back(&rows);
      class_size += rows.size();
    }
    std::shuffle(objects.begin(), objects.end(), rng);
    const std::size_t quota = class_size * cap / labels.size();
    std::size_t taken = 0;
    for (std::size_t g = 0; g < objects.size() && (taken < quota || g < static_cast<std::size_t>(folds)); ++g) {
      subset.insert(subset.end(), objects[g]->begin(), objects[g]->end());
      taken += objects[g]->size();
    }
  }
  std::sort(subset.begin(), subset.end());
  return subset;
}

// Rows of `members` in fold f (test) and not (train).
std::pair<std::vector<std::size_t>, std::vector<std::size_t>> Split(std::span<const std::size_t> members,
                                                                      std::span<const int> fold_of_member, int f) {
  std::pair<std::vector<std::size_t>, std::vector<std::size_t>> out;
  for (std::size_t i = 0; i < members.size(); ++i) (fold_of_member[i] == f ? out.second : out.first).push_back(members[i]);
  return out;
}

// One grid point's (weights, gamma factor) fold accuracies for every C. `phi` holds the features
// of the subset's members in their order (row i = member i).
std::vector<std::vector<double>> ScoreCs(const RowMatrixF& phi, std::span<const int> member_labels,
                                         std::span<const int> member_fold, int folds, int num_classes,
                                         std::span<const double> cs_ascending, const LinearSvmParams& linear,
                                         std::uint64_t seed, int threads, ProgressCounter& fits) {
  std::vector<std::size_t> rows(phi.rows());
  std::iota(rows.begin(), rows.end(), std::size_t{0});
  std::vector<std::vector<double>> accuracy(cs_ascending.size(), std::vector<double>(static_cast<std::size_t>(folds)));
  ParallelFor(static_cast<std::size_t>(folds), threads, "folds", {}, [&](std::size_t f) {
    const auto [train, test] = Split(rows, member_fold, static_cast<int>(f));
    const auto decisions =
        OneVsRestDecisions(phi, member_labels, train, test, num_classes, cs_ascending, linear, seed + f);
    const auto k = static_cast<std::size_t>(num_classes);
    for (std::size_t ci = 0; ci < cs_ascending.size(); ++ci) {
      std::size_t correct = 0;
      for (std::size_t t = 0; t < test.size(); ++t) {
        correct += static_cast<int>(ArgMax(&decisions[ci][t * k], k)) == member_labels[test[t]] ? 1 : 0;
      }
      accuracy[ci][f] = test.empty() ? 0.0 : static_cast<double>(correct) / static_cast<double>(test.size());
    }
    for (std::size_t ci = 0; ci < cs_ascending.size(); ++ci) fits.Tick();
  });
  return accuracy;
}

// Everything the grid and the final fit share: the checked inputs, the folds over every sample,
// the landmarks and every sample's distances to them, and the base gammas.
struct LinearSetup {
  int num_classes = 0;
  int folds = 0;
  std::vector<int> fold_of;
  Layout layout;
  std::vector<std::size_t> landmark_rows;
  std::vector<std::vector<float>> landmarks;
  std::vector<Eigen::MatrixXf> distances;
  std::vector<double> base_gammas;
};

Result<LinearSetup> PrepareLinear(Features features, std::span<const int> labels, std::span<const int> groups,
                                  const SvmTrainParams& params, const LinearSvmParams& linear) {
  if (auto ok = CheckParams(params, linear); !ok) return std::unexpected(ok.error());
  if (auto ok = ValidateFeatures(features); !ok) return std::unexpected(ok.error());
  LinearSetup setup;
  Result<int> num_classes = models_detail::CheckLabels(labels, features.size(), groups.size());
  if (!num_classes) return std::unexpected(num_classes.error());
  setup.num_classes = *num_classes;
  Result<Layout> layout = ResolveLayout(params, features[0].size());
  if (!layout) return std::unexpected(layout.error());
  setup.layout = std::move(*layout);
  // Folds over every sample (for the Platt fits and the report), as the exact path makes them.
  Result<int> folds = models_detail::UsableFolds(labels, groups, setup.num_classes, params.folds);
  if (!folds) return std::unexpected(folds.error());
  setup.folds = *folds;
  Result<std::vector<int>> fold_of = AssignGroupedFolds(labels, groups, setup.folds, params.seed);
  if (!fold_of) return std::unexpected(fold_of.error());
  setup.fold_of = std::move(*fold_of);
  setup.landmark_rows = ChooseLandmarks(labels, linear.landmarks, params.seed);
  for (std::size_t i : setup.landmark_rows) setup.landmarks.push_back(features[i]);
  auto distances =
      LandmarkDistances(features, setup.landmarks, setup.layout.spec.block_sizes, params.threads, params.progress);
  if (!distances) return std::unexpected(distances.error());
  setup.distances = std::move(*distances);
  setup.base_gammas = params.kernel.gammas;
  if (setup.base_gammas.empty()) {
    auto g = BaseGammas(setup.distances, setup.landmark_rows.size());
    if (!g) return std::unexpected(g.error());
    setup.base_gammas = std::move(*g);
  }
  return setup;
}

// The grid on a subset of whole objects with folds of its own: every (weights, gamma factor, C)
// point's fold accuracies into `report`, and the chosen point's Nystrom transform (kept as the
// grid goes, so that the final fit does not recompute it).
Result<Eigen::MatrixXd> SearchGrid(const LinearSetup& setup, std::span<const int> labels, std::span<const int> groups,
                                   const SvmTrainParams& params, const LinearSvmParams& linear, ProgressCounter& fits,
                                   SvmTrainingReport& report) {
  const std::vector<std::size_t> subset =
      SearchSubset(labels, groups, setup.num_classes, linear.search_samples, setup.folds, params.seed);
  std::vector<int> subset_labels, subset_groups;
  for (std::size_t i : subset) {
    subset_labels.push_back(labels[i]);
    subset_groups.push_back(groups[i]);
  }
  Result<std::vector<int>> subset_fold = AssignGroupedFolds(subset_labels, subset_groups, setup.folds, params.seed);
  if (!subset_fold) return std::unexpected(subset_fold.error());
  std::vector<std::size_t> c_order(params.c_grid.size());
  std::iota(c_order.begin(), c_order.end(), std::size_t{0});
  std::stable_sort(c_order.begin(), c_order.end(),
                   [&](std::size_t a, std::size_t b) { return params.c_grid[a] < params.c_grid[b]; });
  std::vector<double> cs_ascending;
  for (std::size_t ci : c_order) cs_ascending.push_back(params.c_grid[ci]);
  Eigen::MatrixXd chosen_t;
  for (const std::vector<double>& weights : setup.layout.weight_grid) {
    for (double factor : params.gamma_factor_grid) {
      const KernelSpec spec = SpecAt(setup.layout.spec.block_sizes, weights, setup.base_gammas, factor);
      auto t = NystromTransform(setup.distances, setup.landmark_rows, spec);
      if (!t) return std::unexpected(t.error());
      const RowMatrixF phi = NystromFeatures(setup.distances, subset, spec, *t, params.threads);
      const auto accuracy = ScoreCs(phi, subset_labels, *subset_fold, setup.folds, setup.num_classes, cs_ascending,
                                    linear, params.seed, params.threads, fits);
      const std::size_t first = report.grid.size();
      report.grid.resize(first + params.c_grid.size());
      for (std::size_t s = 0; s < c_order.size(); ++s) {
        const std::vector<double>& per_fold = accuracy[s];
        const double mean = std::accumulate(per_fold.begin(), per_fold.end(), 0.0) / static_cast<double>(per_fold.size());
        report.grid[first + c_order[s]] = {params.c_grid[c_order[s]], factor, weights, mean, per_fold};
      }
      // ChooseGridPoint over a longer grid keeps its answer or takes one of the new points.
      if (ChooseGridPoint(report.grid) >= first) chosen_t = std::move(*t);
    }
  }
  report.chosen = ChooseGridPoint(report.grid);
  return chosen_t;
}

// The model: the landmarks as support vectors, each class's machine w mapped back through T to
// coefficients over them, and one Platt sigmoid per class from the held-out decisions.
SvmModel AssembleModel(const LinearSetup& setup, std::span<const int> labels, const KernelSpec& spec,
                       const Eigen::MatrixXd& t, const std::vector<Machine>& machines,
                       const std::vector<double>& held_out) {
  const auto k = static_cast<std::size_t>(setup.num_classes);
  const std::size_t n = labels.size();
  SvmModel model;
  model.decision = SvmDecision::kOneVsRest;
  model.num_classes = setup.num_classes;
  model.labels.resize(k);
  std::iota(model.labels.begin(), model.labels.end(), 0);
  model.kernel = spec;
  model.support_vectors = setup.landmarks;
  model.num_support_vectors.assign(k, 0);
  for (std::size_t i : setup.landmark_rows) ++model.num_support_vectors[static_cast<std::size_t>(labels[i])];
  for (std::size_t c = 0; c < k; ++c) {
    const Eigen::Map<const Eigen::VectorXd> w(machines[c].w.data(), t.cols());
    const Eigen::VectorXd alpha = t * w;
    model.coefficients.emplace_back(alpha.data(), alpha.data() + alpha.size());
    model.rho.push_back(-machines[c].w.back());
    std::vector<double> f(n);
    std::vector<char> positive(n);
    for (std::size_t i = 0; i < n; ++i) {
      f[i] = held_out[i * k + c];
      positive[i] = labels[i] == static_cast<int>(c) ? 1 : 0;
    }
    const PlattSigmoid s = FitPlattSigmoid(f, positive);
    model.prob_a.push_back(s.a);
    model.prob_b.push_back(s.b);
  }
  return model;
}

}  // namespace

Result<TrainedSvm> TrainLinearSvmWithReport(Features features, std::span<const int> labels, std::span<const int> groups,
                                            const SvmTrainParams& params, const LinearSvmParams& linear) {
  Result<LinearSetup> setup = PrepareLinear(features, labels, groups, params, linear);
  if (!setup) return std::unexpected(setup.error());
  const auto k = static_cast<std::size_t>(setup->num_classes);
  const auto folds = static_cast<std::size_t>(setup->folds);
  const std::size_t points = setup->layout.weight_grid.size() * params.gamma_factor_grid.size();
  ProgressCounter fits(params.progress, "SVM search", "fits", points * params.c_grid.size() * folds + folds + 1);
  TrainedSvm out;
  out.report.folds = setup->folds;
  out.report.fold_of_sample = setup->fold_of;
  out.report.base_gammas = setup->base_gammas;
  Result<Eigen::MatrixXd> t = SearchGrid(*setup, labels, groups, params, linear, fits, out.report);
  if (!t) return std::unexpected(t.error());
  const GridPointScore& chosen = out.report.grid[out.report.chosen];

  // The chosen point on every sample: held-out decisions for the Platt fits, then the final machines.
  const KernelSpec spec = SpecAt(setup->layout.spec.block_sizes, chosen.weights, setup->base_gammas, chosen.gamma_factor);
  std::vector<std::size_t> all(features.size());
  std::iota(all.begin(), all.end(), std::size_t{0});
  const RowMatrixF phi = NystromFeatures(setup->distances, all, spec, *t, params.threads);
  setup->distances.clear();
  const std::vector<double> c_chosen{chosen.c};
  std::vector<double> held_out(features.size() * k);
  std::vector<Machine> machines;
  ParallelFor(folds + 1, params.threads, "fits", {}, [&](std::size_t f) {
    if (f == folds) {  // the final machines, on every sample
      OneVsRestDecisions(phi, labels, all, {}, setup->num_classes, c_chosen, linear, params.seed + 7919, &machines);
    } else {
      const auto [train, test] = Split(all, setup->fold_of, static_cast<int>(f));
      const auto d = OneVsRestDecisions(phi, labels, train, test, setup->num_classes, c_chosen, linear,
                                        params.seed + 104729 + f);
      for (std::size_t i = 0; i < test.size(); ++i) std::copy_n(&d[0][i * k], k, &held_out[test[i] * k]);
    }
    fits.Tick();
  });
  out.model = AssembleModel(*setup, labels, spec, *t, machines, held_out);
  out.held_out_decisions = std::move(held_out);
  if (auto ok = ValidateSvmModel(out.model); !ok) {
    return MakeError(ErrorCode::kInternal, "linear SVM: " + ok.error().message);
  }
  return out;
}

}  // namespace gsh
