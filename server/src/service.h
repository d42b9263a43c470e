#pragma once
// The gsh.v1.Classifier callback service: routes each RPC to the handlers, queues pipeline work
// on the pool and finishes the RPC from the worker. Private to gsh_service.

#include <memory>

#include "gsh/bundle.h"
#include "gsh/server/grpc_handoff.h"
#include "gsh/server/handlers.h"
#include "gsh/server/logging.h"
#include "gsh/server/metrics.h"
#include "gsh/server/server.h"
#include "gsh/server/worker_pool.h"
#include "gsh/v1/gsh.grpc.pb.h"
#include "stream_watchdog.h"

namespace gsh::server {

// What every call needs: shared by the service and the stream reactors.
struct ServiceContext {
  std::shared_ptr<const ModelBundle> bundle;
  ServiceLimits limits;
  WorkerPool* pool = nullptr;
  Metrics* metrics = nullptr;
  const EventLog* log = nullptr;
  TestHooks hooks;
  StreamWatchdog* watchdog = nullptr;  // null: idle streams are kept
};

class ClassifierService final : public v1::Classifier::CallbackService {
 public:
  explicit ClassifierService(ServiceContext context) : context_(std::move(context)) {}

  // After grpc::Server::Shutdown has returned, before the service is destroyed: every reactor's
  // OnDone (the last reads of the context) ends with HandToGrpc(&context), and gRPC's wait for
  // them is invisible to ThreadSanitizer.
  void AfterLastCall() const { BackFromGrpc(&context_); }

  grpc::ServerUnaryReactor* ClassifyCloud(grpc::CallbackServerContext* context,
                                          const v1::ClassifyCloudRequest* request,
                                          v1::ClassifyCloudResponse* response) override;
  grpc::ServerBidiReactor<v1::ClassifyCloudRequest, v1::ClassifyCloudResponse>* ClassifyStream(
      grpc::CallbackServerContext* context) override;
  grpc::ServerUnaryReactor* ComputeDescriptor(grpc::CallbackServerContext* context,
                                              const v1::ComputeDescriptorRequest* request,
                                              v1::ComputeDescriptorResponse* response) override;
  grpc::ServerUnaryReactor* GetModelInfo(grpc::CallbackServerContext* context, const v1::GetModelInfoRequest* request,
                                         v1::GetModelInfoResponse* response) override;

 private:
  ServiceContext context_;
};

}  // namespace gsh::server
