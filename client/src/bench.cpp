#include "gsh/client/bench.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>
#include <utility>
#include <vector>

#include "gsh/client/calls.h"

namespace gsh::client {
namespace {

using Clock = std::chrono::steady_clock;

struct CallerLog {
  std::vector<double> latencies;
  std::map<grpc::StatusCode, BenchErrors> errors;
};

// Calls are handed out one at a time from a shared counter, so the total is exact however the
// callers' speeds differ; the time bound is checked before each call.
class CallBudget {
 public:
  CallBudget(std::size_t requests, double duration_seconds)
      : requests_(requests),
        timed_(duration_seconds > 0.0),
        end_(Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(duration_seconds))) {}

  bool Take() {
    if (timed_ && Clock::now() >= end_) return false;
    return requests_ == 0 || issued_.fetch_add(1, std::memory_order_relaxed) < requests_;
  }

 private:
  std::size_t requests_;
  bool timed_;
  Clock::time_point end_;
  std::atomic<std::size_t> issued_{0};
};

void RunCaller(const std::shared_ptr<grpc::Channel>& channel, const v1::ClassifyCloudRequest& request,
               double timeout_seconds, CallBudget& budget, CallerLog& log) {
  auto stub = v1::Classifier::NewStub(channel);
  while (budget.Take()) {
    auto result = ClassifyCloud(*stub, request, timeout_seconds);
    if (result) {
      log.latencies.push_back(result->milliseconds);
      continue;
    }
    BenchErrors& errors = log.errors[result.error().error_code()];
    if (errors.count++ == 0) errors.first_message = result.error().error_message();
  }
}

}  // namespace

std::size_t BenchReport::Calls() const { return ok + Failed(); }

std::size_t BenchReport::Failed() const {
  std::size_t n = 0;
  for (const auto& entry : errors) n += entry.second.count;
  return n;
}

std::size_t BenchReport::Rejected() const {
  auto it = errors.find(grpc::StatusCode::RESOURCE_EXHAUSTED);
  return it == errors.end() ? 0 : it->second.count;
}

double BenchReport::Throughput() const { return wall_seconds > 0.0 ? static_cast<double>(ok) / wall_seconds : 0.0; }

CallResult<BenchReport> RunBench(const std::shared_ptr<grpc::Channel>& channel, const v1::ClassifyCloudRequest& request,
                                 const BenchOptions& options) {
  if (options.concurrency < 1) {
    return std::unexpected(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "--concurrency must be at least 1"));
  }
  if (options.requests == 0 && !(options.duration_seconds > 0.0)) {
    return std::unexpected(
        grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "give --requests, --duration or both: the bench needs a bound"));
  }
  // Connection set-up is not the service's latency: connect before the clock starts.
  channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(5));

  CallBudget budget(options.requests, options.duration_seconds);
  std::vector<CallerLog> logs(static_cast<std::size_t>(options.concurrency));
  const auto start = Clock::now();
  {
    std::vector<std::jthread> callers;
    callers.reserve(logs.size());
    for (CallerLog& log : logs) {
      callers.emplace_back([&, log_ptr = &log] { RunCaller(channel, request, options.timeout_seconds, budget, *log_ptr); });
    }
  }
  BenchReport report;
  report.concurrency = options.concurrency;
  report.wall_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  std::vector<double> latencies;
  for (CallerLog& log : logs) {
    latencies.insert(latencies.end(), log.latencies.begin(), log.latencies.end());
    for (auto& [code, errors] : log.errors) {
      BenchErrors& total = report.errors[code];
      if (total.count == 0) total.first_message = errors.first_message;
      total.count += errors.count;
    }
  }
  report.ok = latencies.size();
  report.latency = SummariseLatencies(std::move(latencies));
  return report;
}

}  // namespace gsh::client
