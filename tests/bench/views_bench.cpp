// A view's visibility test at the size the trainer renders views from: Hidden Point Removal on
// a dense sampling, and the mesh's own depth buffer (MeshVisibility) on the same number of
// samples of a torus mesh of about as many triangles as a psb-dev mesh.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>

#include "gsh/sampling.h"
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

// A torus (radii 1 and 0.35) of rings x segments quads, two triangles each.
Mesh TorusMesh(int rings, int segments) {
  Mesh mesh;
  for (int i = 0; i < rings; ++i) {
    const double u = 2.0 * std::numbers::pi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double v = 2.0 * std::numbers::pi * j / segments;
      const double r = 1.0 + 0.35 * std::cos(v);
      mesh.vertices.emplace_back(static_cast<float>(r * std::cos(u)), static_cast<float>(r * std::sin(u)),
                                 static_cast<float>(0.35 * std::sin(v)));
    }
  }
  const auto at = [&](int i, int j) { return (i % rings) * segments + (j % segments); };
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      mesh.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      mesh.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  }
  return mesh;
}

// Argument: the number of samples; the mesh has 10,000 triangles.
void BM_MeshVisibility(benchmark::State& state) {
  const Mesh mesh = TorusMesh(100, 50);
  const auto samples = SampleSurface(mesh, {.num_points = static_cast<std::size_t>(state.range(0))});
  if (!samples) return state.SkipWithError(samples.error().message.c_str());
  const auto camera = CameraPosition(*samples, {30.0f, 0.0f}, ViewParams{});
  if (!camera) return state.SkipWithError(camera.error().message.c_str());
  for (auto _ : state) {
    auto visible = MeshVisibility(mesh, *samples, *camera);
    if (!visible) return state.SkipWithError(visible.error().message.c_str());
    benchmark::DoNotOptimize(visible->data());
    state.counters["visible"] = static_cast<double>(visible->size());
  }
}
BENCHMARK(BM_MeshVisibility)->Arg(8000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace gsh
