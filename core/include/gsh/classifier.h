#pragma once
// The classifier (paper section V.B.1): a C-SVM in the space induced by the chi^2 kernel, which
// suits histogram descriptors (the paper's [9]; Zhang et al. 2007). libsvm 3.24 does the
// training (C-SVC, one-vs-one over the K classes, on a precomputed kernel) and the prediction.
//
// Kernel. A feature vector is a concatenation of B blocks (one descriptor each, e.g.
// [GSH | ESF]); with chi2_b the chi^2 distance on block b,
//   chi2(x, y) = sum_i (x_i - y_i)^2 / (x_i + y_i)    (terms with x_i + y_i = 0 skipped)
//   K(x, y)    = sum_b w_b exp(-gamma_b chi2_b(x, y)),   w_b >= 0, sum_b w_b = 1.
// We take the weighted SUM of per-block kernels, not exp(-sum_b gamma_b chi2_b) (their product):
// the sum is the "average kernel" that Gehler & Nowozin (ICCV 2009) found as good as learnt
// multiple-kernel combinations, one block far apart cannot zero the similarity of the others, and
// K(x, x) = 1 whatever B. Both forms are positive definite. Default gamma_b (Zhang et al. 2007):
// 1 / the mean chi2_b over all training pairs, times a factor that cross-validation picks.
//
// Model selection. C and the gamma factor come from a grid searched by k-fold cross-validation
// whose folds are grouped by object instance (all views of one object fall in one fold, as the
// paper never tests on a trained object, section V.B) and stratified by class. chi^2 distances
// are computed once, the kernel matrix once per gamma factor. The base gammas use all training
// samples, held-out folds included (they use no labels). Folds are scored by one-vs-one vote
// accuracy; ties between grid points go to the smaller C (the smoother model).
//
// Probabilities. libsvm's multi-class estimate (Wu, Lin & Weng 2004, "second approach"): each
// pair's decision value is mapped by a Platt sigmoid 1 / (1 + exp(A f + B)) to a pairwise
// probability, and the K class probabilities are coupled from those by libsvm's fixed-point
// method. libsvm fits A and B on decision values from its own 5-fold CV, shuffled with rand():
// process-wide state, racy across threads, and its folds would put views of one object on both
// sides. So we train libsvm with probability = 0 (its solver then never calls rand() and is
// deterministic) and fit A, B ourselves (Lin, Lin & Weng 2007, Algorithm 1: Newton's method with
// backtracking on Platt's smoothed targets) on the held-out decision values of the same grouped
// folds at the chosen (C, gamma). The model then carries probA/probB exactly as libsvm's would,
// and prediction runs libsvm's own svm_predict_probability on it. Training touches no process
// state, is thread-safe, and the same inputs and seed give a bitwise-identical model.
//
// libsvm prints training progress to stdout through a process-wide hook; this library never
// sets it. Programs call SilenceLibsvmOutput() once in main. (libsvm's setlocale calls are in its
// model-file reader and writer, which we do not use: SvmModel is a plain struct instead.)

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "gsh/error.h"
#include "gsh/progress.h"

namespace gsh {

// ---- Kernel -------------------------------------------------------------------------------------

// Block layout of the kernel. For training each field may be left empty (then the default in its
// comment applies); a trained model's spec has every field filled ("concrete").
struct KernelSpec {
  std::vector<int> block_sizes;  // lengths of consecutive blocks, summing to the dimension; {} = 1
  std::vector<double> weights;   // w_b >= 0 with a positive sum, normalised to 1; {} = uniform
  std::vector<double> gammas;    // gamma_b > 0; {} = 1 / mean chi2_b over the training pairs
};

// chi^2 distance between two histograms of equal size, entries finite and >= 0. Symmetric and
// bitwise the same for (x, y) and (y, x).
Result<double> ChiSquaredDistance(std::span<const float> x, std::span<const float> y);

// A concrete spec for vectors of `dimension` entries: B >= 1 positive block sizes summing to it,
// B finite weights >= 0 summing to 1 (within 1e-9), B finite gammas > 0.
Status ValidateKernelSpec(const KernelSpec& spec, std::size_t dimension);

// K(x, y) under a concrete spec; inputs as for ChiSquaredDistance.
Result<double> ChiSquaredKernel(const KernelSpec& spec, std::span<const float> x,
                                std::span<const float> y);

// Per-block chi^2 distances of every row of `a` against every row of `b`: one rows(a) x rows(b)
// matrix per block of `block_sizes` (which must sum to the rows' dimension), as the kernel
// computes them. Inputs as for ChiSquaredDistance.
Result<std::vector<Eigen::MatrixXf>> ChiSquaredBlockDistances(std::span<const int> block_sizes,
                                                              std::span<const std::vector<float>> a,
                                                              std::span<const std::vector<float>> b);

// rows(a) x rows(b) matrix of K(a_i, b_j) under a concrete spec.
Result<Eigen::MatrixXd> ChiSquaredKernelMatrix(const KernelSpec& spec,
                                               std::span<const std::vector<float>> a,
                                               std::span<const std::vector<float>> b);

// Fills a layout's empty fields from training features (see KernelSpec) and normalises the
// weights. Fails on bad features or layout, or (kFailedPrecondition) when a block has the same
// values in every sample, so that its mean distance is 0.
Result<KernelSpec> ResolveKernelSpec(const KernelSpec& layout,
                                     std::span<const std::vector<float>> features);

// ---- Folds --------------------------------------------------------------------------------------

// Fold (0..folds-1) of every sample such that all samples of one group share a fold, and each
// class's groups are spread over the folds (every fold holds some of every class; sample counts
// per class balanced greedily). groups are arbitrary ids (one per object instance); a group must
// not mix classes. Deterministic for a seed. Errors: kInvalidArgument on empty or mismatched
// inputs, a negative label, folds < 2 or a group with two labels; kFailedPrecondition when a
// class has fewer groups than folds.
Result<std::vector<int>> AssignGroupedFolds(std::span<const int> labels, std::span<const int> groups,
                                            int folds, std::uint64_t seed);

// ---- Training -----------------------------------------------------------------------------------

// Platt's sigmoid P(positive | f) = 1 / (1 + exp(a f + b)) for decision values f, fitted by
// FitPlattSigmoid (Lin, Lin & Weng 2007, Algorithm 1, libsvm's own method) to held-out decision
// values and their classes (positive[i] = 1 or 0). Deterministic; sizes must match.
struct PlattSigmoid {
  double a = 0.0;
  double b = 0.0;
};
PlattSigmoid FitPlattSigmoid(std::span<const double> decision_values, std::span<const char> positive);

struct SvmTrainParams {
  KernelSpec kernel;  // block layout; given gammas replace the 1/mean heuristic as base gammas
  std::vector<double> c_grid = {0.1, 1.0, 10.0, 100.0, 1000.0};  // C-SVC costs tried
  std::vector<double> gamma_factor_grid = {0.25, 0.5, 1.0, 2.0, 4.0};  // base gammas scaled by
  // Block weight vectors tried as well (each normalised to sum 1; one weight per kernel block),
  // so cross-validation picks how much each descriptor counts. {} = the kernel's weights only.
  std::vector<std::vector<double>> weight_grid;
  int folds = 5;            // CV folds, >= 2; reduced to the fewest groups of any class (>= 2)
  double tolerance = 1e-3;  // libsvm's stopping tolerance eps (its default)
  double cache_mb = 100.0;  // libsvm's kernel cache per training run, MB (its default)
  std::uint64_t seed = 1;   // fold assignment; same data + params + seed = bitwise same model
  int threads = 1;          // parallel CV trainings; 1 = none started. Result independent of it.
  std::size_t max_samples = 10000;  // kResourceExhausted above: memory is O(n^2), ~2.4 GB here
  // Called as the pairwise distances ("kernel distances", rows) and the grid's cross-validation
  // and final fits ("SVM search", fits) progress; never concurrently. Empty = not called.
  StageProgressFn progress;
};

// How a model's decision values are formed from the query's kernel values K(x, sv_j).
enum class SvmDecision {
  // libsvm's K(K-1)/2 pairwise machines, voted (TrainSvm, the exact kernel).
  kOneVsOne = 0,
  // K machines f_c(x) = sum_j coefficients[c][j] K(x, sv_j) - rho[c], class c against the rest,
  // over the same support vectors (the linear-memory path's landmarks, gsh/linear_svm.h); the
  // label is the largest f_c; one Platt sigmoid per class (prob_a[c], prob_b[c]) and the K
  // probabilities normalised to sum 1.
  kOneVsRest = 1,
};

// A trained model, self-contained and serialisable field by field (no libsvm file format). The
// layout is libsvm's: support vectors grouped by class, classes in `labels` order, pairs
// (0,1), (0,2), ..., (0,K-1), (1,2), ..., (K-2,K-1) for rho, prob_a and prob_b. A kOneVsRest
// model has K coefficient rows and K entries in rho, prob_a and prob_b, one per class in `labels`
// order.
struct SvmModel {
  SvmDecision decision = SvmDecision::kOneVsOne;
  int num_classes = 0;                              // K >= 2
  std::vector<int> labels;                          // label of libsvm class c; a permutation of 0..K-1
  KernelSpec kernel;                                // concrete
  std::vector<std::vector<float>> support_vectors;  // l feature vectors (the training samples)
  std::vector<int> num_support_vectors;             // per class, summing to l
  std::vector<std::vector<double>> coefficients;    // (K-1) x l, libsvm's sv_coef (y_i alpha_i)
  std::vector<double> rho;                          // K(K-1)/2 decision offsets
  std::vector<double> prob_a;                       // K(K-1)/2 Platt slopes A
  std::vector<double> prob_b;                       // K(K-1)/2 Platt offsets B
  // (kOneVsRest: K rows of l coefficients; K entries in rho, prob_a, prob_b.)

  std::size_t Dimension() const { return support_vectors.empty() ? 0 : support_vectors[0].size(); }
};

struct GridPointScore {
  double c = 0.0;
  double gamma_factor = 0.0;
  std::vector<double> weights;         // the block weights (normalised)
  double mean_accuracy = 0.0;          // mean of fold_accuracy
  std::vector<double> fold_accuracy;   // one-vs-one vote accuracy on each held-out fold
};

struct SvmTrainingReport {
  int folds = 0;                     // folds used (params.folds, or fewer; see SvmTrainParams)
  std::vector<int> fold_of_sample;   // AssignGroupedFolds' answer
  std::vector<double> base_gammas;   // gamma_b before the factor
  std::vector<GridPointScore> grid;  // gamma factor major, C minor, in the params' order
  std::size_t chosen = 0;            // index into grid: best mean accuracy; ties to smaller C,
                                     // then to the gamma factor nearest 1
};

// The grid point a search keeps: the best mean accuracy; ties to the smaller C, then to the gamma
// factor nearest 1, then to the smaller (SvmTrainingReport::chosen). grid must not be empty.
std::size_t ChooseGridPoint(std::span<const GridPointScore> grid);

struct TrainedSvm {
  SvmModel model;
  SvmTrainingReport report;
};

// Grid search by grouped cross-validation, then Platt fits on the chosen point's held-out
// decision values, then the final model on all samples. features: n rows of one dimension,
// finite and >= 0; labels in 0..K-1 with every class present; groups: object-instance ids.
// Memory O(n^2): the chi^2 distances (8 B per block) and one kernel matrix (16 B) per entry.
// Errors: kInvalidArgument for bad inputs or params; kFailedPrecondition for a single class, a
// class with one group only, or a block that is constant over all samples; kResourceExhausted
// above max_samples; kInternal if libsvm misbehaves.
Result<TrainedSvm> TrainSvmWithReport(std::span<const std::vector<float>> features,
                                      std::span<const int> labels, std::span<const int> groups,
                                      const SvmTrainParams& params = {});
Result<SvmModel> TrainSvm(std::span<const std::vector<float>> features, std::span<const int> labels,
                          std::span<const int> groups, const SvmTrainParams& params = {});

// ---- Prediction ---------------------------------------------------------------------------------

// For a loaded model: consistent sizes, a concrete kernel spec, labels a permutation of 0..K-1,
// support vectors finite and >= 0, every number finite. kInvalidArgument otherwise.
Status ValidateSvmModel(const SvmModel& model);

// The prediction functions check the input vector and the model's sizes, not every model entry
// (ValidateSvmModel does, once, at load). Thread-safe: any number of threads may share one const
// model; they only read it and libsvm's predictors keep no state.

// K class probabilities summing to 1, indexed by class label.
Result<std::vector<double>> PredictProbabilities(const SvmModel& model, std::span<const float> features);

// The one-vs-one vote winner (libsvm's svm_predict; ties to the first class in `labels`); for a
// kOneVsRest model the class of the largest decision value (ties to the first).
Result<int> PredictLabel(const SvmModel& model, std::span<const float> features);

// K(K-1)/2 pairwise decision values in the pair order above; > 0 votes for the pair's first class.
// A kOneVsRest model gives its K values f_c, in `labels` order.
Result<std::vector<double>> PredictDecisionValues(const SvmModel& model,
                                                  std::span<const float> features);

// How much a query resembles what the model was trained on: the mean of its k largest kernel
// values K(x, sv) over the support vectors (the training samples the model keeps). K(x, x) = 1,
// so it is 1 for a query equal to k of them and falls towards 0 far from all of them; the
// out-of-distribution score (gsh/ood.h) ranks it against held-out training samples. `excluded`
// (empty, or one flag per support vector) leaves support vectors out, e.g. those of the query's
// own object when calibrating. k in [1, 100]; fewer usable support vectors than k: the mean of
// those there are (kFailedPrecondition if none).
Result<double> SupportSimilarity(const SvmModel& model, std::span<const float> features, int k = 3,
                                 std::span<const std::uint8_t> excluded = {});

// PredictProbabilities and SupportSimilarity(k) from one computation of the query's kernel
// values against the support vectors (a request needs both).
struct ProbabilitiesAndSimilarity {
  std::vector<double> probabilities;  // as PredictProbabilities
  double similarity = 0.0;            // as SupportSimilarity, nothing excluded
};
Result<ProbabilitiesAndSimilarity> PredictProbabilitiesAndSimilarity(const SvmModel& model,
                                                                     std::span<const float> features, int k = 3);

// Routes libsvm's training messages to nowhere. Process-wide: call once from main, before any
// thread trains. The library itself never calls it.
void SilenceLibsvmOutput();

}  // namespace gsh
