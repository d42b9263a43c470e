// gsh_client's pure parts, without a server: statistics, status names, file -> cloud
// preparation, output formatting and option validation.

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <grpcpp/create_channel.h>
#include <gtest/gtest.h>

#include "e2e/process.h"
#include "gsh/client/bench.h"
#include "gsh/client/cloud_files.h"
#include "gsh/client/connection.h"
#include "gsh/client/fusion.h"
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

// The support plane travels as Cloud.support_plane beside the cloud, as the file has it.
TEST(PrepareCloud, SupportPlaneIsSentBesideTheCloud) {
  e2e::TempDir dir;
  WriteSphere(dir / "s.xyz", 200, false);
  PrepareOptions options;
  options.support_plane = {0.0f, 0.0f, 1.0f, 2.0f, 0.01f};
  auto prepared = PrepareCloud(dir / "s.xyz", options);
  ASSERT_TRUE(prepared) << prepared.error().message;
  const v1::ClassifyCloudRequest request = MakeClassifyRequest(*prepared, 3);
  ASSERT_EQ(request.cloud().support_plane_size(), 5);
  EXPECT_EQ(request.cloud().support_plane(3), 2.0f);
  EXPECT_EQ(MakeDescriptorRequest(*prepared, v1::DESCRIPTOR_KIND_ESF).cloud().support_plane_size(), 5);
  options.support_plane = {0.0f, 0.0f, 1.0f, 2.0f};
  auto bad = PrepareCloud(dir / "s.xyz", options);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("--support-plane takes a b c d distance"), std::string::npos)
      << bad.error().message;
  options.support_plane = {0.0f, 0.0f, 1.0f, std::numeric_limits<float>::quiet_NaN(), 0.01f};
  bad = PrepareCloud(dir / "s.xyz", options);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("--support-plane is not finite"), std::string::npos) << bad.error().message;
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

v1::ClassifyCloudResponse Answer(std::vector<std::pair<std::string, float>> scores, std::optional<double> ood = {},
                                 const std::string& model = "m1") {
  v1::ClassifyCloudResponse r;
  r.set_model_id(model);
  for (const auto& [label, score] : scores) {
    v1::LabelScore* l = r.add_labels();
    l->set_label(label);
    l->set_score(score);
  }
  if (ood) r.set_ood_score(*ood);
  return r;
}

TEST(FuseViews, MultipliesTheViewsProbabilitiesAndRenormalises) {
  const std::vector<v1::ClassifyCloudResponse> views = {Answer({{"a", 0.6f}, {"b", 0.3f}, {"c", 0.1f}}),
                                                        Answer({{"b", 0.7f}, {"a", 0.2f}, {"c", 0.1f}})};
  auto fused = FuseViews(views, 0.0, 0);
  ASSERT_TRUE(fused) << fused.error().error_message();
  ASSERT_EQ(fused->labels_size(), 3);
  // 0.6 x 0.2 = 0.12, 0.3 x 0.7 = 0.21, 0.1 x 0.1 = 0.01, over 0.34.
  EXPECT_EQ(fused->labels(0).label(), "b");
  EXPECT_NEAR(fused->labels(0).score(), 0.21 / 0.34, 1e-6);
  EXPECT_EQ(fused->labels(1).label(), "a");
  EXPECT_NEAR(fused->labels(1).score(), 0.12 / 0.34, 1e-6);
  EXPECT_NEAR(fused->labels(2).score(), 0.01 / 0.34, 1e-6);
  EXPECT_EQ(fused->model_id(), "m1");
  EXPECT_FALSE(fused->has_ood_score());  // the views had none
  EXPECT_FALSE(fused->unknown());

  auto one = FuseViews(views, 0.0, 1);  // top_k: the best, its probability over every class
  ASSERT_TRUE(one);
  ASSERT_EQ(one->labels_size(), 1);
  EXPECT_NEAR(one->labels(0).score(), 0.21 / 0.34, 1e-6);
  auto alone = FuseViews(std::span(views).first(1), 0.0, 0);  // one view: its own answer
  ASSERT_TRUE(alone);
  EXPECT_EQ(alone->labels(0).label(), "a");
  EXPECT_NEAR(alone->labels(0).score(), 0.6, 1e-6);
}

TEST(FuseViews, AZeroDoesNotVetoAndManyViewsDoNotUnderflow) {
  const std::vector<v1::ClassifyCloudResponse> opposed = {Answer({{"b", 1.0f}, {"a", 0.0f}, {"c", 0.0f}}),
                                                          Answer({{"a", 1.0f}, {"b", 0.0f}, {"c", 0.0f}})};
  auto fused = FuseViews(opposed, 0.0, 0);
  ASSERT_TRUE(fused);
  EXPECT_EQ(fused->labels(0).label(), "a");  // a tie, by name
  EXPECT_NEAR(fused->labels(0).score(), 0.5, 1e-6);
  EXPECT_NEAR(fused->labels(1).score(), 0.5, 1e-6);
  EXPECT_LT(fused->labels(2).score(), 1e-6);

  const std::vector<v1::ClassifyCloudResponse> many(300, Answer({{"a", 0.01f}, {"b", 0.02f}}));
  auto sure = FuseViews(many, 0.0, 0);  // 0.01^300 underflows a double; the log-sums do not
  ASSERT_TRUE(sure);
  EXPECT_EQ(sure->labels(0).label(), "b");
  EXPECT_NEAR(sure->labels(0).score(), 1.0, 1e-9);
}

TEST(FuseViews, OodIsTheMeanScoreAgainstTheThreshold) {
  const std::vector<v1::ClassifyCloudResponse> views = {Answer({{"a", 0.5f}, {"b", 0.5f}}, 0.90),
                                                        Answer({{"a", 0.5f}, {"b", 0.5f}}, 0.99)};
  auto at_095 = FuseViews(views, 0.95, 0);
  ASSERT_TRUE(at_095);
  ASSERT_TRUE(at_095->has_ood_score());
  EXPECT_NEAR(at_095->ood_score(), 0.945, 1e-12);
  EXPECT_FALSE(at_095->unknown());
  auto at_094 = FuseViews(views, 0.94, 0);
  ASSERT_TRUE(at_094);
  EXPECT_TRUE(at_094->unknown());
  auto none = FuseViews(views, 0.0, 0);  // no threshold: the score, no decision
  ASSERT_TRUE(none);
  EXPECT_TRUE(none->has_ood_score());
  EXPECT_FALSE(none->unknown());
  const std::vector<v1::ClassifyCloudResponse> mixed = {views[0], Answer({{"a", 0.5f}, {"b", 0.5f}})};
  auto partial = FuseViews(mixed, 0.5, 0);  // one view without a score: no mean
  ASSERT_TRUE(partial);
  EXPECT_FALSE(partial->has_ood_score());
  EXPECT_FALSE(partial->unknown());
}

TEST(FuseViews, RefusesViewsThatDoNotRankTheSameClasses) {
  const auto expect_invalid = [](const std::vector<v1::ClassifyCloudResponse>& views, const std::string& part) {
    auto fused = FuseViews(views, 0.0, 0);
    ASSERT_FALSE(fused);
    EXPECT_EQ(fused.error().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(fused.error().error_message().find(part), std::string::npos) << fused.error().error_message();
  };
  expect_invalid({}, "no view");
  expect_invalid({Answer({{"a", 1.0f}})}, "every class");  // asked with top_k 1
  expect_invalid({Answer({{"a", 0.5f}, {"a", 0.5f}})}, "every class, each once");
  expect_invalid({Answer({{"a", 0.5f}, {"b", 0.5f}}), Answer({{"a", 0.4f}, {"b", 0.3f}, {"c", 0.3f}})},
                 "view 1 ranks 3 labels");
  expect_invalid({Answer({{"a", 0.5f}, {"b", 0.5f}}), Answer({{"a", 0.5f}, {"c", 0.5f}})}, "view 1 ranks label 'c', view 0 does not");
  expect_invalid({Answer({{"a", 0.5f}, {"b", 0.5f}}), Answer({{"a", 0.5f}, {"b", 0.5f}}, {}, "m2")},
                 "view 1 comes from another model");
  expect_invalid({Answer({{"a", 0.5f}, {"b", std::nanf("")}})}, "view 0 has no finite score >= 0 for 'b'");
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
