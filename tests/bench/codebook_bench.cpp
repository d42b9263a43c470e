// Codebook stage timings: per-request assignment (2000 points, FPFH-sized) and offline training.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>

#include "gsh/codebook.h"
#include "gsh/codebook_training.h"

namespace gsh {
namespace {

// FPFH-like rows: three 11-bin sub-histograms, each summing to 100 as in PCL.
DescriptorMatrix RandomFpfh(Eigen::Index rows, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  DescriptorMatrix m(rows, 33);
  for (Eigen::Index p = 0; p < rows; ++p) {
    for (Eigen::Index part = 0; part < 3; ++part) {
      const Eigen::Index peak = static_cast<Eigen::Index>(rng() % 11);
      float sum = 0.0f;
      for (Eigen::Index i = 0; i < 11; ++i) {
        const float spread = i == peak ? 8.0f : 1.0f;
        m(p, part * 11 + i) = spread * static_cast<float>(rng() >> 40) * 0x1.0p-24f;
        sum += m(p, part * 11 + i);
      }
      m.block(p, part * 11, 1, 11) *= 100.0f / sum;
    }
  }
  return m;
}

void BM_CodebookAssign(benchmark::State& state) {
  const DescriptorMatrix points = RandomFpfh(state.range(0), 1);
  CodebookParams params;
  params.num_types = static_cast<int>(state.range(1));
  params.max_iterations = 0;  // seeds are enough to time the assignment
  const Codebook codebook = TrainCodebook(RandomFpfh(5000, 2), params).value();
  for (auto _ : state) {
    auto labels = AssignTypes(codebook, points);
    benchmark::DoNotOptimize(labels);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK(BM_CodebookAssign)->ArgsProduct({{2000}, {7, 30, 50}})->Unit(benchmark::kMicrosecond);

void BM_CodebookTrain(benchmark::State& state) {
  const DescriptorMatrix samples = RandomFpfh(state.range(0), 3);
  CodebookParams params;
  params.num_types = static_cast<int>(state.range(1));
  for (auto _ : state) {
    auto codebook = TrainCodebook(samples, params);
    benchmark::DoNotOptimize(codebook);
  }
}
BENCHMARK(BM_CodebookTrain)->ArgsProduct({{20000}, {7, 30}})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace gsh
