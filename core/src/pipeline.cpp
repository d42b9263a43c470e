#include "gsh/pipeline.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>
#include <string>
#include <string_view>

#include "checked_stages.h"
#include "pcl_convert.h"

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
      // "esf: ESF: ..." says the same thing twice: a message that already names the stage keeps
      // its own wording.
      const std::string& message = result.error().message;
      const std::string_view name(stage);
      const bool named = message.size() > name.size() && message[name.size()] == ':' &&
                         std::equal(name.begin(), name.end(), message.begin(), [](char a, char b) {
                           return std::tolower(static_cast<unsigned char>(a)) == std::tolower(static_cast<unsigned char>(b));
                         });
      return std::unexpected(Error{result.error().code, named ? message : std::string(stage) + ": " + message});
    }
    return result;
  }

  // For the stages that check it inside their own loops.
  const StopCheck& stop() const { return stop_; }

 private:
  PipelineDiagnostics& diagnostics_;
  const StopCheck& stop_;
};

// Once, at the entry, before any work: the same refusal whatever the descriptor. The only pass
// over the request's points that checks finiteness and magnitude; the stages after it trust it
// (checked_stages.h).
Result<internal::ObjectGeometry> CheckInputCloud(const Cloud& cloud) {
  return internal::CheckObjectCloud(cloud, false, "", kMinRadiusToCoordinate);
}

Descriptor Vector(DescriptorKind kind, std::vector<float> values) {
  Descriptor d;
  d.kind = kind;
  d.rows = 1;
  d.cols = static_cast<int>(values.size());
  d.values = std::move(values);
  return d;
}

// The shared prefix of every descriptor: the input checked, the point budget, then (when
// `normals`) spacing and normals over one search space that the later stages share.
struct Prepared {
  Cloud cloud;  // with normals when asked for
  float spacing = 0.0f;
  internal::ObjectGeometry geometry;              // of `cloud`, checked once
  std::optional<internal::SearchSpace> search;    // over `cloud` (with its normals), when asked for
};

// Sparse outliers go before anything measures the object: the extent and the thinning would give
// each of them the weight of a patch of surface. `filtered` stays empty when the stage is off.
Status DropOutliers(const Cloud& cloud, const OutlierParams& params, StageRunner& run, std::optional<Cloud>& filtered) {
  if (params.distance_ratio == 0.0f) return {};
  auto kept = run.Run("outliers", [&] { return RemoveSparseOutliers(cloud, params, run.stop()); });
  if (!kept) return std::unexpected(kept.error());
  filtered = std::move(*kept);
  return {};
}

Result<Prepared> Prepare(const Cloud& input_cloud, const PipelineParams& params, bool normals, StageRunner& run,
                         PipelineDiagnostics& diag) {
  // Parameters once per request (the bundle loader has checked them too); the stages below do
  // not validate their own.
  if (auto ok = ValidatePipelineParams(params); !ok) return std::unexpected(ok.error());
  const auto input = CheckInputCloud(input_cloud);
  if (!input) return std::unexpected(input.error());
  diag.points_in = input_cloud.size();
  std::optional<Cloud> filtered;
  if (auto ok = DropOutliers(input_cloud, params.outliers, run, filtered); !ok) return std::unexpected(ok.error());
  const Cloud& cloud = filtered ? *filtered : input_cloud;
  // kObjectExtent: the scale comes from the whole cloud, and the budget thins it to that scale,
  // so every descriptor sees the same density whatever the sensor or sampling gave.
  const bool extent = params.spacing.scale == LocalScale::kObjectExtent;
  Prepared out;
  if (extent) {
    auto spacing = run.Run("spacing", [&] { return internal::ObjectScaleOf(cloud, input->max_abs, params.spacing); });
    if (!spacing) return std::unexpected(spacing.error());
    out.spacing = diag.spacing = *spacing;
  }
  const float min_distance = extent ? params.spacing.resample_factor * out.spacing : 0.0f;
  auto budgeted = run.Run("budget", [&]() -> Result<Cloud> {
    auto kept = ReduceToBudget(cloud, params.budget, min_distance, run.stop());
    if (!kept) return kept;
    // A subset keeps the input's finiteness and magnitude, not its geometry.
    auto geometry = internal::CheckObjectGeometry(*kept, "", kMinRadiusToCoordinate);
    if (!geometry) return std::unexpected(geometry.error());
    out.geometry = *geometry;
    return kept;
  });
  if (!budgeted) return std::unexpected(budgeted.error());
  diag.points_used = budgeted->size();
  out.cloud = std::move(*budgeted);
  if (!normals) return out;
  // One PCL cloud and kd-tree for the rest of the request.
  if (auto indexed = run.Run("index", [&]() -> Status {
        out.search.emplace(out.cloud);
        return {};
      });
      !indexed) {
    return std::unexpected(indexed.error());
  }
  if (!extent) {
    auto spacing = run.Run("spacing", [&] {
      return internal::PointSpacingOf(out.cloud, out.geometry.max_abs, params.spacing, &*out.search);
    });
    if (!spacing) return std::unexpected(spacing.error());
    out.spacing = diag.spacing = *spacing;
  }
  auto with_normals =
      run.Run("normals", [&] { return internal::NormalsOf(out.cloud, out.spacing, params.normals, *out.search); });
  if (!with_normals) return std::unexpected(with_normals.error());
  out.cloud = std::move(*with_normals);
  out.search->SetNormals(out.cloud.normals);
  return out;
}

// FPFH or RSD, on the prepared cloud and its search space.
Result<DescriptorMatrix> LocalDescriptors(Prepared& prepared, const PipelineParams& params, StageRunner& run) {
  return run.Run("local_features", [&] {
    return params.local_feature == LocalFeature::kFpfh
               ? internal::FpfhOf(prepared.cloud, prepared.spacing, params.fpfh, *prepared.search)
               : internal::RsdOf(prepared.cloud, prepared.spacing, params.rsd, *prepared.search);
  });
}

// The median Euclidean edge length of the surface graph (its lengths are always set here).
double MedianEdgeLength(const SurfaceGraph& graph) {
  std::vector<float> lengths = graph.lengths;
  if (lengths.empty()) return 1.0;
  const auto middle = lengths.begin() + static_cast<std::ptrdiff_t>(lengths.size() / 2);
  std::nth_element(lengths.begin(), middle, lengths.end());
  return *middle > 0.0f ? static_cast<double>(*middle) : 1.0;
}

// The surface types of a prepared cloud's points: soft weights (BOW and GSH, when the bundle
// asks for them) with each point's nearest type as its label, or hard labels.
struct Types {
  std::vector<int> labels;  // nearest type per point
  TypeWeights weights;      // empty when hard
  bool soft = false;
};

Result<Types> AssignPointTypes(const PreparedCloud& prepared, const Codebook& codebook, const PipelineParams& params,
                               bool allow_soft, StageRunner& run) {
  Types out;
  out.soft = allow_soft && params.types.neighbours > 1;
  auto labels = run.Run("assign", [&]() -> Result<std::vector<int>> {
    if (!out.soft) return AssignTypes(codebook, prepared.local_features);
    auto w = AssignSoftTypes(codebook, prepared.local_features, params.types);
    if (!w) return std::unexpected(w.error());
    out.weights = std::move(*w);
    return NearestTypes(out.weights);
  });
  if (!labels) return std::unexpected(labels.error());
  out.labels = std::move(*labels);
  return out;
}

Descriptor WithLabels(Descriptor d, std::vector<int> labels) {
  d.labels = std::move(labels);
  return d;
}

Result<Descriptor> DescribeBow(const PreparedCloud& prepared, const Codebook& codebook, const PipelineParams& params,
                               StageRunner& run) {
  auto types = AssignPointTypes(prepared, codebook, params, true, run);
  if (!types) return std::unexpected(types.error());
  auto bow = run.Run("bow", [&] {
    return types->soft ? ComputeBow(types->weights) : ComputeBow(types->labels, codebook.NumTypes());
  });
  if (!bow) return std::unexpected(bow.error());
  return WithLabels(Vector(DescriptorKind::kBow, std::move(*bow)), std::move(types->labels));
}

// GFPFH stays hard (its octree cells vote by label).
Result<Descriptor> DescribeGfpfh(const PreparedCloud& prepared, const Codebook& codebook,
                                 const PipelineParams& params, StageRunner& run) {
  auto types = AssignPointTypes(prepared, codebook, params, false, run);
  if (!types) return std::unexpected(types.error());
  auto gfpfh = run.Run("gfpfh", [&]() -> Result<std::vector<float>> {
    // PreparedCloud is public and keeps no geometry: the frame comes from its points, which the
    // preparation checked (finiteness and magnitude are not checked again).
    const auto geometry = internal::CheckObjectGeometry(prepared.cloud, "GFPFH", kMinRadiusToCoordinate);
    if (!geometry) return std::unexpected(geometry.error());
    return internal::GfpfhOf(prepared.cloud, *geometry, types->labels, codebook.NumTypes(), params.gfpfh);
  });
  if (!gfpfh) return std::unexpected(gfpfh.error());
  return WithLabels(Vector(DescriptorKind::kGfpfh, std::move(*gfpfh)), std::move(types->labels));
}

// The distance range in the geodesics' own unit (0 = the object's diameter): kExtent's
// range_extents object extents, as a length, or in hops over the median edge length (so it
// follows the cloud's density where the budget, not the scale, set it).
double GeodesicRange(const PreparedCloud& prepared, const PipelineParams& params, bool hops) {
  if (params.gsh.range == GshDistanceRange::kDiameter) return 0.0;
  const double length =
      static_cast<double>(params.gsh.range_extents) * prepared.spacing * params.spacing.extent_divisions;
  return hops ? length / MedianEdgeLength(prepared.surface.graph) : length;
}

// Pair distances counted per type pair (hop counts, the paper; edge lengths; or straight lines),
// then the matrix.
Result<GshMatrix> GshOfTypes(const PreparedCloud& prepared, const Types& types, int num_types,
                             const PipelineParams& params, StageRunner& run, PipelineDiagnostics& diag) {
  if (params.gsh.distance == GshDistance::kEuclidean) {
    EuclideanPairParams euclidean;
    euclidean.num_bins = params.gsh.num_bins;
    euclidean.fixed_range = GeodesicRange(prepared, params, false);
    euclidean.max_points = params.geodesic.max_vertices;  // the same V^2 bound as the surface search
    auto histogram = run.Run("geodesics", [&] {
      return HistogramEuclideanDistances(prepared.cloud.points,
                                         types.soft ? types.weights : HardTypeWeights(types.labels, num_types),
                                         euclidean);
    });
    if (!histogram) return std::unexpected(histogram.error());
    diag.max_geodesic_length = histogram->max_distance;
    return run.Run("gsh", [&] { return ComputeGsh(*histogram, params.gsh); });
  }
  const SurfaceGraph& graph = prepared.surface.graph;
  if (params.weighted_geodesics) {
    WeightedGeodesicParams weighted = params.weighted;
    weighted.num_bins = params.gsh.num_bins;  // binned once against the final boundaries
    if (params.gsh.range != GshDistanceRange::kDiameter) weighted.fixed_range = GeodesicRange(prepared, params, false);
    auto histogram = run.Run("geodesics", [&] {
      return types.soft ? HistogramPairDistances(graph, types.weights, weighted)
                        : HistogramPairDistances(graph, types.labels, num_types, weighted);
    });
    if (!histogram) return std::unexpected(histogram.error());
    diag.max_geodesic_length = histogram->max_distance;
    return run.Run("gsh", [&] { return ComputeGsh(*histogram, params.gsh); });
  }
  auto counts = run.Run("geodesics", [&] {
    return types.soft ? CountPairHopDistances(graph, types.weights, params.geodesic)
                      : CountPairHopDistances(graph, types.labels, num_types, params.geodesic);
  });
  if (!counts) return std::unexpected(counts.error());
  diag.max_geodesic_hops = counts->max_hops;
  const double range = GeodesicRange(prepared, params, true);
  return run.Run("gsh", [&] { return ComputeGsh(*counts, params.gsh, range); });
}

Result<Descriptor> DescribeGsh(const PreparedCloud& prepared, const Codebook& codebook, const PipelineParams& params,
                               StageRunner& run, PipelineDiagnostics& diag) {
  auto types = AssignPointTypes(prepared, codebook, params, true, run);
  if (!types) return std::unexpected(types.error());
  auto gsh = GshOfTypes(prepared, *types, codebook.NumTypes(), params, run, diag);
  if (!gsh) return std::unexpected(gsh.error());
  Descriptor d;
  d.kind = DescriptorKind::kGsh;
  d.rows = gsh->rows;
  d.cols = gsh->cols;
  d.values = std::move(gsh->values);
  return WithLabels(std::move(d), std::move(types->labels));
}

}  // namespace

double PipelineDiagnostics::TotalMilliseconds() const {
  return std::accumulate(stages.begin(), stages.end(), 0.0,
                         [](double sum, const StageTime& s) { return sum + s.milliseconds; });
}

Status ValidatePipelineParams(const PipelineParams& params) {
  for (const Status& ok : {ValidateParams(params.outliers), ValidateParams(params.spacing),
                           ValidateParams(params.normals),
                           ValidateParams(params.fpfh), ValidateParams(params.rsd), ValidateParams(params.surface),
                           ValidateParams(params.vfh), ValidateParams(params.esf), ValidateParams(params.gfpfh),
                           ValidateParams(params.types)}) {
    if (!ok) return ok;
  }
  if (auto ok = ValidateParams(params.gsh); !ok) return ok;
  if (params.gsh.distance == GshDistance::kEuclidean && params.weighted_geodesics) {
    return MakeError(ErrorCode::kInvalidArgument, "weighted_geodesics are surface paths: not with gsh.distance euclidean");
  }
  if (params.gsh.range != GshDistanceRange::kDiameter) {
    if (params.spacing.scale != LocalScale::kObjectExtent) {
      return MakeError(ErrorCode::kInvalidArgument, "gsh.range extent needs spacing.scale object extent");
    }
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
  auto descriptors = LocalDescriptors(*prepared, params, run);
  if (!descriptors) return std::unexpected(descriptors.error());
  return LocalFeatures{std::move(prepared->cloud), prepared->spacing, std::move(*descriptors)};
}

Result<PreparedCloud> PrepareCloud(const Cloud& cloud, std::span<const DescriptorKind> kinds,
                                   const PipelineParams& params, const StopCheck& stop) {
  if (kinds.empty()) return MakeError(ErrorCode::kInvalidArgument, "no descriptor kind given");
  auto wants = [&](DescriptorKind k) { return std::find(kinds.begin(), kinds.end(), k) != kinds.end(); };
  const bool local = std::any_of(kinds.begin(), kinds.end(), NeedsCodebook);
  const bool normals = local || wants(DescriptorKind::kVfh);

  PreparedCloud out;
  PipelineDiagnostics& diag = out.diagnostics;
  StageRunner run(diag, stop);
  auto prepared = Prepare(cloud, params, normals, run, diag);
  if (!prepared) return std::unexpected(prepared.error());
  out.spacing = prepared->spacing;
  out.has_local_features = local;
  out.has_surface = wants(DescriptorKind::kGsh) && params.gsh.distance == GshDistance::kSurface;
  if (local) {
    auto descriptors = LocalDescriptors(*prepared, params, run);
    if (!descriptors) return std::unexpected(descriptors.error());
    out.local_features = std::move(*descriptors);
  }
  const Cloud& points = prepared->cloud;
  if (out.has_surface) {
    auto triangulation = run.Run("triangulate", [&] {
      return internal::TriangulateOn(points, prepared->spacing, params.surface, *prepared->search);
    });
    if (!triangulation) return std::unexpected(triangulation.error());
    auto surface = run.Run("surface_graph", [&] {
      return internal::SurfaceGraphOf(points, triangulation->triangles, params.graph);
    });
    if (!surface) return std::unexpected(surface.error());
    diag.surface = surface->diagnostics;
    out.surface = std::move(*surface);
  }
  if (wants(DescriptorKind::kVfh)) {
    auto vfh = run.Run("vfh", [&] { return internal::VfhOf(points, prepared->geometry, params.vfh); });
    if (!vfh) return std::unexpected(vfh.error());
    out.vfh = std::move(*vfh);
  }
  if (wants(DescriptorKind::kEsf)) {
    auto esf = run.Run("esf", [&] { return internal::EsfOf(points, prepared->geometry, params.esf); });
    if (!esf) return std::unexpected(esf.error());
    out.esf = std::move(*esf);
  }
  out.cloud = std::move(prepared->cloud);
  return out;
}

Result<Descriptor> DescribePrepared(const PreparedCloud& prepared, DescriptorKind kind, const Codebook* codebook,
                                    const PipelineParams& params, const StopCheck& stop) {
  const std::string name(DescriptorKindName(kind));
  if (NeedsCodebook(kind) && codebook == nullptr) {
    return MakeError(ErrorCode::kFailedPrecondition, name + " needs a codebook, and none was given");
  }
  const bool missing = (kind == DescriptorKind::kVfh && prepared.vfh.empty()) ||
                       (kind == DescriptorKind::kEsf && prepared.esf.empty()) ||
                       (NeedsCodebook(kind) && !prepared.has_local_features) ||
                       (kind == DescriptorKind::kGsh && params.gsh.distance == GshDistance::kSurface &&
                        !prepared.has_surface);
  if (missing) return MakeError(ErrorCode::kFailedPrecondition, "the cloud was not prepared for " + name);

  PipelineDiagnostics diag;
  diag.points_in = prepared.diagnostics.points_in;
  diag.points_used = prepared.diagnostics.points_used;
  diag.spacing = prepared.spacing;
  diag.surface = prepared.diagnostics.surface;
  StageRunner run(diag, stop);
  Result<Descriptor> d = MakeError(ErrorCode::kInvalidArgument, "unknown descriptor kind " + name);
  switch (kind) {
    case DescriptorKind::kEsf: d = Vector(kind, prepared.esf); break;
    case DescriptorKind::kVfh: d = Vector(kind, prepared.vfh); break;
    case DescriptorKind::kBow: d = DescribeBow(prepared, *codebook, params, run); break;
    case DescriptorKind::kGfpfh: d = DescribeGfpfh(prepared, *codebook, params, run); break;
    case DescriptorKind::kGsh: d = DescribeGsh(prepared, *codebook, params, run, diag); break;
  }
  if (d) d->diagnostics = std::move(diag);
  return d;
}

Result<Descriptor> ComputeDescriptor(const Cloud& cloud, DescriptorKind kind, const Codebook* codebook,
                                     const PipelineParams& params, const StopCheck& stop) {
  if (NeedsCodebook(kind) && codebook == nullptr) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     std::string(DescriptorKindName(kind)) + " needs a codebook, and none was given");
  }
  const DescriptorKind kinds[] = {kind};
  Result<PreparedCloud> prepared = PrepareCloud(cloud, kinds, params, stop);
  if (!prepared) return std::unexpected(prepared.error());
  Result<Descriptor> d = DescribePrepared(*prepared, kind, codebook, params, stop);
  if (!d) return d;
  std::vector<StageTime> stages = prepared->diagnostics.stages;
  stages.insert(stages.end(), d->diagnostics.stages.begin(), d->diagnostics.stages.end());
  d->diagnostics.stages = std::move(stages);
  return d;
}

}  // namespace gsh
