// Hidden Point Removal on a dense sampling, the size the trainer renders views from.
#include <benchmark/benchmark.h>

#include "gsh/views.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

void BM_HiddenPointRemoval(benchmark::State& state) {
  const Cloud torus = test::MakeTorus(static_cast<int>(state.range(0)));
  const auto camera = CameraPosition(torus, {30.0f, 0.0f}, ViewParams{});
  if (!camera) return state.SkipWithError(camera.error().message.c_str());
  for (auto _ : state) {
    auto visible = HiddenPointRemoval(torus, *camera, HprParams{});
    if (!visible) return state.SkipWithError(visible.error().message.c_str());
    benchmark::DoNotOptimize(visible->data());
  }
}
BENCHMARK(BM_HiddenPointRemoval)->Arg(8000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace gsh
