// gsh_client's pure parts, without a server: statistics, status names, file -> cloud
// preparation, output formatting and option validation.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <vector>

#include <grpcpp/create_channel.h>
#include <gtest/gtest.h>

#include "e2e/process.h"
#include "gsh/client/bench.h"
#include "gsh/client/cloud_files.h"
#include "gsh/client/connection.h"
#include "gsh/client/output.h"
#include "gsh/client/stats.h"
#include "gsh/rpc.h"

namespace gsh::client {
namespace {

TEST(Percentile, IsNearestRank) {
  const std::vector<double> v = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  EXPECT_EQ(Percentile(v, 0), 1);
  EXPECT_EQ(Percentile(v, 50), 5);
  EXPECT_EQ(Percentile(v, 90), 9);
  EXPECT_EQ(Percentile(v, 91), 10);
  EXPECT_EQ(Percentile(v, 99), 10);
  EXPECT_EQ(Percentile(v, 100), 10);
  EXPECT_EQ(Percentile(std::vector<double>{7}, 50), 7);
  EXPECT_EQ(Percentile(std::vector<double>{}, 50), 0);
}

TEST(SummariseLatencies, SortsAndSummarises) {
  const LatencySummary s = SummariseLatencies({40, 10, 30, 20});
  EXPECT_EQ(s.count, 4u);
  EXPECT_DOUBLE_EQ(s.mean, 25);
  EXPECT_EQ(s.p50, 20);
  EXPECT_EQ(s.p90, 40);
  EXPECT_EQ(s.max, 40);
  EXPECT_EQ(SummariseLatencies({}).count, 0u);
}

TEST(StatusNames, RoundTripEveryCode) {
  for (int c = 0; c <= 16; ++c) {
    const auto code = static_cast<grpc::StatusCode>(c);
    EXPECT_EQ(rpc::GrpcCodeFromName(rpc::GrpcCodeName(code)), code) << c;
  }
  EXPECT_EQ(rpc::GrpcCodeName(grpc::StatusCode::RESOURCE_EXHAUSTED), "RESOURCE_EXHAUSTED");
  EXPECT_EQ(FormatError(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "bad cloud")),
            "error: INVALID_ARGUMENT: bad cloud");
  EXPECT_EQ(ToStatus(Error{ErrorCode::kNotFound, "gone"}, "a.pcd").error_message(), "a.pcd: gone");
  EXPECT_EQ(ToStatus(Error{ErrorCode::kNotFound, "file 'a.pcd' gone"}, "a.pcd").error_message(), "file 'a.pcd' gone");
  EXPECT_EQ(ToStatus(Error{ErrorCode::kFailedPrecondition, "flat"}).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

void WriteSphere(const std::filesystem::path& path, int n, bool with_nan_line) {
  std::ofstream out(path);
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    out << r * std::cos(2.4 * i) << " " << r * std::sin(2.4 * i) << " " << z << "\n";
  }
  if (with_nan_line) out << "nan 0 0\n";
}

TEST(PrepareCloud, DropsNonFinitePointsAndReducesAboveTheLimit) {
  e2e::TempDir dir;
  WriteSphere(dir / "s.xyz", 5000, true);
  auto as_is = PrepareCloud(dir / "s.xyz", {});
  ASSERT_TRUE(as_is) << as_is.error().message;
  EXPECT_EQ(as_is->cloud.size(), 5000u);
  EXPECT_FALSE(as_is->reduced);
  EXPECT_EQ(ReductionWarning(dir / "s.xyz", *as_is, 0), "");

  PrepareOptions limited;
  limited.max_points = 1000;
  auto reduced = PrepareCloud(dir / "s.xyz", limited);
  ASSERT_TRUE(reduced) << reduced.error().message;
  EXPECT_TRUE(reduced->reduced);
  EXPECT_EQ(reduced->points_loaded, 5000u);
  EXPECT_LE(reduced->cloud.size(), 1000u);
  EXPECT_GT(reduced->cloud.size(), 500u);
  const std::string warning = ReductionWarning(dir / "s.xyz", *reduced, 1000);
  EXPECT_NE(warning.find("5000"), std::string::npos) << warning;
  EXPECT_NE(warning.find("1000"), std::string::npos) << warning;
  // Same file, same seed: the same cloud.
  EXPECT_EQ(PrepareCloud(dir / "s.xyz", limited)->cloud.points, reduced->cloud.points);
}

TEST(PrepareCloud, SamplesMeshesWithTheGivenCount) {
  e2e::TempDir dir;
  std::ofstream(dir / "t.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  PrepareOptions options;
  options.mesh_points = 300;
  auto mesh = PrepareCloud(dir / "t.obj", options);
  ASSERT_TRUE(mesh) << mesh.error().message;
  EXPECT_EQ(mesh->cloud.size(), 300u);
  EXPECT_TRUE(mesh->cloud.HasNormals());
  auto missing = PrepareCloud(dir / "none.xyz", options);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
}

// The viewpoint travels as Cloud.viewpoint with the cloud as the file has it: the server alone
// moves the cloud into the sensor frame (rpc::CloudFromProto), so the two sides cannot both do it.
TEST(PrepareCloud, ViewpointIsSentBesideTheCloudAndTheServerMovesIt) {
  e2e::TempDir dir;
  WriteSphere(dir / "s.xyz", 200, false);
  auto plain = PrepareCloud(dir / "s.xyz", {});
  ASSERT_TRUE(plain) << plain.error().message;
  PrepareOptions options;
  options.viewpoint = {1.0f, -2.0f, 0.5f};
  auto local = PrepareCloud(dir / "s.xyz", options);
  ASSERT_TRUE(local) << local.error().message;
  ASSERT_EQ(local->cloud.size(), plain->cloud.size());
  EXPECT_EQ(local->cloud.points[7], plain->cloud.points[7]);
  const v1::ClassifyCloudRequest request = MakeClassifyRequest(*local, 3);
  ASSERT_EQ(request.cloud().viewpoint_size(), 3);
  EXPECT_EQ(request.cloud().viewpoint(1), -2.0f);
  EXPECT_EQ(MakeDescriptorRequest(*local, v1::DESCRIPTOR_KIND_VFH).cloud().viewpoint_size(), 3);
  EXPECT_EQ(MakeClassifyRequest(*plain, 3).cloud().viewpoint_size(), 0);
  auto received = rpc::CloudFromProto(request.cloud(), 1000);
  ASSERT_TRUE(received) << received.error().message;
  EXPECT_EQ(received->points[7], (plain->cloud.points[7] - Eigen::Vector3f(1.0f, -2.0f, 0.5f)).eval());
  options.viewpoint = {1.0f, 2.0f};
  auto bad = PrepareCloud(dir / "s.xyz", options);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("--viewpoint takes x y z"), std::string::npos) << bad.error().message;
  options.viewpoint = {1.0f, std::numeric_limits<float>::infinity(), 0.0f};
  bad = PrepareCloud(dir / "s.xyz", options);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("not finite"), std::string::npos) << bad.error().message;
}

TEST(Kinds, ParseAndName) {
  for (const char* name : {"gsh", "bow", "vfh", "esf", "gfpfh"}) {
    auto kind = ParseKind(name);
    ASSERT_TRUE(kind) << name;
    EXPECT_EQ(KindName(*kind), name);
  }
  EXPECT_FALSE(ParseKind("GSH"));
  EXPECT_EQ(KindName(v1::DESCRIPTOR_KIND_UNSPECIFIED), "unspecified");
}

TEST(Output, DescriptorValuesAreRowsOfCols) {
  v1::ComputeDescriptorResponse d;
  d.set_rows(2);
  d.set_cols(3);
  for (float v : {0.5f, 0.25f, 0.0f, 1.0f, 2.0f, 0.125f}) d.add_values(v);
  EXPECT_EQ(DescriptorValues(d, ','), "0.5,0.25,0\n1,2,0.125\n");
  EXPECT_EQ(DescriptorValues(d, ' '), "0.5 0.25 0\n1 2 0.125\n");
}

TEST(Output, ClassifyJsonHasOneObjectPerFile) {
  std::vector<ClassifyOutcome> outcomes;
  TimedClassification ok;
  ok.milliseconds = 12.5;
  v1::LabelScore* label = ok.response.add_labels();
  label->set_label("Cup");
  label->set_score(0.75f);
  ok.response.set_model_id("m");
  outcomes.push_back({"a.pcd", 10, {"reduced"}, ok});
  outcomes.push_back({"b \"q\".pcd", 0, {}, std::unexpected(grpc::Status(grpc::StatusCode::NOT_FOUND, "gone"))});
  const std::string json = ClassifyJson(outcomes);
  EXPECT_EQ(json.front(), '[');
  EXPECT_NE(json.find(R"({"file":"a.pcd","ok":true,"points_sent":10,"warnings":["reduced"],"round_trip_ms":12.500,)"),
            std::string::npos)
      << json;
  EXPECT_NE(json.find(R"("labels":[{"label":"Cup","score":0.75}])"), std::string::npos) << json;
  EXPECT_NE(json.find(R"("model_id":"m")"), std::string::npos) << json;
  EXPECT_NE(json.find(R"({"file":"b \"q\".pcd","ok":false,"points_sent":0,"warnings":[],"error":{"code":"NOT_FOUND","message":"gone"}})"),
            std::string::npos)
      << json;
}

TEST(Output, ClassifyRowShowsTheCodeOfAFailure) {
  ClassifyOutcome failed{"x.xyz", 0, {}, std::unexpected(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "2 points"))};
  const std::string row = ClassifyRow(failed, 8);
  EXPECT_EQ(row.rfind("x.xyz     INVALID_ARGUMENT", 0), 0u) << row;
  EXPECT_NE(row.find("2 points"), std::string::npos) << row;
}

TEST(Connection, RejectsBadOptionsBeforeConnecting) {
  ConnectionOptions o;
  o.timeout_seconds = 0;
  auto channel = MakeChannel(o);
  ASSERT_FALSE(channel);
  EXPECT_EQ(channel.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  o.timeout_seconds = 1;
  o.tls_cert = "/nonexistent/cert.pem";
  channel = MakeChannel(o);
  ASSERT_FALSE(channel);
  EXPECT_EQ(channel.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  o.tls_cert.clear();
  o.tls_ca = "/nonexistent/ca.pem";
  channel = MakeChannel(o);
  ASSERT_FALSE(channel);
  EXPECT_EQ(channel.error().error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST(RunBench, NeedsABoundAndACaller) {
  auto channel = grpc::CreateChannel("127.0.0.1:1", grpc::InsecureChannelCredentials());
  BenchOptions options;
  options.requests = 0;
  options.duration_seconds = 0;
  auto report = RunBench(channel, {}, options);
  ASSERT_FALSE(report);
  EXPECT_EQ(report.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  options.requests = 1;
  options.concurrency = 0;
  report = RunBench(channel, {}, options);
  ASSERT_FALSE(report);
  EXPECT_EQ(report.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST(BenchReport, CountsRejectionsApart) {
  BenchReport r;
  r.ok = 8;
  r.wall_seconds = 2;
  r.errors[grpc::StatusCode::RESOURCE_EXHAUSTED].count = 3;
  r.errors[grpc::StatusCode::INTERNAL].count = 1;
  EXPECT_EQ(r.Calls(), 12u);
  EXPECT_EQ(r.Failed(), 4u);
  EXPECT_EQ(r.Rejected(), 3u);
  EXPECT_DOUBLE_EQ(r.Throughput(), 4.0);
}

}  // namespace
}  // namespace gsh::client
