// Many threads computing descriptors on one shared, read-only codebook give the same results as
// one thread. Run under ThreadSanitizer by `make test-tsan` (label "concurrency").
#include <thread>

#include <gtest/gtest.h>

#include "gsh/pipeline.h"
#include "support/synthetic_codebook.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

TEST(PipelineConcurrency, SharedCodebookIsRaceFreeAndResultsMatchSerial) {
  PipelineParams params;
  auto trained = test::TrainSyntheticCodebook({test::MakeSphere(800), test::MakeBoxSurface(800), test::MakeTorus(800)},
                                              {.num_types = 5});
  ASSERT_TRUE(trained) << trained.error().message;
  const auto codebook = std::make_shared<const Codebook>(std::move(*trained));

  const std::vector<Cloud> inputs = {test::MakeCylinder(600), test::MakeTorus(600, 1.0f, 0.4f, 2),
                                     test::MakeEllipsoidView(600)};
  const DescriptorKind kinds[] = {DescriptorKind::kGsh, DescriptorKind::kBow, DescriptorKind::kGfpfh,
                                  DescriptorKind::kVfh};
  std::vector<std::vector<float>> serial;
  for (const auto& cloud : inputs) {
    for (auto kind : kinds) {
      auto d = ComputeDescriptor(cloud, kind, codebook.get(), params);
      ASSERT_TRUE(d) << d.error().message;
      serial.push_back(d->values);
    }
  }

  constexpr int kThreads = 4;
  std::vector<std::vector<std::vector<float>>> parallel(kThreads);
  std::vector<std::string> errors(kThreads);
  {
    std::vector<std::jthread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        for (const auto& cloud : inputs) {
          for (auto kind : kinds) {
            auto d = ComputeDescriptor(cloud, kind, codebook.get(), params);
            if (!d) {
              errors[static_cast<std::size_t>(t)] = d.error().message;
              return;
            }
            parallel[static_cast<std::size_t>(t)].push_back(d->values);
          }
        }
      });
    }
  }
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(errors[static_cast<std::size_t>(t)], "");
    EXPECT_EQ(parallel[static_cast<std::size_t>(t)], serial) << "thread " << t;
  }
}

}  // namespace
}  // namespace gsh
