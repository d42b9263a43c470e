#pragma once
// gsh-server in a library: the gsh.v1.Classifier service over one loaded model bundle, with
// health checking, reflection, metrics and graceful shutdown. main.cpp only parses flags, loads
// the bundle and waits for a signal; tests start it in-process on "localhost:0".

#include <chrono>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include "gsh/bundle.h"
#include "gsh/error.h"
#include "gsh/server/handlers.h"
#include "gsh/server/logging.h"

namespace grpc {
class CallbackServerContext;
}

namespace gsh::server {

// Test-only: lets a test hold a worker (to fill the queue, or to let a deadline pass) at a known
// point. Given to Server::Start apart from the configuration; gsh-server never passes any.
struct TestHooks {
  // Called by the worker when it takes a task, before the deadline/cancellation check.
  std::function<void(std::string_view method, grpc::CallbackServerContext& context)> on_task_start;
};

struct ServerConfig {
  std::string address = "localhost:50051";  // host:port; port 0 picks a free one (see port())
  ServiceLimits limits;                       // points, message size, workers, queue
  int max_concurrent_streams = 100;           // per connection (HTTP/2 SETTINGS); more wait on the client
  // gRPC's memory quota (grpc::ResourceQuota) over what its transport holds: messages being
  // received and parsed. Past it gRPC refuses new calls' messages (RESOURCE_EXHAUSTED) instead
  // of growing until the container is killed. 0 = no quota.
  std::size_t memory_quota_bytes = std::size_t{256} << 20;  // 4 largest messages; a 1 GiB container holds it
  // A connection older than this gets GOAWAY and max_connection_age_grace for its calls to
  // finish, so that clients reconnect and spread over replicas an autoscaler added. 0 = never.
  double max_connection_age_seconds = 1800.0;
  double max_connection_age_grace_seconds = 30.0;
  // A ClassifyStream that sends no message for this long (while the server waits for one) is
  // ended with DEADLINE_EXCEEDED, freeing its HTTP/2 stream and its slot in a graceful drain.
  // Checked timeout / 8 apart (at most 1 s). 0 = never. Whatever it is, Shutdown ends streams
  // waiting between messages at once (UNAVAILABLE) rather than at the end of the drain.
  double stream_idle_timeout_seconds = 300.0;
  std::string tls_cert;                       // PEM file; with tls_key enables TLS
  std::string tls_key;                        // PEM file
  std::string tls_client_ca;                  // PEM file; requires and verifies client certificates
  bool require_tls = false;                   // refuse to start without tls_cert and tls_key
  std::string metrics_address;                // host:port of /metrics; "" = off (gsh-server: localhost:9464)
  LogFormat log_format = LogFormat::kText;
  LogLevel log_level = LogLevel::kInfo;
  std::shared_ptr<spdlog::sinks::sink> log_sink;  // nullptr = stderr
};

class Server {
 public:
  // Reads the TLS files, binds the ports, starts the pool and serves; health turns SERVING once
  // everything is up. Errors: unreadable TLS files (kNotFound), inconsistent TLS flags, a bad
  // bundle, a port that cannot be bound (kInvalidArgument).
  static Result<std::unique_ptr<Server>> Start(ServerConfig config, std::shared_ptr<const ModelBundle> bundle,
                                               TestHooks test_hooks = {});
  ~Server();  // Shutdown(0) if not done yet

  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  int port() const;          // the bound gRPC port
  int metrics_port() const;  // the bound /metrics port; 0 when off
  int workers() const;
  int queue_capacity() const;

  // Health NOT_SERVING for "" and "gsh.v1.Classifier", while still answering: lets load
  // balancers move away before Shutdown refuses new calls.
  void MarkNotServing();
  // MarkNotServing, then refuses new calls and lets in-flight ones finish for up to `drain`
  // (then cancels them), then stops the pool and the metrics endpoint. Idempotent, thread-safe.
  void Shutdown(std::chrono::milliseconds drain);
  // Blocks until Shutdown has stopped the gRPC server.
  void Wait();

  std::string MetricsText() const;  // Prometheus text format, as /metrics serves it

 private:
  struct Impl;
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace gsh::server
