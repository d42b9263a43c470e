#pragma once
// Training past one machine's kernel matrix (issue 16): the same weighted chi^2 kernel as the exact
// path (gsh/classifier.h), approximated on m landmarks by the Nystrom method, and a linear SVM in
// that space, so that memory grows with n x m instead of n^2.
//
// Nystrom (Williams & Seeger 2001). With L the landmarks (m training samples drawn by the seed),
// K_LL = U diag(lambda) U^T and T = U_r diag(lambda_r)^-1/2 over the eigenvalues above 1e-6 of
// the largest (the kernel values are stored as floats), a sample's features are phi(x) = T^T k_L(x), k_L(x) = (K(x, l_1) .. K(x, l_m)),
// so that phi(x) . phi(y) = k_L(x)^T K_LL^+ k_L(y) ~ K(x, y) (exact when every sample is a landmark).
//
// Linear SVM: one class against the rest, each an L2-regularised squared-hinge SVM with a bias
// feature of 1, solved in its dual by coordinate descent (Hsieh, Chang, Lin, Keerthi & Sundararajan,
// ICML 2008: liblinear's default solver, -s 1), written here rather than called from liblinear
// because liblinear's solver permutes with rand() (process-wide state: neither thread-safe nor
// reproducible across thread counts) and copies every value into a 16-byte node. Each machine is
// seeded from (seed, fold, class), so the model does not depend on the thread count.
//
// Since w_c . phi(x) + b_c = (T w_c) . k_L(x) + b_c, the trained model is an SvmModel of kind
// kOneVsRest whose support vectors are the landmarks and whose coefficients are T w_c: prediction
// is m kernel values, as for the exact model with m support vectors, and the bundle, the server
// and the OOD score work on it unchanged.
//
// Model selection as the exact path: C, the gamma factor and the block weights by grouped,
// stratified cross-validation (the folds of AssignGroupedFolds), scored by accuracy; base gammas
// 1 / the mean chi^2_b between samples and landmarks (no labels used). Above search_samples the
// grid runs on a subset of whole objects; the chosen point's Platt sigmoids (one per class) are
// fitted on held-out decision values of every sample, then the final machines on all of them.
// Memory: B n x m floats of distances and n x r (r <= m) floats of features, so ~1.5 GB at
// n = 64,000, m = 2,000 and B = 2 (12 B per sample and landmark); the kernel values are made
// in chunks of rows.

#include <cstddef>
#include <span>
#include <vector>

#include "gsh/classifier.h"
#include "gsh/svm_training.h"
#include "gsh/error.h"

namespace gsh {

struct LinearSvmParams {
  std::size_t landmarks = 2000;        // m; every sample when there are fewer
  std::size_t search_samples = 6000;   // the grid's subset of whole objects; 0 = every sample
  double tolerance = 0.1;              // projected-gradient spread at which a machine stops (liblinear's)
  int max_epochs = 300;                // passes over the samples per machine
};

// The exact path's inputs and grids (SvmTrainParams; max_samples, cache_mb and tolerance are the
// exact solver's and not used here) plus the linear path's own. The report's grid and chosen point
// mean what they mean for TrainSvmWithReport. Errors as TrainSvmWithReport's (bar the size
// limit), kInvalidArgument on bad linear params.
Result<TrainedSvm> TrainLinearSvmWithReport(std::span<const std::vector<float>> features,
                                            std::span<const int> labels, std::span<const int> groups,
                                            const SvmTrainParams& params = {},
                                            const LinearSvmParams& linear = {});

}  // namespace gsh
