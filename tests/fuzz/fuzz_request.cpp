// The request path on arbitrary bytes, as a worker runs it, without the network: bytes ->
// ClassifyCloudRequest or ComputeDescriptorRequest -> the handlers' validation -> the pipeline on
// a small bundle (small_bundle.h, trained once at start-up).
//
// The first byte picks: bit 0 the request (0 classify, 1 describe); bits 1-4 a stop check that
// cancels the work at its n-th call (0 = never), so that abandoning the pipeline between any two
// stages is fuzzed too. The rest is the serialised request.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <string>

#include <pcl/console/print.h>

#include "fuzz_support.h"
#include "gsh/classifier.h"
#include "gsh/svm_training.h"
#include "gsh/server/handlers.h"
#include "small_bundle.h"

namespace {

// Requests above this many points are rejected before any work, as the server does with its
// --max-points; a few hundred keeps one input in milliseconds.
constexpr std::size_t kMaxPoints = 300;

const gsh::ModelBundle* g_bundle = nullptr;

void CheckError(const gsh::Error& error, const char* where) {
  gsh::fuzz::Report(where, false, error.message);
  if (error.message.empty()) gsh::fuzz::Fail(std::string(where) + ": an error without a message");
  // kInternal means a library handed back something it should not have: never an input's fault.
  if (error.code == gsh::ErrorCode::kInternal) gsh::fuzz::Fail(std::string(where) + ": " + error.message);
}

void CheckScores(const gsh::v1::ClassifyCloudResponse& response, const gsh::server::ClassifyJob& job) {
  const auto& classes = g_bundle->classes;
  if (response.labels_size() != std::min<int>(job.top_k, static_cast<int>(classes.size()))) {
    gsh::fuzz::Fail("RunClassify: not top_k labels");
  }
  double sum = 0.0;
  for (int i = 0; i < response.labels_size(); ++i) {
    const float score = response.labels(i).score();
    if (!std::isfinite(score) || score < 0.0f || score > 1.0f) gsh::fuzz::Fail("RunClassify: a score outside [0, 1]");
    if (i > 0 && score > response.labels(i - 1).score()) gsh::fuzz::Fail("RunClassify: labels not best first");
    sum += score;
  }
  if (sum > 1.0 + 1e-3) gsh::fuzz::Fail("RunClassify: scores sum past 1");
}

void FuzzClassify(const std::uint8_t* data, std::size_t size, const gsh::StopCheck& stop) {
  gsh::v1::ClassifyCloudRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return;
  auto job = gsh::server::PrepareClassify(*g_bundle, request, kMaxPoints);
  if (!job) {
    CheckError(job.error(), "PrepareClassify");
    if (job.error().code != gsh::ErrorCode::kInvalidArgument) gsh::fuzz::Fail("PrepareClassify: not kInvalidArgument");
    return;
  }
  gsh::fuzz::CheckCloud(job->cloud, "PrepareClassify");
  gsh::v1::ClassifyCloudResponse response;
  if (auto ok = gsh::server::RunClassify(*g_bundle, *job, stop, &response); !ok) {
    CheckError(ok.error(), "RunClassify");
    return;
  }
  gsh::fuzz::Report("RunClassify", true, response.ShortDebugString().substr(0, 200));
  CheckScores(response, *job);
}

void FuzzDescribe(const std::uint8_t* data, std::size_t size, const gsh::StopCheck& stop) {
  gsh::v1::ComputeDescriptorRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return;
  auto job = gsh::server::PrepareDescribe(*g_bundle, request, kMaxPoints);
  if (!job) {
    CheckError(job.error(), "PrepareDescribe");
    if (job.error().code != gsh::ErrorCode::kInvalidArgument) gsh::fuzz::Fail("PrepareDescribe: not kInvalidArgument");
    return;
  }
  gsh::fuzz::CheckCloud(job->cloud, "PrepareDescribe");
  gsh::v1::ComputeDescriptorResponse response;
  if (auto ok = gsh::server::RunDescribe(*g_bundle, *job, stop, &response); !ok) {
    CheckError(ok.error(), "RunDescribe");
    return;
  }
  gsh::fuzz::Report("RunDescribe", true,
                    std::to_string(response.rows()) + " x " + std::to_string(response.cols()) + " values");
  if (static_cast<std::int64_t>(response.rows()) * response.cols() != response.values_size() ||
      response.values_size() == 0) {
    gsh::fuzz::Fail("RunDescribe: rows x cols is not the number of values");
  }
  for (float v : response.values()) {
    if (!std::isfinite(v)) gsh::fuzz::Fail("RunDescribe: a non-finite descriptor value");
  }
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);  // GP3 warns per sparse point
  gsh::SilenceLibsvmOutput();
  static auto bundle = gsh::fuzz::TrainSmallBundle(gsh::fuzz::ScratchDir());
  if (!bundle) gsh::fuzz::Fail("cannot train the small bundle: " + bundle.error().message);
  g_bundle = &*bundle;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const int stop_at = (data[0] >> 1) & 0x0F;
  auto calls = std::make_shared<int>(0);
  const gsh::StopCheck stop = [stop_at, calls]() -> gsh::Status {
    if (stop_at != 0 && ++*calls >= stop_at) return gsh::MakeError(gsh::ErrorCode::kCancelled, "fuzz: stopped");
    return {};
  };
  if (data[0] & 1u) {
    FuzzDescribe(data + 1, size - 1, stop);
  } else {
    FuzzClassify(data + 1, size - 1, stop);
  }
  return 0;
}
