#include "gsh/classifier.h"

#include <libsvm/svm.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>

namespace gsh {
namespace {

using Features = std::span<const std::vector<float>>;

std::string Str(std::size_t v) { return std::to_string(v); }

// ---- Input checks -------------------------------------------------------------------------------

Status CheckHistogram(std::span<const float> x, const std::string& what) {
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(x[i]) || x[i] < 0.0f) {
      return MakeError(ErrorCode::kInvalidArgument,
                       what + " entry " + Str(i) + " is negative or not finite (chi^2 needs "
                       "histograms)");
    }
  }
  return {};
}

}  // namespace

Status ValidateFeatures(Features features) {
  if (features.empty()) return MakeError(ErrorCode::kInvalidArgument, "no feature vectors");
  const std::size_t dim = features[0].size();
  if (dim == 0) return MakeError(ErrorCode::kInvalidArgument, "feature vectors are empty");
  for (std::size_t s = 0; s < features.size(); ++s) {
    if (features[s].size() != dim) {
      return MakeError(ErrorCode::kInvalidArgument, "feature vector " + Str(s) + " has " +
                                                        Str(features[s].size()) + " entries, not " +
                                                        Str(dim));
    }
    if (auto ok = CheckHistogram(features[s], "feature vector " + Str(s)); !ok) return ok;
  }
  return {};
}

namespace {

// ---- Kernel -------------------------------------------------------------------------------------

// The same function serves training and prediction, so a training sample's kernel row at
// prediction time equals the one libsvm trained on, bit for bit. Four fixed accumulator lanes and
// no branch let GCC vectorise it (2x on SSE2) while the summation order stays the same on every
// machine. Inputs are >= 0 floats, so a positive x_i + y_i exceeds DBL_MIN, and x_i + y_i = 0
// implies x_i - y_i = 0: dividing by max(x_i + y_i, DBL_MIN) skips exactly the 0/0 terms.
double Chi2(const float* x, const float* y, std::size_t n) {
  constexpr std::size_t kLanes = 4;
  std::array<double, kLanes> acc{};
  const auto term = [&](std::size_t i) {
    const double a = x[i];
    const double b = y[i];
    return (a - b) * (a - b) / std::max(a + b, std::numeric_limits<double>::min());
  };
  std::size_t i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    for (std::size_t j = 0; j < kLanes; ++j) acc[j] += term(i + j);
  }
  for (; i < n; ++i) acc[0] += term(i);
  return (acc[0] + acc[1]) + (acc[2] + acc[3]);
}

}  // namespace

// sum_b w_b exp(-gamma_b chi2_b), the combination chosen in classifier.h.
double CombineKernelBlocks(const KernelSpec& spec, std::span<const double> chi2) {
  double k = 0.0;
  for (std::size_t b = 0; b < spec.weights.size(); ++b) {
    k += spec.weights[b] * std::exp(-spec.gammas[b] * chi2[b]);
  }
  return k;
}

BlockChiSquared::BlockChiSquared(std::span<const int> block_sizes) : start_(block_sizes.size() + 1, 0) {
  for (std::size_t b = 0; b < block_sizes.size(); ++b) {
    start_[b + 1] = start_[b] + static_cast<std::size_t>(block_sizes[b]);
  }
}

void BlockChiSquared::operator()(std::span<const float> x, std::span<const float> y, std::span<double> chi2) const {
  for (std::size_t b = 0; b + 1 < start_.size(); ++b) {
    chi2[b] = Chi2(x.data() + start_[b], y.data() + start_[b], start_[b + 1] - start_[b]);
  }
}

Result<KernelSpec> ResolveKernelLayout(const KernelSpec& layout, std::size_t dim) {
  KernelSpec spec = layout;
  if (spec.block_sizes.empty()) spec.block_sizes = {static_cast<int>(dim)};
  const std::size_t blocks = spec.block_sizes.size();
  std::size_t total = 0;
  for (int size : spec.block_sizes) {
    if (size <= 0) return MakeError(ErrorCode::kInvalidArgument, "kernel block size must be > 0");
    total += static_cast<std::size_t>(size);
  }
  if (total != dim) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel block sizes sum to " + Str(total) +
                                                      ", the features have " + Str(dim) + " entries");
  }
  if (spec.weights.empty()) spec.weights.assign(blocks, 1.0);
  if (spec.weights.size() != blocks) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel has " + Str(blocks) + " blocks but " +
                                                      Str(spec.weights.size()) + " weights");
  }
  double sum = 0.0;
  for (double w : spec.weights) {
    if (!std::isfinite(w) || w < 0.0) {
      return MakeError(ErrorCode::kInvalidArgument, "kernel weights must be finite and >= 0");
    }
    sum += w;
  }
  if (!(sum > 0.0)) return MakeError(ErrorCode::kInvalidArgument, "kernel weights sum to 0");
  for (double& w : spec.weights) w /= sum;
  if (!spec.gammas.empty()) {
    if (spec.gammas.size() != blocks) {
      return MakeError(ErrorCode::kInvalidArgument, "kernel has " + Str(blocks) + " blocks but " +
                                                        Str(spec.gammas.size()) + " gammas");
    }
    for (double g : spec.gammas) {
      if (!(std::isfinite(g) && g > 0.0)) {
        return MakeError(ErrorCode::kInvalidArgument, "kernel gammas must be finite and > 0");
      }
    }
  }
  return spec;
}

namespace {
std::size_t NumPairs(int k) { return static_cast<std::size_t>(k) * static_cast<std::size_t>(k - 1) / 2; }

// ---- Prediction glue ----------------------------------------------------------------------------

std::unexpected<Error> BadModel(const std::string& why) {
  return MakeError(ErrorCode::kInvalidArgument, "SVM model: " + why);
}

Status CheckModelLabels(const SvmModel& model) {
  if (model.num_classes < 2) return BadModel("fewer than two classes");
  const auto k = static_cast<std::size_t>(model.num_classes);
  if (model.labels.size() != k) return BadModel("labels do not match num_classes");
  std::vector<char> seen(k, 0);
  for (int label : model.labels) {
    if (label < 0 || static_cast<std::size_t>(label) >= k || seen[static_cast<std::size_t>(label)]) {
      return BadModel("labels are not a permutation of 0..K-1");
    }
    seen[static_cast<std::size_t>(label)] = 1;
  }
  return {};
}

Status CheckModelKernelShape(const KernelSpec& spec, std::size_t dim) {
  const std::size_t blocks = spec.block_sizes.size();
  if (blocks == 0 || spec.weights.size() != blocks || spec.gammas.size() != blocks) {
    return BadModel("kernel spec is not concrete");
  }
  std::size_t total = 0;
  for (int size : spec.block_sizes) {
    if (size <= 0) return BadModel("kernel block size <= 0");
    total += static_cast<std::size_t>(size);
  }
  if (total != dim) return BadModel("kernel blocks do not cover the support vectors");
  return {};
}

Status CheckSupportVectorShape(const SvmModel& model) {
  if (model.support_vectors.empty()) return BadModel("no support vectors");
  const std::size_t l = model.support_vectors.size();
  if (l > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2)) return BadModel("too large");
  for (const auto& sv : model.support_vectors) {
    if (sv.size() != model.Dimension()) return BadModel("support vectors differ in size");
  }
  if (model.num_support_vectors.size() != model.labels.size()) {
    return BadModel("num_support_vectors does not match K");
  }
  std::size_t sum = 0;
  for (int c : model.num_support_vectors) {
    if (c < 0) return BadModel("negative support vector count");
    sum += static_cast<std::size_t>(c);
  }
  if (sum != l) return BadModel("num_support_vectors does not sum to the support vectors");
  const bool one_vs_rest = model.decision == SvmDecision::kOneVsRest;
  if (model.coefficients.size() != model.labels.size() - (one_vs_rest ? 0 : 1)) {
    return BadModel(one_vs_rest ? "a one-vs-rest model needs K coefficient rows" : "coefficients need K-1 rows");
  }
  for (const auto& row : model.coefficients) {
    if (row.size() != l) return BadModel("a coefficient row does not match the support vectors");
  }
  return {};
}

// Sizes only (O(K^2 + l)); ValidateSvmModel checks the values.
Status CheckModelShape(const SvmModel& model) {
  if (model.decision != SvmDecision::kOneVsOne && model.decision != SvmDecision::kOneVsRest) {
    return BadModel("unknown decision kind");
  }
  if (auto ok = CheckModelLabels(model); !ok) return ok;
  if (auto ok = CheckSupportVectorShape(model); !ok) return ok;
  if (auto ok = CheckModelKernelShape(model.kernel, model.Dimension()); !ok) return ok;
  if (model.decision == SvmDecision::kOneVsRest) {
    const auto k = static_cast<std::size_t>(model.num_classes);
    if (model.rho.size() != k || model.prob_a.size() != k || model.prob_b.size() != k) {
      return BadModel("a one-vs-rest model needs K entries in rho, prob_a and prob_b");
    }
    return {};
  }
  const std::size_t pairs = NumPairs(model.num_classes);
  if (model.rho.size() != pairs || model.prob_a.size() != pairs || model.prob_b.size() != pairs) {
    return BadModel("rho, prob_a and prob_b need K(K-1)/2 entries");
  }
  return {};
}

// A non-owning libsvm view of an SvmModel plus the query's kernel row, in libsvm's precomputed
// form: support vector i is {0: serial i + 1}, the query is {i + 1: K(query, sv_i)}. libsvm's
// predictors only read the model; its pointers are non-const in the C API only.
// K(x, sv_i) for every support vector i: the query's kernel row, computed once per query.
std::vector<double> KernelRowOf(const SvmModel& model, std::span<const float> x) {
  const BlockChiSquared blocks(model.kernel.block_sizes);
  std::vector<double> chi2(model.kernel.block_sizes.size());
  std::vector<double> row(model.support_vectors.size());
  for (std::size_t i = 0; i < row.size(); ++i) {
    blocks(x, model.support_vectors[i], chi2);
    row[i] = CombineKernelBlocks(model.kernel, chi2);
  }
  return row;
}

class LibsvmQuery {
 public:
  LibsvmQuery(const SvmModel& model, const std::vector<double>& kernel_row)
      : sv_nodes_(2 * model.support_vectors.size()),
        sv_(model.support_vectors.size()),
        query_(model.support_vectors.size() + 2) {
    const std::size_t l = sv_.size();
    query_[0] = {0, 0.0};
    for (std::size_t i = 0; i < l; ++i) {
      sv_nodes_[2 * i] = {0, static_cast<double>(i + 1)};
      sv_nodes_[2 * i + 1] = {-1, 0.0};
      sv_[i] = &sv_nodes_[2 * i];
      query_[i + 1] = {static_cast<int>(i + 1), kernel_row[i]};
    }
    query_[l + 1] = {-1, 0.0};
    for (const auto& row : model.coefficients) coef_.push_back(const_cast<double*>(row.data()));
    model_.param.svm_type = C_SVC;  // what prediction reads of the parameters
    model_.param.kernel_type = PRECOMPUTED;
    model_.nr_class = model.num_classes;
    model_.l = static_cast<int>(l);
    model_.SV = sv_.data();
    model_.sv_coef = coef_.data();
    model_.rho = const_cast<double*>(model.rho.data());
    model_.probA = const_cast<double*>(model.prob_a.data());
    model_.probB = const_cast<double*>(model.prob_b.data());
    model_.label = const_cast<int*>(model.labels.data());
    model_.nSV = const_cast<int*>(model.num_support_vectors.data());
  }

  LibsvmQuery(const LibsvmQuery&) = delete;  // model_ points into the members
  LibsvmQuery& operator=(const LibsvmQuery&) = delete;

  const svm_model* Model() const { return &model_; }
  const svm_node* Query() const { return query_.data(); }

 private:
  std::vector<svm_node> sv_nodes_;
  std::vector<svm_node*> sv_;
  std::vector<svm_node> query_;
  std::vector<double*> coef_;
  svm_model model_{};
};

Status CheckQuery(const SvmModel& model, std::span<const float> x) {
  if (auto ok = CheckModelShape(model); !ok) return ok;
  if (x.size() != model.Dimension()) {
    return MakeError(ErrorCode::kInvalidArgument, "feature vector has " + Str(x.size()) +
                                                      " entries, the model expects " +
                                                      Str(model.Dimension()));
  }
  return CheckHistogram(x, "feature vector");
}

}  // namespace

// ---- Public: kernel -----------------------------------------------------------------------------

Result<double> ChiSquaredDistance(std::span<const float> x, std::span<const float> y) {
  if (x.size() != y.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "chi^2 of vectors of sizes " + Str(x.size()) +
                                                      " and " + Str(y.size()));
  }
  if (auto ok = CheckHistogram(x, "first vector"); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckHistogram(y, "second vector"); !ok) return std::unexpected(ok.error());
  return Chi2(x.data(), y.data(), x.size());
}

Status ValidateKernelSpec(const KernelSpec& spec, std::size_t dimension) {
  if (spec.block_sizes.empty()) return MakeError(ErrorCode::kInvalidArgument, "kernel has no blocks");
  if (spec.gammas.size() != spec.block_sizes.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel needs one gamma per block");
  }
  auto resolved = ResolveKernelLayout(spec, dimension);
  if (!resolved) return std::unexpected(resolved.error());
  if (spec.weights.size() != spec.block_sizes.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel needs one weight per block");
  }
  const double sum = std::accumulate(spec.weights.begin(), spec.weights.end(), 0.0);
  if (std::abs(sum - 1.0) > 1e-9) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel weights must sum to 1");
  }
  return {};
}

Result<double> ChiSquaredKernel(const KernelSpec& spec, std::span<const float> x,
                                std::span<const float> y) {
  if (x.size() != y.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel of vectors of different sizes");
  }
  if (auto ok = ValidateKernelSpec(spec, x.size()); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckHistogram(x, "first vector"); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckHistogram(y, "second vector"); !ok) return std::unexpected(ok.error());
  std::vector<double> chi2(spec.block_sizes.size());
  BlockChiSquared(spec.block_sizes)(x, y, chi2);
  return CombineKernelBlocks(spec, chi2);
}

Result<Eigen::MatrixXd> ChiSquaredKernelMatrix(const KernelSpec& spec, Features a, Features b) {
  if (auto ok = ValidateFeatures(a); !ok) return std::unexpected(ok.error());
  if (auto ok = ValidateFeatures(b); !ok) return std::unexpected(ok.error());
  if (a[0].size() != b[0].size()) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel matrix of vectors of different sizes");
  }
  if (auto ok = ValidateKernelSpec(spec, a[0].size()); !ok) return std::unexpected(ok.error());
  const BlockChiSquared blocks(spec.block_sizes);
  std::vector<double> chi2(spec.block_sizes.size());
  Eigen::MatrixXd k(static_cast<Eigen::Index>(a.size()), static_cast<Eigen::Index>(b.size()));
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = 0; j < b.size(); ++j) {
      blocks(a[i], b[j], chi2);
      k(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = CombineKernelBlocks(spec, chi2);
    }
  }
  return k;
}

Result<std::vector<Eigen::MatrixXf>> ChiSquaredBlockDistances(std::span<const int> block_sizes, Features a,
                                                              Features b) {
  if (auto ok = ValidateFeatures(a); !ok) return std::unexpected(ok.error());
  if (auto ok = ValidateFeatures(b); !ok) return std::unexpected(ok.error());
  if (a[0].size() != b[0].size()) {
    return MakeError(ErrorCode::kInvalidArgument, "distances between vectors of different sizes");
  }
  std::size_t total = 0;
  for (int size : block_sizes) {
    if (size <= 0) return MakeError(ErrorCode::kInvalidArgument, "kernel block size <= 0");
    total += static_cast<std::size_t>(size);
  }
  if (block_sizes.empty() || total != a[0].size()) {
    return MakeError(ErrorCode::kInvalidArgument, "kernel blocks do not cover the feature vectors");
  }
  const BlockChiSquared blocks(block_sizes);
  std::vector<double> chi2(block_sizes.size());
  std::vector<Eigen::MatrixXf> d(block_sizes.size(),
                                 Eigen::MatrixXf(static_cast<Eigen::Index>(a.size()), static_cast<Eigen::Index>(b.size())));
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = 0; j < b.size(); ++j) {
      blocks(a[i], b[j], chi2);
      for (std::size_t k = 0; k < chi2.size(); ++k) {
        d[k](static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = static_cast<float>(chi2[k]);
      }
    }
  }
  return d;
}

// ---- Public: prediction -------------------------------------------------------------------------

Status ValidateSvmModel(const SvmModel& model) {
  if (auto ok = CheckModelShape(model); !ok) return ok;
  if (auto ok = ValidateKernelSpec(model.kernel, model.Dimension()); !ok) {
    return MakeError(ErrorCode::kInvalidArgument, "SVM model: " + ok.error().message);
  }
  for (std::size_t i = 0; i < model.support_vectors.size(); ++i) {
    if (auto ok = CheckHistogram(model.support_vectors[i], "SVM model: support vector " + Str(i));
        !ok) {
      return ok;
    }
  }
  const auto finite = [](const std::vector<double>& v) {
    return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
  };
  const bool all_finite = std::all_of(model.coefficients.begin(), model.coefficients.end(), finite) &&
                          finite(model.rho) && finite(model.prob_a) && finite(model.prob_b);
  if (!all_finite) {
    return MakeError(ErrorCode::kInvalidArgument, "SVM model: a coefficient is not finite");
  }
  return {};
}

namespace {

// The K one-vs-rest decision values f_c of a query's kernel row, in `labels` order.
std::vector<double> OneVsRestDecisions(const SvmModel& model, const std::vector<double>& row) {
  std::vector<double> f(model.coefficients.size());
  for (std::size_t c = 0; c < f.size(); ++c) {
    double sum = 0.0;
    for (std::size_t j = 0; j < row.size(); ++j) sum += model.coefficients[c][j] * row[j];
    f[c] = sum - model.rho[c];
  }
  return f;
}

// Decision values from a query's kernel row: K(K-1)/2 pairwise ones, or K one-vs-rest ones.
std::vector<double> DecisionsOf(const SvmModel& model, const std::vector<double>& row) {
  if (model.decision == SvmDecision::kOneVsRest) return OneVsRestDecisions(model, row);
  const LibsvmQuery query(model, row);
  std::vector<double> values(NumPairs(model.num_classes));
  svm_predict_values(query.Model(), query.Query(), values.data());
  return values;
}

int LabelOf(const SvmModel& model, const std::vector<double>& row) {
  if (model.decision == SvmDecision::kOneVsRest) {
    const std::vector<double> f = OneVsRestDecisions(model, row);
    const auto best = std::max_element(f.begin(), f.end()) - f.begin();
    return model.labels[static_cast<std::size_t>(best)];
  }
  const LibsvmQuery query(model, row);
  return static_cast<int>(svm_predict(query.Model(), query.Query()));
}

// One-vs-rest class probabilities, in `labels` order: each class's Platt probability
// 1 / (1 + exp(z_c)), z_c = A_c f_c + B_c, normalised to sum 1 (in logarithms, so that no class
// underflows to 0 / 0).
std::vector<double> OneVsRestProbabilities(const SvmModel& model, std::span<const double> f) {
  std::vector<double> p(f.size());
  for (std::size_t c = 0; c < f.size(); ++c) {
    const double z = model.prob_a[c] * f[c] + model.prob_b[c];
    p[c] = -(z > 0 ? z + std::log1p(std::exp(-z)) : std::log1p(std::exp(z)));  // log p_c
  }
  const double top = *std::max_element(p.begin(), p.end());
  double sum = 0.0;
  for (double& v : p) sum += (v = std::exp(v - top));
  for (double& v : p) v /= sum;
  return p;
}

// One-vs-one class probabilities, in `labels` order, as libsvm 3.24's svm_predict_probability
// forms them from the pairwise decision values: each pair's Platt probability r_ij, clamped to
// [1e-7, 1 - 1e-7], then (for more than two classes) coupled by Wu, Lin & Weng (2004)'s second
// method, the fixed-point iteration on min_p p^T Q p (Q_tt = sum_{j != t} r_jt^2, Q_tj = -r_jt r_tj) subject to
// sum p = 1, stopped when every (Qp)_t is within 0.005 / K of p^T Q p, at most max(100, K) sweeps.
// libsvm keeps both steps private, and a trainer needs them for held-out decision values.
std::vector<double> OneVsOneProbabilities(const SvmModel& model, std::span<const double> f) {
  constexpr double kMinProbability = 1e-7;
  const auto k = static_cast<std::size_t>(model.num_classes);
  std::vector<double> r(k * k, 0.0);  // r[i * k + j] = P(i | i or j)
  for (std::size_t i = 0, pair = 0; i < k; ++i) {
    for (std::size_t j = i + 1; j < k; ++j, ++pair) {
      const double z = f[pair] * model.prob_a[pair] + model.prob_b[pair];
      const double sigmoid = z >= 0 ? std::exp(-z) / (1.0 + std::exp(-z)) : 1.0 / (1 + std::exp(z));
      r[i * k + j] = std::min(std::max(sigmoid, kMinProbability), 1 - kMinProbability);
      r[j * k + i] = 1 - r[i * k + j];
    }
  }
  if (k == 2) return {r[1], r[2]};  // the pair's own probabilities, as libsvm answers two classes
  std::vector<double> q(k * k, 0.0);
  for (std::size_t t = 0; t < k; ++t) {
    for (std::size_t j = 0; j < t; ++j) {
      q[t * k + t] += r[j * k + t] * r[j * k + t];
      q[t * k + j] = q[j * k + t];
    }
    for (std::size_t j = t + 1; j < k; ++j) {
      q[t * k + t] += r[j * k + t] * r[j * k + t];
      q[t * k + j] = -r[j * k + t] * r[t * k + j];
    }
  }
  std::vector<double> p(k, 1.0 / static_cast<double>(k));
  std::vector<double> qp(k);
  const double eps = 0.005 / static_cast<double>(k);
  const std::size_t sweeps = std::max<std::size_t>(100, k);
  for (std::size_t iter = 0; iter < sweeps; ++iter) {
    double pqp = 0.0;  // recomputed each sweep for accuracy, as libsvm does
    for (std::size_t t = 0; t < k; ++t) {
      qp[t] = 0.0;
      for (std::size_t j = 0; j < k; ++j) qp[t] += q[t * k + j] * p[j];
      pqp += p[t] * qp[t];
    }
    double max_error = 0.0;
    for (std::size_t t = 0; t < k; ++t) max_error = std::max(max_error, std::abs(qp[t] - pqp));
    if (max_error < eps) break;
    for (std::size_t t = 0; t < k; ++t) {
      const double diff = (-qp[t] + pqp) / q[t * k + t];
      p[t] += diff;
      pqp = (pqp + diff * (diff * q[t * k + t] + 2 * qp[t])) / (1 + diff) / (1 + diff);
      for (std::size_t j = 0; j < k; ++j) {
        qp[j] = (qp[j] + diff * q[t * k + j]) / (1 + diff);
        p[j] /= (1 + diff);
      }
    }
  }
  return p;
}

std::vector<double> ByLabel(const SvmModel& model, const std::vector<double>& by_class) {
  std::vector<double> by_label(by_class.size());
  for (std::size_t c = 0; c < by_class.size(); ++c) {
    by_label[static_cast<std::size_t>(model.labels[c])] = by_class[c];
  }
  return by_label;
}

// The class probabilities of a query's kernel row, indexed by class label; one-vs-one through
// libsvm's own predictor.
std::vector<double> ProbabilitiesOf(const SvmModel& model, const std::vector<double>& row) {
  if (model.decision == SvmDecision::kOneVsRest) {
    return ByLabel(model, OneVsRestProbabilities(model, OneVsRestDecisions(model, row)));
  }
  std::vector<double> by_class(static_cast<std::size_t>(model.num_classes));
  const LibsvmQuery query(model, row);
  svm_predict_probability(query.Model(), query.Query(), by_class.data());
  return ByLabel(model, by_class);
}

}  // namespace

Result<std::vector<double>> PredictProbabilities(const SvmModel& model, std::span<const float> features) {
  if (auto ok = CheckQuery(model, features); !ok) return std::unexpected(ok.error());
  return ProbabilitiesOf(model, KernelRowOf(model, features));
}

Result<std::vector<double>> ProbabilitiesFromDecisions(const SvmModel& model, std::span<const double> decisions) {
  if (auto ok = CheckModelShape(model); !ok) return std::unexpected(ok.error());
  const std::size_t expected = model.decision == SvmDecision::kOneVsRest ? static_cast<std::size_t>(model.num_classes)
                                                                         : NumPairs(model.num_classes);
  if (decisions.size() != expected) {
    return MakeError(ErrorCode::kInvalidArgument, Str(decisions.size()) + " decision values, the model gives " +
                                                      Str(expected));
  }
  if (!std::all_of(decisions.begin(), decisions.end(), [](double v) { return std::isfinite(v); })) {
    return MakeError(ErrorCode::kInvalidArgument, "decision values must be finite");
  }
  return ByLabel(model, model.decision == SvmDecision::kOneVsRest ? OneVsRestProbabilities(model, decisions)
                                                                  : OneVsOneProbabilities(model, decisions));
}

Result<int> PredictLabel(const SvmModel& model, std::span<const float> features) {
  if (auto ok = CheckQuery(model, features); !ok) return std::unexpected(ok.error());
  return LabelOf(model, KernelRowOf(model, features));
}

Result<std::vector<double>> PredictDecisionValues(const SvmModel& model,
                                                  std::span<const float> features) {
  if (auto ok = CheckQuery(model, features); !ok) return std::unexpected(ok.error());
  return DecisionsOf(model, KernelRowOf(model, features));
}

namespace {

// The mean of the k largest kernel values (SupportSimilarity), the excluded ones left out.
Result<double> TopMean(std::vector<double> values, int k, std::span<const std::uint8_t> excluded) {
  if (k < 1 || k > 100) return MakeError(ErrorCode::kInvalidArgument, "similarity k must be in [1, 100]");
  if (!excluded.empty() && excluded.size() != values.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "one exclusion flag per support vector expected");
  }
  if (!excluded.empty()) {
    std::size_t kept = 0;
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (excluded[i] == 0) values[kept++] = values[i];
    }
    values.resize(kept);
  }
  if (values.empty()) return MakeError(ErrorCode::kFailedPrecondition, "every support vector is excluded");
  const std::size_t top = std::min(values.size(), static_cast<std::size_t>(k));
  std::partial_sort(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(top), values.end(),
                    std::greater<>());
  double sum = 0.0;
  for (std::size_t i = 0; i < top; ++i) sum += values[i];
  return sum / static_cast<double>(top);
}

}  // namespace

Result<double> SupportSimilarity(const SvmModel& model, std::span<const float> features, int k,
                                 std::span<const std::uint8_t> excluded) {
  if (auto ok = CheckQuery(model, features); !ok) return std::unexpected(ok.error());
  return TopMean(KernelRowOf(model, features), k, excluded);
}

Result<ProbabilitiesAndSimilarity> PredictProbabilitiesAndSimilarity(const SvmModel& model,
                                                                     std::span<const float> features, int k) {
  if (auto ok = CheckQuery(model, features); !ok) return std::unexpected(ok.error());
  const std::vector<double> row = KernelRowOf(model, features);
  Result<double> similarity = TopMean(row, k, {});
  if (!similarity) return std::unexpected(similarity.error());
  return ProbabilitiesAndSimilarity{ProbabilitiesOf(model, row), *similarity};
}

}  // namespace gsh
