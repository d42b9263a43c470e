// Prediction cost of the two model kinds (issue 16: the linear-memory path must not cost a request
// more than the exact one): K = 12 classes, GSH + ESF-sized vectors (280 + 640), l support vectors
// (the exact model's) or landmarks (the linear one's). Timed: PredictProbabilitiesAndSimilarity,
// what a request runs. The coefficients are random: the cost does not depend on their values.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <random>
#include <vector>

#include "gsh/classifier.h"

namespace gsh {
namespace {

constexpr int kClasses = 12;

std::vector<float> Histogram(std::mt19937_64& rng, std::size_t dim) {
  std::vector<float> h(dim);
  for (float& v : h) v = static_cast<float>(rng() >> 40) * 0x1.0p-24f;
  return h;
}

SvmModel SyntheticModel(SvmDecision decision, int l) {
  std::mt19937_64 rng(static_cast<std::uint64_t>(l));
  SvmModel m;
  m.decision = decision;
  m.num_classes = kClasses;
  for (int c = 0; c < kClasses; ++c) m.labels.push_back(c);
  m.kernel = {{280, 640}, {0.5, 0.5}, {2.0, 2.0}};
  for (int i = 0; i < l; ++i) m.support_vectors.push_back(Histogram(rng, 920));
  m.num_support_vectors.assign(kClasses, l / kClasses);
  m.num_support_vectors.back() += l % kClasses;
  const int rows = decision == SvmDecision::kOneVsRest ? kClasses : kClasses - 1;
  const std::size_t offsets = decision == SvmDecision::kOneVsRest ? kClasses : kClasses * (kClasses - 1) / 2;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int r = 0; r < rows; ++r) {
    std::vector<double> row(static_cast<std::size_t>(l));
    for (double& v : row) v = u(rng);
    m.coefficients.push_back(std::move(row));
  }
  for (std::size_t p = 0; p < offsets; ++p) {
    m.rho.push_back(u(rng));
    m.prob_a.push_back(-1.0 - u(rng) * 0.5);
    m.prob_b.push_back(u(rng) * 0.1);
  }
  return m;
}

void Predict(benchmark::State& state, SvmDecision decision) {
  const SvmModel model = SyntheticModel(decision, static_cast<int>(state.range(0)));
  if (!ValidateSvmModel(model)) {
    state.SkipWithError("invalid synthetic model");
    return;
  }
  std::mt19937_64 rng(99);
  const std::vector<float> query = Histogram(rng, 920);
  for (auto _ : state) {
    auto answer = PredictProbabilitiesAndSimilarity(model, query);
    benchmark::DoNotOptimize(answer);
  }
}

void BM_PredictExactOneVsOne(benchmark::State& state) { Predict(state, SvmDecision::kOneVsOne); }
void BM_PredictLinearOneVsRest(benchmark::State& state) { Predict(state, SvmDecision::kOneVsRest); }

BENCHMARK(BM_PredictExactOneVsOne)->Arg(1000)->Arg(2000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PredictLinearOneVsRest)->Arg(1000)->Arg(2000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace gsh
