#pragma once
// Training the classifier of gsh/classifier.h (paper section V.B.1): libsvm 3.24's C-SVC,
// one-vs-one over the K classes, on a precomputed chi^2 kernel. Part of the training library
// (gsh_training): the server links none of it.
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

#include "gsh/classifier.h"
#include "gsh/error.h"
#include "gsh/progress.h"

namespace gsh {

// ---- Kernel -------------------------------------------------------------------------------------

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
  // Every training sample's decision values at the chosen grid point from the model of the
  // cross-validation fold that held its object out (laid out as PredictDecisionValues returns
  // them: K(K-1)/2 or K per sample, samples in input order): what the Platt sigmoids are fitted on,
  // and, through ProbabilitiesFromDecisions, each sample's held-out class probabilities.
  std::vector<double> held_out_decisions;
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

// Routes libsvm's training messages to nowhere. Process-wide: call once from main, before any
// thread trains. The library itself never calls it.
void SilenceLibsvmOutput();

}  // namespace gsh
