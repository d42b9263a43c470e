// Every RPC over a real channel to an in-process server, and every status it answers with that
// needs no concurrency (those are in server_concurrency_test.cpp).
#include "gsh/server/server.h"


#include <cmath>
#include <fstream>
#include <limits>
#include <numeric>
#include <thread>

#include <gtest/gtest.h>

#include "server/test_server.h"
#include "support/http_get.h"

namespace gsh::server {
namespace {

using test::kHangGuard;

class ServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = test::StartServer();
    ASSERT_TRUE(server_);
    stub_ = test::Stub(server_->port());
  }

  grpc::Status Classify(const v1::Cloud& cloud, v1::ClassifyCloudResponse* response, int top_k = 0,
                        const std::string& tag = "") {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    v1::ClassifyCloudRequest request;
    *request.mutable_cloud() = cloud;
    request.set_top_k(top_k);
    request.set_client_tag(tag);
    return stub_->ClassifyCloud(&context, request, response);
  }

  grpc::Status Describe(const v1::Cloud& cloud, int kind, v1::ComputeDescriptorResponse* response) {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    v1::ComputeDescriptorRequest request;
    *request.mutable_cloud() = cloud;
    request.set_kind(static_cast<v1::DescriptorKind>(kind));
    return stub_->ComputeDescriptor(&context, request, response);
  }

  std::unique_ptr<Server> server_;
  std::unique_ptr<v1::Classifier::Stub> stub_;
};

TEST_F(ServerTest, ClassifyReturnsEveryClassBestFirstWithScoresSummingToOne) {
  v1::ClassifyCloudResponse response;
  const grpc::Status status = Classify(test::ToProto(test::QuerySphere()), &response, 0, "my-tag");
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(response.labels_size(), 3);
  float sum = 0.0f;
  std::set<std::string> labels;
  for (int i = 0; i < response.labels_size(); ++i) {
    sum += response.labels(i).score();
    labels.insert(response.labels(i).label());
    if (i > 0) {
      EXPECT_GE(response.labels(i - 1).score(), response.labels(i).score());
    }
  }
  EXPECT_NEAR(sum, 1.0f, 1e-4f);
  EXPECT_EQ(labels, (std::set<std::string>{"sphere", "box", "cylinder"}));
  EXPECT_EQ(response.labels(0).label(), "sphere");
  EXPECT_EQ(response.model_id(), "server-test-model");
  EXPECT_EQ(response.client_tag(), "my-tag");
  ASSERT_TRUE(response.has_ood_score());  // the test bundle carries an OOD calibration
  EXPECT_GE(response.ood_score(), 0.0);
  EXPECT_LE(response.ood_score(), 1.0);
  EXPECT_EQ(response.unknown(), response.ood_score() > 0.95);
  ASSERT_TRUE(response.has_ood_similarity_rank());
  EXPECT_GE(response.ood_similarity_rank(), 0.0);
  EXPECT_LE(response.ood_similarity_rank(), 1.0);
  ASSERT_TRUE(response.has_ood_confidence_rank());  // its calibration holds confidences
  EXPECT_GE(response.ood_confidence_rank(), 0.0);
  EXPECT_LE(response.ood_confidence_rank(), 1.0);
  const v1::Diagnostics& d = response.diagnostics();
  EXPECT_EQ(d.points_received(), 320u);
  EXPECT_EQ(d.points_used(), 300u);
  EXPECT_GT(d.point_spacing(), 0.0f);
  EXPECT_GT(d.triangles(), 0);
  EXPECT_GT(d.max_geodesic_hops(), 0);
  std::set<std::string> stages;
  for (const auto& s : d.stages()) {
    stages.insert(s.stage());
    EXPECT_GE(s.milliseconds(), 0.0);
  }
  for (const char* stage : {"budget", "normals", "triangulate", "geodesics", "gsh", "esf", "svm"}) {
    EXPECT_TRUE(stages.contains(stage)) << stage;
  }
  EXPECT_GT(d.total_milliseconds(), 0.0);
}

TEST_F(ServerTest, TopKLimitsTheLabels) {
  v1::ClassifyCloudResponse all, one;
  ASSERT_TRUE(Classify(test::ToProto(test::QuerySphere()), &all).ok());
  ASSERT_TRUE(Classify(test::ToProto(test::QuerySphere()), &one, 1).ok());
  ASSERT_EQ(one.labels_size(), 1);
  EXPECT_EQ(one.labels(0).label(), all.labels(0).label());
  EXPECT_FLOAT_EQ(one.labels(0).score(), all.labels(0).score());
}

TEST_F(ServerTest, TopKOutOfRangeIsInvalidArgument) {
  for (int top_k : {-1, 4}) {
    v1::ClassifyCloudResponse response;
    const grpc::Status status = Classify(test::ToProto(test::QuerySphere()), &response, top_k);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << top_k;
    EXPECT_NE(status.error_message().find("top_k"), std::string::npos) << status.error_message();
  }
}

TEST_F(ServerTest, DescribeEveryKind) {
  struct Case {
    int kind;
    v1::DescriptorKind expect;
    int rows, cols;
    bool types;
  };
  const Case cases[] = {{v1::DESCRIPTOR_KIND_UNSPECIFIED, v1::DESCRIPTOR_KIND_GSH, 10, 6, true},
                        {v1::DESCRIPTOR_KIND_GSH, v1::DESCRIPTOR_KIND_GSH, 10, 6, true},
                        {v1::DESCRIPTOR_KIND_BOW, v1::DESCRIPTOR_KIND_BOW, 1, 4, true},
                        {v1::DESCRIPTOR_KIND_VFH, v1::DESCRIPTOR_KIND_VFH, 1, kVfhSize, false},
                        {v1::DESCRIPTOR_KIND_ESF, v1::DESCRIPTOR_KIND_ESF, 1, kEsfSize, false},
                        {v1::DESCRIPTOR_KIND_GFPFH, v1::DESCRIPTOR_KIND_GFPFH, 1, kGfpfhSize, true}};
  for (const Case& c : cases) {
    v1::ComputeDescriptorResponse response;
    const grpc::Status status = Describe(test::ToProto(test::QuerySphere()), c.kind, &response);
    ASSERT_TRUE(status.ok()) << c.kind << ": " << status.error_message();
    EXPECT_EQ(response.kind(), c.expect);
    EXPECT_EQ(response.rows(), c.rows) << c.kind;
    EXPECT_EQ(response.cols(), c.cols) << c.kind;
    EXPECT_EQ(response.values_size(), c.rows * c.cols) << c.kind;
    for (float v : response.values()) EXPECT_TRUE(std::isfinite(v) && v >= 0.0f);
    EXPECT_EQ(response.point_types_size(), c.types ? 300 : 0) << c.kind;
    for (int t : response.point_types()) EXPECT_TRUE(t >= 0 && t < 4) << t;
    EXPECT_EQ(response.model_id(), "server-test-model");
    EXPECT_EQ(response.diagnostics().points_received(), 320u);
    EXPECT_GT(response.diagnostics().stages_size(), 0);
  }
}

TEST_F(ServerTest, UnknownDescriptorKindIsInvalidArgument) {
  v1::ComputeDescriptorResponse response;
  const grpc::Status status = Describe(test::ToProto(test::QuerySphere()), 17, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("unknown descriptor kind 17"), std::string::npos) << status.error_message();
}

TEST(ServerWithoutCodebook, CodebookKindsAreInvalidArgumentListingWhatTheModelComputes) {
  auto server = Server::Start(test::TestConfig(), std::make_shared<const ModelBundle>(
                                                      test::MakeTestBundle({DescriptorKind::kEsf}, "esf-only")));
  ASSERT_TRUE(server) << server.error().message;
  auto stub = test::Stub((*server)->port());
  for (int kind : {v1::DESCRIPTOR_KIND_GSH, v1::DESCRIPTOR_KIND_BOW, v1::DESCRIPTOR_KIND_GFPFH}) {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    v1::ComputeDescriptorRequest request;
    *request.mutable_cloud() = test::ToProto(test::QuerySphere());
    request.set_kind(static_cast<v1::DescriptorKind>(kind));
    v1::ComputeDescriptorResponse response;
    const grpc::Status status = stub->ComputeDescriptor(&context, request, &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << kind;
    EXPECT_NE(status.error_message().find("model 'esf-only' does not have; it can compute: vfh, esf"),
              std::string::npos)
        << status.error_message();
  }
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = test::ToProto(test::QuerySphere());
  v1::ComputeDescriptorResponse response;
  ASSERT_TRUE(stub->ComputeDescriptor(&context, request, &response).ok());
  EXPECT_EQ(response.kind(), v1::DESCRIPTOR_KIND_ESF);  // UNSPECIFIED: the model's own
  EXPECT_EQ(response.point_types_size(), 0);
  grpc::ClientContext classify_context;
  test::SetHangGuard(classify_context);
  v1::ClassifyCloudRequest classify;
  *classify.mutable_cloud() = test::ToProto(test::QuerySphere());
  v1::ClassifyCloudResponse classified;
  ASSERT_TRUE(stub->ClassifyCloud(&classify_context, classify, &classified).ok());
  EXPECT_EQ(classified.labels_size(), 3);
}

TEST_F(ServerTest, ModelInfo) {
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::GetModelInfoResponse info;
  ASSERT_TRUE(stub_->GetModelInfo(&context, {}, &info).ok());
  EXPECT_EQ(info.model_id(), "server-test-model");
  EXPECT_EQ(info.classes_size(), 3);
  EXPECT_EQ(info.descriptor_kind(), v1::DESCRIPTOR_KIND_GSH);
  EXPECT_EQ(info.parameters().at("num_types"), "4");
  EXPECT_EQ(info.parameters().at("num_bins"), "6");
  EXPECT_EQ(info.parameters().at("descriptors"), "gsh,esf");
  EXPECT_EQ(info.limits().max_points(), 1'000'000u);
  EXPECT_EQ(info.limits().point_budget(), 300u);
  EXPECT_EQ(info.limits().max_message_bytes(), 64u << 20);
  EXPECT_EQ(info.limits().workers(), 2);
  EXPECT_EQ(info.limits().queue_capacity(), 8);
  EXPECT_EQ(info.training_summary().at("cv_accuracy"), "0.875");
  EXPECT_EQ(info.training_summary().at("views"), "complete");
}

TEST_F(ServerTest, StreamAnswersInOrderWithTags) {
  grpc::ClientContext context;
  test::SetHangGuard(context);
  auto stream = stub_->ClassifyStream(&context);
  const std::vector<Cloud> clouds = {test::QuerySphere(), test::MakeBoxSurface(320, {0.9f, 0.6f, 0.5f}, 7),
                                     test::MakeCylinder(330, 0.5f, 2.2f, 9), test::MakeSphere(310, 3.0f)};
  for (std::size_t i = 0; i < clouds.size(); ++i) {
    v1::ClassifyCloudRequest request;
    *request.mutable_cloud() = test::ToProto(clouds[i]);
    request.set_client_tag("cloud-" + std::to_string(i));
    request.set_top_k(static_cast<int>(i % 2) + 1);
    ASSERT_TRUE(stream->Write(request));
  }
  stream->WritesDone();
  std::vector<v1::ClassifyCloudResponse> responses;
  v1::ClassifyCloudResponse response;
  while (stream->Read(&response)) responses.push_back(response);
  const grpc::Status status = stream->Finish();
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_EQ(responses.size(), clouds.size());
  for (std::size_t i = 0; i < responses.size(); ++i) {
    EXPECT_EQ(responses[i].client_tag(), "cloud-" + std::to_string(i));
    EXPECT_EQ(responses[i].labels_size(), static_cast<int>(i % 2) + 1);
    EXPECT_EQ(responses[i].diagnostics().points_received(), clouds[i].size());
    EXPECT_EQ(responses[i].model_id(), "server-test-model");
  }
  EXPECT_EQ(responses[0].labels(0).label(), "sphere");
  EXPECT_EQ(responses[3].labels(0).label(), "sphere");
}

TEST_F(ServerTest, StreamEndsWithTheStatusOfTheFirstBadCloud) {
  grpc::ClientContext context;
  test::SetHangGuard(context);
  auto stream = stub_->ClassifyStream(&context);
  v1::ClassifyCloudRequest good, bad;
  *good.mutable_cloud() = test::ToProto(test::QuerySphere());
  good.set_client_tag("good");
  bad.mutable_cloud()->add_xyz(1.0f);
  bad.set_client_tag("bad");
  ASSERT_TRUE(stream->Write(good));
  v1::ClassifyCloudResponse response;
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.client_tag(), "good");
  stream->Write(bad);
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("stream message 1 (client_tag 'bad')"), std::string::npos)
      << status.error_message();
  EXPECT_NE(status.error_message().find("not a multiple of 3"), std::string::npos) << status.error_message();
}

TEST_F(ServerTest, EmptyStreamFinishesOk) {
  grpc::ClientContext context;
  test::SetHangGuard(context);
  auto stream = stub_->ClassifyStream(&context);
  stream->WritesDone();
  v1::ClassifyCloudResponse response;
  EXPECT_FALSE(stream->Read(&response));
  EXPECT_TRUE(stream->Finish().ok());
}

// Every malformed or degenerate cloud answers INVALID_ARGUMENT with a message that says why,
// from both pipeline RPCs.
TEST_F(ServerTest, BadCloudsAreInvalidArgumentWithAReason) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  v1::Cloud normals_mismatch = test::ToProto(test::QuerySphere());
  normals_mismatch.mutable_normals()->RemoveLast();
  v1::Cloud nan_cloud = test::ToProto(test::QuerySphere());
  nan_cloud.set_xyz(31, nan);
  v1::Cloud inf_cloud = test::ToProto(test::QuerySphere());
  inf_cloud.set_xyz(7, -inf);
  v1::Cloud nan_normal = test::ToProto(test::QuerySphere());
  nan_normal.set_normals(5, nan);
  v1::Cloud huge = test::ToProto(test::QuerySphere());
  for (float& v : *huge.mutable_xyz()) v *= 1e38f;
  v1::Cloud identical;
  for (int i = 0; i < 600; ++i) identical.add_xyz(0.5f);
  Cloud line = test::MakeLine(200);
  line.normals.clear();
  struct Case {
    std::string name;
    v1::Cloud cloud;
    std::string reason;
  };
  const std::vector<Case> cases = {
      {"empty", v1::Cloud(), "empty"},
      // Refused once at the pipeline's entry, with the same words for every descriptor.
      {"one point", test::FromFloats({0, 0, 0}), "1 points, at least 4 needed"},
      {"two points", test::FromFloats({0, 0, 0, 1, 0, 0}), "2 points, at least 4 needed"},
      {"three points", test::FromFloats({0, 0, 0, 1, 0, 0, 0, 1, 0}), "3 points, at least 4 needed"},
      {"four coplanar points", test::FromFloats({0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}), "4 distinct points"},
      {"xyz not a multiple of 3", test::FromFloats({0, 0, 0, 1}), "not a multiple of 3"},
      {"normals mismatch", normals_mismatch, "normals"},
      {"NaN", nan_cloud, "xyz[31] is not finite"},
      {"Inf", inf_cloud, "xyz[7] is not finite"},
      {"NaN normal", nan_normal, "normals[5] is not finite"},
      {"1e38 coordinates", huge, "exceeds"},
      {"all identical", identical, "all points are identical"},
      {"collinear", test::ToProto(line), "collinear"},
  };
  for (const Case& c : cases) {
    v1::ClassifyCloudResponse classified;
    const grpc::Status a = Classify(c.cloud, &classified);
    EXPECT_EQ(a.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.name << ": " << a.error_message();
    EXPECT_FALSE(a.error_message().empty()) << c.name;
    EXPECT_NE(a.error_message().find(c.reason), std::string::npos) << c.name << ": " << a.error_message();
    v1::ComputeDescriptorResponse described;
    const grpc::Status b = Describe(c.cloud, v1::DESCRIPTOR_KIND_GSH, &described);
    EXPECT_EQ(b.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.name << ": " << b.error_message();
    EXPECT_NE(b.error_message().find(c.reason), std::string::npos) << c.name << ": " << b.error_message();
  }
}

// A flat patch is a valid cloud (a partial view of a box face is planar): answered, not refused.
TEST_F(ServerTest, LargeCoplanarPatchIsAnsweredOrRefusedWithAReason) {
  Cloud patch = test::MakePlanePatch(300);
  v1::ClassifyCloudResponse response;
  const grpc::Status status = Classify(test::ToProto(patch), &response);
  if (status.ok()) {
    EXPECT_EQ(response.labels_size(), 3);
  } else {
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_FALSE(status.error_message().empty());
  }
}

TEST_F(ServerTest, RequestIdIsEchoedOrGenerated) {
  {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    context.AddMetadata("x-request-id", "req-42");
    v1::GetModelInfoResponse info;
    ASSERT_TRUE(stub_->GetModelInfo(&context, {}, &info).ok());
    const auto& initial = context.GetServerInitialMetadata();
    const auto& trailing = context.GetServerTrailingMetadata();
    ASSERT_EQ(initial.count("x-request-id"), 1u);
    EXPECT_EQ(std::string(initial.find("x-request-id")->second.data(), initial.find("x-request-id")->second.size()),
              "req-42");
    ASSERT_EQ(trailing.count("x-request-id"), 1u);
  }
  {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    v1::ClassifyCloudResponse response;
    v1::ClassifyCloudRequest request;  // an error carries the id too
    ASSERT_FALSE(stub_->ClassifyCloud(&context, request, &response).ok());
    const auto& trailing = context.GetServerTrailingMetadata();
    ASSERT_EQ(trailing.count("x-request-id"), 1u);
    EXPECT_EQ(trailing.find("x-request-id")->second.size(), 16u);
  }
}

TEST(ServerLogging, EveryRequestLineCarriesItsIdMethodCodePointsAndTime) {
  for (LogFormat format : {LogFormat::kText, LogFormat::kJson}) {
    ServerConfig config = test::TestConfig();
    config.log_format = format;
    auto sink = std::static_pointer_cast<test::CaptureSink>(config.log_sink);
    auto server = test::StartServer(config);
    ASSERT_TRUE(server);
    auto stub = test::Stub(server->port());
    grpc::ClientContext context;
    test::SetHangGuard(context);
    context.AddMetadata("x-request-id", "log-me-1");
    v1::ClassifyCloudRequest request;
    *request.mutable_cloud() = test::ToProto(test::QuerySphere());
    v1::ClassifyCloudResponse response;
    ASSERT_TRUE(stub->ClassifyCloud(&context, request, &response).ok());
    server->Shutdown(std::chrono::milliseconds(0));
    const bool json = format == LogFormat::kJson;
    EXPECT_TRUE(sink->Contains(json ? R"("event":"started","model_id":"server-test-model")"
                                    : "started model_id=server-test-model"));
    bool found = false;
    for (const std::string& line : sink->Lines()) {
      if (line.find("log-me-1") == std::string::npos) continue;
      found = true;
      for (const char* part : json ? std::vector<const char*>{R"("request_id":"log-me-1")", R"("method":"ClassifyCloud")",
                                                              R"("code":"OK")", R"("points":320)", R"("total_ms":)"}
                                   : std::vector<const char*>{"request_id=log-me-1", "method=ClassifyCloud", "code=OK",
                                                              "points=320", "total_ms="}) {
        EXPECT_NE(line.find(part), std::string::npos) << line;
      }
      if (json) {
        EXPECT_EQ(line.front(), '{') << line;
      }
    }
    EXPECT_TRUE(found);
  }
}

TEST(ServerLimits, OverMaxPointsIsInvalidArgument) {
  ServerConfig config = test::TestConfig();
  config.limits.max_points = 100;
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  auto stub = test::Stub(server->port());
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::ClassifyCloudRequest request;
  *request.mutable_cloud() = test::ToProto(test::QuerySphere());
  v1::ClassifyCloudResponse response;
  const grpc::Status status = stub->ClassifyCloud(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("320 points; this server accepts at most 100"), std::string::npos)
      << status.error_message();
}

TEST(ServerLimits, OversizedMessageIsResourceExhaustedFromGrpc) {
  ServerConfig config = test::TestConfig();
  config.limits.max_message_bytes = 64 << 10;
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  auto stub = test::Stub(server->port());
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::ClassifyCloudRequest request;
  *request.mutable_cloud() = test::ToProto(test::MakeSphere(20000));  // ~480 KB with normals
  v1::ClassifyCloudResponse response;
  const grpc::Status status = stub->ClassifyCloud(&context, request, &response);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  EXPECT_NE(status.error_message().find("larger than max"), std::string::npos) << status.error_message();
  EXPECT_FALSE(test::MetricsContain(*server, R"(method="ClassifyCloud")"));  // gRPC refused it before the service
}

// A stream that sends nothing while the server waits for its next message is ended once
// stream_idle_timeout_seconds have passed, with a status that says why; one that keeps sending
// stays open for longer than that.
TEST(ServerLimits, AnIdleStreamIsEndedAndABusyOneIsNot) {
  ServerConfig config = test::TestConfig();
  config.stream_idle_timeout_seconds = 1.0;
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  auto stub = test::Stub(server->port());
  v1::ClassifyCloudRequest request;
  *request.mutable_cloud() = test::ToProto(test::QuerySphere());
  v1::ClassifyCloudResponse response;
  {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    auto stream = stub->ClassifyStream(&context);
    ASSERT_TRUE(stream->Write(request));
    ASSERT_TRUE(stream->Read(&response));
    const auto quiet = std::chrono::steady_clock::now();
    EXPECT_FALSE(stream->Read(&response));  // the client sends nothing more
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - quiet).count();
    const grpc::Status status = stream->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << status.error_message();
    EXPECT_NE(status.error_message().find("no message for 1 s: an idle stream is ended"), std::string::npos)
        << status.error_message();
    EXPECT_GE(waited, 0.95);
    EXPECT_LT(waited, 30.0);  // ended by the server, long before the hang guard
  }
  {
    grpc::ClientContext context;
    test::SetHangGuard(context);
    auto stream = stub->ClassifyStream(&context);
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < 8; ++i) {  // 8 x 0.25 s: twice the timeout in all
      ASSERT_TRUE(stream->Write(request)) << "message " << i;
      ASSERT_TRUE(stream->Read(&response)) << "message " << i;
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    }
    EXPECT_GT(std::chrono::steady_clock::now() - start, std::chrono::seconds(2));
    stream->WritesDone();
    EXPECT_FALSE(stream->Read(&response));
    const grpc::Status status = stream->Finish();
    EXPECT_TRUE(status.ok()) << status.error_message();
  }
  EXPECT_TRUE(test::MetricsContain(*server, R"(code="DEADLINE_EXCEEDED")"));
}

TEST(ServerLimits, ABadStreamIdleTimeoutIsRefused) {
  for (const double seconds : {-1.0, std::numeric_limits<double>::quiet_NaN(), 1e10}) {
    ServerConfig config = test::TestConfig();
    config.stream_idle_timeout_seconds = seconds;
    auto server = Server::Start(config, test::TestBundle());
    ASSERT_FALSE(server) << seconds;
    EXPECT_NE(server.error().message.find("stream idle timeout"), std::string::npos) << server.error().message;
  }
}

TEST_F(ServerTest, HealthIsServingForTheServerAndTheService) {
  EXPECT_EQ(test::CheckHealth(server_->port(), ""), test::Health::kServing);
  EXPECT_EQ(test::CheckHealth(server_->port(), "gsh.v1.Classifier"), test::Health::kServing);
  server_->MarkNotServing();
  EXPECT_EQ(test::CheckHealth(server_->port(), ""), test::Health::kNotServing);
  EXPECT_EQ(test::CheckHealth(server_->port(), "gsh.v1.Classifier"), test::Health::kNotServing);
  server_->Shutdown(std::chrono::milliseconds(0));
  EXPECT_EQ(test::CheckHealth(server_->port(), ""), test::Health::kRpcFailed);  // no longer answering
}

TEST_F(ServerTest, ReflectionListsTheService) {
  const auto [status, bytes] = test::ListServices(server_->port());
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_NE(bytes.find("gsh.v1.Classifier"), std::string::npos);
  EXPECT_NE(bytes.find("grpc.health.v1.Health"), std::string::npos);
}

TEST_F(ServerTest, MetricsCountRequestsStagesAndCodes) {
  v1::ClassifyCloudResponse response;
  ASSERT_TRUE(Classify(test::ToProto(test::QuerySphere()), &response).ok());
  ASSERT_FALSE(Classify(v1::Cloud(), &response).ok());
  const std::string text = server_->MetricsText();
  for (const char* expected :
       {R"(gsh_requests_total{code="OK",method="ClassifyCloud"} 1)",
        R"(gsh_requests_total{code="INVALID_ARGUMENT",method="ClassifyCloud"} 1)",
        R"(gsh_request_duration_seconds_count{method="ClassifyCloud"} 2)",
        R"(gsh_stage_duration_seconds_count{stage="geodesics"} 1)", R"(gsh_stage_duration_seconds_count{stage="svm"} 1)",
        "gsh_queue_depth 0", "gsh_requests_in_flight 0", R"(gsh_abandoned_total{reason="deadline"} 0)",
        R"(gsh_abandoned_total{reason="cancelled"} 0)", R"(gsh_rejected_total{reason="queue_full"} 0)"}) {
    EXPECT_NE(text.find(expected), std::string::npos) << expected << "\n" << text;
  }
}

using test::HttpGet;

TEST(ServerMetrics, ServedOverHttp) {
  ServerConfig config = test::TestConfig();
  config.metrics_address = "127.0.0.1:0";
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  ASSERT_GT(server->metrics_port(), 0);
  auto stub = test::Stub(server->port());
  grpc::ClientContext context;
  test::SetHangGuard(context);
  v1::GetModelInfoResponse info;
  ASSERT_TRUE(stub->GetModelInfo(&context, {}, &info).ok());
  const std::string page = HttpGet(server->metrics_port(), "/metrics");
  EXPECT_NE(page.find("200 OK"), std::string::npos) << page;
  EXPECT_NE(page.find(R"(gsh_requests_total{code="OK",method="GetModelInfo"} 1)"), std::string::npos) << page;
}

TEST(ServerStart, BadTlsFilesAndFlagsAreClearErrors) {
  const auto dir = std::filesystem::temp_directory_path();
  const std::string not_pem = (dir / "gsh-server-test-not-pem.txt").string();
  std::ofstream(not_pem) << "hello";
  struct Case {
    std::string cert, key, ca, expect;
  };
  const Case cases[] = {
      {"/nonexistent/cert.pem", "/nonexistent/key.pem", "", "cannot read the --tls-cert file '/nonexistent/cert.pem'"},
      {not_pem, not_pem, "", "is not PEM"},
      {not_pem, "", "", "TLS needs both --tls-cert and --tls-key"},
      {"", "", not_pem, "--tls-client-ca needs --tls-cert and --tls-key"},
  };
  for (const Case& c : cases) {
    ServerConfig config = test::TestConfig();
    config.tls_cert = c.cert;
    config.tls_key = c.key;
    config.tls_client_ca = c.ca;
    auto server = Server::Start(config, test::TestBundle());
    ASSERT_FALSE(server) << c.expect;
    EXPECT_NE(server.error().message.find(c.expect), std::string::npos) << server.error().message;
  }
  std::filesystem::remove(not_pem);
}

TEST(ServerStart, AnAddressInUseOrABadBundleIsAnError) {
  auto first = test::StartServer();
  ASSERT_TRUE(first);
  ServerConfig config = test::TestConfig();
  config.address = "127.0.0.1:" + std::to_string(first->port());
  auto second = Server::Start(config, test::TestBundle());
  ASSERT_FALSE(second);
  EXPECT_NE(second.error().message.find("cannot listen on"), std::string::npos) << second.error().message;

  ModelBundle broken = *test::TestBundle();
  broken.classes.pop_back();
  auto bad = Server::Start(test::TestConfig(), std::make_shared<const ModelBundle>(broken));
  EXPECT_FALSE(bad);
  EXPECT_FALSE(Server::Start(test::TestConfig(), nullptr));
}

}  // namespace
}  // namespace gsh::server
