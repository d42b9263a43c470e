// Malformed requests against the real gsh-server binary, from C++ stubs: each answers
// INVALID_ARGUMENT with a message that names the problem, and the server keeps serving.
// Also ClassifyStream's ordering and tag echo over a real connection.

#include <cmath>
#include <functional>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "e2e/e2e_env.h"
#include "gsh/client/calls.h"

namespace gsh::e2e {
namespace {

// Points on a unit sphere (golden-angle spiral): a valid cloud to break in one way per case.
v1::Cloud SphereCloud(int points) {
  v1::Cloud cloud;
  for (int i = 0; i < points; ++i) {
    const float z = 1.0f - 2.0f * (static_cast<float>(i) + 0.5f) / static_cast<float>(points);
    const float r = std::sqrt(1.0f - z * z);
    const float phi = 2.3999632f * static_cast<float>(i);
    for (float v : {r * std::cos(phi), r * std::sin(phi), z}) cloud.add_xyz(v);
  }
  return cloud;
}

constexpr int kMaxPoints = 5000;

class MalformedE2eTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new ServerProcess(kServerBinary, kDefaultModel,
                                {"--workers", "1", "--max-points", std::to_string(kMaxPoints)});
  }
  static void TearDownTestSuite() {
    const std::string log = server_->Log();
    EXPECT_EQ(server_->Terminate(), 0) << log;
    delete server_;
    server_ = nullptr;
  }
  void TearDown() override {
    auto channel = client::MakeChannel(ConnectionTo(server_->address()));
    ASSERT_TRUE(channel);
    auto health = client::CheckHealth(*channel, "", 30.0);
    ASSERT_TRUE(health) << client::FormatError(health.error());
    EXPECT_EQ(*health, grpc::health::v1::HealthCheckResponse::SERVING);
  }

  static ServerProcess* server_;
};

ServerProcess* MalformedE2eTest::server_ = nullptr;

struct MalformedCase {
  std::string name;
  std::function<void(v1::Cloud&)> damage;
  std::vector<std::string> message_has;  // each must appear in the status message
};

// GoogleTest names the case in its output instead of dumping its bytes.
void PrintTo(const MalformedCase& c, std::ostream* out) { *out << c.name; }

std::vector<MalformedCase> Cases() {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  return {
      {"Empty", [](v1::Cloud& c) { c.clear_xyz(); }, {"empty"}},
      {"XyzNotMultipleOfThree", [](v1::Cloud& c) { c.add_xyz(1.0f); }, {"multiple of 3"}},
      {"NanCoordinate", [nan](v1::Cloud& c) { c.set_xyz(7, nan); }, {"xyz[7]", "not finite"}},
      {"InfCoordinate", [inf](v1::Cloud& c) { c.set_xyz(0, -inf); }, {"xyz[0]", "not finite"}},
      {"NormalsShorterThanXyz",
       [](v1::Cloud& c) {
         for (int i = 0; i < 30; ++i) c.add_normals(i % 3 == 2 ? 1.0f : 0.0f);
       },
       {"normals", "30"}},
      {"NanNormal",
       [nan](v1::Cloud& c) {
         for (int i = 0; i < c.xyz_size(); ++i) c.add_normals(i % 3 == 2 ? 1.0f : 0.0f);
         c.set_normals(5, nan);
       },
       {"normals[5]", "not finite"}},
      {"TooManyPoints",
       [](v1::Cloud& c) { c = SphereCloud(kMaxPoints + 1); },
       {std::to_string(kMaxPoints + 1), std::to_string(kMaxPoints)}},
      {"TwoPoints",
       [](v1::Cloud& c) {
         c.clear_xyz();
         for (float v : {0.f, 0.f, 0.f, 1.f, 1.f, 1.f}) c.add_xyz(v);
       },
       {"2"}},
  };
}

class MalformedCloudTest : public MalformedE2eTest, public ::testing::WithParamInterface<MalformedCase> {};

TEST_P(MalformedCloudTest, ClassifyCloudAndComputeDescriptorAnswerInvalidArgument) {
  const MalformedCase& c = GetParam();
  auto stub = MakeStub(server_->address());
  v1::ClassifyCloudRequest classify;
  *classify.mutable_cloud() = SphereCloud(1200);
  c.damage(*classify.mutable_cloud());
  auto result = client::ClassifyCloud(*stub, classify, 120.0);
  ASSERT_FALSE(result) << "accepted";
  EXPECT_EQ(result.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT) << client::FormatError(result.error());
  for (const std::string& part : c.message_has) {
    EXPECT_NE(result.error().error_message().find(part), std::string::npos)
        << "'" << part << "' not in: " << result.error().error_message();
  }

  v1::ComputeDescriptorRequest describe;
  *describe.mutable_cloud() = classify.cloud();
  describe.set_kind(v1::DESCRIPTOR_KIND_ESF);  // needs no codebook: every model can compute it
  auto descriptor = client::ComputeDescriptor(*stub, describe, 120.0);
  ASSERT_FALSE(descriptor) << "accepted";
  EXPECT_EQ(descriptor.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT)
      << client::FormatError(descriptor.error());
}

INSTANTIATE_TEST_SUITE_P(Cases, MalformedCloudTest, ::testing::ValuesIn(Cases()),
                         [](const auto& param_info) { return param_info.param.name; });

TEST_F(MalformedE2eTest, UnknownDescriptorKindIsInvalidArgument) {
  auto stub = MakeStub(server_->address());
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = SphereCloud(1200);
  request.set_kind(static_cast<v1::DescriptorKind>(42));
  auto result = client::ComputeDescriptor(*stub, request, 120.0);
  ASSERT_FALSE(result);
  EXPECT_EQ(result.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(result.error().error_message().find("42"), std::string::npos) << result.error().error_message();
}

TEST_F(MalformedE2eTest, NegativeTopKIsInvalidArgument) {
  auto stub = MakeStub(server_->address());
  v1::ClassifyCloudRequest request;
  *request.mutable_cloud() = SphereCloud(1200);
  request.set_top_k(-1);
  auto result = client::ClassifyCloud(*stub, request, 120.0);
  ASSERT_FALSE(result);
  EXPECT_EQ(result.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(result.error().error_message().find("top_k"), std::string::npos) << result.error().error_message();
}

TEST_F(MalformedE2eTest, StreamAnswersInOrderWithTagsEchoed) {
  auto stub = MakeStub(server_->address());
  auto context = client::MakeContext(300.0);
  auto stream = stub->ClassifyStream(context.get());
  constexpr int kRequests = 6;
  for (int i = 0; i < kRequests; ++i) {
    v1::ClassifyCloudRequest request;
    *request.mutable_cloud() = SphereCloud(400 + 100 * i);
    request.set_top_k(1);
    request.set_client_tag("tag-" + std::to_string(i));
    ASSERT_TRUE(stream->Write(request));
  }
  stream->WritesDone();
  v1::ClassifyCloudResponse response;
  int received = 0;
  while (stream->Read(&response)) {
    EXPECT_EQ(response.client_tag(), "tag-" + std::to_string(received));
    EXPECT_EQ(response.labels_size(), 1);
    EXPECT_EQ(response.diagnostics().points_received(), static_cast<std::uint64_t>(400 + 100 * received));
    ++received;
  }
  const grpc::Status status = stream->Finish();
  EXPECT_TRUE(status.ok()) << client::FormatError(status);
  EXPECT_EQ(received, kRequests);
}

}  // namespace
}  // namespace gsh::e2e
