#pragma once
// The classifier (paper section V.B.1): a C-SVM in the space induced by the chi^2 kernel, which
// suits histogram descriptors (the paper's [9]; Zhang et al. 2007). This header is what serves a
// trained model: the kernel, the model, prediction (libsvm 3.24's predictors for one-vs-one
// models). Training (grid search, cross-validation, Platt fits, libsvm's solver) lives in the
// training library, gsh/svm_training.h; core starts no threads.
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

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "gsh/error.h"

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

// ---- For trainers ------------------------------------------------------------------------------
// The pieces of the kernel a trainer builds on (gsh/svm_training.h, gsh/linear_svm.h), so that
// training and prediction compute every kernel value with the same arithmetic, bit for bit.

// Feature vectors as the kernel takes them: at least one, all of one dimension >= 1, every entry
// finite and >= 0. kInvalidArgument naming the first bad vector otherwise.
Status ValidateFeatures(std::span<const std::vector<float>> features);

// A layout (KernelSpec, fields possibly empty) for vectors of `dimension` entries: block sizes
// ({} = one block) positive and summing to it, weights ({} = uniform) finite, >= 0 and
// normalised to sum 1; given gammas (one per block, finite, > 0) kept, empty ones left empty.
Result<KernelSpec> ResolveKernelLayout(const KernelSpec& layout, std::size_t dimension);

// chi2_b(x, y) of every block of a layout, unchecked: for the n^2 pairs of a training set whose
// vectors ValidateFeatures has accepted. x and y have the blocks' total size, chi2 one entry per
// block. Bitwise the same as ChiSquaredDistance on each block.
class BlockChiSquared {
 public:
  explicit BlockChiSquared(std::span<const int> block_sizes);  // sizes > 0
  void operator()(std::span<const float> x, std::span<const float> y, std::span<double> chi2) const;

 private:
  std::vector<std::size_t> start_;  // B + 1 offsets
};

// K = sum_b w_b exp(-gamma_b chi2_b) under a concrete spec, from BlockChiSquared's distances.
double CombineKernelBlocks(const KernelSpec& spec, std::span<const double> chi2);

// ---- Model --------------------------------------------------------------------------------------

// How a model's decision values are formed from the query's kernel values K(x, sv_j).
enum class SvmDecision {
  // libsvm's K(K-1)/2 pairwise machines, voted (TrainSvm in gsh/svm_training.h, the exact
  // kernel).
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

// The K class probabilities (indexed by class label) that the model's Platt sigmoids give for
// decision values laid out as PredictDecisionValues returns them: for a one-vs-one model libsvm
// 3.24's pairwise coupling, for a one-vs-rest one the normalised per-class sigmoids, so that
// PredictProbabilities(x) equals this of PredictDecisionValues(x) to rounding. For trainers, which
// hold decision values of samples held out of a cross-validation fold. kInvalidArgument on a
// wrong count or a value that is not finite.
Result<std::vector<double>> ProbabilitiesFromDecisions(const SvmModel& model, std::span<const double> decisions);

// How much a query resembles what the model was trained on: the mean of its k largest kernel
// values K(x, sv) over the support vectors (the training samples the model keeps). K(x, x) = 1,
// so it is 1 for a query equal to k of them and falls towards 0 far from all of them; the
// out-of-distribution score (OodScore, gsh/classify.h) ranks it against held-out training samples. `excluded`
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

}  // namespace gsh
