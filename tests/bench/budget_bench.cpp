// The budget stage against adversarial clouds (issue 14): each case has about 1M points, and the
// goal is that none costs more than 2x the uniform cloud of the same size. Measured end to end
// as the server pays it for the default model's descriptor (ESF: entry checks, extent scale,
// budget, ESF), so that any O(N) stage shows up. Report the ratios of one run, not the times.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "gsh/pipeline.h"
#include "gsh/preprocess.h"

namespace gsh {
namespace {

constexpr std::size_t kPoints = 999'999;

float Uniform(std::mt19937_64& rng) { return static_cast<float>(static_cast<double>(rng() >> 11) * 0x1.0p-53); }

Eigen::Vector3f InCube(std::mt19937_64& rng) { return {Uniform(rng), Uniform(rng), Uniform(rng)}; }

// 999,999 points uniform in a unit cube (12 MB on the wire).
Cloud UniformCube() {
  std::mt19937_64 rng(1);
  Cloud cloud;
  for (std::size_t i = 0; i < kPoints; ++i) cloud.points.push_back(InCube(rng));
  return cloud;
}

// 760,000 points at one spot plus a 62^3 lattice: a voxel leaf search that counts on the cloud
// thinning as the leaf grows meets a clump that never thins.
Cloud SpotAndLattice() {
  Cloud cloud;
  for (int x = 0; x < 62; ++x)
    for (int y = 0; y < 62; ++y)
      for (int z = 0; z < 62; ++z) cloud.points.emplace_back(static_cast<float>(x) / 61.0f, static_cast<float>(y) / 61.0f, static_cast<float>(z) / 61.0f);
  while (cloud.size() < kPoints) cloud.points.emplace_back(0.5f, 0.5f, 0.5f);
  return cloud;
}

// The points the budget stage's probe will draw (the seed is in the model file) all in one spot,
// the rest uniform: the probe says the cloud is tiny, the cloud says otherwise.
Cloud AroundTheProbe() {
  std::mt19937_64 rng(2);
  Cloud cloud;
  for (std::size_t i = 0; i < kPoints; ++i) cloud.points.push_back(InCube(rng));
  for (std::size_t i : internal::BudgetProbe(kPoints, PipelineParams{}.budget)) cloud.points[i] = {0.5f, 0.5f, 0.5f};
  return cloud;
}

// The other way round: the probe spread over the cube, everything else at one spot.
Cloud ProbeSpread() {
  std::mt19937_64 rng(3);
  Cloud cloud{std::vector<Eigen::Vector3f>(kPoints, Eigen::Vector3f(0.5f, 0.5f, 0.5f)), {}};
  for (std::size_t i : internal::BudgetProbe(kPoints, PipelineParams{}.budget)) cloud.points[i] = InCube(rng);
  return cloud;
}

// All but 1000 points identical, those 1000 spread 10^6 units away: a huge extent over a clump.
Cloud ClumpAndFarOutliers() {
  std::mt19937_64 rng(4);
  Cloud cloud{std::vector<Eigen::Vector3f>(kPoints, Eigen::Vector3f(0.5f, 0.5f, 0.5f)), {}};
  for (std::size_t i = 0; i < 1000; ++i) cloud.points[i * 997] = InCube(rng) * 1e6f;
  return cloud;
}

// 28^3 clumps of identical points on a lattice, the probe at one spot: no grid the passes try
// fits, and the random fallback answers.
Cloud ClumpsAroundTheProbe() {
  Cloud cloud;
  while (cloud.size() + 28 * 28 * 28 <= kPoints)
    for (int x = 0; x < 28; ++x)
      for (int y = 0; y < 28; ++y)
        for (int z = 0; z < 28; ++z) cloud.points.emplace_back(static_cast<float>(x) / 27.0f, static_cast<float>(y) / 27.0f,
                                                              static_cast<float>(z) / 27.0f);
  for (std::size_t i : internal::BudgetProbe(cloud.size(), PipelineParams{}.budget)) cloud.points[i] = {0.5f, 0.5f, 0.5f};
  return cloud;
}

void BM_BudgetEndToEnd(benchmark::State& state, Cloud (*make)()) {
  const Cloud cloud = make();
  for (auto _ : state) {
    auto d = ComputeDescriptor(cloud, DescriptorKind::kEsf, nullptr);
    benchmark::DoNotOptimize(d);
    if (!d) {
      state.SetLabel("refused: " + d.error().message.substr(0, 60));
      continue;
    }
    std::string label;  // where the time goes, ms per stage (last iteration)
    for (const StageTime& t : d->diagnostics.stages) {
      if (t.milliseconds >= 1.0) label += t.stage + " " + std::to_string(static_cast<int>(t.milliseconds)) + " ";
    }
    state.SetLabel(label + "points " + std::to_string(d->diagnostics.points_used));
  }
}

BENCHMARK_CAPTURE(BM_BudgetEndToEnd, uniform_cube, UniformCube)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_BudgetEndToEnd, spot_and_lattice, SpotAndLattice)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_BudgetEndToEnd, around_the_probe, AroundTheProbe)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_BudgetEndToEnd, probe_spread, ProbeSpread)->Unit(benchmark::kMillisecond)->MinTime(1.0);
BENCHMARK_CAPTURE(BM_BudgetEndToEnd, clump_and_far_outliers, ClumpAndFarOutliers)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);
BENCHMARK_CAPTURE(BM_BudgetEndToEnd, clumps_around_the_probe, ClumpsAroundTheProbe)
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);

// How late a deadline is noticed: the stop check expires `state.range(0)` ms into the request,
// and overrun_ms is the time from expiry to the pipeline's return (goal: under 50 ms, whatever
// stage was running). Worst case over the adversarial clouds.
void BM_DeadlineOverrun(benchmark::State& state) {
  static const std::vector<Cloud> clouds = {UniformCube(), SpotAndLattice(), AroundTheProbe(), ProbeSpread(),
                                            ClumpsAroundTheProbe()};
  const auto after = std::chrono::milliseconds(state.range(0));
  double worst = 0.0;
  for (auto _ : state) {
    for (const Cloud& cloud : clouds) {
      const auto expiry = std::chrono::steady_clock::now() + after;
      const StopCheck stop = [expiry]() -> Status {
        if (std::chrono::steady_clock::now() >= expiry) return MakeError(ErrorCode::kDeadlineExceeded, "deadline");
        return {};
      };
      auto d = ComputeDescriptor(cloud, DescriptorKind::kEsf, nullptr, {}, stop);
      const std::chrono::duration<double, std::milli> late = std::chrono::steady_clock::now() - expiry;
      if (!d) worst = std::max(worst, late.count());
    }
  }
  state.counters["overrun_ms"] = worst;
}

BENCHMARK(BM_DeadlineOverrun)->Arg(5)->Arg(30)->Arg(60)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace gsh
