#include "stream_watchdog.h"

#include <algorithm>
#include <vector>

namespace gsh::server {

StreamWatchdog::StreamWatchdog(std::chrono::milliseconds timeout) : timeout_(timeout) {
  if (timeout_.count() > 0) thread_ = std::thread([this] { Run(); });
}

StreamWatchdog::~StreamWatchdog() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

std::shared_ptr<StreamWatchdog::Watch> StreamWatchdog::Add() {
  auto watch = std::make_shared<Watch>();
  std::lock_guard lock(mutex_);
  watches_.insert(watch);
  return watch;
}

void StreamWatchdog::Remove(const std::shared_ptr<Watch>& watch) {
  if (!watch) return;
  std::lock_guard lock(mutex_);
  watches_.erase(watch);
}

void StreamWatchdog::MarkIdle(Watch* watch) {
  if (watch == nullptr) return;
  std::lock_guard lock(watch->mutex);
  watch->idle = true;
  watch->idle_since = Clock::now();
}

void StreamWatchdog::MarkBusy(Watch* watch) {
  if (watch == nullptr) return;
  std::lock_guard lock(watch->mutex);
  watch->idle = false;
}

void StreamWatchdog::Drain() {
  draining_ = true;
  Fire(Clock::now(), true);
}

void StreamWatchdog::Fire(Clock::time_point cutoff, bool draining) {
  std::vector<std::shared_ptr<Watch>> watches;
  {
    std::lock_guard lock(mutex_);  // released below: a stream ending inline removes itself
    watches.assign(watches_.begin(), watches_.end());
  }
  for (const std::shared_ptr<Watch>& watch : watches) {
    std::lock_guard watch_lock(watch->mutex);
    if (!watch->idle || watch->fired || !watch->on_idle || watch->idle_since > cutoff) continue;
    watch->fired = true;
    const std::function<void(bool)> on_idle = watch->on_idle;  // the stream may clear it inline
    on_idle(draining);
  }
}

void StreamWatchdog::Run() {
  // A stream is ended between timeout and timeout + period after its last message.
  const auto period = std::clamp<std::chrono::milliseconds>(timeout_ / 8, std::chrono::milliseconds(10),
                                                            std::chrono::milliseconds(1000));
  std::unique_lock lock(mutex_);
  while (!stopping_) {
    wake_.wait_for(lock, period, [this] { return stopping_; });
    if (stopping_) break;
    lock.unlock();
    Fire(Clock::now() - timeout_, false);
    lock.lock();
  }
}

}  // namespace gsh::server
