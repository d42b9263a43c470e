#pragma once
// The small model the request target classifies with, and the seed generator encodes: trained by
// TrainModel on the synthetic boxes, cylinders and spheres of tests/models/synthetic_dataset.h
// (two OBJ meshes per class, written to a scratch folder), on a 256-point budget so that one
// request costs milliseconds, not seconds. Deterministic: fixed shapes, seeds, one thread.

#include <filesystem>

#include "gsh/bundle.h"
#include "gsh/dataset.h"
#include "gsh/training.h"
#include "models/synthetic_dataset.h"

namespace gsh::fuzz {

inline constexpr std::size_t kPointBudget = 256;

inline Result<ModelBundle> TrainSmallBundle(const std::filesystem::path& scratch) {
  const std::filesystem::path root = scratch / "dataset";
  test::WriteDataset(root, 2, 7);
  Result<Dataset> dataset = ScanDataset(root);
  if (!dataset) return std::unexpected(dataset.error());
  TrainOptions options = test::SmallOptions();
  options.num_points = 300;
  options.pipeline.budget.max_points = kPointBudget;
  options.svm.c_grid = {10.0};
  options.svm.gamma_factor_grid = {1.0};
  options.threads = 1;
  options.command_line = "tests/fuzz/small_bundle.h TrainSmallBundle()";
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  std::error_code ignored;
  std::filesystem::remove_all(root, ignored);
  if (bundle) {
    bundle->model_id = "fuzz-small";
    bundle->summary.data_dir = "tests/models/synthetic_dataset.h WriteDataset(root, 2, 7)";  // not the scratch path
    bundle->summary.created_utc = "2024-01-01T00:00:00Z";
  }
  return bundle;
}

}  // namespace gsh::fuzz
