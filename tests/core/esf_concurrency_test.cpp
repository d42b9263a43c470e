// Concurrent ESF calls share no state and give bitwise the serial result (PCL's ESF drew from
// the one process-wide rand() sequence, so concurrent calls took each other's numbers). Run
// under ThreadSanitizer by `make test-tsan` (label "concurrency").
#include <cstddef>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "gsh/baselines.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

TEST(EsfConcurrency, ThreadsAreRaceFreeAndMatchSerial) {
  const std::vector<Cloud> inputs = {test::MakeSphere(1000), test::MakeBoxSurface(1000), test::MakeTorus(1000)};
  const EsfParams params{.triples = 5000};  // fewer triples keep the sanitised run short
  std::vector<std::vector<float>> serial;
  for (const auto& cloud : inputs) {
    auto esf = ComputeEsf(cloud, params);
    ASSERT_TRUE(esf) << esf.error().message;
    serial.push_back(std::move(*esf));
  }

  constexpr std::size_t kThreads = 4;
  std::vector<std::vector<std::vector<float>>> parallel(kThreads);
  std::vector<std::string> errors(kThreads);
  {
    std::vector<std::jthread> threads;
    for (std::size_t t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        for (const auto& cloud : inputs) {
          auto esf = ComputeEsf(cloud, params);
          if (!esf) {
            errors[t] = esf.error().message;
            return;
          }
          parallel[t].push_back(std::move(*esf));
        }
      });
    }
  }
  for (std::size_t t = 0; t < kThreads; ++t) {
    EXPECT_EQ(errors[t], "") << "thread " << t;
    EXPECT_EQ(parallel[t], serial) << "thread " << t;
  }
}

}  // namespace
}  // namespace gsh
