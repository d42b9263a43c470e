// All-pairs geodesic stage: the paper's Floyd-Warshall against the bit-parallel BFS, on a
// synthetic triangulated view (synthetic_graph.h); the argument is the point count.

#include <benchmark/benchmark.h>

#include <cstdint>
#include <numeric>

#include "gsh/geodesic.h"
#include "synthetic_graph.h"

namespace gsh {
namespace {

constexpr int kTypes = 8;

void ReportPairs(benchmark::State& state, const std::vector<std::uint64_t>& counts) {
  state.counters["pairs"] = static_cast<double>(std::accumulate(counts.begin(), counts.end(), std::uint64_t{0}));
}

void BM_GeodesicFloydWarshall(benchmark::State& state) {
  const SyntheticView view = MakeSyntheticView(static_cast<int>(state.range(0)), kTypes);
  for (auto _ : state) {
    auto result = FloydWarshallCounts(view.graph, view.labels, kTypes);
    if (!result) return state.SkipWithError(result.error().message.c_str());
    benchmark::DoNotOptimize(result->counts.data());
    state.counters["max_hops"] = result->max_hops;
    ReportPairs(state, result->counts);
  }
}
BENCHMARK(BM_GeodesicFloydWarshall)->Arg(2000)->Iterations(1)->Unit(benchmark::kMillisecond);

void BM_GeodesicExact(benchmark::State& state) {
  const SyntheticView view = MakeSyntheticView(static_cast<int>(state.range(0)), kTypes);
  for (auto _ : state) {
    auto result = CountPairHopDistances(view.graph, view.labels, kTypes);
    if (!result) return state.SkipWithError(result.error().message.c_str());
    benchmark::DoNotOptimize(result->counts.data());
    state.counters["max_hops"] = result->max_hops;
    ReportPairs(state, result->counts);
  }
}
BENCHMARK(BM_GeodesicExact)->Arg(2000)->Arg(10000)->Unit(benchmark::kMillisecond);

// The same search built for the baseline ISA (no POPCNT, no AVX2): what older CPUs get.
void BM_GeodesicExactBaselineKernel(benchmark::State& state) {
  const SyntheticView view = MakeSyntheticView(static_cast<int>(state.range(0)), kTypes);
  for (auto _ : state) {
    auto result = CountPairHopDistances(view.graph, view.labels, kTypes, {.kernel = GeodesicKernel::kBaseline});
    if (!result) return state.SkipWithError(result.error().message.c_str());
    benchmark::DoNotOptimize(result->counts.data());
  }
}
BENCHMARK(BM_GeodesicExactBaselineKernel)->Arg(2000)->Unit(benchmark::kMillisecond);

void BM_GeodesicWeighted(benchmark::State& state) {
  const SyntheticView view = MakeSyntheticView(static_cast<int>(state.range(0)), kTypes);
  for (auto _ : state) {
    auto result = HistogramPairDistances(view.graph, view.labels, kTypes);
    if (!result) return state.SkipWithError(result.error().message.c_str());
    benchmark::DoNotOptimize(result->counts.data());
    ReportPairs(state, result->counts);
  }
}
BENCHMARK(BM_GeodesicWeighted)->Arg(2000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace gsh
