// The service against the library: what gRPC over loopback adds to one classification, and what
// a second pipeline worker buys under concurrent load. Starts real gsh-server processes on
// models/default.gshm (free loopback ports) and classifies one 2000-point cloud: a psb-dev mesh
// sampled with a fixed seed, or a synthetic torus when the shared data is missing.
//
//   BM_InProcessClassify       gsh::ClassifyCloud(bundle, cloud), sequential; counters: ms and
//                              heap allocations per call
//   BM_LoopbackClassify        ClassifyCloud RPCs, sequential, server --workers 1;
//                              counters: in-process ms, overhead ms and ratio
//   BM_Throughput/workers:W    4 concurrent callers x 40 calls per iteration, server --workers W;
//                              counters: req/s, and for W > 1 the speed-up over --workers 1

#include <benchmark/benchmark.h>

#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <string>

#include "allocation_counter.h"
#include "e2e/process.h"
#include "gsh/bundle.h"
#include "gsh/classifier.h"
#include "gsh/classify.h"
#include "gsh/client/bench.h"
#include "gsh/client/calls.h"
#include "gsh/client/cloud_files.h"
#include "gsh/io.h"
#include "gsh/rpc.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

constexpr int kPoints = 2000;
constexpr int kCallers = 4;
constexpr std::size_t kCallsPerIteration = 40;

// The benchmark's cloud and where it came from (reported as the run's context).
const Cloud& BenchCloud() {
  static const Cloud cloud = [] {
    const std::string points = std::to_string(kPoints);
    const std::filesystem::path mesh = std::filesystem::path(GSH_SHARED_DATA_DIR) / "psb-dev/Cup/D00035.obj";
    LoadParams params;
    params.sampling.num_points = kPoints;
    if (auto loaded = LoadCloud(mesh, params)) {
      benchmark::AddCustomContext("cloud", mesh.string() + " (" + points + " surface samples)");
      return *loaded;
    }
    benchmark::AddCustomContext("cloud", "synthetic torus, " + points + " points");
    return test::MakeTorus(kPoints);
  }();
  return cloud;
}

const ModelBundle& Bundle() {
  static const ModelBundle bundle = [] {
    auto read = ReadBundle(GSH_DEFAULT_MODEL);
    if (!read) throw std::runtime_error(read.error().message);
    benchmark::AddCustomContext("model", read->model_id);
    return std::move(*read);
  }();
  return bundle;
}

// One server per worker count, started on first use and stopped (SIGTERM) after the run. The
// queue is deep enough that kCallers callers never see RESOURCE_EXHAUSTED.
std::map<int, std::unique_ptr<e2e::ServerProcess>>& Servers() {
  static std::map<int, std::unique_ptr<e2e::ServerProcess>> servers;
  return servers;
}

e2e::ServerProcess& ServerWithWorkers(int workers) {
  auto& server = Servers()[workers];
  if (!server) {
    server = std::make_unique<e2e::ServerProcess>(
        GSH_SERVER_BINARY, GSH_DEFAULT_MODEL,
        std::vector<std::string>{"--workers", std::to_string(workers), "--queue", std::to_string(2 * kCallers)});
  }
  return *server;
}

std::shared_ptr<grpc::Channel> ChannelTo(const e2e::ServerProcess& server) {
  auto channel = client::MakeChannel(e2e::ConnectionTo(server.address()));
  if (!channel) throw std::runtime_error(client::FormatError(channel.error()));
  return *channel;
}

double in_process_ms = 0.0;            // BM_InProcessClassify's mean, for the overhead ratio
std::map<int, double> throughput_rps;  // BM_Throughput's result per worker count

void BM_InProcessClassify(benchmark::State& state) {
  const Cloud& cloud = BenchCloud();
  const ModelBundle& bundle = Bundle();
  double total_ms = 0.0;
  std::uint64_t allocations = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const std::uint64_t before = bench::Allocations();
    auto result = ClassifyCloud(bundle, cloud);
    allocations += bench::Allocations() - before;
    total_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (!result) return state.SkipWithError(result.error().message.c_str());
    benchmark::DoNotOptimize(result->probabilities.data());
  }
  in_process_ms = total_ms / static_cast<double>(state.iterations());
  state.counters["ms_per_call"] = in_process_ms;
  // Heap allocations per ClassifyCloud (allocation_counter.h), the default model's whole path.
  if (bench::Counting()) {
    state.counters["allocations"] = static_cast<double>(allocations) / static_cast<double>(state.iterations());
  }
}
BENCHMARK(BM_InProcessClassify)->Unit(benchmark::kMillisecond)->MinTime(5.0)->UseRealTime();

void BM_LoopbackClassify(benchmark::State& state) {
  auto channel = ChannelTo(ServerWithWorkers(1));
  auto stub = v1::Classifier::NewStub(channel);
  const v1::ClassifyCloudRequest request = client::MakeClassifyRequest(BenchCloud(), 3);
  if (auto warm = client::ClassifyCloud(*stub, request, 120.0); !warm) {
    return state.SkipWithError(client::FormatError(warm.error()).c_str());
  }
  double total_ms = 0.0;
  for (auto _ : state) {
    auto result = client::ClassifyCloud(*stub, request, 120.0);
    if (!result) return state.SkipWithError(client::FormatError(result.error()).c_str());
    total_ms += result->milliseconds;
  }
  const double loopback_ms = total_ms / static_cast<double>(state.iterations());
  state.counters["ms_per_call"] = loopback_ms;
  if (in_process_ms > 0.0) {
    state.counters["in_process_ms"] = in_process_ms;
    state.counters["overhead_ms"] = loopback_ms - in_process_ms;
    state.counters["overhead_ratio"] = loopback_ms / in_process_ms;
  }
}
BENCHMARK(BM_LoopbackClassify)->Unit(benchmark::kMillisecond)->MinTime(5.0)->UseRealTime();

void BM_Throughput(benchmark::State& state) {
  const int workers = static_cast<int>(state.range(0));
  auto channel = ChannelTo(ServerWithWorkers(workers));
  const v1::ClassifyCloudRequest request = client::MakeClassifyRequest(BenchCloud(), 3);
  client::BenchOptions options;
  options.concurrency = kCallers;
  options.requests = kCallsPerIteration;
  options.timeout_seconds = 300.0;
  std::size_t ok = 0;
  double seconds = 0.0;
  client::LatencySummary last;
  for (auto _ : state) {
    auto report = client::RunBench(channel, request, options);
    if (!report) return state.SkipWithError(client::FormatError(report.error()).c_str());
    if (report->Failed() != 0) {
      const auto& [code, errors] = *report->errors.begin();
      const std::string message = std::string(rpc::GrpcCodeName(code)) + ": " + errors.first_message;
      return state.SkipWithError(message.c_str());
    }
    ok += report->ok;
    seconds += report->wall_seconds;
    last = report->latency;
  }
  const double rps = static_cast<double>(ok) / seconds;
  throughput_rps[workers] = rps;
  state.SetItemsProcessed(static_cast<std::int64_t>(ok));
  state.counters["req_per_s"] = rps;
  state.counters["p50_ms"] = last.p50;
  state.counters["p99_ms"] = last.p99;
  if (workers > 1 && throughput_rps.contains(1)) state.counters["speedup_vs_1_worker"] = rps / throughput_rps[1];
}
BENCHMARK(BM_Throughput)
    ->ArgName("workers")
    ->Arg(1)
    ->Arg(2)
    ->MinTime(5.0)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string one, five, fifteen;
  in >> one >> five >> fifteen;
  return one + " " + five + " " + fifteen;
}

}  // namespace
}  // namespace gsh

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("load_average_at_start", gsh::LoadAverage());
  benchmark::AddCustomContext("server", GSH_SERVER_BINARY);
  gsh::BenchCloud();  // loaded now, so that their context lines are printed with the others
  gsh::Bundle();
  benchmark::RunSpecifiedBenchmarks();
  // Graceful stop: a server that does not exit 0 on SIGTERM is worth seeing here too.
  for (auto& [workers, server] : gsh::Servers()) {
    if (const int code = server->Terminate(); code != 0) {
      std::fprintf(stderr, "gsh-server --workers %d exited with %d on SIGTERM\n", workers, code);
    }
  }
  std::fprintf(stderr, "load average at the end: %s\n", gsh::LoadAverage().c_str());
  benchmark::Shutdown();
  return 0;
}
