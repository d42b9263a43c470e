#include "gsh/classify.h"

#include <algorithm>
#include <chrono>
#include <numeric>
#include <string>

namespace gsh {

Result<Classification> ClassifyCloud(const ModelBundle& bundle, const Cloud& cloud, const StopCheck& stop) {
  Classification out;
  std::vector<float> features;
  const Codebook* codebook = bundle.codebook ? &*bundle.codebook : nullptr;
  // One preparation (budget, normals, local features, surface) serves every descriptor.
  Result<PreparedCloud> prepared = PrepareCloud(cloud, bundle.descriptors, bundle.pipeline, stop);
  if (!prepared) return std::unexpected(prepared.error());
  out.diagnostics = prepared->diagnostics;
  for (DescriptorKind kind : bundle.descriptors) {
    Result<Descriptor> d = DescribePrepared(*prepared, kind, codebook, bundle.pipeline, stop);
    if (!d) return MakeError(d.error().code, std::string(DescriptorKindName(kind)) + ": " + d.error().message);
    PipelineDiagnostics& diag = out.diagnostics;
    diag.stages.insert(diag.stages.end(), d->diagnostics.stages.begin(), d->diagnostics.stages.end());
    if (kind == DescriptorKind::kGsh) {
      diag.max_geodesic_hops = d->diagnostics.max_geodesic_hops;
      diag.max_geodesic_length = d->diagnostics.max_geodesic_length;
    }
    features.insert(features.end(), d->values.begin(), d->values.end());
  }
  if (stop) {
    if (Status s = stop(); !s) return std::unexpected(s.error());
  }
  const auto start = std::chrono::steady_clock::now();
  Result<std::vector<double>> probabilities = PredictProbabilities(bundle.svm, features);
  if (!probabilities) return MakeError(probabilities.error().code, "svm: " + probabilities.error().message);
  const std::chrono::duration<double, std::milli> elapsed = std::chrono::steady_clock::now() - start;
  out.diagnostics.stages.push_back({"svm", elapsed.count()});
  out.probabilities = std::move(*probabilities);
  out.ranking.resize(out.probabilities.size());
  std::iota(out.ranking.begin(), out.ranking.end(), 0);
  std::stable_sort(out.ranking.begin(), out.ranking.end(),
                   [&](int a, int b) { return out.probabilities[a] > out.probabilities[b]; });
  return out;
}

}  // namespace gsh
