#pragma once
// One function per RPC the client makes, each with its own deadline; the caller owns the stub.

#include <memory>
#include <string>

#include <grpcpp/channel.h>

#include "gsh/client/connection.h"
#include "gsh/v1/gsh.grpc.pb.h"
#include "grpc/health/v1/health.pb.h"

namespace gsh::client {

struct TimedClassification {
  v1::ClassifyCloudResponse response;
  double milliseconds = 0.0;  // round trip, as the client saw it
};

CallResult<v1::GetModelInfoResponse> GetModelInfo(v1::Classifier::StubInterface& stub, double timeout_seconds);

CallResult<TimedClassification> ClassifyCloud(v1::Classifier::StubInterface& stub,
                                              const v1::ClassifyCloudRequest& request, double timeout_seconds);

CallResult<v1::ComputeDescriptorResponse> ComputeDescriptor(v1::Classifier::StubInterface& stub,
                                                            const v1::ComputeDescriptorRequest& request,
                                                            double timeout_seconds);

using ServingStatus = grpc::health::v1::HealthCheckResponse::ServingStatus;

// grpc.health.v1.Health/Check for `service` ("" = the whole server). Does not wait for the
// channel to connect: a server that is down answers UNAVAILABLE at once, as a health probe needs.
CallResult<ServingStatus> CheckHealth(const std::shared_ptr<grpc::Channel>& channel, const std::string& service,
                                      double timeout_seconds);

// "SERVING", "NOT_SERVING", "UNKNOWN", "SERVICE_UNKNOWN".
std::string ServingStatusName(ServingStatus status);

}  // namespace gsh::client
