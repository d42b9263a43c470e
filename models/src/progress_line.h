#pragma once
// Private to the gsh-train and gsh-eval mains: one progress line on stderr.

#include <chrono>
#include <cstdio>
#include <string>

#include "gsh/evaluation.h"
#include "gsh/training.h"

namespace gsh {

// "\r<step> done/total unit  rate unit/s  ETA" on stderr, the line rewritten in place.
class ProgressLine {
 public:
  void operator()(const TrainingProgress& p) { Show(std::string(p.step), p); }
  void operator()(const ProtocolProgress& p) {
    if (p.repeat < 0) return Show(std::string(p.step.step), p.step);  // the shared preparation
    Show("split " + std::to_string(p.repeat + 1) + " " + DescriptorSetName(p.descriptor) + " " +
             std::string(p.step.step),
         p.step);
  }

 private:
  void Show(const std::string& step, const TrainingProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (step != step_) {
      step_ = step;
      start_ = now;
      first_done_ = p.done;  // the rate counts objects finished after the first report
    }
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double rate = elapsed > 0.0 ? static_cast<double>(p.done - first_done_) / elapsed : 0.0;
    const double eta = rate > 0.0 ? static_cast<double>(p.total - p.done) / rate : 0.0;
    const std::string unit(p.unit);
    std::fprintf(stderr, "\r%-28s %zu/%zu %s  %.2f %s/s  ETA %.0f s   ", step_.c_str(), p.done, p.total,
                 unit.c_str(), rate, unit.c_str(), eta);
    if (p.done == p.total) std::fprintf(stderr, "(%.1f s)\n", elapsed);
    std::fflush(stderr);
  }

  std::string step_;
  std::chrono::steady_clock::time_point start_;
  std::size_t first_done_ = 0;
};

}  // namespace gsh
