// The bounded pool: runs everything it accepts, refuses deterministically when full, drains on
// Stop.
#include "gsh/server/worker_pool.h"

#include <atomic>
#include <future>

#include <gtest/gtest.h>

#include "server/test_server.h"

namespace gsh::server {
namespace {

TEST(WorkerPool, RunsEveryAcceptedTask) {
  std::atomic<int> ran = 0;
  {
    WorkerPool pool(3, 100);
    for (int i = 0; i < 100; ++i) ASSERT_TRUE(pool.TrySubmit([&] { ++ran; }));
  }  // the destructor drains the queue
  EXPECT_EQ(ran.load(), 100);
}

TEST(WorkerPool, FullQueueIsRefusedWhileTheWorkerIsHeld) {
  WorkerPool pool(1, 2);
  test::Gate gate;
  ASSERT_TRUE(pool.TrySubmit([&] { gate.Enter(); }));
  ASSERT_TRUE(gate.WaitEntered());  // the only worker is busy: the queue is empty
  std::atomic<int> ran = 0;
  EXPECT_TRUE(pool.TrySubmit([&] { ++ran; }));
  EXPECT_TRUE(pool.TrySubmit([&] { ++ran; }));
  EXPECT_EQ(pool.QueueDepth(), 2u);
  EXPECT_FALSE(pool.TrySubmit([&] { ran += 100; }));  // full
  gate.Release();
  pool.Stop();
  EXPECT_EQ(ran.load(), 2);
}

TEST(WorkerPool, CapacityZeroAcceptsOnlyWhatAFreeWorkerCanTake) {
  WorkerPool pool(1, 0);
  test::Gate gate;
  ASSERT_TRUE(pool.TrySubmit([&] { gate.Enter(); }));
  ASSERT_TRUE(gate.WaitEntered());
  EXPECT_FALSE(pool.TrySubmit([] {}));
  gate.Release();
  // Once the worker is idle again it takes the next task.
  EXPECT_TRUE(test::Eventually([&] {
    std::promise<void> done;
    if (!pool.TrySubmit([&] { done.set_value(); })) return false;
    done.get_future().wait();
    return true;
  }));
}

TEST(WorkerPool, StopRunsQueuedTasksThenRefuses) {
  WorkerPool pool(1, 4);
  test::Gate gate;
  std::atomic<int> ran = 0;
  ASSERT_TRUE(pool.TrySubmit([&] { gate.Enter(); }));
  ASSERT_TRUE(gate.WaitEntered());
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(pool.TrySubmit([&] { ++ran; }));
  std::thread stopper([&] { pool.Stop(); });
  gate.Release();
  stopper.join();
  EXPECT_EQ(ran.load(), 4);  // each queued task owes a client an answer
  EXPECT_FALSE(pool.TrySubmit([] {}));
  pool.Stop();  // idempotent
  EXPECT_EQ(pool.threads(), 1);
  EXPECT_EQ(pool.queue_capacity(), 4u);
}

TEST(WorkerPool, MoveOnlyTasks) {
  WorkerPool pool(1, 1);
  auto value = std::make_unique<int>(7);
  std::promise<int> got;
  ASSERT_TRUE(pool.TrySubmit([v = std::move(value), &got] { got.set_value(*v); }));
  EXPECT_EQ(got.get_future().get(), 7);
}

}  // namespace
}  // namespace gsh::server
