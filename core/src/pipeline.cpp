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

// The shared prefix of every descriptor: point budget, then (when `normals`) spacing and normals.
struct Prepared {
  Cloud cloud;  // with normals when asked for
  float spacing = 0.0f;
};

Result<Prepared> Prepare(const Cloud& cloud, const PipelineParams& params, bool normals, StageRunner& run,
                         PipelineDiagnostics& diag) {
  if (auto ok = CheckInputCloud(cloud); !ok) return std::unexpected(ok.error());
  diag.points_in = cloud.size();
  auto budgeted = run.Run("budget", [&] { return ReduceToBudget(cloud, params.budget); });
  if (!budgeted) return std::unexpected(budgeted.error());
  diag.points_used = budgeted->size();
  if (!normals) return Prepared{std::move(*budgeted), 0.0f};
  auto spacing = run.Run("spacing", [&] { return EstimatePointSpacing(*budgeted, params.spacing); });
  if (!spacing) return std::unexpected(spacing.error());
  diag.spacing = *spacing;
  auto with_normals = run.Run("normals", [&] { return EstimateNormals(*budgeted, *spacing, params.normals); });
  if (!with_normals) return std::unexpected(with_normals.error());
  return Prepared{std::move(*with_normals), *spacing};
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
  auto prepared = Prepare(cloud, params, true, run, diag);
  if (!prepared) return std::unexpected(prepared.error());
  auto descriptors = run.Run("local_features", [&] {
    return params.local_feature == LocalFeature::kFpfh ? ComputeFpfh(prepared->cloud, prepared->spacing, params.fpfh)
                                                       : ComputeRsd(prepared->cloud, prepared->spacing, params.rsd);
  });
  if (!descriptors) return std::unexpected(descriptors.error());
  return LocalFeatures{std::move(prepared->cloud), prepared->spacing, std::move(*descriptors)};
}

Result<Descriptor> ComputeDescriptor(const Cloud& cloud, DescriptorKind kind, const Codebook* codebook,
                                     const PipelineParams& params, const StopCheck& stop) {
  if (NeedsCodebook(kind) && codebook == nullptr) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     std::string(DescriptorKindName(kind)) + " needs a codebook, and none was given");
  }
  PipelineDiagnostics diag;
  StageRunner run(diag, stop);

  // ESF works on the points alone, VFH on points and normals.
  if (kind == DescriptorKind::kEsf || kind == DescriptorKind::kVfh) {
    auto prepared = Prepare(cloud, params, kind == DescriptorKind::kVfh, run, diag);
    if (!prepared) return std::unexpected(prepared.error());
    auto values = kind == DescriptorKind::kEsf ? run.Run("esf", [&] { return ComputeEsf(prepared->cloud, params.esf); })
                                               : run.Run("vfh", [&] { return ComputeVfh(prepared->cloud, params.vfh); });
    if (!values) return std::unexpected(values.error());
    Descriptor d = Vector(kind, std::move(*values));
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
