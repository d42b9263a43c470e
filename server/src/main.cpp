// gsh-server: loads a model bundle and serves gsh.v1.Classifier until SIGTERM or SIGINT.
// Exit codes: 0 after a graceful shutdown, 2 for a bad bundle, flag or start-up failure.
#include <cerrno>
#include <csignal>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <utility>

#include <CLI/CLI.hpp>
#include <pcl/console/print.h>

#include "gsh/bundle.h"
#include "gsh/classifier.h"
#include "gsh/server/server.h"

namespace {

struct Flags {
  std::string model = "models/default.gshm";
  std::string address = "localhost:50051";
  gsh::server::ServiceLimits limits;
  int max_concurrent_streams = 100;
  std::size_t memory_quota_mb = 256;
  double max_connection_age_seconds = 1800.0;
  double max_connection_age_grace_seconds = 30.0;
  double stream_idle_timeout_seconds = 300.0;
  double drain_seconds = 10.0;
  double lame_duck_seconds = 0.0;
  std::string metrics_address = "localhost:9464";
  std::string log_format = "text";
  std::string log_level = "info";
  std::string tls_cert, tls_key, tls_client_ca;
  bool require_tls = false;
};

// The model, the address and the request limits.
void AddServingFlags(CLI::App& app, Flags& f) {
  app.add_option("--model", f.model, "model bundle (.gshm) to serve")->envname("GSH_MODEL")->capture_default_str();
  app.add_option("--address", f.address, "host:port to listen on (port 0 picks one)")
      ->envname("GSH_ADDRESS")
      ->capture_default_str();
  app.add_option("--workers", f.limits.workers, "pipeline worker threads; 0 = hardware cores")
      ->envname("GSH_WORKERS")
      ->check(CLI::Range(0, 4096))
      ->capture_default_str();
  app.add_option("--queue", f.limits.queue_capacity, "requests that may wait for a worker; -1 = 2 x workers (full: RESOURCE_EXHAUSTED)")
      ->envname("GSH_QUEUE_CAPACITY")
      ->check(CLI::Range(-1, 1'000'000))
      ->capture_default_str();
  app.add_option("--max-points", f.limits.max_points, "largest cloud accepted, in points (larger: INVALID_ARGUMENT)")
      ->envname("GSH_MAX_POINTS")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--max-message-bytes", f.limits.max_message_bytes,
                 "largest request message, in bytes (larger: RESOURCE_EXHAUSTED from gRPC)")
      ->envname("GSH_MAX_MESSAGE_BYTES")
      ->check(CLI::Range(std::size_t{1}, std::size_t{2147483647}))
      ->capture_default_str();
}

// Connections, memory and shutdown.
void AddConnectionFlags(CLI::App& app, Flags& f) {
  app.add_option("--max-concurrent-streams", f.max_concurrent_streams,
                 "calls at once on one client connection (HTTP/2); more wait on the client's side")
      ->envname("GSH_MAX_CONCURRENT_STREAMS")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--memory-quota-mb", f.memory_quota_mb,
                 "gRPC's memory quota for messages being received, in MiB: past it new calls get "
                 "RESOURCE_EXHAUSTED instead of the process growing; 0 = none")
      ->envname("GSH_MEMORY_QUOTA_MB")
      ->check(CLI::Range(std::size_t{0}, std::size_t{1} << 20))
      ->capture_default_str();
  app.add_option("--max-connection-age-seconds", f.max_connection_age_seconds,
                 "after this, a connection is asked to reconnect (GOAWAY), so clients spread over new replicas; "
                 "0 = never")
      ->envname("GSH_MAX_CONNECTION_AGE_SECONDS")
      ->check(CLI::Range(0.0, 31536000.0))
      ->capture_default_str();
  app.add_option("--max-connection-age-grace-seconds", f.max_connection_age_grace_seconds,
                 "time the calls of an aged connection get to finish before it is closed")
      ->envname("GSH_MAX_CONNECTION_AGE_GRACE_SECONDS")
      ->check(CLI::Range(0.0, 31536000.0))
      ->capture_default_str();
  app.add_option("--stream-idle-timeout-seconds", f.stream_idle_timeout_seconds,
                 "a ClassifyStream that sends no message for this long is ended (DEADLINE_EXCEEDED); 0 = never")
      ->envname("GSH_STREAM_IDLE_TIMEOUT_SECONDS")
      ->check(CLI::Range(0.0, 31536000.0))
      ->capture_default_str();
  app.add_option("--drain-seconds", f.drain_seconds, "on SIGTERM/SIGINT, time in-flight requests get to finish")
      ->envname("GSH_DRAIN_SECONDS")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  app.add_option("--lame-duck-seconds", f.lame_duck_seconds,
                 "on SIGTERM/SIGINT, first report NOT_SERVING for this long while still serving (so that load "
                 "balancers move away), then drain; a second signal ends it early")
      ->envname("GSH_LAME_DUCK_SECONDS")
      ->check(CLI::Range(0.0, 3600.0))
      ->capture_default_str();
}

// Metrics, logs and TLS.
void AddObservabilityAndTlsFlags(CLI::App& app, Flags& f) {
  app.add_option("--metrics-address", f.metrics_address, "host:port of the Prometheus /metrics endpoint; 'off' or '' = none")
      ->envname("GSH_METRICS_ADDRESS")
      ->capture_default_str();
  app.add_option("--log-format", f.log_format, "text or json")
      ->envname("GSH_LOG_FORMAT")
      ->check(CLI::IsMember({"text", "json"}))
      ->capture_default_str();
  app.add_option("--log-level", f.log_level, "debug, info, warn, error or off")
      ->envname("GSH_LOG_LEVEL")
      ->check(CLI::IsMember({"debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  app.add_option("--tls-cert", f.tls_cert, "server certificate chain (PEM); with --tls-key enables TLS")
      ->envname("GSH_TLS_CERT");
  app.add_option("--tls-key", f.tls_key, "server private key (PEM)")->envname("GSH_TLS_KEY");
  app.add_option("--tls-client-ca", f.tls_client_ca, "CA (PEM) that client certificates must chain to: mutual TLS")
      ->envname("GSH_TLS_CLIENT_CA");
  app.add_flag("--require-tls", f.require_tls, "refuse to start without --tls-cert and --tls-key")
      ->envname("GSH_REQUIRE_TLS");
}

// A deployment that sets GSH_TLS_CERT to an empty value (a missing secret) meant TLS: CLI11 reads
// an empty variable as unset, which would serve plaintext. Refused, naming the variable.
bool EmptyTlsVariable(const Flags& f, std::string& which) {
  const std::pair<const char*, const std::string*> vars[] = {
      {"GSH_TLS_CERT", &f.tls_cert}, {"GSH_TLS_KEY", &f.tls_key}, {"GSH_TLS_CLIENT_CA", &f.tls_client_ca}};
  for (const auto& [name, value] : vars) {
    const char* env = std::getenv(name);
    if (env != nullptr && *env == '\0' && value->empty()) {
      which = name;
      return true;
    }
  }
  return false;
}

gsh::server::ServerConfig ConfigFrom(const Flags& flags) {
  gsh::server::ServerConfig config;
  config.address = flags.address;
  config.limits = flags.limits;
  config.max_concurrent_streams = flags.max_concurrent_streams;
  config.memory_quota_bytes = flags.memory_quota_mb << 20;
  config.max_connection_age_seconds = flags.max_connection_age_seconds;
  config.max_connection_age_grace_seconds = flags.max_connection_age_grace_seconds;
  config.stream_idle_timeout_seconds = flags.stream_idle_timeout_seconds;
  // "off" too, because an empty environment variable reads as unset.
  config.metrics_address = flags.metrics_address == "off" ? "" : flags.metrics_address;
  config.log_format = *gsh::server::ParseLogFormat(flags.log_format);  // checked by CLI11
  config.log_level = *gsh::server::ParseLogLevel(flags.log_level);
  config.tls_cert = flags.tls_cert;
  config.tls_key = flags.tls_key;
  config.tls_client_ca = flags.tls_client_ca;
  config.require_tls = flags.require_tls;
  return config;
}

// Waits for SIGTERM or SIGINT, then (after the lame-duck period, which a second signal ends)
// shuts the server down with the drain.
void StopOnSignal(const sigset_t& signals, gsh::server::Server& server, const Flags& flags) {
  const auto drain = std::chrono::milliseconds(static_cast<long long>(flags.drain_seconds * 1000.0));
  const auto lame_duck = std::chrono::milliseconds(static_cast<long long>(flags.lame_duck_seconds * 1000.0));
  int signal = 0;
  sigwait(&signals, &signal);
  if (lame_duck.count() > 0) {
    // Lame duck: health says NOT_SERVING, calls are still accepted and served, until the
    // period ends or another signal comes.
    server.MarkNotServing();
    const auto secs = std::chrono::duration_cast<std::chrono::seconds>(lame_duck);
    timespec wait{static_cast<time_t>(secs.count()), static_cast<long>((lame_duck - secs).count() * 1000000)};
    while (sigtimedwait(&signals, nullptr, &wait) < 0 && errno == EINTR) {
    }
  }
  server.Shutdown(drain);
}

}  // namespace

int main(int argc, char** argv) {
  // Blocked here, before any thread exists, so that every thread inherits the mask and only
  // the sigwait thread below ever receives them (no async-signal-safety concerns).
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  CLI::App app{"gsh-server: 3D object classification with Global Structure Histograms over gRPC (gsh.v1.Classifier)"};
  Flags flags;
  AddServingFlags(app, flags);
  AddConnectionFlags(app, flags);
  AddObservabilityAndTlsFlags(app, flags);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }

  if (std::string empty; EmptyTlsVariable(flags, empty)) {
    std::cerr << "gsh-server: " << empty << " is set but empty: give it the PEM file's path, or unset it to "
              << "serve without TLS\n";
    return 2;
  }

  // Third-party noise off once, process-wide (the libraries themselves never do this).
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);

  gsh::Result<gsh::ModelBundle> bundle = gsh::ReadBundle(flags.model);
  if (!bundle) {
    std::cerr << "gsh-server: cannot load the model: " << bundle.error().message << "\n";
    return 2;
  }

  auto server = gsh::server::Server::Start(ConfigFrom(flags),
                                           std::make_shared<const gsh::ModelBundle>(std::move(*bundle)));
  if (!server) {
    std::cerr << "gsh-server: " << server.error().message << "\n";
    return 2;
  }

  std::thread stopper([&] { StopOnSignal(signals, **server, flags); });
  (*server)->Wait();
  stopper.join();
  return 0;
}
