#pragma once
// Private to gsh_training: the one parallel loop of the trainer, the evaluator, the SVM trainers
// and k-means (core starts no threads), and a progress counter that many workers tick.

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <mutex>
#include <string_view>
#include <thread>
#include <vector>

#include "gsh/progress.h"

namespace gsh::models_detail {

inline int ResolveThreads(int threads) {
  return threads > 0 ? threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Runs fn(i) for i in [0, n) on `threads` jthreads; progress is serialised by a mutex.
template <typename Fn>
void ParallelFor(std::size_t n, int threads, std::string_view step, const StageProgressFn& progress, Fn fn) {
  std::atomic<std::size_t> next{0};
  std::size_t done = 0;
  std::mutex mutex;
  auto work = [&] {
    for (std::size_t i = next++; i < n; i = next++) {
      fn(i);
      if (!progress) continue;
      std::lock_guard lock(mutex);
      progress({step, ++done, n});
    }
  };
  const std::size_t workers = std::min<std::size_t>(static_cast<std::size_t>(std::max(threads, 1)), n);
  if (workers <= 1) {
    work();
    return;
  }
  std::vector<std::jthread> pool;
  for (std::size_t t = 0; t < workers; ++t) pool.emplace_back(work);
}

// Counts finished units of one step towards a fixed total for a StageProgressFn: Tick() from any
// thread, the callback one call at a time. An empty callback makes Tick() free.
class ProgressCounter {
 public:
  ProgressCounter(const StageProgressFn& fn, std::string_view step, std::string_view unit, std::size_t total)
      : fn_(fn), step_(step), unit_(unit), total_(total) {}
  void Tick() {
    if (!fn_) return;
    std::lock_guard lock(mutex_);
    fn_({step_, ++done_, total_, unit_});
  }

 private:
  const StageProgressFn& fn_;
  std::string_view step_, unit_;
  std::size_t total_;
  std::size_t done_ = 0;
  std::mutex mutex_;
};

}  // namespace gsh::models_detail
