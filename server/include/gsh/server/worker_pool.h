#pragma once
// The bounded pool that runs all pipeline work, so that gRPC's own threads only move bytes.
// A full queue is answered at once (TrySubmit returns false: the caller replies
// RESOURCE_EXHAUSTED) instead of letting work pile up behind slow requests.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace gsh::server {

class WorkerPool {
 public:
  using Task = std::move_only_function<void()>;

  // threads >= 1. queue_capacity tasks may wait in addition to one per idle worker: with
  // capacity 0 a task is accepted only when a worker is free to take it.
  WorkerPool(int threads, std::size_t queue_capacity);
  ~WorkerPool();  // Stop()

  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // False when the queue is full or the pool is stopping; the task is then not run.
  bool TrySubmit(Task task);

  // Refuses new tasks, runs the queued ones (each must finish its RPC), joins the threads.
  // Idempotent.
  void Stop();

  std::size_t QueueDepth() const;  // tasks waiting, not yet taken by a worker
  int threads() const { return thread_count_; }
  std::size_t queue_capacity() const { return capacity_; }

 private:
  void Run();

  const int thread_count_;
  const std::size_t capacity_;
  std::mutex stop_mutex_;  // serialises Stop(): joining one thread twice is undefined
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<Task> queue_;
  std::size_t idle_;  // workers not running a task (all of them before they first wait)
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace gsh::server
