#pragma once
// Private to gsh_training: the checks and grids that the exact SVM trainer (svm_training.cpp)
// and the linear-memory one (linear_svm.cpp) share, so that both read SvmTrainParams alike.

#include <cmath>
#include <cstddef>
#include <span>
#include <vector>

#include "gsh/classifier.h"
#include "gsh/error.h"
#include "gsh/svm_training.h"

namespace gsh::models_detail {

inline bool IsFinitePositive(double v) { return std::isfinite(v) && v > 0.0; }

// Non-empty C and gamma-factor grids of finite values > 0, folds >= 2, libsvm's tolerance and
// cache finite and > 0, threads >= 1.
Status CheckParams(const SvmTrainParams& params);

// One label and one group id per feature vector, labels 0..K-1 all present, K >= 2; returns K.
Result<int> CheckLabels(std::span<const int> labels, std::size_t n, std::size_t groups);

// Folds: `wanted`, or the fewest groups (object instances) of any class if that is smaller;
// kFailedPrecondition when a class has one group only.
Result<int> UsableFolds(std::span<const int> labels, std::span<const int> groups, int num_classes, int wanted);

// The block-weight vectors to try: params.weight_grid, each checked and normalised to sum 1,
// or, when it is empty, the resolved layout's own weights.
Result<std::vector<std::vector<double>>> WeightVectors(const KernelSpec& layout, const SvmTrainParams& params);

}  // namespace gsh::models_detail
