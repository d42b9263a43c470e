#pragma once
// Progress of a long stage, reported to a function the caller supplies (training's k-means and
// SVM search; the trainer's loops over objects). Calls are serialised: never two at once.

#include <cstddef>
#include <functional>
#include <string_view>

namespace gsh {

struct StageProgress {
  std::string_view step;            // "local features", "codebook", "SVM search", ...
  std::size_t done = 0;             // units finished
  std::size_t total = 0;            // units in the step
  std::string_view unit = "objects";  // what is counted: objects, samples, iterations, fits, rows
};

using StageProgressFn = std::function<void(const StageProgress&)>;

}  // namespace gsh
