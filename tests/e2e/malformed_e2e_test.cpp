// The hostile-input table (hostile_cases.h) against the real gsh-server binary, from C++ stubs:
// each row answers its code (INVALID_ARGUMENT for a bad cloud) with a message that names the
// problem, and the server keeps serving.
// Also ClassifyStream's ordering and tag echo over a real connection.

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "e2e/e2e_env.h"
#include "e2e/hostile_cases.h"
#include "gsh/client/calls.h"

namespace gsh::e2e {
namespace {

class MalformedE2eTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    server_ = new ServerProcess(kServerBinary, kDefaultModel, HostileServerFlags());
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

class HostileInputTest : public MalformedE2eTest, public ::testing::WithParamInterface<HostileCase> {};

// Each row of the hostile-input table gets its code and a message naming the problem; cloud rows
// get the same code from ComputeDescriptor. The server is still SERVING afterwards (TearDown).
TEST_P(HostileInputTest, AnswersTheTablesCodeWithAClearMessage) {
  const HostileCase& c = GetParam();
  auto stub = MakeStub(server_->address());
  const grpc::Status status = SendHostile(*stub, c, 120.0);
  ASSERT_EQ(status.error_code(), c.code) << client::FormatError(status);
  for (const std::string& part : c.message_has) {
    EXPECT_NE(status.error_message().find(part), std::string::npos)
        << "'" << part << "' not in: " << status.error_message();
  }
  if (!c.also_describe) return;
  v1::ComputeDescriptorRequest describe;
  *describe.mutable_cloud() = c.classify.cloud();
  describe.set_kind(v1::DESCRIPTOR_KIND_ESF);
  auto descriptor = client::ComputeDescriptor(*stub, describe, 120.0);
  const grpc::Status describe_status = descriptor ? grpc::Status::OK : descriptor.error();
  EXPECT_EQ(describe_status.error_code(), c.code) << client::FormatError(describe_status);
}

INSTANTIATE_TEST_SUITE_P(Table, HostileInputTest, ::testing::ValuesIn(HostileCases()),
                         [](const auto& param_info) { return param_info.param.name; });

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
