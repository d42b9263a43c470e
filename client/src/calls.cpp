#include "gsh/client/calls.h"

#include <chrono>

#include "grpc/health/v1/health.grpc.pb.h"

namespace gsh::client {

CallResult<v1::GetModelInfoResponse> GetModelInfo(v1::Classifier::StubInterface& stub, double timeout_seconds) {
  auto context = MakeContext(timeout_seconds);
  v1::GetModelInfoResponse response;
  grpc::Status status = stub.GetModelInfo(context.get(), v1::GetModelInfoRequest(), &response);
  if (!status.ok()) return std::unexpected(status);
  return response;
}

CallResult<TimedClassification> ClassifyCloud(v1::Classifier::StubInterface& stub,
                                              const v1::ClassifyCloudRequest& request, double timeout_seconds) {
  auto context = MakeContext(timeout_seconds);
  TimedClassification out;
  const auto start = std::chrono::steady_clock::now();
  grpc::Status status = stub.ClassifyCloud(context.get(), request, &out.response);
  out.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!status.ok()) return std::unexpected(status);
  return out;
}

CallResult<v1::ComputeDescriptorResponse> ComputeDescriptor(v1::Classifier::StubInterface& stub,
                                                            const v1::ComputeDescriptorRequest& request,
                                                            double timeout_seconds) {
  auto context = MakeContext(timeout_seconds);
  v1::ComputeDescriptorResponse response;
  grpc::Status status = stub.ComputeDescriptor(context.get(), request, &response);
  if (!status.ok()) return std::unexpected(status);
  return response;
}

CallResult<ServingStatus> CheckHealth(const std::shared_ptr<grpc::Channel>& channel, const std::string& service,
                                      double timeout_seconds) {
  auto stub = grpc::health::v1::Health::NewStub(channel);
  auto context = MakeContext(timeout_seconds);
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  grpc::Status status = stub->Check(context.get(), request, &response);
  if (!status.ok()) return std::unexpected(status);
  return response.status();
}

std::string ServingStatusName(ServingStatus status) {
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(status);
}

}  // namespace gsh::client
