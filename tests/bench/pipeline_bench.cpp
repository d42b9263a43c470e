// The whole pipeline against its floor: PCL's own normals + FPFH + GP3, called directly with the
// pipeline's default parameters. The input is a synthetic partial view of a closed surface (an
// ellipsoid seen from one side), the same in every run; the argument is the point count, and
// the point budget is off.

#include <benchmark/benchmark.h>

#include <pcl/common/io.h>
#include <pcl/features/fpfh.h>
#include <pcl/features/normal_3d.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/gp3.h>

#include <cmath>
#include <cstdint>

#include "allocation_counter.h"
#include "gsh/pipeline.h"
#include "support/synthetic_codebook.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

Cloud BenchView(int n) {
  return test::MakeEllipsoidView(n, Eigen::Vector3f(1.0f, 0.7f, 0.5f), Eigen::Vector3f(0.3f, 0.2f, 1.0f).normalized());
}

// The point-spacing scale keeps every point, so the pipeline does the same work as PCL's own
// stages below (BM_PclReferenceStages) at the same radii, and the point count is the argument.
PipelineParams BenchParams() {
  PipelineParams params;
  params.budget.max_points = 0;
  params.spacing.scale = LocalScale::kPointSpacing;
  params.gsh.range = GshDistanceRange::kDiameter;
  params.types.neighbours = 1;  // hard types, as before soft assignment: the soft cost is in BM_GshPipelineExtentScale/*/3
  params.fpfh.max_normal_angle_deg = 0.0f;  // every neighbour, as PCL's FPFH
  params.outliers.distance_ratio = 0.0f;    // no outlier stage, as the bundles of that pipeline
  return params;
}

// A codebook trained once on other synthetic shapes (fixed seeds: the same every run).
const Codebook& BenchCodebook() {
  static const Codebook codebook =
      *test::TrainSyntheticCodebook({test::MakeSphere(2000), test::MakeBoxSurface(2000), test::MakeTorus(2000)}, {},
                                    BenchParams());
  return codebook;
}

void BM_GshPipeline(benchmark::State& state) {
  const Cloud cloud = BenchView(static_cast<int>(state.range(0)));
  const PipelineParams params = BenchParams();
  const Codebook& codebook = BenchCodebook();
  for (auto _ : state) {
    auto d = ComputeDescriptor(cloud, DescriptorKind::kGsh, &codebook, params);
    if (!d) return state.SkipWithError(d.error().message.c_str());
    benchmark::DoNotOptimize(d->values.data());
    for (const auto& stage : d->diagnostics.stages) state.counters[stage.stage] = stage.milliseconds;
  }
}
BENCHMARK(BM_GshPipeline)->Arg(2000)->Arg(10000)->Unit(benchmark::kMillisecond);

// The defaults of new models (object-extent scale): the cloud is first thinned to the scale's
// density, so a denser input of the same surface costs little more.
// Second argument: surface types per point (1 hard, 3 soft assignment).
void BM_GshPipelineExtentScale(benchmark::State& state) {
  const Cloud cloud = BenchView(static_cast<int>(state.range(0)));
  PipelineParams params;
  params.budget.max_points = 0;
  params.types = {.neighbours = static_cast<int>(state.range(1)), .sharpness = 2.0f};
  const Codebook& codebook = BenchCodebook();
  for (auto _ : state) {
    const std::uint64_t before = bench::Allocations();
    auto d = ComputeDescriptor(cloud, DescriptorKind::kGsh, &codebook, params);
    if (bench::Counting()) state.counters["allocations"] = static_cast<double>(bench::Allocations() - before);
    if (!d) return state.SkipWithError(d.error().message.c_str());
    benchmark::DoNotOptimize(d->values.data());
    state.counters["points_used"] = static_cast<double>(d->diagnostics.points_used);
  }
}
BENCHMARK(BM_GshPipelineExtentScale)->ArgsProduct({{2000, 10000}, {1, 3}})->Unit(benchmark::kMillisecond);

// BM_GshPipelineExtentScale/N/3 with straight-line pair distances (GshDistance::kEuclidean): no
// triangulation, no surface graph.
void BM_GshPipelineEuclidean(benchmark::State& state) {
  const Cloud cloud = BenchView(static_cast<int>(state.range(0)));
  PipelineParams params;
  params.budget.max_points = 0;
  params.gsh.distance = GshDistance::kEuclidean;
  const Codebook& codebook = BenchCodebook();
  for (auto _ : state) {
    auto d = ComputeDescriptor(cloud, DescriptorKind::kGsh, &codebook, params);
    if (!d) return state.SkipWithError(d.error().message.c_str());
    benchmark::DoNotOptimize(d->values.data());
    state.counters["points_used"] = static_cast<double>(d->diagnostics.points_used);
  }
}
BENCHMARK(BM_GshPipelineEuclidean)->Arg(2000)->Arg(10000)->Unit(benchmark::kMillisecond);

// The ESF path at the defaults of new models (the default bundle's other descriptor, and the
// model before it): time and heap allocations per call (malloc, calloc, realloc and the aligned
// forms; allocation_counter.h).
void BM_EsfPipeline(benchmark::State& state) {
  const Cloud cloud = BenchView(static_cast<int>(state.range(0)));
  PipelineParams params;
  params.budget.max_points = 0;
  for (auto _ : state) {
    const std::uint64_t before = bench::Allocations();
    auto d = ComputeDescriptor(cloud, DescriptorKind::kEsf, nullptr, params);
    if (bench::Counting()) state.counters["allocations"] = static_cast<double>(bench::Allocations() - before);
    if (!d) return state.SkipWithError(d.error().message.c_str());
    benchmark::DoNotOptimize(d->values.data());
    state.counters["points_used"] = static_cast<double>(d->diagnostics.points_used);
  }
}
BENCHMARK(BM_EsfPipeline)->Arg(2000)->Arg(10000)->Unit(benchmark::kMillisecond);

// The sparse-outlier stage alone (on in both pipelines above), at the point counts of a view and
// of its cap: a random subset, one kd-tree, an 8-NN search per point.
void BM_SparseOutliers(benchmark::State& state) {
  const Cloud cloud = BenchView(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    auto kept = RemoveSparseOutliers(cloud);
    if (!kept) return state.SkipWithError(kept.error().message.c_str());
    benchmark::DoNotOptimize(kept->points.data());
  }
}
BENCHMARK(BM_SparseOutliers)->Arg(2000)->Arg(10000)->Arg(16384)->Unit(benchmark::kMillisecond);

void BM_PclReferenceStages(benchmark::State& state) {
  const Cloud cloud = BenchView(static_cast<int>(state.range(0)));
  const PipelineParams params = BenchParams();
  const float spacing = *EstimatePointSpacing(cloud, params.spacing);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : cloud.points) xyz->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  for (auto _ : state) {
    auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>();
    tree->setInputCloud(xyz);
    pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> ne;
    ne.setInputCloud(xyz);
    ne.setSearchMethod(tree);
    ne.setRadiusSearch(params.normals.SearchRadius(spacing));
    pcl::PointCloud<pcl::Normal>::Ptr normals(new pcl::PointCloud<pcl::Normal>);
    ne.compute(*normals);

    pcl::FPFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> fpfh;
    fpfh.setInputCloud(xyz);
    fpfh.setInputNormals(normals);
    fpfh.setSearchMethod(tree);
    fpfh.setRadiusSearch(params.fpfh.SearchRadius(spacing));
    pcl::PointCloud<pcl::FPFHSignature33> features;
    fpfh.compute(features);

    pcl::PointCloud<pcl::PointNormal>::Ptr with_normals(new pcl::PointCloud<pcl::PointNormal>);
    pcl::concatenateFields(*xyz, *normals, *with_normals);
    auto tree2 = std::make_shared<pcl::search::KdTree<pcl::PointNormal>>();
    tree2->setInputCloud(with_normals);
    pcl::GreedyProjectionTriangulation<pcl::PointNormal> gp3;
    gp3.setSearchRadius(params.surface.SearchRadius(spacing));
    gp3.setMu(params.surface.mu);
    gp3.setMaximumNearestNeighbors(params.surface.max_nearest_neighbors);
    gp3.setMaximumSurfaceAngle(params.surface.max_surface_angle_deg * static_cast<float>(M_PI) / 180.0f);
    gp3.setMinimumAngle(params.surface.min_angle_deg * static_cast<float>(M_PI) / 180.0f);
    gp3.setMaximumAngle(params.surface.max_angle_deg * static_cast<float>(M_PI) / 180.0f);
    gp3.setNormalConsistency(params.surface.normal_consistency);
    gp3.setInputCloud(with_normals);
    gp3.setSearchMethod(tree2);
    std::vector<pcl::Vertices> polygons;
    gp3.reconstruct(polygons);
    benchmark::DoNotOptimize(polygons.data());
    benchmark::DoNotOptimize(features.data());
  }
}
BENCHMARK(BM_PclReferenceStages)->Arg(2000)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace gsh
