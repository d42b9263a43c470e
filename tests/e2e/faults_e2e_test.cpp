// Faults against the real gsh-server binary: SIGTERM under load, a client deadline far shorter
// than the work, bad model bundles at start-up, the bundle file replaced while serving. Also that
// no request message can name a file for the server to open.

#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <gtest/gtest.h>

#include "e2e/e2e_env.h"
#include "e2e/hostile_cases.h"
#include "gsh/rpc.h"
#include "support/http_get.h"

namespace gsh::e2e {
namespace {

namespace fs = std::filesystem;
using std::chrono::seconds;

// A GSH descriptor of a 2048-point cloud (the server's point budget): the slowest request the
// default model answers, a few hundred milliseconds of pipeline work in a Release build.
v1::ComputeDescriptorRequest SlowRequest() {
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = SphereCloud(20000);
  request.set_kind(v1::DESCRIPTOR_KIND_GSH);
  return request;
}

std::vector<std::string> WithMetrics(std::vector<std::string> flags, int metrics_port) {
  flags.insert(flags.end(), {"--metrics-address", "127.0.0.1:" + std::to_string(metrics_port)});
  return flags;
}

// Polls the metrics page until `done` holds for it; false after `guard`.
template <typename Done>
bool WaitForMetrics(int metrics_port, Done done, seconds guard = seconds(120)) {
  const auto end = std::chrono::steady_clock::now() + guard;
  while (std::chrono::steady_clock::now() < end) {
    if (done(test::HttpGet(metrics_port, "/metrics"))) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

// Requests accepted by the server: running on a worker or waiting in its queue. The in-flight
// gauge already holds the queued ones (a call enters it before it is queued); adding
// gsh_queue_depth counted them twice, so "all taken" held while calls were still on the wire.
double Accepted(const std::string& page) { return test::MetricValue(page, "gsh_requests_in_flight"); }

// ComputeDescriptor calls the server has taken: accepted, or already answered OK.
double Taken(const std::string& page) {
  const double ok = test::MetricValue(page, R"(gsh_requests_total{code="OK",method="ComputeDescriptor"})");
  return Accepted(page) + std::max(ok, 0.0);
}

// Waits until the server no longer answers SERVING (NOT_SERVING, or no answer at all).
void WaitNotServing(const std::string& address) {
  auto channel = client::MakeChannel(ConnectionTo(address));
  ASSERT_TRUE(channel);
  const auto end = std::chrono::steady_clock::now() + seconds(120);
  while (std::chrono::steady_clock::now() < end) {
    auto health = client::CheckHealth(*channel, "", 2.0);
    if (!health || *health != grpc::health::v1::HealthCheckResponse::SERVING) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  FAIL() << "still SERVING 120 s after SIGTERM";
}

// One thread per entry of `codes`, each making one ComputeDescriptor call on its own channel
// and writing its status code there when it returns.
std::vector<std::thread> StartCalls(const std::string& address, const v1::ComputeDescriptorRequest& request,
                                    std::vector<grpc::StatusCode>& codes) {
  std::vector<std::thread> callers;
  for (std::size_t i = 0; i < codes.size(); ++i) {
    callers.emplace_back([&address, &request, &codes, i] {
      auto result = client::ComputeDescriptor(*MakeStub(address), request, 600.0);
      codes[i] = result ? grpc::StatusCode::OK : result.error().error_code();
    });
  }
  return callers;
}

TEST(FaultsE2e, SigtermUnderLoadFinishesEveryAcceptedRequestRefusesNewOnesAndExitsZero) {
  constexpr int kCalls = 6;  // 2 running, 4 queued
  const int metrics_port = FreePort();
  ServerProcess server(kServerBinary, kDefaultModel,
                       WithMetrics({"--workers", "2", "--queue", "8", "--drain-seconds", "300"}, metrics_port));
  const v1::ComputeDescriptorRequest request = SlowRequest();
  std::vector<grpc::StatusCode> codes(kCalls, grpc::StatusCode::UNKNOWN);
  std::vector<std::thread> callers = StartCalls(server.address(), request, codes);
  const bool all_taken = WaitForMetrics(metrics_port, [](const std::string& page) { return Taken(page) == kCalls; });
  EXPECT_TRUE(all_taken) << "the server never took all " << kCalls << " calls";

  server.Signal(SIGTERM);
  WaitNotServing(server.address());
  auto late = client::ComputeDescriptor(*MakeStub(server.address()), request, 60.0);
  ASSERT_FALSE(late) << "a call made after SIGTERM was served";
  // Refused either way: UNAVAILABLE when the channel sees the server's GOAWAY first, CANCELLED
  // when the stream reached the transport just before gRPC's Shutdown cancelled it (seen once in
  // CI on a loaded machine). Never OK, and never an error of the pipeline.
  const grpc::StatusCode refused = late.error().error_code();
  EXPECT_TRUE(refused == grpc::StatusCode::UNAVAILABLE || refused == grpc::StatusCode::CANCELLED)
      << client::FormatError(late.error());

  for (std::thread& t : callers) t.join();
  for (int i = 0; i < kCalls; ++i) EXPECT_EQ(codes[i], grpc::StatusCode::OK) << "call " << i;
  EXPECT_EQ(server.WaitForExit(seconds(300)), 0) << server.Log();
}

// --lame-duck-seconds: after SIGTERM health says NOT_SERVING at once, but calls are still
// served (a load balancer has time to move away before anything is refused); then the server
// drains and exits 0. A second signal ends the period early.
TEST(FaultsE2e, LameDuckReportsNotServingAndStillServesUntilItEnds) {
  ServerProcess server(kServerBinary, kDefaultModel, {"--workers", "1", "--lame-duck-seconds", "600"});
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = SphereCloud(1200);
  request.set_kind(v1::DESCRIPTOR_KIND_ESF);
  server.Signal(SIGTERM);
  WaitNotServing(server.address());
  for (int i = 0; i < 3; ++i) {
    auto during = client::ComputeDescriptor(*MakeStub(server.address()), request, 60.0);
    EXPECT_TRUE(during) << "call " << i << " in the lame-duck period: " << client::FormatError(during.error());
  }
  server.Signal(SIGTERM);  // ends the 600 s period now
  EXPECT_EQ(server.WaitForExit(seconds(120)), 0) << server.Log();
}

// --max-connection-age-seconds: an old connection gets GOAWAY and is closed after the grace (the
// channel leaves READY), and the next call reconnects; clients thus spread over new replicas.
TEST(FaultsE2e, AnAgedConnectionIsClosedAndTheNextCallReconnects) {
  ServerProcess server(kServerBinary, kDefaultModel,
                       {"--workers", "1", "--max-connection-age-seconds", "0.5", "--max-connection-age-grace-seconds",
                        "0.5", "--max-concurrent-streams", "4"});
  auto channel = client::MakeChannel(ConnectionTo(server.address()));
  ASSERT_TRUE(channel);
  ASSERT_TRUE(client::CheckHealth(*channel, "", 30.0));
  const auto end = std::chrono::steady_clock::now() + seconds(60);
  bool aged = false;
  while (!aged && std::chrono::steady_clock::now() < end) {
    aged = (*channel)->GetState(false) != GRPC_CHANNEL_READY;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_TRUE(aged) << "the connection was still open after 60 s";
  auto again = client::CheckHealth(*channel, "", 30.0);
  EXPECT_TRUE(again) << client::FormatError(again.error());
  EXPECT_EQ(server.Terminate(), 0) << server.Log();
}

// Under AddressSanitizer a process's peak memory also holds freed blocks kept in quarantine
// (256 MiB by default), redzones and shadow memory: the quota's saving drowns in them (a CI run
// measured +1051 MiB with the quota against +953 without, where a release build shows +480 against
// +1000), so the sanitizer build checks the refusals only.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kPeakMemoryIsMeaningful = false;
#else
constexpr bool kPeakMemoryIsMeaningful = true;
#endif

// The peak resident memory of a process, in MiB (VmHWM of /proc/<pid>/status); -1 if unreadable.
double PeakMib(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return -1.0;
}

// 16 concurrent 60 MB requests against a server with --memory-quota-mb `quota_mb` (0 = none);
// how many were refused RESOURCE_EXHAUSTED and how much the server's peak memory grew (MiB).
// Every call must get an answer and the server must serve normally afterwards.
struct LargeMessagesOutcome {
  int exhausted = 0;
  double growth_mib = 0.0;
};

LargeMessagesOutcome SendLargeMessages(const v1::ComputeDescriptorRequest& request, int quota_mb) {
  constexpr int kCalls = 16;
  ServerProcess server(kServerBinary, kDefaultModel,
                       {"--workers", "1", "--memory-quota-mb", std::to_string(quota_mb), "--max-message-bytes",
                        "67108864", "--max-points", "1000000"});
  const double before = PeakMib(server.pid());
  std::vector<grpc::StatusCode> codes(kCalls, grpc::StatusCode::UNKNOWN);
  std::vector<std::thread> callers = StartCalls(server.address(), request, codes);
  for (std::thread& t : callers) t.join();
  LargeMessagesOutcome out;
  for (int i = 0; i < kCalls; ++i) {
    // Past the quota: RESOURCE_EXHAUSTED; inside it, the handler refuses 5M points (> --max-points).
    EXPECT_TRUE(codes[i] == grpc::StatusCode::RESOURCE_EXHAUSTED || codes[i] == grpc::StatusCode::INVALID_ARGUMENT)
        << "quota " << quota_mb << " MiB, call " << i << ": code " << codes[i];
    out.exhausted += codes[i] == grpc::StatusCode::RESOURCE_EXHAUSTED ? 1 : 0;
  }
  out.growth_mib = PeakMib(server.pid()) - before;
  v1::ComputeDescriptorRequest small;
  *small.mutable_cloud() = SphereCloud(1200);
  small.set_kind(v1::DESCRIPTOR_KIND_ESF);
  auto after = client::ComputeDescriptor(*MakeStub(server.address()), small, 60.0);
  EXPECT_TRUE(after) << client::FormatError(after.error());
  EXPECT_EQ(server.Terminate(), 0) << server.Log();
  return out;
}

// --memory-quota-mb: with a quota of about 4 messages, gRPC refuses what does not fit
// (RESOURCE_EXHAUSTED) instead of holding all 16, and the peak memory grows less than without
// a quota, measured in the same run.
TEST(FaultsE2e, ManyLargeMessagesUnderAMemoryQuotaAreRefusedAndTheServerStaysUp) {
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = SphereCloud(5'000'000);  // 60 MB of coordinates
  request.set_kind(v1::DESCRIPTOR_KIND_ESF);
  ASSERT_GE(request.ByteSizeLong(), 60u * 1000 * 1000);
  ASSERT_LT(request.ByteSizeLong(), 64u << 20);
  const LargeMessagesOutcome open = SendLargeMessages(request, 0);
  const LargeMessagesOutcome quota = SendLargeMessages(request, 256);
  std::cerr << "16 x 60 MB: no quota " << open.exhausted << " refused, peak +" << open.growth_mib
            << " MiB; quota 256 MiB " << quota.exhausted << " refused, peak +" << quota.growth_mib << " MiB\n";
  EXPECT_EQ(open.exhausted, 0);
  EXPECT_GT(quota.exhausted, 0) << "no call was refused: the quota did not act";
  if (kPeakMemoryIsMeaningful) {
    EXPECT_LT(quota.growth_mib, open.growth_mib);
  } else {
    std::cerr << "peak memory not compared: under AddressSanitizer it counts the quarantine and redzones\n";
  }
}

// The most calls the server held at once (its in-flight gauge, polled) while `kCalls` slow calls
// ran on one client connection, with --max-concurrent-streams `streams` and 2 workers.
double MostCallsAtOnceOnOneConnection(int streams) {
  constexpr int kCalls = 3;
  const int metrics_port = FreePort();
  ServerProcess server(kServerBinary, kDefaultModel,
                       WithMetrics({"--workers", "2", "--max-concurrent-streams", std::to_string(streams)},
                                   metrics_port));
  const v1::ComputeDescriptorRequest request = SlowRequest();
  auto stub = MakeStub(server.address());  // one channel: one connection
  std::vector<grpc::StatusCode> codes(kCalls, grpc::StatusCode::UNKNOWN);
  std::atomic<int> done{0};
  std::vector<std::thread> callers;
  for (int i = 0; i < kCalls; ++i) {
    callers.emplace_back([&, i] {
      auto result = client::ComputeDescriptor(*stub, request, 600.0);
      codes[static_cast<std::size_t>(i)] = result ? grpc::StatusCode::OK : result.error().error_code();
      ++done;
    });
  }
  double most = 0.0;
  while (done < kCalls) {
    most = std::max(most, Accepted(test::HttpGet(metrics_port, "/metrics")));
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  for (std::thread& t : callers) t.join();
  for (int i = 0; i < kCalls; ++i) EXPECT_EQ(codes[static_cast<std::size_t>(i)], grpc::StatusCode::OK) << "call " << i;
  EXPECT_EQ(server.Terminate(), 0) << server.Log();
  return most;
}

// --max-concurrent-streams: with 1, a connection's second call waits on the client until the
// first is answered, although a worker is free; with 4 the same calls run side by side.
TEST(FaultsE2e, MaxConcurrentStreamsHoldsBackTheCallsOfOneConnection) {
  EXPECT_EQ(MostCallsAtOnceOnOneConnection(1), 1.0);
  EXPECT_GE(MostCallsAtOnceOnOneConnection(4), 2.0);
}

TEST(FaultsE2e, SigtermWithAShortDrainCancelsWhatIsLeftAndExitsZero) {
  constexpr int kCalls = 6;
  const int metrics_port = FreePort();
  ServerProcess server(kServerBinary, kDefaultModel,
                       WithMetrics({"--workers", "1", "--queue", "8", "--drain-seconds", "0.05"}, metrics_port));
  const v1::ComputeDescriptorRequest request = SlowRequest();
  std::vector<grpc::StatusCode> codes(kCalls, grpc::StatusCode::UNKNOWN);
  std::vector<std::thread> callers = StartCalls(server.address(), request, codes);
  // One running and at least two waiting: more work than a 50 ms drain allows.
  EXPECT_TRUE(WaitForMetrics(metrics_port, [](const std::string& page) { return Accepted(page) >= 3; }));
  server.Signal(SIGTERM);
  // The drain is 50 ms; the queue holds several seconds of work. The server must not wait for it.
  EXPECT_EQ(server.WaitForExit(seconds(120)), 0) << server.Log();
  for (std::thread& t : callers) t.join();
  const auto unfinished = std::count_if(codes.begin(), codes.end(), [](grpc::StatusCode c) {
    return c == grpc::StatusCode::CANCELLED || c == grpc::StatusCode::UNAVAILABLE;
  });
  EXPECT_GT(unfinished, 0) << "every call finished inside a 50 ms drain";
  for (grpc::StatusCode c : codes) {
    EXPECT_TRUE(c == grpc::StatusCode::OK || c == grpc::StatusCode::CANCELLED || c == grpc::StatusCode::UNAVAILABLE)
        << rpc::GrpcCodeName(c);
  }
}

TEST(FaultsE2e, TenMillisecondDeadlineIsDeadlineExceededAndTheServerDropsTheWork) {
  const int metrics_port = FreePort();
  ServerProcess server(kServerBinary, kDefaultModel, WithMetrics({"--workers", "1"}, metrics_port));
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = SphereCloud(2000);  // small enough to arrive in 10 ms, slow to describe
  request.set_kind(v1::DESCRIPTOR_KIND_GSH);
  auto stub = MakeStub(server.address());
  const std::string abandoned = R"(gsh_abandoned_total{reason="deadline"})";
  // A call whose deadline passes before the server even reads it is dropped by gRPC, not by us:
  // retry until one reaches the service (the first does on any but a very loaded machine).
  bool seen = false;
  for (int attempt = 0; attempt < 10 && !seen; ++attempt) {
    auto result = client::ComputeDescriptor(*stub, request, 0.010);
    ASSERT_FALSE(result) << "a GSH descriptor in under 10 ms";
    EXPECT_EQ(result.error().error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << client::FormatError(result.error());
    seen = WaitForMetrics(
        metrics_port, [&](const std::string& page) { return test::MetricValue(page, abandoned) >= 1.0; }, seconds(30));
  }
  EXPECT_TRUE(seen) << "gsh_abandoned_total{reason=\"deadline\"} never rose";
  // The worker is free again: nothing left running, and a call with time to spare succeeds.
  EXPECT_TRUE(WaitForMetrics(metrics_port, [](const std::string& page) { return Accepted(page) == 0; }));
  auto ok = client::ComputeDescriptor(*stub, request, 300.0);
  EXPECT_TRUE(ok) << client::FormatError(ok.error());
  EXPECT_EQ(server.Terminate(), 0);
}

struct BadBundle {
  std::string name;
  std::string bytes;            // written as the bundle file (ignored when `path` is set)
  std::string path;             // a path to pass instead of a written file
  std::string message_has;
};

TEST(FaultsE2e, ABadBundleStopsTheServerAtStartWithExitTwoAndAClearMessage) {
  const std::string good = ReadFile(kDefaultModel);
  ASSERT_GT(good.size(), 1000u);
  std::string corrupted = good;
  corrupted[good.size() / 2] = static_cast<char>(corrupted[good.size() / 2] ^ 0x5a);
  std::string wrong_version = good;
  wrong_version[8] = 99;  // the little-endian format version follows the 8-byte magic
  TempDir dir;
  const std::vector<BadBundle> bundles = {
      {"truncated", good.substr(0, good.size() / 2), "", "truncated"},
      {"header only", good.substr(0, 10), "", "truncated"},
      {"corrupted", corrupted, "", "checksum"},
      {"wrong version", wrong_version, "", "format version 99"},
      {"empty", "", "", "truncated"},
      {"not a bundle", "solid cube\nendsolid\n", "", "not a gsh model bundle"},
      {"missing", "", (dir / "nowhere.gshm").string(), "nowhere.gshm"},
      {"a directory", "", dir.path().string(), dir.path().string()},
  };
  for (const BadBundle& b : bundles) {
    std::string path = b.path;
    if (path.empty()) {
      path = (dir / "bundle.gshm").string();
      std::ofstream(path, std::ios::binary) << b.bytes;
    }
    const ProcessResult run = RunProcess({kServerBinary, "--model", path, "--address",
                                          "127.0.0.1:" + std::to_string(FreePort()), "--metrics-address", ""});
    EXPECT_EQ(run.exit_code, 2) << b.name << ":\n" << run.err;
    EXPECT_NE(run.err.find(b.message_has), std::string::npos) << b.name << ": '" << b.message_has << "' not in:\n"
                                                              << run.err;
  }
}

TEST(FaultsE2e, ReplacingTheBundleFileWhileServingChangesNothingUntilRestart) {
  TempDir dir;
  const fs::path model = dir / "model.gshm";
  fs::copy_file(kDefaultModel, model);
  ServerProcess server(kServerBinary, model.string(), {"--workers", "1"});
  auto stub = MakeStub(server.address());
  v1::ClassifyCloudRequest request;
  *request.mutable_cloud() = SphereCloud(1500);
  auto before = client::ClassifyCloud(*stub, request, 300.0);
  ASSERT_TRUE(before) << client::FormatError(before.error());

  // Overwritten in place with garbage, then replaced by a rename (how deployments swap files).
  std::ofstream(model, std::ios::binary | std::ios::trunc) << "garbage";
  const fs::path other = dir / "other.gshm";
  std::ofstream(other, std::ios::binary) << std::string(4096, 'x');
  fs::rename(other, model);

  auto after = client::ClassifyCloud(*stub, request, 300.0);
  ASSERT_TRUE(after) << client::FormatError(after.error());
  EXPECT_EQ(after->response.model_id(), before->response.model_id());
  ASSERT_EQ(after->response.labels_size(), before->response.labels_size());
  for (int i = 0; i < after->response.labels_size(); ++i) {
    EXPECT_EQ(after->response.labels(i).label(), before->response.labels(i).label());
    EXPECT_FLOAT_EQ(after->response.labels(i).score(), before->response.labels(i).score());
  }
  EXPECT_EQ(server.Terminate(), 0);
  // A restart reads the file again, and refuses the garbage.
  const ProcessResult restart = RunProcess({kServerBinary, "--model", model.string(), "--address",
                                            "127.0.0.1:" + std::to_string(FreePort()), "--metrics-address", ""});
  EXPECT_EQ(restart.exit_code, 2) << restart.err;
}

// The server opens exactly one file, the bundle named on its command line. A request cannot
// name another: no request message has a string or bytes field but the echoed client tag.
TEST(FaultsE2e, NoRequestFieldCanNameAFile) {
  const google::protobuf::ServiceDescriptor* service =
      google::protobuf::DescriptorPool::generated_pool()->FindServiceByName("gsh.v1.Classifier");
  ASSERT_NE(service, nullptr);
  std::set<std::string> text_fields;
  std::set<const google::protobuf::Descriptor*> seen;
  std::vector<const google::protobuf::Descriptor*> pending;
  for (int m = 0; m < service->method_count(); ++m) pending.push_back(service->method(m)->input_type());
  while (!pending.empty()) {
    const google::protobuf::Descriptor* message = pending.back();
    pending.pop_back();
    if (!seen.insert(message).second) continue;
    for (int f = 0; f < message->field_count(); ++f) {
      const google::protobuf::FieldDescriptor* field = message->field(f);
      if (field->type() == google::protobuf::FieldDescriptor::TYPE_MESSAGE) pending.push_back(field->message_type());
      if (field->type() == google::protobuf::FieldDescriptor::TYPE_STRING ||
          field->type() == google::protobuf::FieldDescriptor::TYPE_BYTES) {
        text_fields.insert(field->full_name());
      }
    }
  }
  EXPECT_EQ(text_fields, (std::set<std::string>{"gsh.v1.ClassifyCloudRequest.client_tag"}));
}

}  // namespace
}  // namespace gsh::e2e
