#include "gsh/server/worker_pool.h"

#include <stdexcept>

namespace gsh::server {

WorkerPool::WorkerPool(int threads, std::size_t queue_capacity)
    : thread_count_(threads), capacity_(queue_capacity), idle_(static_cast<std::size_t>(threads)) {
  if (threads < 1) throw std::logic_error("WorkerPool needs at least one thread");  // a bug in the caller
  threads_.reserve(static_cast<std::size_t>(threads));
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
}

WorkerPool::~WorkerPool() { Stop(); }

bool WorkerPool::TrySubmit(Task task) {
  {
    std::lock_guard lock(mutex_);
    // Idle workers count as free slots, so that capacity 0 still accepts work a worker can start.
    if (stopping_ || queue_.size() >= capacity_ + idle_) return false;
    queue_.push_back(std::move(task));
  }
  ready_.notify_one();
  return true;
}

void WorkerPool::Stop() {
  std::lock_guard stop_lock(stop_mutex_);
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  ready_.notify_all();
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

std::size_t WorkerPool::QueueDepth() const {
  std::lock_guard lock(mutex_);
  return queue_.size();
}

void WorkerPool::Run() {
  std::unique_lock lock(mutex_);
  for (;;) {
    ready_.wait(lock, [this] { return stopping_ || !queue_.empty(); });
    // Queued tasks still run when stopping: each one owes its client a reply.
    if (queue_.empty()) return;
    {
      Task task = std::move(queue_.front());
      queue_.pop_front();
      --idle_;
      lock.unlock();
      task();
    }  // the task's captures are released outside the lock
    lock.lock();
    ++idle_;
  }
}

}  // namespace gsh::server
