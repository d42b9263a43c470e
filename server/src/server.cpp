#include "gsh/server/server.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include "grpc/health/v1/health.pb.h"
#include <prometheus/exposer.h>
#include <prometheus/registry.h>

#include "service.h"

namespace gsh::server {
namespace {

constexpr const char* kServiceName = "gsh.v1.Classifier";

Result<std::string> ReadPem(const std::string& path, std::string_view flag) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return MakeError(ErrorCode::kNotFound, "cannot read the " + std::string(flag) + " file '" + path + "'");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (text.str().find("-----BEGIN") == std::string::npos) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the " + std::string(flag) + " file '" + path + "' is not PEM (no -----BEGIN line)");
  }
  return text.str();
}

// gRPC reports a key that does not fit its certificate only as a failed bind ("address in use"
// or nothing at all): check the pair first and name the files.
Status CheckKeyPair(const std::string& cert_pem, const std::string& key_pem, const ServerConfig& config) {
  const auto bio = [](const std::string& pem) {
    return std::unique_ptr<BIO, decltype(&BIO_free)>(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())),
                                                     &BIO_free);
  };
  auto cert_bio = bio(cert_pem);
  std::unique_ptr<X509, decltype(&X509_free)> cert(PEM_read_bio_X509(cert_bio.get(), nullptr, nullptr, nullptr),
                                                   &X509_free);
  if (!cert) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "the --tls-cert file '" + config.tls_cert + "' holds no readable PEM certificate");
  }
  auto key_bio = bio(key_pem);
  std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(
      PEM_read_bio_PrivateKey(key_bio.get(), nullptr, nullptr, const_cast<char*>("")), &EVP_PKEY_free);
  ERR_clear_error();  // OpenSSL's queue is per thread; gRPC's own TLS code reads it later
  if (!key) {
    return MakeError(ErrorCode::kInvalidArgument, "the --tls-key file '" + config.tls_key +
                                                      "' holds no readable PEM private key (an encrypted key is "
                                                      "not supported)");
  }
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    ERR_clear_error();
    return MakeError(ErrorCode::kInvalidArgument, "the --tls-key file '" + config.tls_key +
                                                      "' does not match the certificate in the --tls-cert file '" +
                                                      config.tls_cert + "'");
  }
  return {};
}

// Insecure without a certificate; TLS with one; mutual TLS (client certificates required and
// verified against the CA) with a client CA as well.
Result<std::shared_ptr<grpc::ServerCredentials>> MakeCredentials(const ServerConfig& config) {
  if (config.tls_cert.empty() && config.tls_key.empty()) {
    if (!config.tls_client_ca.empty()) {
      return MakeError(ErrorCode::kInvalidArgument, "--tls-client-ca needs --tls-cert and --tls-key");
    }
    if (config.require_tls) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "--require-tls: no --tls-cert and --tls-key (GSH_TLS_CERT, GSH_TLS_KEY) given");
    }
    return grpc::InsecureServerCredentials();
  }
  if (config.tls_cert.empty() || config.tls_key.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "TLS needs both --tls-cert and --tls-key");
  }
  Result<std::string> cert = ReadPem(config.tls_cert, "--tls-cert");
  if (!cert) return std::unexpected(cert.error());
  Result<std::string> key = ReadPem(config.tls_key, "--tls-key");
  if (!key) return std::unexpected(key.error());
  if (auto ok = CheckKeyPair(*cert, *key, config); !ok) return std::unexpected(ok.error());
  grpc::SslServerCredentialsOptions options;
  options.pem_key_cert_pairs.push_back({*key, *cert});
  if (!config.tls_client_ca.empty()) {
    Result<std::string> ca = ReadPem(config.tls_client_ca, "--tls-client-ca");
    if (!ca) return std::unexpected(ca.error());
    options.pem_root_certs = *ca;
    options.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

// Channel arguments are int milliseconds.
int Milliseconds(double seconds) {
  return static_cast<int>(std::min(seconds * 1000.0, static_cast<double>(INT_MAX)));
}

// What Start refuses before anything is bound (the limits' workers and queue may be defaults).
Status CheckConfig(const ServerConfig& config) {
  if (config.limits.max_points == 0) return MakeError(ErrorCode::kInvalidArgument, "max points must be at least 1");
  if (config.max_concurrent_streams < 1) {
    return MakeError(ErrorCode::kInvalidArgument, "max_concurrent_streams must be at least 1");
  }
  const auto seconds_ok = [](double s) { return std::isfinite(s) && s >= 0.0 && s <= 86400.0 * 365; };
  if (!seconds_ok(config.max_connection_age_seconds) || !seconds_ok(config.max_connection_age_grace_seconds)) {
    return MakeError(ErrorCode::kInvalidArgument, "connection age and grace must be in [0, 1 year] seconds");
  }
  if (!seconds_ok(config.stream_idle_timeout_seconds)) {
    return MakeError(ErrorCode::kInvalidArgument, "the stream idle timeout must be in [0, 1 year] seconds");
  }
  const std::size_t message = config.limits.max_message_bytes;
  if (config.memory_quota_bytes != 0 && config.memory_quota_bytes < message) {
    return MakeError(ErrorCode::kInvalidArgument, "the memory quota (" + std::to_string(config.memory_quota_bytes) +
                                                      " bytes) must hold at least one largest message (" +
                                                      std::to_string(message) + " bytes), or be 0");
  }
  if (message == 0 || message > static_cast<std::size_t>(INT_MAX)) {
    return MakeError(ErrorCode::kInvalidArgument, "max message bytes must be 1.." + std::to_string(INT_MAX));
  }
  return {};
}

// civetweb does not resolve host names; "localhost" is the one a user is likely to write.
std::string CivetwebAddress(std::string address) {
  if (address.starts_with("localhost:")) address.replace(0, 9, "127.0.0.1");
  return address;
}

}  // namespace

struct Server::Impl {
  ServerConfig config;
  std::shared_ptr<const ModelBundle> bundle;
  EventLog log;
  Metrics metrics;
  std::unique_ptr<StreamWatchdog> watchdog;  // outlives the gRPC server and its streams
  std::unique_ptr<WorkerPool> pool;
  std::unique_ptr<ClassifierService> service;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<prometheus::Exposer> exposer;
  int port = 0;
  int metrics_port = 0;
  std::mutex shutdown_mutex;
  bool shut_down = false;

  Impl(ServerConfig c, std::shared_ptr<const ModelBundle> b)
      : config(std::move(c)), bundle(std::move(b)), log(config.log_format, config.log_level, config.log_sink) {}

  // The /metrics endpoint, when configured.
  Status StartMetrics() {
    if (config.metrics_address.empty()) return {};
    try {
      exposer = std::make_unique<prometheus::Exposer>(CivetwebAddress(config.metrics_address));
    } catch (const std::exception& e) {  // civetweb reports a failed bind by throwing
      return MakeError(ErrorCode::kInvalidArgument, "cannot serve metrics on '" + config.metrics_address + "': " + e.what());
    }
    exposer->RegisterCollectable(metrics.registry());
    const std::vector<int> ports = exposer->GetListeningPorts();
    metrics_port = ports.empty() ? 0 : ports.front();
    return {};
  }

  // The gRPC server with the service, health and reflection, bound and started.
  Status StartGrpc(const std::shared_ptr<grpc::ServerCredentials>& credentials) {
    // Both are process-wide switches read by the next ServerBuilder. The health service's protobuf
    // descriptor (gsh_proto compiles grpc/health/v1/health.proto) is referenced here so that the
    // linker keeps it and reflection can describe the service it lists.
    (void)grpc::health::v1::HealthCheckRequest::descriptor();
    grpc::EnableDefaultHealthCheckService(true);
    grpc::reflection::InitProtoReflectionServerBuilderPlugin();
    grpc::ServerBuilder builder;
    builder.AddListeningPort(config.address, credentials, &port);
    // gRPC sets SO_REUSEPORT by default: a second server on the same port would then silently
    // share its traffic instead of failing to start.
    builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
    builder.SetMaxReceiveMessageSize(static_cast<int>(config.limits.max_message_bytes));
    builder.AddChannelArgument(GRPC_ARG_MAX_CONCURRENT_STREAMS, config.max_concurrent_streams);
    if (config.memory_quota_bytes > 0) {
      grpc::ResourceQuota quota("gsh-server");
      quota.Resize(config.memory_quota_bytes);
      builder.SetResourceQuota(quota);
    }
    if (config.max_connection_age_seconds > 0.0) {
      builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, Milliseconds(config.max_connection_age_seconds));
      builder.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS,
                                 Milliseconds(config.max_connection_age_grace_seconds));
    }
    builder.RegisterService(service.get());
    server = builder.BuildAndStart();
    if (!server || port == 0) {
      return MakeError(ErrorCode::kInvalidArgument, "cannot listen on '" + config.address +
                                                        "' (address in use, or not a host:port this machine has)");
    }
    return {};
  }

  void SetServing(bool serving) {
    grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService();
    if (health == nullptr) return;
    health->SetServingStatus(serving);  // "" and every service
    health->SetServingStatus(kServiceName, serving);
  }
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Server::~Server() { Shutdown(std::chrono::milliseconds(0)); }

Result<std::unique_ptr<Server>> Server::Start(ServerConfig config, std::shared_ptr<const ModelBundle> bundle,
                                              TestHooks test_hooks) {
  if (!bundle) return MakeError(ErrorCode::kInvalidArgument, "no model bundle");
  if (Status s = ValidateBundle(*bundle); !s) return std::unexpected(s.error());
  if (Status s = CheckConfig(config); !s) return std::unexpected(s.error());
  Result<std::shared_ptr<grpc::ServerCredentials>> credentials = MakeCredentials(config);
  if (!credentials) return std::unexpected(credentials.error());

  ServiceLimits& limits = config.limits;  // resolved here, once
  if (limits.workers <= 0) limits.workers = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  if (limits.queue_capacity < 0) limits.queue_capacity = 2 * limits.workers;
  auto impl = std::make_unique<Impl>(std::move(config), std::move(bundle));
  const ServerConfig& c = impl->config;
  impl->pool = std::make_unique<WorkerPool>(c.limits.workers, static_cast<std::size_t>(c.limits.queue_capacity));
  impl->watchdog = std::make_unique<StreamWatchdog>(
      std::chrono::milliseconds(static_cast<long long>(std::llround(c.stream_idle_timeout_seconds * 1000.0))));
  impl->service = std::make_unique<ClassifierService>(ServiceContext{
      impl->bundle, c.limits, impl->pool.get(),
      &impl->metrics, &impl->log, std::move(test_hooks), impl->watchdog.get()});

  // The metrics endpoint comes first: gRPC's default health service answers SERVING from the
  // moment the server starts, so everything else must already be up by then.
  if (Status s = impl->StartMetrics(); !s) return std::unexpected(s.error());
  if (Status s = impl->StartGrpc(*credentials); !s) return std::unexpected(s.error());
  impl->SetServing(true);
  impl->log.Info("started", {{"model_id", impl->bundle->model_id},
                             {"address", c.address},
                             {"port", impl->port},
                             {"workers", c.limits.workers},
                             {"queue_capacity", c.limits.queue_capacity},
                             {"tls", c.tls_cert.empty() ? "off" : (c.tls_client_ca.empty() ? "on" : "mutual")},
                             {"metrics", c.metrics_address.empty() ? "off" : c.metrics_address},
                             {"classes", impl->bundle->classes.size()}});
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

int Server::port() const { return impl_->port; }
int Server::metrics_port() const { return impl_->metrics_port; }
int Server::workers() const { return impl_->pool->threads(); }
int Server::queue_capacity() const { return static_cast<int>(impl_->pool->queue_capacity()); }

void Server::MarkNotServing() {
  std::lock_guard lock(impl_->shutdown_mutex);
  if (!impl_->shut_down) impl_->SetServing(false);
}

void Server::Shutdown(std::chrono::milliseconds drain) {
  std::lock_guard lock(impl_->shutdown_mutex);
  if (impl_->shut_down) return;
  impl_->shut_down = true;
  impl_->log.Info("shutting_down", {{"drain_ms", static_cast<long long>(drain.count())}});
  impl_->SetServing(false);
  // New calls are refused at once; calls in flight have until the deadline, then are cancelled
  // (their stop checks then end the pipeline work). Returns when every call has finished.
  // Streams waiting for their client's next message end now (UNAVAILABLE), and the others
  // once their current message is answered: they have nothing in flight.
  impl_->watchdog->Drain();
  impl_->server->Shutdown(std::chrono::system_clock::now() + drain);
  impl_->service->AfterLastCall();
  impl_->pool->Stop();
  impl_->exposer.reset();
  impl_->log.Info("stopped", {});
  impl_->log.Flush();
}

void Server::Wait() { impl_->server->Wait(); }

std::string Server::MetricsText() const { return impl_->metrics.Text(); }

}  // namespace gsh::server
