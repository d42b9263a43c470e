#pragma once
// A codebook trained on the local features of synthetic shapes, for tests and benchmarks that
// need one. Deterministic: the shapes and the k-means seed are fixed.

#include <utility>
#include <vector>

#include "gsh/codebook.h"
#include "gsh/codebook_training.h"
#include "gsh/pipeline.h"

namespace gsh::test {

inline Result<Codebook> TrainSyntheticCodebook(const std::vector<Cloud>& shapes, const CodebookParams& codebook = {},
                                               const PipelineParams& params = {}) {
  std::vector<DescriptorMatrix> parts;
  Eigen::Index rows = 0;
  for (const auto& cloud : shapes) {
    auto local = ComputeLocalFeatures(cloud, params);
    if (!local) return std::unexpected(local.error());
    rows += local->descriptors.rows();
    parts.push_back(std::move(local->descriptors));
  }
  DescriptorMatrix all(rows, parts.empty() ? 0 : parts.front().cols());
  Eigen::Index at = 0;
  for (const auto& part : parts) {
    all.middleRows(at, part.rows()) = part;
    at += part.rows();
  }
  return TrainCodebook(all, codebook);
}

}  // namespace gsh::test
