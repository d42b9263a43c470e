#pragma once
// Load generation: concurrent callers repeating one ClassifyCloud request.

#include <cstddef>
#include <map>
#include <memory>
#include <string>

#include <grpcpp/channel.h>

#include "gsh/client/connection.h"
#include "gsh/client/stats.h"
#include "gsh/v1/gsh.pb.h"

namespace gsh::client {

struct BenchOptions {
  int concurrency = 4;            // caller threads, each with its own stub on the shared channel
  std::size_t requests = 100;     // total calls over all callers; 0 = until duration_seconds
  double duration_seconds = 0.0;  // stop issuing calls after this long; 0 = no time bound
  double timeout_seconds = 30.0;  // deadline of each call
};

struct BenchErrors {
  std::size_t count = 0;
  std::string first_message;  // what the server said the first time, for the report
};

struct BenchReport {
  int concurrency = 0;
  std::size_t ok = 0;
  std::map<grpc::StatusCode, BenchErrors> errors;  // by status code, RESOURCE_EXHAUSTED included
  double wall_seconds = 0.0;
  LatencySummary latency;  // of the successful calls (a rejected call's latency is not the service's)

  std::size_t Calls() const;
  std::size_t Failed() const;
  std::size_t Rejected() const;  // RESOURCE_EXHAUSTED: the server shedding load, not a fault
  double Throughput() const;     // successful calls per second of wall time
};

// INVALID_ARGUMENT on bad options (no bound at all, concurrency < 1).
CallResult<BenchReport> RunBench(const std::shared_ptr<grpc::Channel>& channel, const v1::ClassifyCloudRequest& request,
                                 const BenchOptions& options);

}  // namespace gsh::client
