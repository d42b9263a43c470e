#include "gsh/classify.h"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <optional>
#include <string>

namespace gsh {

Result<std::vector<float>> FeatureVector(const PreparedCloud& prepared, std::span<const DescriptorKind> kinds,
                                         const Codebook* codebook, const PipelineParams& params,
                                         const StopCheck& stop, PipelineDiagnostics* diagnostics) {
  std::vector<float> features;
  for (DescriptorKind kind : kinds) {
    Result<Descriptor> d = DescribePrepared(prepared, kind, codebook, params, stop);
    if (!d) return MakeError(d.error().code, std::string(DescriptorKindName(kind)) + ": " + d.error().message);
    if (diagnostics != nullptr) {
      diagnostics->stages.insert(diagnostics->stages.end(), d->diagnostics.stages.begin(), d->diagnostics.stages.end());
      if (kind == DescriptorKind::kGsh) {
        diagnostics->max_geodesic_hops = d->diagnostics.max_geodesic_hops;
        diagnostics->max_geodesic_length = d->diagnostics.max_geodesic_length;
      }
    }
    features.insert(features.end(), d->values.begin(), d->values.end());
  }
  return features;
}

namespace {

// The fraction of an ascending list strictly above v (0 for an empty one).
double FractionAbove(const std::vector<float>& ascending, float v) {
  if (ascending.empty()) return 0.0;
  const auto above = ascending.end() - std::upper_bound(ascending.begin(), ascending.end(), v);
  return static_cast<double>(above) / static_cast<double>(ascending.size());
}

// The fraction strictly below v.
double FractionBelow(const std::vector<float>& ascending, float v) {
  if (ascending.empty()) return 0.0;
  const auto below = std::lower_bound(ascending.begin(), ascending.end(), v) - ascending.begin();
  return static_cast<double>(below) / static_cast<double>(ascending.size());
}

// The two ranks of a query among the calibration's held-out samples (OodAtypicality's terms);
// the confidence's only for a calibration that holds confidences.
struct OodRanks {
  double similarity = 0.0;
  std::optional<double> confidence;
};

OodRanks RanksOf(const OodCalibration& calibration, double similarity, double confidence) {
  OodRanks ranks{FractionAbove(calibration.held_out, static_cast<float>(similarity)), std::nullopt};
  if (!calibration.held_out_confidence.empty()) {
    ranks.confidence = FractionAbove(calibration.held_out_confidence, static_cast<float>(confidence));
  }
  return ranks;
}

// The score from the ranks: the fraction of held-out samples less atypical, or, for a
// calibration made before the confidences, the similarity's rank.
double ScoreOf(const OodCalibration& calibration, const OodRanks& ranks) {
  if (calibration.held_out_atypicality.empty() || !ranks.confidence) return ranks.similarity;
  return FractionBelow(calibration.held_out_atypicality, static_cast<float>(ranks.similarity + *ranks.confidence));
}

}  // namespace

double OodAtypicality(const OodCalibration& calibration, double similarity, double confidence) {
  const OodRanks ranks = RanksOf(calibration, similarity, confidence);
  return ranks.confidence ? ranks.similarity + *ranks.confidence : 0.0;
}

double OodScore(const OodCalibration& calibration, double similarity, double confidence) {
  return ScoreOf(calibration, RanksOf(calibration, similarity, confidence));
}

Result<Classification> ClassifyCloud(const ModelBundle& bundle, const Cloud& cloud, const StopCheck& stop,
                                     const ClassifyOptions& options) {
  if (!(options.unknown_threshold == 0.0 || (options.unknown_threshold > 0.0 && options.unknown_threshold <= 1.0))) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown_threshold must be 0 (the model's) or in (0, 1]");
  }
  Classification out;
  const Codebook* codebook = bundle.codebook ? &*bundle.codebook : nullptr;
  // One preparation (budget, normals, local features, surface) serves every descriptor.
  Result<PreparedCloud> prepared = PrepareCloud(cloud, bundle.descriptors, bundle.pipeline, stop);
  if (!prepared) return std::unexpected(prepared.error());
  out.diagnostics = prepared->diagnostics;
  Result<std::vector<float>> features =
      FeatureVector(*prepared, bundle.descriptors, codebook, bundle.pipeline, stop, &out.diagnostics);
  if (!features) return std::unexpected(features.error());
  if (stop) {
    if (Status s = stop(); !s) return std::unexpected(s.error());
  }
  const auto start = std::chrono::steady_clock::now();
  // One kernel row serves the probabilities and, with a calibration, the OOD similarity.
  Result<ProbabilitiesAndSimilarity> predicted =
      PredictProbabilitiesAndSimilarity(bundle.svm, *features, bundle.ood ? bundle.ood->k : 1);
  if (!predicted) return MakeError(predicted.error().code, "svm: " + predicted.error().message);
  if (bundle.ood) {
    const auto& p = predicted->probabilities;
    const OodRanks ranks = RanksOf(*bundle.ood, predicted->similarity, *std::max_element(p.begin(), p.end()));
    out.ood_score = ScoreOf(*bundle.ood, ranks);
    out.ood_similarity_rank = ranks.similarity;
    out.ood_confidence_rank = ranks.confidence;
    const double threshold = options.unknown_threshold > 0.0 ? options.unknown_threshold : bundle.ood->threshold;
    out.unknown = *out.ood_score > threshold;
  }
  const std::chrono::duration<double, std::milli> elapsed = std::chrono::steady_clock::now() - start;
  out.diagnostics.stages.push_back({"svm", elapsed.count()});
  out.probabilities = std::move(predicted->probabilities);
  out.ranking.resize(out.probabilities.size());
  std::iota(out.ranking.begin(), out.ranking.end(), 0);
  std::stable_sort(out.ranking.begin(), out.ranking.end(),
                   [&](int a, int b) { return out.probabilities[a] > out.probabilities[b]; });
  return out;
}

}  // namespace gsh
