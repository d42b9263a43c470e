#include "gsh/pipeline.h"

#include <chrono>
#include <cmath>
#include <numeric>
#include <string>

namespace gsh {
namespace {

// Runs one stage, records its time, and checks the stop condition afterwards.
class StageRunner {
 public:
  StageRunner(PipelineDiagnostics& diagnostics, const StopCheck& stop) : diagnostics_(diagnostics), stop_(stop) {}

  template <typename F>
  auto Run(const char* stage, F&& f) -> decltype(f()) {
    if (stop_) {
      if (auto ok = stop_(); !ok) return std::unexpected(ok.error());
    }
    const auto start = std::chrono::steady_clock::now();
    auto result = f();
    const std::chrono::duration<double, std::milli> elapsed = std::chrono::steady_clock::now() - start;
    diagnostics_.stages.push_back({stage, elapsed.count()});
    if (!result) {
      return std::unexpected(Error{result.error().code, std::string(stage) + ": " + result.error().message});
    }
    return result;
  }

 private:
  PipelineDiagnostics& diagnostics_;
  const StopCheck& stop_;
};

Status CheckInputCloud(const Cloud& cloud) {
  if (cloud.empty()) return MakeError(ErrorCode::kInvalidArgument, "the cloud is empty");
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!cloud.points[i].allFinite()) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "point " + std::to_string(i) + " has a non-finite coordinate (NaN or Inf)");
    }
  }
  return {};
}

bool NeedsCodebook(DescriptorKind kind) {
  return kind == DescriptorKind::kGsh || kind == DescriptorKind::kBow || kind == DescriptorKind::kGfpfh;
}

Descriptor Vector(DescriptorKind kind, std::vector<float> values) {
  Descriptor d;
  d.kind = kind;
  d.rows = 1;
  d.cols = static_cast<int>(values.size());
  d.values = std::move(values);
  return d;
}

}  // namespace

double PipelineDiagnostics::TotalMilliseconds() const {
  return std::accumulate(stages.begin(), stages.end(), 0.0,
                         [](double sum, const StageTime& s) { return sum + s.milliseconds; });
}

Status ValidatePipelineParams(const PipelineParams& params) {
  for (const Status& ok : {ValidateParams(params.spacing), ValidateParams(params.normals),
                           ValidateParams(params.fpfh), ValidateParams(params.rsd), ValidateParams(params.surface),
                           ValidateParams(params.vfh), ValidateParams(params.esf), ValidateParams(params.gfpfh)}) {
    if (!ok) return ok;
  }
  if (params.gsh.num_bins < 1 || params.gsh.num_bins > 1000) {
    return MakeError(ErrorCode::kInvalidArgument, "gsh.num_bins must be in [1, 1000]");
  }
  if (params.budget.max_points != 0 && params.budget.max_points < kMinStagePoints) {
    return MakeError(ErrorCode::kInvalidArgument, "budget.max_points must be 0 (off) or at least " +
                                                      std::to_string(kMinStagePoints));
  }
  return {};
}

Result<LocalFeatures> ComputeLocalFeatures(const Cloud& cloud, const PipelineParams& params,
                                           PipelineDiagnostics* diagnostics, const StopCheck& stop) {
  PipelineDiagnostics local_diagnostics;
  PipelineDiagnostics& diag = diagnostics ? *diagnostics : local_diagnostics;
  StageRunner run(diag, stop);
  if (auto ok = CheckInputCloud(cloud); !ok) return std::unexpected(ok.error());
  diag.points_in = cloud.size();

  auto budgeted = run.Run("budget", [&] { return ReduceToBudget(cloud, params.budget); });
  if (!budgeted) return std::unexpected(budgeted.error());
  diag.points_used = budgeted->size();
  auto spacing = run.Run("spacing", [&] { return EstimatePointSpacing(*budgeted, params.spacing); });
  if (!spacing) return std::unexpected(spacing.error());
  diag.spacing = *spacing;
  auto with_normals = run.Run("normals", [&] { return EstimateNormals(*budgeted, *spacing, params.normals); });
  if (!with_normals) return std::unexpected(with_normals.error());
  auto descriptors = run.Run("local_features", [&] {
    return params.local_feature == LocalFeature::kFpfh ? ComputeFpfh(*with_normals, *spacing, params.fpfh)
                                                       : ComputeRsd(*with_normals, *spacing, params.rsd);
  });
  if (!descriptors) return std::unexpected(descriptors.error());
  return LocalFeatures{std::move(*with_normals), *spacing, std::move(*descriptors)};
}

Result<Descriptor> ComputeDescriptor(const Cloud& cloud, DescriptorKind kind, const Codebook* codebook,
                                     const PipelineParams& params, const StopCheck& stop) {
  if (NeedsCodebook(kind) && codebook == nullptr) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     std::string(DescriptorKindName(kind)) + " needs a codebook, and none was given");
  }
  PipelineDiagnostics diag;
  StageRunner run(diag, stop);
  if (auto ok = CheckInputCloud(cloud); !ok) return std::unexpected(ok.error());
  diag.points_in = cloud.size();

  if (kind == DescriptorKind::kEsf) {  // ESF works on the points alone
    auto budgeted = run.Run("budget", [&] { return ReduceToBudget(cloud, params.budget); });
    if (!budgeted) return std::unexpected(budgeted.error());
    diag.points_used = budgeted->size();
    auto esf = run.Run("esf", [&] { return ComputeEsf(*budgeted, params.esf); });
    if (!esf) return std::unexpected(esf.error());
    Descriptor d = Vector(kind, std::move(*esf));
    d.diagnostics = std::move(diag);
    return d;
  }

  if (kind == DescriptorKind::kVfh) {  // VFH needs normals, not local descriptors
    auto budgeted = run.Run("budget", [&] { return ReduceToBudget(cloud, params.budget); });
    if (!budgeted) return std::unexpected(budgeted.error());
    diag.points_used = budgeted->size();
    auto spacing = run.Run("spacing", [&] { return EstimatePointSpacing(*budgeted, params.spacing); });
    if (!spacing) return std::unexpected(spacing.error());
    diag.spacing = *spacing;
    auto with_normals = run.Run("normals", [&] { return EstimateNormals(*budgeted, *spacing, params.normals); });
    if (!with_normals) return std::unexpected(with_normals.error());
    auto vfh = run.Run("vfh", [&] { return ComputeVfh(*with_normals, params.vfh); });
    if (!vfh) return std::unexpected(vfh.error());
    Descriptor d = Vector(kind, std::move(*vfh));
    d.diagnostics = std::move(diag);
    return d;
  }

  auto local = ComputeLocalFeatures(cloud, params, &diag, stop);
  if (!local) return std::unexpected(local.error());
  auto labels = run.Run("assign", [&] { return AssignTypes(*codebook, local->descriptors); });
  if (!labels) return std::unexpected(labels.error());
  const int num_types = codebook->NumTypes();

  Descriptor d;
  if (kind == DescriptorKind::kBow) {
    auto bow = run.Run("bow", [&] { return ComputeBow(*labels, num_types); });
    if (!bow) return std::unexpected(bow.error());
    d = Vector(kind, std::move(*bow));
  } else if (kind == DescriptorKind::kGfpfh) {
    auto gfpfh = run.Run("gfpfh", [&] { return ComputeGfpfh(local->cloud, *labels, num_types, params.gfpfh); });
    if (!gfpfh) return std::unexpected(gfpfh.error());
    d = Vector(kind, std::move(*gfpfh));
  } else {
    auto triangulation =
        run.Run("triangulate", [&] { return Triangulate(local->cloud, local->spacing, params.surface); });
    if (!triangulation) return std::unexpected(triangulation.error());
    auto surface = run.Run("surface_graph", [&] {
      return BuildSurfaceGraph(local->cloud, triangulation->triangles, params.graph);
    });
    if (!surface) return std::unexpected(surface.error());
    diag.surface = surface->diagnostics;
    Result<GshMatrix> gsh = MakeError(ErrorCode::kInternal, "unreachable");
    if (params.weighted_geodesics) {
      WeightedGeodesicParams weighted = params.weighted;
      weighted.num_bins = params.gsh.num_bins;  // binned once against the final boundaries
      auto histogram = run.Run("geodesics", [&] {
        return HistogramPairDistances(surface->graph, *labels, num_types, weighted);
      });
      if (!histogram) return std::unexpected(histogram.error());
      diag.max_geodesic_length = histogram->max_distance;
      gsh = run.Run("gsh", [&] { return ComputeGsh(*histogram, params.gsh); });
    } else {
      auto counts = run.Run("geodesics", [&] {
        return CountPairHopDistances(surface->graph, *labels, num_types, params.geodesic);
      });
      if (!counts) return std::unexpected(counts.error());
      diag.max_geodesic_hops = counts->max_hops;
      gsh = run.Run("gsh", [&] { return ComputeGsh(*counts, params.gsh); });
    }
    if (!gsh) return std::unexpected(gsh.error());
    d.kind = kind;
    d.rows = gsh->rows;
    d.cols = gsh->cols;
    d.values = std::move(gsh->values);
  }
  d.labels = std::move(*labels);
  d.diagnostics = std::move(diag);
  return d;
}

}  // namespace gsh
