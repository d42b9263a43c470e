#pragma once
// Shared by the server tests: a small model bundle trained on synthetic shapes in a second or
// two, an in-process server on a free port, a stub, raw-bytes clients for the standard health
// and reflection services (their generated C++ is not installed), a log sink, and a gate to hold
// a worker at a known point.

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/base_sink.h>

#include "gsh/bundle.h"
#include "gsh/svm_training.h"
#include "gsh/training.h"
#include "gsh/rpc.h"
#include "gsh/server/grpc_handoff.h"
#include "gsh/server/server.h"
#include "gsh/v1/gsh.grpc.pb.h"
#include "support/synthetic_codebook.h"
#include "support/synthetic_shapes.h"

namespace gsh::test {

inline constexpr auto kHangGuard = std::chrono::seconds(60);

// Three classes (sphere, box, cylinder), three instances each, on a 300-point budget; the
// descriptors given (GSH: 4 surface types, 6 bins; ESF: 2000 triples), with a codebook only
// when one of them needs it.
inline ModelBundle MakeTestBundle(std::vector<DescriptorKind> descriptors, std::string model_id) {
  SilenceLibsvmOutput();
  ModelBundle b;
  b.model_id = std::move(model_id);
  b.descriptors = std::move(descriptors);
  b.pipeline.budget.max_points = 300;
  b.pipeline.gsh.num_bins = 6;
  b.pipeline.esf.triples = 2000;
  const bool needs_codebook = std::ranges::any_of(b.descriptors, [](DescriptorKind k) {
    return k == DescriptorKind::kGsh || k == DescriptorKind::kBow || k == DescriptorKind::kGfpfh;
  });
  if (needs_codebook) {
    auto codebook = TrainSyntheticCodebook({MakeSphere(300), MakeBoxSurface(300), MakeCylinder(300)},
                                           {.num_types = 4}, b.pipeline);
    EXPECT_TRUE(codebook) << codebook.error().message;
    b.codebook = *codebook;
  }
  const std::vector<Cloud> samples = {
      MakeSphere(300),     MakeSphere(340, 2.0f),                     MakeSphere(380, 0.5f),
      MakeBoxSurface(300), MakeBoxSurface(340, {1.0f, 1.0f, 0.5f}, 2), MakeBoxSurface(380, {0.8f, 0.5f, 0.5f}, 3),
      MakeCylinder(300),   MakeCylinder(340, 0.4f, 2.5f, 2),          MakeCylinder(380, 0.6f, 1.8f, 3)};
  std::vector<std::vector<float>> features;
  std::vector<int> labels, groups;
  SvmTrainParams params;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    std::vector<float> f;
    params.kernel.block_sizes.clear();
    for (DescriptorKind kind : b.descriptors) {
      auto d = ComputeDescriptor(samples[i], kind, b.codebook ? &*b.codebook : nullptr, b.pipeline);
      EXPECT_TRUE(d) << d.error().message;
      params.kernel.block_sizes.push_back(static_cast<int>(d->values.size()));
      f.insert(f.end(), d->values.begin(), d->values.end());
    }
    features.push_back(std::move(f));
    labels.push_back(static_cast<int>(i / 3));
    groups.push_back(static_cast<int>(i));
  }
  params.folds = 3;
  params.c_grid = {1.0, 10.0};
  params.gamma_factor_grid = {1.0};
  auto svm = TrainSvmWithReport(features, labels, groups, params);
  EXPECT_TRUE(svm) << svm.error().message;
  b.svm = svm->model;
  // The trainer's OOD calibration: each sample against the other objects' support vectors, with
  // its held-out confidence.
  auto ood = CalibrateOod(b.svm, features, groups, {}, svm->held_out_decisions, 1);
  EXPECT_TRUE(ood) << ood.error().message;
  b.ood = *ood;
  b.classes = {"sphere", "box", "cylinder"};
  b.summary.command_line = "test_server.h MakeTestBundle()";
  b.summary.created_utc = "2024-01-01T00:00:00Z";
  b.summary.views = "complete";
  b.summary.samples_per_class = {{"sphere", 3}, {"box", 3}, {"cylinder", 3}};
  b.summary.objects_per_class = b.summary.samples_per_class;
  b.summary.cv_accuracy = 0.875;
  b.summary.cv_folds = 3;
  b.summary.notes = {{"purpose", "tests"}};
  const Status valid = ValidateBundle(b);
  EXPECT_TRUE(valid) << valid.error().message;
  return b;
}

// GSH + ESF with a codebook; built once per test executable.
inline std::shared_ptr<const ModelBundle> TestBundle() {
  static const auto bundle = std::make_shared<const ModelBundle>(
      MakeTestBundle({DescriptorKind::kGsh, DescriptorKind::kEsf}, "server-test-model"));
  return bundle;
}

// Collects log lines; thread-safe.
class CaptureSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  std::vector<std::string> Lines() {
    std::lock_guard lock(mutex_);
    return lines_;
  }
  bool Contains(std::string_view text) {
    for (const std::string& line : Lines()) {
      if (line.find(text) != std::string::npos) return true;
    }
    return false;
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t out;
    formatter_->format(msg, out);
    lines_.emplace_back(out.data(), out.size());
  }
  void flush_() override {}

 private:
  std::vector<std::string> lines_;
};

inline server::ServerConfig TestConfig() {
  server::ServerConfig config;
  // An IP literal, not "localhost": name resolution goes through c-ares, which leaks a few bytes
  // that LeakSanitizer reports.
  config.address = "127.0.0.1:0";
  config.limits.workers = 2;
  config.limits.queue_capacity = 8;
  config.metrics_address = "";
  config.log_level = server::LogLevel::kInfo;
  config.log_sink = std::make_shared<CaptureSink>();
  return config;
}

inline std::unique_ptr<server::Server> StartServer(server::ServerConfig config = TestConfig(),
                                                   server::TestHooks hooks = {}) {
  auto server = server::Server::Start(std::move(config), TestBundle(), std::move(hooks));
  EXPECT_TRUE(server) << server.error().message;
  return server ? std::move(*server) : nullptr;
}

inline std::shared_ptr<grpc::Channel> Channel(int port, std::size_t max_send = 256u << 20) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(static_cast<int>(max_send));
  args.SetMaxReceiveMessageSize(64 << 20);
  return grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port), grpc::InsecureChannelCredentials(), args);
}

inline std::unique_ptr<v1::Classifier::Stub> Stub(int port) { return v1::Classifier::NewStub(Channel(port)); }

inline void SetHangGuard(grpc::ClientContext& context) {
  context.set_deadline(std::chrono::system_clock::now() + kHangGuard);
}

inline v1::Cloud ToProto(const Cloud& cloud) {
  v1::Cloud out;
  rpc::CloudToProto(cloud, &out);
  return out;
}

inline v1::Cloud FromFloats(std::vector<float> xyz) {
  v1::Cloud out;
  out.mutable_xyz()->Add(xyz.begin(), xyz.end());
  return out;
}

// A test cloud the model has not seen: a sphere of another size and point count.
inline Cloud QuerySphere() { return MakeSphere(320, 1.5f); }

// ---- Raw clients for the standard services ------------------------------------------------------

inline grpc::ByteBuffer ToBuffer(const std::string& bytes) {
  grpc::Slice slice(bytes);
  return grpc::ByteBuffer(&slice, 1);
}

inline std::string FromBuffer(const grpc::ByteBuffer& buffer) {
  std::vector<grpc::Slice> slices;
  (void)buffer.Dump(&slices);
  std::string out;
  for (const grpc::Slice& s : slices) out.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return out;
}

enum class Health { kUnknown = 0, kServing = 1, kNotServing = 2, kServiceUnknown = 3, kRpcFailed = -1 };

// grpc.health.v1.Health/Check: request {1: service}, response {1: status enum}.
inline Health CheckHealth(int port, const std::string& service) {
  grpc::GenericStub stub(Channel(port));
  grpc::ClientContext context;
  SetHangGuard(context);
  std::string request;
  if (!service.empty()) request = std::string("\x0a", 1) + static_cast<char>(service.size()) + service;
  const grpc::ByteBuffer request_buffer = ToBuffer(request);
  grpc::ByteBuffer response;
  std::promise<grpc::Status> done;
  server::HandToGrpc(&done);
  stub.UnaryCall(&context, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &request_buffer, &response,
                 [&](grpc::Status s) {
                   server::BackFromGrpc(&done);
                   done.set_value(std::move(s));
                 });
  const grpc::Status status = done.get_future().get();
  if (!status.ok()) return Health::kRpcFailed;
  const std::string bytes = FromBuffer(response);
  if (bytes.size() == 2 && bytes[0] == '\x08') return static_cast<Health>(bytes[1]);
  return Health::kUnknown;  // status 0 is the default and is not on the wire
}

// grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo with one request; returns the
// raw response bytes (the service names appear in them as strings).
class ReflectionCall final : public grpc::ClientBidiReactor<grpc::ByteBuffer, grpc::ByteBuffer> {
 public:
  ReflectionCall(grpc::GenericStub& stub, std::string request) : request_(ToBuffer(request)) {
    SetHangGuard(context_);
    stub.PrepareBidiStreamingCall(&context_, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
                                  grpc::StubOptions(), this);
    StartWrite(&request_);
    StartRead(&response_);
    StartCall();
  }
  void OnWriteDone(bool /*ok*/) override { StartWritesDone(); }
  void OnReadDone(bool ok) override {
    if (!ok) return;
    received_ += FromBuffer(response_);
    StartRead(&response_);
  }
  void OnDone(const grpc::Status& status) override { done_.set_value(status); }

  std::pair<grpc::Status, std::string> Wait() {
    grpc::Status status = done_.get_future().get();
    return {status, received_};
  }

 private:
  grpc::ClientContext context_;
  grpc::ByteBuffer request_;
  grpc::ByteBuffer response_;
  std::string received_;
  std::promise<grpc::Status> done_;
};

inline std::pair<grpc::Status, std::string> ListServices(int port) {
  grpc::GenericStub stub(Channel(port));
  ReflectionCall call(stub, std::string("\x3a\x01*", 3));  // field 7 list_services = "*"
  return call.Wait();
}

// ---- Holding a worker ---------------------------------------------------------------------------

// The test hook blocks in Enter() until the test calls Release(); the test learns that a worker
// is held from WaitEntered().
class Gate {
 public:
  void Enter() {
    std::unique_lock lock(mutex_);
    ++entered_;
    changed_.notify_all();
    changed_.wait_for(lock, kHangGuard, [this] { return released_; });
  }
  bool WaitEntered(int count = 1) {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, kHangGuard, [&] { return entered_ >= count; });
  }
  void Release() {
    std::lock_guard lock(mutex_);
    released_ = true;
    changed_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable changed_;
  int entered_ = 0;
  bool released_ = false;
};

// Polls `condition` until it holds or the hang guard runs out.
template <typename Condition>
bool Eventually(Condition condition) {
  const auto until = std::chrono::steady_clock::now() + kHangGuard;
  while (std::chrono::steady_clock::now() < until) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

inline bool MetricsContain(const server::Server& server, const std::string& text) {
  return server.MetricsText().find(text) != std::string::npos;
}

}  // namespace gsh::test
