// What needs more than one thread: a full queue, deadlines, cancellation, graceful shutdown and
// many clients at once. Workers are held at a known point by the test hook, so every outcome is
// deterministic; the only waits are hang guards. Label server_concurrency (ThreadSanitizer).
#include <atomic>
#include <future>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "gsh/server/server.h"
#include "server/test_server.h"

namespace gsh::server {
namespace {

v1::ClassifyCloudRequest SphereRequest(const std::string& tag = "") {
  v1::ClassifyCloudRequest request;
  *request.mutable_cloud() = test::ToProto(test::QuerySphere());
  request.set_client_tag(tag);
  return request;
}

// A server with one worker whose first ClassifyCloud task waits at the gate.
struct HeldServer {
  explicit HeldServer(int queue_capacity, std::function<void(grpc::CallbackServerContext&)> hold = {}) {
    ServerConfig config = test::TestConfig();
    config.limits.workers = 1;
    config.limits.queue_capacity = queue_capacity;
    TestHooks hooks;
    hooks.on_task_start = [this, hold](std::string_view, grpc::CallbackServerContext& context) {
      if (held_.exchange(true)) return;  // only the first task is held
      if (hold) {
        gate.Enter();
        hold(context);
      } else {
        gate.Enter();
      }
    };
    server = test::StartServer(config, std::move(hooks));
  }
  ~HeldServer() {
    gate.Release();
    if (server) server->Shutdown(std::chrono::milliseconds(0));
  }

  test::Gate gate;
  std::atomic<bool> held_ = false;
  std::unique_ptr<Server> server;
};

// Runs one ClassifyCloud on its own thread.
std::future<grpc::Status> ClassifyAsync(int port, v1::ClassifyCloudRequest request,
                                        std::chrono::milliseconds deadline = test::kHangGuard,
                                        grpc::ClientContext** context_out = nullptr) {
  auto context = std::make_shared<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() + deadline);
  if (context_out) *context_out = context.get();
  return std::async(std::launch::async, [port, request = std::move(request), context] {
    auto stub = test::Stub(port);
    v1::ClassifyCloudResponse response;
    return stub->ClassifyCloud(context.get(), request, &response);
  });
}

grpc::Status ClassifyNow(int port, const v1::ClassifyCloudRequest& request) {
  auto stub = test::Stub(port);
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::ClassifyCloudResponse response;
  return stub->ClassifyCloud(&context, request, &response);
}

TEST(ServerQueue, FullQueueIsResourceExhaustedWithCapacityZero) {
  HeldServer held(0);
  ASSERT_TRUE(held.server);
  auto first = ClassifyAsync(held.server->port(), SphereRequest());
  ASSERT_TRUE(held.gate.WaitEntered());  // the only worker is busy
  const grpc::Status rejected = ClassifyNow(held.server->port(), SphereRequest());
  EXPECT_EQ(rejected.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(rejected.error_message().find("work queue is full"), std::string::npos) << rejected.error_message();
  // ComputeDescriptor shares the pool.
  {
    auto stub = test::Stub(held.server->port());
    grpc::ClientContext context;
    test::SetHangGuard(context);
    v1::ComputeDescriptorRequest request;
    *request.mutable_cloud() = test::ToProto(test::QuerySphere());
    v1::ComputeDescriptorResponse response;
    EXPECT_EQ(stub->ComputeDescriptor(&context, request, &response).error_code(),
              grpc::StatusCode::RESOURCE_EXHAUSTED);
  }
  // Validation comes first: a bad request is still INVALID_ARGUMENT, not queued.
  EXPECT_EQ(ClassifyNow(held.server->port(), v1::ClassifyCloudRequest()).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_TRUE(test::MetricsContain(*held.server, R"(gsh_rejected_total{reason="queue_full"} 2)"))
      << held.server->MetricsText();
  held.gate.Release();
  EXPECT_TRUE(first.get().ok());
}

TEST(ServerQueue, FullQueueIsResourceExhaustedWithCapacityOne) {
  HeldServer held(1);
  ASSERT_TRUE(held.server);
  auto first = ClassifyAsync(held.server->port(), SphereRequest("first"));
  ASSERT_TRUE(held.gate.WaitEntered());
  auto second = ClassifyAsync(held.server->port(), SphereRequest("second"));
  ASSERT_TRUE(test::Eventually([&] { return test::MetricsContain(*held.server, "gsh_queue_depth 1"); }));
  // In flight counts the queued call too (one running, one waiting): what clients of the metric,
  // such as the SIGTERM e2e test, must not add the queue depth to.
  EXPECT_TRUE(test::MetricsContain(*held.server, "gsh_requests_in_flight 2")) << held.server->MetricsText();
  EXPECT_EQ(ClassifyNow(held.server->port(), SphereRequest("third")).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  // A stream that cannot queue its cloud ends with the same status.
  {
    auto stub = test::Stub(held.server->port());
    grpc::ClientContext context;
    test::SetHangGuard(context);
    auto stream = stub->ClassifyStream(&context);
    stream->Write(SphereRequest("streamed"));
    v1::ClassifyCloudResponse response;
    EXPECT_FALSE(stream->Read(&response));
    const grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(status.error_message().find("client_tag 'streamed'"), std::string::npos) << status.error_message();
  }
  held.gate.Release();
  EXPECT_TRUE(first.get().ok());
  EXPECT_TRUE(second.get().ok());  // the queued one ran
}

TEST(ServerDeadline, WorkWhoseDeadlinePassedInTheQueueIsDropped) {
  // Held until the call's own deadline has passed, as if the queue had been slow.
  HeldServer held(1, [](grpc::CallbackServerContext& context) {
    const auto deadline = context.deadline();
    test::Eventually([&] { return std::chrono::system_clock::now() > deadline; });
  });
  ASSERT_TRUE(held.server);
  // Long enough for the call to reach a worker on a loaded machine under ThreadSanitizer (300 ms
  // was not); the hold then waits it out.
  auto call = ClassifyAsync(held.server->port(), SphereRequest(), std::chrono::seconds(5));
  ASSERT_TRUE(held.gate.WaitEntered());
  held.gate.Release();
  EXPECT_EQ(call.get().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
  EXPECT_TRUE(test::Eventually(
      [&] { return test::MetricsContain(*held.server, R"(gsh_abandoned_total{reason="deadline"} 1)"); }))
      << held.server->MetricsText();
  // Dropped before the pipeline ran: no stage was timed.
  EXPECT_FALSE(test::MetricsContain(*held.server, "gsh_stage_duration_seconds_count"));
  EXPECT_TRUE(test::MetricsContain(*held.server, R"(code="DEADLINE_EXCEEDED",method="ClassifyCloud"} 1)"));
}

TEST(ServerDeadline, AnAlreadyShortDeadlineAnswersDeadlineExceeded) {
  auto server = test::StartServer();
  ASSERT_TRUE(server);
  auto call = ClassifyAsync(server->port(), SphereRequest(), std::chrono::milliseconds(1));
  EXPECT_EQ(call.get().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED);
}

TEST(ServerCancel, CancelledWorkIsAbandoned) {
  HeldServer held(1, [](grpc::CallbackServerContext& context) {
    test::Eventually([&] { return context.IsCancelled(); });  // the server has seen the cancel
  });
  ASSERT_TRUE(held.server);
  grpc::ClientContext* context = nullptr;
  auto call = ClassifyAsync(held.server->port(), SphereRequest(), test::kHangGuard, &context);
  ASSERT_TRUE(held.gate.WaitEntered());
  context->TryCancel();
  EXPECT_EQ(call.get().error_code(), grpc::StatusCode::CANCELLED);
  held.gate.Release();
  EXPECT_TRUE(test::Eventually(
      [&] { return test::MetricsContain(*held.server, R"(gsh_abandoned_total{reason="cancelled"} 1)"); }))
      << held.server->MetricsText();
  EXPECT_FALSE(test::MetricsContain(*held.server, "gsh_stage_duration_seconds_count"));
}

TEST(ServerCancel, CancelledStreamIsAbandoned) {
  HeldServer held(1, [](grpc::CallbackServerContext& context) {
    test::Eventually([&] { return context.IsCancelled(); });
  });
  ASSERT_TRUE(held.server);
  auto stub = test::Stub(held.server->port());
  grpc::ClientContext context;
  test::SetHangGuard(context);
  auto stream = stub->ClassifyStream(&context);
  ASSERT_TRUE(stream->Write(SphereRequest("s")));
  ASSERT_TRUE(held.gate.WaitEntered());
  context.TryCancel();
  EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  held.gate.Release();
  EXPECT_TRUE(test::Eventually(
      [&] { return test::MetricsContain(*held.server, R"(gsh_abandoned_total{reason="cancelled"} 1)"); }));
}

// Many streams whose idle timeout fires while their clients cancel them, close them or send
// again, around the same moment: every stream ends once, with one of the statuses that race
// allows, and the server goes on answering. (Under ThreadSanitizer this is the watchdog's
// Finish against the streams' own reactions and OnDone.)
TEST(ServerStreams, IdleTimeoutsRaceWithClientsEndingTheirStreams) {
  ServerConfig config = test::TestConfig();
  config.stream_idle_timeout_seconds = 1.0;
  config.limits.queue_capacity = 32;  // every first message is answered
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  auto stub = test::Stub(server->port());
  constexpr int kStreams = 24;
  std::vector<std::thread> clients;
  std::atomic<int> ended{0};
  for (int i = 0; i < kStreams; ++i) {
    clients.emplace_back([&, i] {
      grpc::ClientContext context;
      test::SetHangGuard(context);
      auto stream = stub->ClassifyStream(&context);
      v1::ClassifyCloudResponse response;
      // (A client slow to send its first message, as under ThreadSanitizer, is idle too.)
      if (stream->Write(SphereRequest("s" + std::to_string(i))) && stream->Read(&response)) {
        // Quiet for about the timeout, then each of three ways out.
        std::this_thread::sleep_for(std::chrono::milliseconds(880 + 20 * (i % 12)));
      }
      if (i % 3 == 0) context.TryCancel();
      if (i % 3 == 1) stream->WritesDone();
      if (i % 3 == 2 && stream->Write(SphereRequest("late"))) stream->Read(&response);
      while (stream->Read(&response)) {
      }
      const grpc::StatusCode code = stream->Finish().error_code();
      EXPECT_TRUE(code == grpc::StatusCode::OK || code == grpc::StatusCode::CANCELLED ||
                  code == grpc::StatusCode::DEADLINE_EXCEEDED)
          << "stream " << i << ": " << code;
      ++ended;
    });
  }
  for (std::thread& client : clients) client.join();
  EXPECT_EQ(ended.load(), kStreams);
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::ClassifyCloudResponse response;
  EXPECT_TRUE(stub->ClassifyCloud(&context, SphereRequest("after"), &response).ok());
}

// A stream waiting for its client's next message has nothing in flight: a graceful shutdown
// ends it at once (UNAVAILABLE, so the client retries elsewhere) instead of at the end of the
// drain, whatever the idle timeout.
TEST(ServerShutdown, AStreamBetweenMessagesEndsAtOnce) {
  for (const double idle_timeout : {300.0, 0.0}) {
    ServerConfig config = test::TestConfig();
    config.stream_idle_timeout_seconds = idle_timeout;
    auto server = test::StartServer(config);
    ASSERT_TRUE(server);
    auto stub = test::Stub(server->port());
    grpc::ClientContext context;
    test::SetHangGuard(context);
    auto stream = stub->ClassifyStream(&context);
    v1::ClassifyCloudResponse response;
    ASSERT_TRUE(stream->Write(SphereRequest("first")));
    ASSERT_TRUE(stream->Read(&response));
    const auto start = std::chrono::steady_clock::now();
    server->Shutdown(std::chrono::seconds(50));
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LT(seconds, 25.0) << "the shutdown waited for the idle stream";
    EXPECT_FALSE(stream->Read(&response));
    const grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
    EXPECT_NE(status.error_message().find("shutting down"), std::string::npos) << status.error_message();
  }
}

TEST(ServerShutdown, InFlightRequestFinishesAndNewOnesAreRefused) {
  HeldServer held(1);
  ASSERT_TRUE(held.server);
  const int port = held.server->port();
  auto in_flight = ClassifyAsync(port, SphereRequest("in-flight"));
  ASSERT_TRUE(held.gate.WaitEntered());
  EXPECT_EQ(test::CheckHealth(port, "gsh.v1.Classifier"), test::Health::kServing);
  std::thread stopper([&] { held.server->Shutdown(std::chrono::seconds(60)); });
  // Shutdown waits for the held request; meanwhile new calls are refused.
  EXPECT_TRUE(test::Eventually([&] {
    auto stub = test::Stub(port);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::GetModelInfoResponse info;
    return !stub->GetModelInfo(&context, {}, &info).ok();
  }));
  held.gate.Release();
  const grpc::Status finished = in_flight.get();
  EXPECT_TRUE(finished.ok()) << finished.error_message();
  stopper.join();
  held.server->Wait();  // returns: the server has stopped
  EXPECT_EQ(ClassifyNow(port, SphereRequest()).error_code(), grpc::StatusCode::UNAVAILABLE);
}

TEST(ServerConcurrency, ManyClientsAndStreamsGetTheSameAnswersAsOne) {
  ServerConfig config = test::TestConfig();
  config.limits.workers = 2;
  config.limits.queue_capacity = 64;
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  const std::vector<Cloud> clouds = {test::QuerySphere(), test::MakeBoxSurface(320, {0.9f, 0.6f, 0.5f}, 7),
                                     test::MakeCylinder(330, 0.5f, 2.2f, 9)};
  std::vector<std::string> serial;
  for (const Cloud& cloud : clouds) {
    auto stub = test::Stub(server->port());
    grpc::ClientContext context;
    test::SetHangGuard(context);
    v1::ClassifyCloudRequest request;
    *request.mutable_cloud() = test::ToProto(cloud);
    v1::ClassifyCloudResponse response;
    ASSERT_TRUE(stub->ClassifyCloud(&context, request, &response).ok());
    response.clear_diagnostics();
    serial.push_back(response.SerializeAsString());
  }
  constexpr int kClients = 4;
  std::vector<std::string> failures(kClients);
  std::vector<std::thread> clients;
  for (int c = 0; c < kClients; ++c) {
    clients.emplace_back([&, c] {
      auto stub = test::Stub(server->port());
      if (c % 2 == 0) {
        for (std::size_t i = 0; i < clouds.size(); ++i) {
          grpc::ClientContext context;
          test::SetHangGuard(context);
          v1::ClassifyCloudRequest request;
          *request.mutable_cloud() = test::ToProto(clouds[i]);
          v1::ClassifyCloudResponse response;
          const grpc::Status s = stub->ClassifyCloud(&context, request, &response);
          response.clear_diagnostics();
          if (!s.ok() || response.SerializeAsString() != serial[i]) failures[c] += "unary " + std::to_string(i) + "; ";
        }
      } else {
        grpc::ClientContext context;
        test::SetHangGuard(context);
        auto stream = stub->ClassifyStream(&context);
        for (const Cloud& cloud : clouds) {
          v1::ClassifyCloudRequest request;
          *request.mutable_cloud() = test::ToProto(cloud);
          stream->Write(request);
        }
        stream->WritesDone();
        v1::ClassifyCloudResponse response;
        std::size_t i = 0;
        for (; stream->Read(&response); ++i) {
          response.clear_diagnostics();
          if (i >= serial.size() || response.SerializeAsString() != serial[i]) failures[c] += "stream " + std::to_string(i) + "; ";
        }
        if (!stream->Finish().ok() || i != clouds.size()) failures[c] += "stream status; ";
      }
    });
  }
  for (std::thread& t : clients) t.join();
  for (int c = 0; c < kClients; ++c) EXPECT_EQ(failures[c], "") << "client " << c;
  EXPECT_TRUE(test::MetricsContain(*server, "gsh_requests_in_flight 0"));
  EXPECT_TRUE(test::MetricsContain(*server, "gsh_queue_depth 0"));
}

}  // namespace
}  // namespace gsh::server
