#include "service.h"

#include <chrono>
#include <mutex>
#include <string>
#include <utility>

#include <grpcpp/grpcpp.h>

#include "gsh/rpc.h"
#include "gsh/text.h"
#include "gsh/server/grpc_handoff.h"

namespace gsh::server {
namespace {

using Clock = std::chrono::steady_clock;

constexpr std::string_view kRequestIdKey = "x-request-id";

// A unary call's reactor: DefaultReactor's, plus the hand-back from gRPC when the call is done
// (gRPC then destroys the request, the response and the context on its own thread).
class UnaryReactor final : public grpc::ServerUnaryReactor {
 public:
  void OnDone() override {
    BackFromGrpc(this);
    delete this;
  }
};

// One RPC's identity for logs and metrics.
struct CallInfo {
  std::string request_id;
  std::string_view method;
  Clock::time_point start = Clock::now();
  std::size_t points = 0;
  std::string client_tag;  // the request's, logged (shortened) with the call
};

std::string ClientRequestId(const grpc::CallbackServerContext& context) {
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find(std::string(kRequestIdKey));
  if (it == metadata.end()) return NewRequestId();
  return RequestIdOrNew(std::string_view(it->second.data(), it->second.size()));
}

// Registers the call: a request id (echoed in the initial metadata) and the in-flight gauge.
CallInfo BeginCall(const ServiceContext& service, grpc::CallbackServerContext* context, std::string_view method) {
  CallInfo call;
  call.request_id = ClientRequestId(*context);
  call.method = method;
  context->AddInitialMetadata(std::string(kRequestIdKey), call.request_id);
  service.metrics->InFlightBegin();
  return call;
}

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void LogCall(const ServiceContext& service, const CallInfo& call, const grpc::Status& status, double seconds) {
  const LogLevel level = status.ok() ? LogLevel::kInfo : LogLevel::kWarn;
  service.log->Write(level, "request",
                     {{"request_id", call.request_id},
                      {"method", call.method},
                      {"code", rpc::GrpcCodeName(status.error_code())},
                      {"points", call.points},
                      {"total_ms", seconds * 1000.0},
                      {"client_tag", TagForLog(call.client_tag)},
                      {"message", status.error_message()}});
}

void CountAbandoned(const ServiceContext& service, const Status& status) {
  if (status) return;
  if (status.error().code == ErrorCode::kDeadlineExceeded) service.metrics->CountAbandoned(AbandonReason::kDeadline);
  if (status.error().code == ErrorCode::kCancelled) service.metrics->CountAbandoned(AbandonReason::kCancelled);
}

void ObserveStages(const ServiceContext& service, const PipelineDiagnostics& diagnostics) {
  for (const StageTime& s : diagnostics.stages) service.metrics->ObserveStage(s.stage, s.milliseconds);
}

// Mapped like every other refusal (kResourceExhausted: RESOURCE_EXHAUSTED).
grpc::Status QueueFullStatus(const ServiceContext& service) {
  return rpc::ToGrpcStatus(Error{ErrorCode::kResourceExhausted,
                                 "the server's work queue is full (" + std::to_string(service.limits.workers) +
                                     " workers busy, " + std::to_string(service.limits.queue_capacity) +
                                     " requests queued); retry with backoff"});
}

// Logs, counts and finishes a unary call; nothing may touch the call's objects afterwards.
void FinishUnary(const ServiceContext& service, grpc::CallbackServerContext* context, grpc::ServerUnaryReactor* reactor,
                 const CallInfo& call, const grpc::Status& status) {
  const double seconds = SecondsSince(call.start);
  context->AddTrailingMetadata(std::string(kRequestIdKey), call.request_id);
  // Leave in-flight before being counted as answered: in-flight + answered never over-counts.
  service.metrics->InFlightEnd();
  service.metrics->CountRequest(call.method, status.error_code(), seconds);
  LogCall(service, call, status, seconds);
  HandToGrpc(reactor);
  reactor->Finish(status);
}

// Runs on a worker: the hook, the deadline check at dequeue (work nobody waits for any more is
// dropped), the pipeline with a stop check between stages.
template <typename Job, typename Response, typename Run>
Status RunQueued(const ServiceContext& service, std::string_view method, grpc::CallbackServerContext* context,
                 const Job& job, Response* response, Run run) {
  service.metrics->QueueLeft();
  if (service.hooks.on_task_start) service.hooks.on_task_start(method, *context);
  const StopCheck stop = MakeStopCheck([context] { return context->IsCancelled(); }, context->deadline());
  Status status = stop();
  PipelineDiagnostics diagnostics;
  if (status) status = run(*service.bundle, job, stop, response, &diagnostics);
  CountAbandoned(service, status);
  if (status) ObserveStages(service, diagnostics);
  return status;
}

// The common shape of ClassifyCloud and ComputeDescriptor: validate on the gRPC thread, then
// queue the pipeline work or answer RESOURCE_EXHAUSTED at once.
template <typename Job, typename Response, typename Run>
grpc::ServerUnaryReactor* ServeQueued(const ServiceContext& service, grpc::CallbackServerContext* context,
                                      std::string_view method, Result<Job> job, Response* response, Run run,
                                      std::string client_tag = {}) {
  grpc::ServerUnaryReactor* reactor = new UnaryReactor;
  CallInfo call = BeginCall(service, context, method);
  call.client_tag = std::move(client_tag);
  if (!job) {
    FinishUnary(service, context, reactor, call, rpc::ToGrpcStatus(job.error()));
    return reactor;
  }
  call.points = job->cloud.size();
  service.metrics->QueueEntered();
  const bool queued = service.pool->TrySubmit(
      [&service, context, reactor, response, call, job = std::move(*job), run] {
        const Status status = RunQueued(service, call.method, context, job, response, run);
        FinishUnary(service, context, reactor, call, status ? grpc::Status::OK : rpc::ToGrpcStatus(status.error()));
      });
  if (!queued) {
    service.metrics->QueueLeft();
    service.metrics->CountQueueFull();
    FinishUnary(service, context, reactor, call, QueueFullStatus(service));
  }
  return reactor;
}

// One stream, one cloud at a time: read, queue, write the answer, read the next. Responses are
// therefore in request order and a stream holds at most one pool slot; clients wanting
// parallelism open several streams. The first failing cloud ends the stream with its status.
class ClassifyStreamReactor final : public grpc::ServerBidiReactor<v1::ClassifyCloudRequest, v1::ClassifyCloudResponse> {
 public:
  ClassifyStreamReactor(const ServiceContext& service, grpc::CallbackServerContext* context)
      : service_(service),
        context_(context),
        call_(BeginCall(service, context, "ClassifyStream")),
        watch_(service.watchdog != nullptr ? service.watchdog->Add() : nullptr) {
    if (watch_) watch_->on_idle = [this](bool draining) { EndIdle(draining); };
    Read();
  }

  void OnReadDone(bool ok) override {
    BackFromGrpc(this);
    StreamWatchdog::MarkBusy(watch_.get());
    if (Finished()) {  // ended as idle while this read completed: OnDone follows
      HandToGrpc(this);
      return;
    }
    if (!ok) {  // the client closed its side (or the call was cancelled)
      Finish(context_->IsCancelled() ? grpc::Status::CANCELLED : grpc::Status::OK);
      return;
    }
    message_call_ = CallInfo{};
    message_call_.request_id = call_.request_id + "." + std::to_string(messages_);
    message_call_.method = "ClassifyStream";
    message_call_.client_tag = request_.client_tag();
    ++messages_;
    Result<ClassifyJob> job = PrepareClassify(*service_.bundle, request_, service_.limits.max_points);
    // The job holds its own copy of the cloud: the message (up to --max-message-bytes) is freed
    // now rather than held while the stream waits for the client's next one. (Clear() would keep
    // the repeated fields' capacity.)
    request_ = v1::ClassifyCloudRequest();
    if (!job) {
      EndMessage(rpc::ToGrpcStatus(job.error()));
      return;
    }
    message_call_.points = job->cloud.size();
    call_.points += job->cloud.size();
    response_.Clear();
    response_.set_client_tag(message_call_.client_tag);
    service_.metrics->QueueEntered();
    const bool queued = service_.pool->TrySubmit([this, job = std::move(*job)] {
      const Status status = RunQueued(service_, "ClassifyStream", context_, job, &response_, RunClassify);
      if (status) {
        LogCall(service_, message_call_, grpc::Status::OK, SecondsSince(message_call_.start));
        HandToGrpc(this);
        StartWrite(&response_);
      } else {
        EndMessage(rpc::ToGrpcStatus(status.error()));
      }
    });
    if (!queued) {
      service_.metrics->QueueLeft();
      service_.metrics->CountQueueFull();
      EndMessage(QueueFullStatus(service_));
    }
  }

  void OnWriteDone(bool ok) override {
    BackFromGrpc(this);
    if (!ok) {
      Finish(grpc::Status(grpc::StatusCode::CANCELLED, "the client stopped reading responses"));
      return;
    }
    Read();
  }

  void OnDone() override {
    BackFromGrpc(this);
    if (watch_) {
      std::lock_guard lock(watch_->mutex);  // waits for an on_idle running on the watchdog
      watch_->on_idle = nullptr;
    }
    if (service_.watchdog != nullptr) service_.watchdog->Remove(watch_);
    HandToGrpc(&service_);  // the last read of the service (Server::Shutdown waits for it)
    delete this;
  }

 private:
  void Read() {
    if (service_.watchdog != nullptr && service_.watchdog->draining()) {
      EndIdle(true);  // shutting down: no wait for a next message
      return;
    }
    StreamWatchdog::MarkIdle(watch_.get());
    HandToGrpc(this);
    StartRead(&request_);
  }

  // From the watchdog while a read waits (gRPC then completes the read with ok = false), or
  // instead of a read once the server drains.
  void EndIdle(bool draining) {
    if (draining) {
      Finish(grpc::Status(grpc::StatusCode::UNAVAILABLE,
                          "the server is shutting down: the stream is ended between messages (retry elsewhere)"));
      return;
    }
    const double seconds = std::chrono::duration<double>(service_.watchdog->timeout()).count();
    Finish(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                        "no message for " + FormatNumber("%g", seconds) +
                            " s: an idle stream is ended (the server's --stream-idle-timeout-seconds)"));
  }

  bool Finished() {
    std::lock_guard lock(finish_mutex_);
    return finished_;
  }

  // A failed message ends the stream; its message says which one.
  void EndMessage(const grpc::Status& status) {
    LogCall(service_, message_call_, status, SecondsSince(message_call_.start));
    Finish(grpc::Status(status.error_code(), "stream message " + std::to_string(messages_ - 1) + " (client_tag '" +
                                                 TagForLog(message_call_.client_tag) + "'): " + status.error_message()));
  }

  // Once: the watchdog and the stream's own reactions may both try.
  void Finish(const grpc::Status& status) {
    {
      std::lock_guard lock(finish_mutex_);
      if (finished_) {
        HandToGrpc(this);  // what this reaction did happens before OnDone
        return;
      }
      finished_ = true;
    }
    const double seconds = SecondsSince(call_.start);
    context_->AddTrailingMetadata(std::string(kRequestIdKey), call_.request_id);
    service_.metrics->InFlightEnd();
    service_.metrics->CountRequest(call_.method, status.error_code(), seconds);
    service_.log->Write(status.ok() ? LogLevel::kInfo : LogLevel::kWarn, "stream",
                        {{"request_id", call_.request_id},
                         {"method", call_.method},
                         {"code", rpc::GrpcCodeName(status.error_code())},
                         {"messages", messages_},
                         {"points", call_.points},
                         {"total_ms", seconds * 1000.0},
                         {"message", status.error_message()}});
    HandToGrpc(this);
    ServerBidiReactor::Finish(status);
  }

  const ServiceContext& service_;
  grpc::CallbackServerContext* context_;
  CallInfo call_;
  CallInfo message_call_;
  int messages_ = 0;
  v1::ClassifyCloudRequest request_;
  v1::ClassifyCloudResponse response_;
  std::shared_ptr<StreamWatchdog::Watch> watch_;  // null only without a watchdog (tests of the service alone)
  std::mutex finish_mutex_;
  bool finished_ = false;
};

}  // namespace

grpc::ServerUnaryReactor* ClassifierService::ClassifyCloud(grpc::CallbackServerContext* context,
                                                           const v1::ClassifyCloudRequest* request,
                                                           v1::ClassifyCloudResponse* response) {
  response->set_client_tag(request->client_tag());  // echoed (PrepareClassify refuses long ones)
  return ServeQueued(context_, context, "ClassifyCloud",
                     PrepareClassify(*context_.bundle, *request, context_.limits.max_points), response, RunClassify,
                     request->client_tag());
}

grpc::ServerBidiReactor<v1::ClassifyCloudRequest, v1::ClassifyCloudResponse>* ClassifierService::ClassifyStream(
    grpc::CallbackServerContext* context) {
  return new ClassifyStreamReactor(context_, context);
}

grpc::ServerUnaryReactor* ClassifierService::ComputeDescriptor(grpc::CallbackServerContext* context,
                                                               const v1::ComputeDescriptorRequest* request,
                                                               v1::ComputeDescriptorResponse* response) {
  return ServeQueued(context_, context, "ComputeDescriptor",
                     PrepareDescribe(*context_.bundle, *request, context_.limits.max_points), response, RunDescribe);
}

grpc::ServerUnaryReactor* ClassifierService::GetModelInfo(grpc::CallbackServerContext* context,
                                                          const v1::GetModelInfoRequest* /*request*/,
                                                          v1::GetModelInfoResponse* response) {
  // No pipeline work: answered on the gRPC thread.
  grpc::ServerUnaryReactor* reactor = new UnaryReactor;
  const CallInfo call = BeginCall(context_, context, "GetModelInfo");
  FillModelInfo(*context_.bundle, context_.limits, response);
  FinishUnary(context_, context, reactor, call, grpc::Status::OK);
  return reactor;
}

}  // namespace gsh::server
