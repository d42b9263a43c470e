#pragma once
// Classifying one cloud with a model bundle: the bundle's descriptors, concatenated, then its
// SVM. The one path the server, the evaluator and the tests share.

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
  PipelineDiagnostics diagnostics;    // every descriptor's stages, then "svm"
};

// The feature vector a bundle's SVM takes: each kind's DescribePrepared values, concatenated in
// order. Errors are prefixed with the kind's name. When `diagnostics` is given, each kind's stages
// are appended to it (and GSH's geodesic diameter recorded).
Result<std::vector<float>> FeatureVector(const PreparedCloud& prepared, std::span<const DescriptorKind> kinds,
                                         const Codebook* codebook, const PipelineParams& params,
                                         const StopCheck& stop = {}, PipelineDiagnostics* diagnostics = nullptr);

// Errors are the pipeline's (kInvalidArgument for a bad cloud, kFailedPrecondition for a
// degenerate one, the stop check's own status), each message prefixed with the descriptor's name.
// Thread-safe: many threads may share one bundle.
Result<Classification> ClassifyCloud(const ModelBundle& bundle, const Cloud& cloud, const StopCheck& stop = {});

}  // namespace gsh
