#pragma once
// Classifying one cloud with a model bundle: the bundle's descriptors, concatenated, then its
// SVM. The one path the server, the evaluator and the tests share.

#include <optional>
#include <span>
#include <vector>

#include "gsh/bundle.h"
#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/pipeline.h"

namespace gsh {

struct Classification {
  std::vector<double> probabilities;  // one per bundle class (bundle.classes order); sum to 1
  std::vector<int> ranking;           // class indices by descending probability (ties: lower index)
  // Out-of-distribution score in [0, 1] (OodScore); absent for a bundle without calibration.
  std::optional<double> ood_score;
  bool unknown = false;               // ood_score above the threshold: of no class the model knows
  // What ood_score ranks (OodAtypicality): the fraction of the calibration's held-out samples
  // more similar to the training set than the cloud, and the fraction more confident of their
  // class. Absent with ood_score; the confidence's also for a calibration without confidences.
  std::optional<double> ood_similarity_rank;
  std::optional<double> ood_confidence_rank;
  PipelineDiagnostics diagnostics;    // every descriptor's stages, then "svm"
};

struct ClassifyOptions {
  // The OOD score above which the answer is `unknown`, in (0, 1]; 0 = the bundle's threshold.
  double unknown_threshold = 0.0;
};

// How atypical a query of this similarity (SupportSimilarity) and confidence (top class
// probability) is among the calibration's held-out training samples: the fraction of them more
// similar to the training set plus the fraction more confident, in [0, 2]. Needs a calibration
// with confidences (0 without).
double OodAtypicality(const OodCalibration& calibration, double similarity, double confidence);

// The fraction of the calibration's held-out training samples more typical than the query: about
// uniform in [0, 1] for objects like the training ones (so a threshold t flags about 1 - t of
// them), near 1 for objects unlike all. With confidences in the calibration, "more typical" is a
// lower OodAtypicality, so that an object far from the training set or between its classes
// scores high; without (bundles made before), a higher similarity, and the confidence is unused.
double OodScore(const OodCalibration& calibration, double similarity, double confidence);

// The feature vector a bundle's SVM takes: each kind's DescribePrepared values, concatenated in
// order. Errors are prefixed with the kind's name. When `diagnostics` is given, each kind's stages
// are appended to it (and GSH's geodesic diameter recorded).
Result<std::vector<float>> FeatureVector(const PreparedCloud& prepared, std::span<const DescriptorKind> kinds,
                                         const Codebook* codebook, const PipelineParams& params,
                                         const StopCheck& stop = {}, PipelineDiagnostics* diagnostics = nullptr);

// Errors are the pipeline's (kInvalidArgument for a bad cloud, kFailedPrecondition for a
// degenerate one, the stop check's own status), each message prefixed with the descriptor's name.
// Thread-safe: many threads may share one bundle.
// kInvalidArgument for an unknown_threshold outside {0} u (0, 1].
Result<Classification> ClassifyCloud(const ModelBundle& bundle, const Cloud& cloud, const StopCheck& stop = {},
                                     const ClassifyOptions& options = {});

}  // namespace gsh
