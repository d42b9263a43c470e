#include "gsh/rpc.h"

#include <array>
#include <cmath>

#include "gsh/preprocess.h"

namespace gsh::rpc {
namespace {

Status CheckFinite(const google::protobuf::RepeatedField<float>& values, const char* field) {
  for (int i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return MakeError(ErrorCode::kInvalidArgument, std::string("cloud.") + field + "[" + std::to_string(i) +
                                                        "] is not finite (point " + std::to_string(i / 3) + ")");
    }
  }
  return {};
}

std::vector<Eigen::Vector3f> Unpack(const google::protobuf::RepeatedField<float>& values) {
  std::vector<Eigen::Vector3f> out(static_cast<std::size_t>(values.size() / 3));
  for (std::size_t i = 0; i < out.size(); ++i) {
    const int at = static_cast<int>(3 * i);
    out[i] = {values[at], values[at + 1], values[at + 2]};
  }
  return out;
}

void Pack(const std::vector<Eigen::Vector3f>& points, google::protobuf::RepeatedField<float>* out) {
  out->Clear();
  out->Reserve(static_cast<int>(3 * points.size()));
  for (const Eigen::Vector3f& p : points) {
    out->Add(p.x());
    out->Add(p.y());
    out->Add(p.z());
  }
}

}  // namespace

void CloudToProto(const Cloud& cloud, v1::Cloud* out) {
  Pack(cloud.points, out->mutable_xyz());
  if (cloud.HasNormals()) {
    Pack(cloud.normals, out->mutable_normals());
  } else {
    out->clear_normals();
  }
}

Result<Cloud> CloudFromProto(const v1::Cloud& cloud, std::size_t max_points) {
  const auto floats = static_cast<std::size_t>(cloud.xyz_size());
  if (floats == 0) return MakeError(ErrorCode::kInvalidArgument, "the cloud is empty (cloud.xyz has no values)");
  if (floats % 3 != 0) {
    return MakeError(ErrorCode::kInvalidArgument, "cloud.xyz has " + std::to_string(floats) +
                                                      " values, not a multiple of 3 (x y z per point)");
  }
  if (floats / 3 > max_points) {
    return MakeError(ErrorCode::kInvalidArgument, "the cloud has " + std::to_string(floats / 3) +
                                                      " points; this server accepts at most " +
                                                      std::to_string(max_points));
  }
  const auto normals = static_cast<std::size_t>(cloud.normals_size());
  if (normals != 0 && normals != floats) {
    return MakeError(ErrorCode::kInvalidArgument, "cloud.normals has " + std::to_string(normals) +
                                                      " values; it must be empty or as long as cloud.xyz (" +
                                                      std::to_string(floats) + ")");
  }
  if (cloud.viewpoint_size() != 0 && cloud.viewpoint_size() != 3) {
    return MakeError(ErrorCode::kInvalidArgument, "cloud.viewpoint has " + std::to_string(cloud.viewpoint_size()) +
                                                      " values; it must be empty (the origin) or x y z");
  }
  if (cloud.support_plane_size() != 0 && cloud.support_plane_size() != 5) {
    return MakeError(ErrorCode::kInvalidArgument, "cloud.support_plane has " +
                                                      std::to_string(cloud.support_plane_size()) +
                                                      " values; it must be empty or a b c d distance");
  }
  if (Status s = CheckFinite(cloud.xyz(), "xyz"); !s) return std::unexpected(s.error());
  if (Status s = CheckFinite(cloud.normals(), "normals"); !s) return std::unexpected(s.error());
  if (Status s = CheckFinite(cloud.viewpoint(), "viewpoint"); !s) return std::unexpected(s.error());
  Cloud out;
  out.points = Unpack(cloud.xyz());
  if (normals != 0) out.normals = Unpack(cloud.normals());
  Eigen::Vector3f viewpoint = Eigen::Vector3f::Zero();
  if (cloud.viewpoint_size() == 3) {  // into the sensor frame, where VFH's viewpoint is the origin
    viewpoint = {cloud.viewpoint(0), cloud.viewpoint(1), cloud.viewpoint(2)};
    for (Eigen::Vector3f& p : out.points) {
      p -= viewpoint;
      if (!p.allFinite()) {
        return MakeError(ErrorCode::kInvalidArgument, "cloud.viewpoint is so far from the points that their offsets overflow");
      }
    }
  }
  if (cloud.support_plane_size() == 0) return out;
  const auto& plane = cloud.support_plane();
  // The plane moved with the points: n . (x + viewpoint) + d = n . x + (d + n . viewpoint).
  const SupportPlane support{.normal = {plane[0], plane[1], plane[2]},
                             .offset = plane[3] + Eigen::Vector3f(plane[0], plane[1], plane[2]).dot(viewpoint),
                             .distance = plane[4]};
  auto kept = RemoveSupportPlane(out, support);
  if (!kept) return MakeError(ErrorCode::kInvalidArgument, "cloud." + kept.error().message);
  return kept;
}

v1::DescriptorKind KindToProto(DescriptorKind kind) {
  return static_cast<v1::DescriptorKind>(static_cast<int>(kind) + 1);
}

Result<DescriptorKind> KindFromProto(int kind) {
  if (kind == v1::DESCRIPTOR_KIND_UNSPECIFIED) {
    return MakeError(ErrorCode::kInvalidArgument, "descriptor kind is unspecified");
  }
  if (!v1::DescriptorKind_IsValid(kind)) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown descriptor kind " + std::to_string(kind) +
                                                      " (1 gsh, 2 bow, 3 vfh, 4 esf, 5 gfpfh)");
  }
  return static_cast<DescriptorKind>(kind - 1);
}

void DiagnosticsToProto(const PipelineDiagnostics& d, v1::Diagnostics* out) {
  out->set_points_received(d.points_in);
  out->set_points_used(d.points_used);
  out->set_point_spacing(d.spacing);
  out->set_triangles(static_cast<std::int32_t>(d.surface.triangles));
  out->set_surface_components(static_cast<std::int32_t>(d.surface.components_before_joining));
  out->set_isolated_points(static_cast<std::int32_t>(d.surface.isolated_points));
  out->set_max_geodesic_hops(d.max_geodesic_hops);
  for (const StageTime& s : d.stages) {
    v1::StageTiming* t = out->add_stages();
    t->set_stage(s.stage);
    t->set_milliseconds(s.milliseconds);
  }
  out->set_total_milliseconds(d.TotalMilliseconds());
}

grpc::StatusCode ToGrpcCode(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument: return grpc::StatusCode::INVALID_ARGUMENT;
    case ErrorCode::kNotFound: return grpc::StatusCode::NOT_FOUND;
    case ErrorCode::kDataLoss: return grpc::StatusCode::DATA_LOSS;
    case ErrorCode::kUnimplemented: return grpc::StatusCode::UNIMPLEMENTED;
    // A degenerate cloud (too few points, no surface) is the caller's input: INVALID_ARGUMENT
    // tells the client not to retry the same cloud.
    case ErrorCode::kFailedPrecondition: return grpc::StatusCode::INVALID_ARGUMENT;
    case ErrorCode::kResourceExhausted: return grpc::StatusCode::RESOURCE_EXHAUSTED;
    case ErrorCode::kCancelled: return grpc::StatusCode::CANCELLED;
    case ErrorCode::kDeadlineExceeded: return grpc::StatusCode::DEADLINE_EXCEEDED;
    case ErrorCode::kInternal: return grpc::StatusCode::INTERNAL;
  }
  return grpc::StatusCode::INTERNAL;
}

grpc::Status ToGrpcStatus(const Error& error) { return grpc::Status(ToGrpcCode(error.code), error.message); }

namespace {
// Indexed by the code's value (grpc::StatusCode is 0..16).
constexpr std::array<std::string_view, 17> kCodeNames = {
    "OK",           "CANCELLED",     "UNKNOWN",        "INVALID_ARGUMENT", "DEADLINE_EXCEEDED", "NOT_FOUND",
    "ALREADY_EXISTS", "PERMISSION_DENIED", "RESOURCE_EXHAUSTED", "FAILED_PRECONDITION", "ABORTED",
    "OUT_OF_RANGE", "UNIMPLEMENTED", "INTERNAL",       "UNAVAILABLE",      "DATA_LOSS",         "UNAUTHENTICATED"};
}  // namespace

std::string_view GrpcCodeName(grpc::StatusCode code) {
  const auto index = static_cast<std::size_t>(code);
  return index < kCodeNames.size() ? kCodeNames[index] : "UNKNOWN";
}

grpc::StatusCode GrpcCodeFromName(std::string_view name) {
  for (std::size_t i = 0; i < kCodeNames.size(); ++i) {
    if (kCodeNames[i] == name) return static_cast<grpc::StatusCode>(i);
  }
  return grpc::StatusCode::UNKNOWN;
}

}  // namespace gsh::rpc
