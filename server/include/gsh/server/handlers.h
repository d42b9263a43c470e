#pragma once
// The service's business logic as free functions of plain inputs (the bundle, a parsed request,
// a stop check), so that it is testable without a network and the gRPC service class only
// routes calls, queues work and finishes RPCs.

#include <chrono>
#include <cstddef>
#include <functional>

#include "gsh/bundle.h"
#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/pipeline.h"
#include "gsh/v1/gsh.pb.h"

namespace gsh::server {

// The request limits, one struct from gsh-server's flags (ServerConfig::limits) to the handlers
// and GetModelInfo. In a ServerConfig, workers and queue_capacity may keep their defaults (0: the
// hardware cores; < 0: 2 x workers); Server::Start resolves them before any handler sees them.
struct ServiceLimits {
  std::size_t max_points = 1'000'000;         // larger clouds: INVALID_ARGUMENT
  std::size_t max_message_bytes = 64u << 20;  // larger requests: RESOURCE_EXHAUSTED from gRPC itself
  int workers = 0;                            // pipeline threads; 0 = hardware cores
  int queue_capacity = -1;                    // tasks waiting for a worker; < 0 = 2 x workers
};

// Checked on the gRPC thread before any work is queued.
struct ClassifyJob {
  Cloud cloud;
  int top_k = 0;  // resolved: 1..classes
  double unknown_threshold = 0.0;  // checked: 0 (the model's) or (0, 1]
};

struct DescribeJob {
  Cloud cloud;
  DescriptorKind kind = DescriptorKind::kGsh;  // resolved: UNSPECIFIED is the model's first
};

// A client_tag is logged and echoed: longer ones are refused.
inline constexpr std::size_t kMaxClientTagBytes = 256;

// What logs and error messages show of a client_tag: at most 64 bytes, marked when cut.
std::string TagForLog(std::string_view tag);

// top_k in 0..classes (0 = all), client_tag at most kMaxClientTagBytes, the cloud valid and at
// most max_points points.
Result<ClassifyJob> PrepareClassify(const ModelBundle& bundle, const v1::ClassifyCloudRequest& request,
                                    std::size_t max_points);
// The kind known and computable with this model (GSH, BOW and GFPFH need its codebook).
Result<DescribeJob> PrepareDescribe(const ModelBundle& bundle, const v1::ComputeDescriptorRequest& request,
                                    std::size_t max_points);
Result<DescriptorKind> ResolveDescriptorKind(const ModelBundle& bundle, int proto_kind);

// The pipeline work, run by a worker. `diagnostics`, when given, receives the pipeline's own
// (stage timings for the metrics); the response carries them as the proto's.
Status RunClassify(const ModelBundle& bundle, const ClassifyJob& job, const StopCheck& stop,
                   v1::ClassifyCloudResponse* out, PipelineDiagnostics* diagnostics = nullptr);
Status RunDescribe(const ModelBundle& bundle, const DescribeJob& job, const StopCheck& stop,
                   v1::ComputeDescriptorResponse* out, PipelineDiagnostics* diagnostics = nullptr);

void FillModelInfo(const ModelBundle& bundle, const ServiceLimits& limits, v1::GetModelInfoResponse* out);

// A StopCheck for one RPC: kDeadlineExceeded once `deadline` has passed (checked first, so a
// call that is cancelled because its deadline passed reports the deadline), kCancelled once
// `cancelled` says so.
StopCheck MakeStopCheck(std::function<bool()> cancelled, std::chrono::system_clock::time_point deadline);

}  // namespace gsh::server
