#include "gsh/server/handlers.h"

#include <algorithm>
#include <string>
#include <utility>

#include <fmt/format.h>

#include "gsh/classify.h"
#include "gsh/rpc.h"

namespace gsh::server {
namespace {

std::string ComputableKinds(const ModelBundle& bundle) {
  std::string out;
  for (DescriptorKind kind :
       {DescriptorKind::kGsh, DescriptorKind::kBow, DescriptorKind::kVfh, DescriptorKind::kEsf, DescriptorKind::kGfpfh}) {
    if (NeedsCodebook(kind) && !bundle.codebook) continue;
    if (!out.empty()) out += ", ";
    out += DescriptorKindName(kind);
  }
  return out;
}

std::string Join(const std::vector<DescriptorKind>& kinds) {
  std::string out;
  for (DescriptorKind k : kinds) {
    if (!out.empty()) out += ",";
    out += DescriptorKindName(k);
  }
  return out;
}

std::string Join(const std::map<std::string, int>& counts) {
  std::string out;
  for (const auto& [name, n] : counts) {
    if (!out.empty()) out += ",";
    out += name + "=" + std::to_string(n);
  }
  return out;
}

// Shortest text that reads back as the same double.
std::string Number(double value) { return fmt::format("{}", value); }

}  // namespace

std::string TagForLog(std::string_view tag) {
  constexpr std::size_t kShown = 64;
  if (tag.size() <= kShown) return std::string(tag);
  return std::string(tag.substr(0, kShown)) + "... (" + std::to_string(tag.size()) + " bytes)";
}

Result<ClassifyJob> PrepareClassify(const ModelBundle& bundle, const v1::ClassifyCloudRequest& request,
                                    std::size_t max_points) {
  if (request.client_tag().size() > kMaxClientTagBytes) {
    return MakeError(ErrorCode::kInvalidArgument, "client_tag is " + std::to_string(request.client_tag().size()) +
                                                      " bytes; at most " + std::to_string(kMaxClientTagBytes));
  }
  const int classes = static_cast<int>(bundle.classes.size());
  if (request.top_k() < 0 || request.top_k() > classes) {
    return MakeError(ErrorCode::kInvalidArgument, "top_k is " + std::to_string(request.top_k()) +
                                                      "; it must be 0 (all classes) up to the model's " +
                                                      std::to_string(classes) + " classes");
  }
  const double threshold = request.unknown_threshold();
  if (!(threshold == 0.0 || (threshold > 0.0 && threshold <= 1.0))) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown_threshold is " + Number(threshold) +
                                                      "; it must be 0 (the model's) or in (0, 1]");
  }
  Result<Cloud> cloud = rpc::CloudFromProto(request.cloud(), max_points);
  if (!cloud) return std::unexpected(cloud.error());
  return ClassifyJob{std::move(*cloud), request.top_k() == 0 ? classes : request.top_k(), threshold};
}

Result<DescriptorKind> ResolveDescriptorKind(const ModelBundle& bundle, int proto_kind) {
  if (proto_kind == v1::DESCRIPTOR_KIND_UNSPECIFIED) {
    if (bundle.descriptors.empty()) return MakeError(ErrorCode::kInternal, "the model lists no descriptor");
    return bundle.descriptors.front();
  }
  Result<DescriptorKind> kind = rpc::KindFromProto(proto_kind);
  if (!kind) return std::unexpected(kind.error());
  if (NeedsCodebook(*kind) && !bundle.codebook) {
    return MakeError(ErrorCode::kInvalidArgument, std::string(DescriptorKindName(*kind)) +
                                                      " needs a surface-type codebook, which model '" +
                                                      bundle.model_id + "' does not have; it can compute: " +
                                                      ComputableKinds(bundle));
  }
  return *kind;
}

Result<DescribeJob> PrepareDescribe(const ModelBundle& bundle, const v1::ComputeDescriptorRequest& request,
                                    std::size_t max_points) {
  Result<DescriptorKind> kind = ResolveDescriptorKind(bundle, request.kind());
  if (!kind) return std::unexpected(kind.error());
  Result<Cloud> cloud = rpc::CloudFromProto(request.cloud(), max_points);
  if (!cloud) return std::unexpected(cloud.error());
  return DescribeJob{std::move(*cloud), *kind};
}

Status RunClassify(const ModelBundle& bundle, const ClassifyJob& job, const StopCheck& stop,
                   v1::ClassifyCloudResponse* out, PipelineDiagnostics* diagnostics) {
  Result<Classification> c = ClassifyCloud(bundle, job.cloud, stop, {.unknown_threshold = job.unknown_threshold});
  if (!c) return std::unexpected(c.error());
  if (c->ood_score) out->set_ood_score(*c->ood_score);
  if (c->ood_similarity_rank) out->set_ood_similarity_rank(*c->ood_similarity_rank);
  if (c->ood_confidence_rank) out->set_ood_confidence_rank(*c->ood_confidence_rank);
  out->set_unknown(c->unknown);
  const std::size_t k = std::min(static_cast<std::size_t>(job.top_k), c->ranking.size());
  for (std::size_t i = 0; i < k; ++i) {
    const auto label = static_cast<std::size_t>(c->ranking[i]);
    v1::LabelScore* score = out->add_labels();
    score->set_label(bundle.classes[label]);
    score->set_score(static_cast<float>(c->probabilities[label]));
  }
  out->set_model_id(bundle.model_id);
  rpc::DiagnosticsToProto(c->diagnostics, out->mutable_diagnostics());
  if (diagnostics != nullptr) *diagnostics = std::move(c->diagnostics);
  return {};
}

Status RunDescribe(const ModelBundle& bundle, const DescribeJob& job, const StopCheck& stop,
                   v1::ComputeDescriptorResponse* out, PipelineDiagnostics* diagnostics) {
  const Codebook* codebook = bundle.codebook ? &*bundle.codebook : nullptr;
  Result<Descriptor> d = ComputeDescriptor(job.cloud, job.kind, codebook, bundle.pipeline, stop);
  if (!d) return std::unexpected(d.error());  // one kind was asked for: its name adds nothing
  out->set_kind(rpc::KindToProto(d->kind));
  out->set_rows(d->rows);
  out->set_cols(d->cols);
  out->mutable_values()->Add(d->values.begin(), d->values.end());
  out->mutable_point_types()->Add(d->labels.begin(), d->labels.end());
  out->set_model_id(bundle.model_id);
  rpc::DiagnosticsToProto(d->diagnostics, out->mutable_diagnostics());
  if (diagnostics != nullptr) *diagnostics = std::move(d->diagnostics);
  return {};
}

void FillModelInfo(const ModelBundle& bundle, const ServiceLimits& limits, v1::GetModelInfoResponse* out) {
  out->set_model_id(bundle.model_id);
  for (const std::string& c : bundle.classes) out->add_classes(c);
  if (!bundle.descriptors.empty()) out->set_descriptor_kind(rpc::KindToProto(bundle.descriptors.front()));

  const PipelineParams& p = bundle.pipeline;
  auto& params = *out->mutable_parameters();
  params["descriptors"] = Join(bundle.descriptors);
  params["num_types"] = std::to_string(bundle.codebook ? bundle.codebook->NumTypes() : 0);
  params["num_bins"] = std::to_string(p.gsh.num_bins);
  params["point_budget"] = std::to_string(p.budget.max_points);
  params["local_feature"] = p.local_feature == LocalFeature::kFpfh ? "fpfh" : "rsd";
  params["weighted_geodesics"] = p.weighted_geodesics ? "true" : "false";
  params["spacing_neighbor_rank"] = std::to_string(p.spacing.neighbor_rank);
  params["local_scale"] = p.spacing.scale == LocalScale::kObjectExtent ? "object_extent" : "point_spacing";
  if (p.spacing.scale == LocalScale::kObjectExtent) {
    params["extent_divisions"] = Number(p.spacing.extent_divisions);
    params["resample_factor"] = Number(p.spacing.resample_factor);
  }
  params["gsh_normalization"] = p.gsh.normalization == GshNormalization::kJoint ? "joint" : "per_row";
  params["gsh_range"] = p.gsh.range == GshDistanceRange::kDiameter ? "diameter" : "extent";
  if (p.gsh.range != GshDistanceRange::kDiameter) params["gsh_range_extents"] = Number(p.gsh.range_extents);
  params["gsh_distance"] = p.gsh.distance == GshDistance::kEuclidean ? "euclidean" : "surface";
  params["outlier_distance_ratio"] = p.outliers.distance_ratio == 0.0f ? "off" : Number(p.outliers.distance_ratio);
  params["unknown_threshold"] = bundle.ood ? Number(bundle.ood->threshold) : "none (no OOD calibration)";
  params["normal_radius_factor"] = Number(p.normals.radius_factor);
  params["fpfh_radius_factor"] = Number(p.fpfh.radius_factor);
  params["surface_search_radius_factor"] = Number(p.surface.search_radius_factor);
  params["surface_mu"] = Number(p.surface.mu);
  params["join_components"] = p.graph.join_components ? "true" : "false";
  params["geodesic_max_vertices"] = std::to_string(p.geodesic.max_vertices);
  params["esf_triples"] = std::to_string(p.esf.triples);
  params["gfpfh_cells_across"] = Number(p.gfpfh.cells_across);
  params["svm_classes"] = std::to_string(bundle.svm.num_classes);
  params["svm_dimension"] = std::to_string(bundle.svm.Dimension());
  params["svm_support_vectors"] = std::to_string(bundle.svm.support_vectors.size());

  v1::Limits* l = out->mutable_limits();
  l->set_max_points(limits.max_points);
  l->set_point_budget(p.budget.max_points);
  l->set_max_message_bytes(limits.max_message_bytes);
  l->set_workers(limits.workers);
  l->set_queue_capacity(limits.queue_capacity);

  const TrainingSummary& s = bundle.summary;
  auto& summary = *out->mutable_training_summary();
  summary["command_line"] = s.command_line;
  summary["created_utc"] = s.created_utc;
  summary["data_dir"] = s.data_dir;
  summary["views"] = s.views;
  summary["objects_per_class"] = Join(s.objects_per_class);
  summary["samples_per_class"] = Join(s.samples_per_class);
  summary["cv_accuracy"] = Number(s.cv_accuracy);
  summary["cv_accuracy_std"] = Number(s.cv_accuracy_std);
  summary["cv_folds"] = std::to_string(s.cv_folds);
  summary["chosen_c"] = Number(s.chosen_c);
  summary["chosen_gamma_factor"] = Number(s.chosen_gamma_factor);
  summary["gsh_version"] = s.gsh_version;
  for (const auto& [key, value] : s.notes) summary["note." + key] = value;
}

StopCheck MakeStopCheck(std::function<bool()> cancelled, std::chrono::system_clock::time_point deadline) {
  return [cancelled = std::move(cancelled), deadline]() -> Status {
    if (std::chrono::system_clock::now() >= deadline) {
      return MakeError(ErrorCode::kDeadlineExceeded, "the client's deadline passed; work abandoned");
    }
    if (cancelled && cancelled()) return MakeError(ErrorCode::kCancelled, "the client cancelled; work abandoned");
    return {};
  };
}

}  // namespace gsh::server
