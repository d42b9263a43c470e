#pragma once
// The one place where core types meet gsh.v1 messages: clouds, descriptor kinds, diagnostics and
// the mapping of core errors to gRPC status codes. Server and client both link this (gsh_rpc).

#include <string_view>
#include <cstddef>
#include <string>

#include <grpcpp/support/status.h>

#include "gsh/baselines.h"
#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/pipeline.h"
#include "gsh/v1/gsh.pb.h"

namespace gsh::rpc {

// Packs points (and normals, when the cloud has them) as float triples.
void CloudToProto(const Cloud& cloud, v1::Cloud* out);

// Unpacks and validates a request cloud: xyz length a multiple of 3, at most max_points points
// (checked before anything is allocated), normals empty or as long as xyz, viewpoint empty or
// x y z, support_plane empty or a b c d distance, every value finite. A given viewpoint is
// subtracted from the points, so the cloud comes back in the sensor frame (what VFH assumes); a
// given support plane is moved with them and its points dropped (RemoveSupportPlane, sensor at
// the origin). kInvalidArgument with a message naming the problem (and the first bad index)
// otherwise.
Result<Cloud> CloudFromProto(const v1::Cloud& cloud, std::size_t max_points);

v1::DescriptorKind KindToProto(DescriptorKind kind);
// kInvalidArgument for DESCRIPTOR_KIND_UNSPECIFIED or an unknown value.
Result<DescriptorKind> KindFromProto(int kind);

void DiagnosticsToProto(const PipelineDiagnostics& diagnostics, v1::Diagnostics* out);

// The only mapping from core error codes to gRPC status codes.
grpc::StatusCode ToGrpcCode(ErrorCode code);
grpc::Status ToGrpcStatus(const Error& error);

// The one table of gRPC code names ("OK", "RESOURCE_EXHAUSTED", ...), for the server's logs and
// metrics and the client's output; "UNKNOWN" for a value outside the enumeration.
std::string_view GrpcCodeName(grpc::StatusCode code);
// The inverse; UNKNOWN for a name that is none.
grpc::StatusCode GrpcCodeFromName(std::string_view name);

}  // namespace gsh::rpc
