// The service's business logic without a network: request checks, kind resolution, the stop
// check, model info, log formatting and request ids.
#include "gsh/server/handlers.h"

#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "gsh/server/logging.h"
#include "server/test_server.h"

namespace gsh::server {
namespace {

v1::ClassifyCloudRequest ClassifyRequest(int top_k) {
  v1::ClassifyCloudRequest r;
  *r.mutable_cloud() = test::ToProto(test::QuerySphere());
  r.set_top_k(top_k);
  r.set_client_tag("tag");
  return r;
}

TEST(Handlers, TopKIsCheckedBeforeTheCloud) {
  const auto bundle = test::TestBundle();
  for (int bad : {-1, 4, 1000}) {
    auto job = PrepareClassify(*bundle, ClassifyRequest(bad), 1000);
    ASSERT_FALSE(job) << bad;
    EXPECT_EQ(job.error().code, ErrorCode::kInvalidArgument);
    EXPECT_NE(job.error().message.find("top_k is " + std::to_string(bad)), std::string::npos) << job.error().message;
    EXPECT_NE(job.error().message.find("3 classes"), std::string::npos) << job.error().message;
  }
  auto all = PrepareClassify(*bundle, ClassifyRequest(0), 1000);
  ASSERT_TRUE(all) << all.error().message;
  EXPECT_EQ(all->top_k, 3);
  EXPECT_EQ(all->cloud.size(), 320u);
  EXPECT_EQ(PrepareClassify(*bundle, ClassifyRequest(2), 1000)->top_k, 2);
}

TEST(Handlers, TheUnknownThresholdIsCheckedAndCarried) {
  const auto bundle = test::TestBundle();
  for (double bad : {-0.1, 1.01, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    v1::ClassifyCloudRequest request = ClassifyRequest(0);
    request.set_unknown_threshold(bad);
    auto job = PrepareClassify(*bundle, request, 1000);
    ASSERT_FALSE(job) << bad;
    EXPECT_EQ(job.error().code, ErrorCode::kInvalidArgument);
    EXPECT_NE(job.error().message.find("unknown_threshold"), std::string::npos) << job.error().message;
  }
  v1::ClassifyCloudRequest request = ClassifyRequest(0);
  request.set_unknown_threshold(0.5);
  auto job = PrepareClassify(*bundle, request, 1000);
  ASSERT_TRUE(job) << job.error().message;
  EXPECT_EQ(job->unknown_threshold, 0.5);
}

TEST(Handlers, MaxPointsIsEnforced) {
  auto job = PrepareClassify(*test::TestBundle(), ClassifyRequest(0), 319);
  ASSERT_FALSE(job);
  EXPECT_NE(job.error().message.find("at most 319"), std::string::npos) << job.error().message;
}

TEST(Handlers, UnspecifiedKindIsTheModelsFirstDescriptor) {
  const auto bundle = test::TestBundle();
  EXPECT_EQ(*ResolveDescriptorKind(*bundle, v1::DESCRIPTOR_KIND_UNSPECIFIED), DescriptorKind::kGsh);
  EXPECT_EQ(*ResolveDescriptorKind(*bundle, v1::DESCRIPTOR_KIND_VFH), DescriptorKind::kVfh);
  auto unknown = ResolveDescriptorKind(*bundle, 42);
  ASSERT_FALSE(unknown);
  EXPECT_EQ(unknown.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(unknown.error().message.find("unknown descriptor kind 42"), std::string::npos);
}

TEST(Handlers, CodebookKindsOnAModelWithoutCodebookListWhatItCanCompute) {
  ModelBundle no_codebook = *test::TestBundle();
  no_codebook.codebook.reset();
  no_codebook.descriptors = {DescriptorKind::kEsf};
  for (int kind : {v1::DESCRIPTOR_KIND_GSH, v1::DESCRIPTOR_KIND_BOW, v1::DESCRIPTOR_KIND_GFPFH}) {
    auto r = ResolveDescriptorKind(no_codebook, kind);
    ASSERT_FALSE(r) << kind;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument);
    EXPECT_NE(r.error().message.find("needs a surface-type codebook"), std::string::npos) << r.error().message;
    EXPECT_NE(r.error().message.find("it can compute: vfh, esf"), std::string::npos) << r.error().message;
  }
  EXPECT_EQ(*ResolveDescriptorKind(no_codebook, v1::DESCRIPTOR_KIND_UNSPECIFIED), DescriptorKind::kEsf);
}

// A ComputeDescriptor request's values, through the handlers' own prepare and run steps.
Result<std::vector<float>> Describe(const ModelBundle& bundle, const v1::Cloud& cloud, v1::DescriptorKind kind) {
  v1::ComputeDescriptorRequest request;
  *request.mutable_cloud() = cloud;
  request.set_kind(kind);
  auto job = PrepareDescribe(bundle, request, 1000);
  if (!job) return std::unexpected(job.error());
  v1::ComputeDescriptorResponse response;
  if (Status s = RunDescribe(bundle, *job, {}, &response); !s) return std::unexpected(s.error());
  return std::vector<float>(response.values().begin(), response.values().end());
}

// Cloud.viewpoint: the server works in the sensor frame, so VFH of (cloud, viewpoint) is VFH of
// cloud - viewpoint (VFH's own viewpoint is the origin).
TEST(Handlers, ViewpointPutsTheCloudInTheSensorFrame) {
  const auto bundle = test::TestBundle();
  const Cloud sphere = test::QuerySphere();
  const auto describe = [&](const v1::Cloud& cloud) { return Describe(*bundle, cloud, v1::DESCRIPTOR_KIND_VFH); };
  const Eigen::Vector3f sensor(0.5f, -2.0f, 9.0f);
  v1::Cloud with_viewpoint = test::ToProto(sphere);
  with_viewpoint.mutable_viewpoint()->Add(sensor.data(), sensor.data() + 3);
  Cloud shifted = sphere;
  for (Eigen::Vector3f& p : shifted.points) p -= sensor;
  auto given = describe(with_viewpoint);
  auto reference = describe(test::ToProto(shifted));
  ASSERT_TRUE(given) << given.error().message;
  ASSERT_TRUE(reference) << reference.error().message;
  EXPECT_EQ(*given, *reference);
  // Another sensor position sees the same sphere from elsewhere: a different VFH.
  v1::Cloud other = test::ToProto(sphere);
  for (float v : {9.0f, 0.0f, 0.0f}) other.add_viewpoint(v);
  auto elsewhere = describe(other);
  ASSERT_TRUE(elsewhere) << elsewhere.error().message;
  EXPECT_NE(*elsewhere, *given);

  const std::pair<std::vector<float>, std::string> bad[] = {
      {{1.0f, 2.0f}, "cloud.viewpoint has 2 values; it must be empty (the origin) or x y z"},
      {{1.0f, 2.0f, 3.0f, 4.0f}, "cloud.viewpoint has 4 values"},
      {{1.0f, std::numeric_limits<float>::quiet_NaN(), 3.0f}, "cloud.viewpoint[1] is not finite"},
      {{-3e38f, 0.0f, 0.0f}, "cloud.viewpoint is so far from the points that their offsets overflow"},
  };
  for (const auto& [values, message] : bad) {
    v1::Cloud cloud = test::ToProto(sphere);
    if (values[0] < -1e38f) {  // a point far out on the other side
      cloud.set_xyz(0, 3e38f);
    }
    cloud.mutable_viewpoint()->Add(values.begin(), values.end());
    auto r = describe(cloud);
    ASSERT_FALSE(r) << message;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument) << r.error().message;
    EXPECT_NE(r.error().message.find(message), std::string::npos) << r.error().message;
  }
}

// Cloud.support_plane: the server drops the table's plane (in the cloud's frame, moved with the
// viewpoint) and what lies beyond it, so a cloud with a rim of table describes as the object alone.
TEST(Handlers, SupportPlaneDropsTheTableBeforeAnything) {
  const auto bundle = test::TestBundle();
  const Cloud sphere = test::QuerySphere();
  float lowest = std::numeric_limits<float>::infinity();
  for (const Eigen::Vector3f& p : sphere.points) lowest = std::min(lowest, p.z());
  Cloud table = sphere;  // the sphere resting on z = lowest - 0.01, with a ring of table around it
  for (int i = 0; i < 400; ++i) {
    const float angle = 0.0157f * static_cast<float>(i), r = 1.2f + 0.002f * static_cast<float>(i % 100);
    table.points.emplace_back(r * std::cos(angle), r * std::sin(angle), lowest - 0.01f);
  }
  const Eigen::Vector3f sensor(0.5f, -2.0f, 9.0f);
  const auto describe = [&](const Cloud& cloud, std::vector<float> plane) {
    v1::Cloud message = test::ToProto(cloud);
    message.mutable_viewpoint()->Add(sensor.data(), sensor.data() + 3);
    message.mutable_support_plane()->Add(plane.begin(), plane.end());
    return Describe(*bundle, message, v1::DESCRIPTOR_KIND_ESF);
  };
  // -2 z + 2 (lowest - 0.01) = 0 in the cloud's frame; everything within 0.005 of it or beneath goes.
  const std::vector<float> plane = {0.0f, 0.0f, -2.0f, 2.0f * (lowest - 0.01f), 0.005f};
  auto with_table = describe(table, plane);
  auto alone = describe(sphere, {});
  auto unfiltered = describe(table, {});
  ASSERT_TRUE(with_table && alone && unfiltered) << (with_table ? "" : with_table.error().message);
  EXPECT_EQ(*with_table, *alone);
  EXPECT_NE(*unfiltered, *alone) << "the table changes the descriptor when it stays";

  const std::pair<std::vector<float>, std::string> bad[] = {
      {{0.0f, 0.0f, 1.0f, 0.0f}, "cloud.support_plane has 4 values; it must be empty or a b c d distance"},
      {{0.0f, 0.0f, 0.0f, 1.0f, 0.01f}, "cloud.support_plane: the normal (a, b, c) must be finite and non-zero"},
      {{0.0f, 0.0f, 1.0f, -9.0f, 0.01f}, "the sensor lies within the distance of the plane"},
      {{0.0f, 0.0f, 1.0f, 0.0f, std::numeric_limits<float>::infinity()}, "distance inf is not finite"},
      {{0.0f, 0.0f, 1.0f, -5.0f, 1.0f}, "none of the"},  // between the sensor and the sphere
  };
  for (const auto& [values, message] : bad) {
    auto r = describe(sphere, values);
    ASSERT_FALSE(r) << message;
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidArgument) << r.error().message;
    EXPECT_NE(r.error().message.find(message), std::string::npos) << r.error().message;
  }
}

TEST(Handlers, StopCheckReportsDeadlineFirstThenCancellation) {
  const auto past = std::chrono::system_clock::now() - std::chrono::seconds(1);
  const auto future = std::chrono::system_clock::now() + std::chrono::hours(1);
  EXPECT_EQ(MakeStopCheck([] { return true; }, past)().error().code, ErrorCode::kDeadlineExceeded);
  EXPECT_EQ(MakeStopCheck([] { return true; }, future)().error().code, ErrorCode::kCancelled);
  EXPECT_TRUE(MakeStopCheck([] { return false; }, future)());
  EXPECT_TRUE(MakeStopCheck([] { return false; }, std::chrono::system_clock::time_point::max())());
}

TEST(Handlers, AFailingStopCheckStopsThePipelineBetweenStages) {
  const auto bundle = test::TestBundle();
  auto job = PrepareClassify(*bundle, ClassifyRequest(0), 1000);
  ASSERT_TRUE(job);
  int calls = 0;
  const StopCheck stop_at_third = [&]() -> Status {
    if (++calls >= 3) return MakeError(ErrorCode::kDeadlineExceeded, "deadline");
    return {};
  };
  v1::ClassifyCloudResponse response;
  const Status s = RunClassify(*bundle, *job, stop_at_third, &response);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::kDeadlineExceeded);
  EXPECT_EQ(calls, 3);  // nothing ran after the check that failed
  EXPECT_EQ(response.labels_size(), 0);
}

TEST(Handlers, ClassifyFillsLabelsBestFirst) {
  const auto bundle = test::TestBundle();
  auto job = PrepareClassify(*bundle, ClassifyRequest(2), 1000);
  ASSERT_TRUE(job);
  v1::ClassifyCloudResponse response;
  ASSERT_TRUE(RunClassify(*bundle, *job, {}, &response));
  ASSERT_EQ(response.labels_size(), 2);
  EXPECT_GE(response.labels(0).score(), response.labels(1).score());
  EXPECT_EQ(response.model_id(), "server-test-model");
  EXPECT_EQ(response.client_tag(), "");  // echoed by the service, which has the request
  EXPECT_EQ(response.diagnostics().points_received(), 320u);
  EXPECT_EQ(response.diagnostics().points_used(), 300u);
}

TEST(Handlers, ModelInfoHasParametersLimitsAndSummary) {
  v1::GetModelInfoResponse info;
  FillModelInfo(*test::TestBundle(), ServiceLimits{5000, 1 << 20, 3, 6}, &info);
  EXPECT_EQ(info.model_id(), "server-test-model");
  ASSERT_EQ(info.classes_size(), 3);
  EXPECT_EQ(info.classes(0), "sphere");
  EXPECT_EQ(info.descriptor_kind(), v1::DESCRIPTOR_KIND_GSH);
  EXPECT_EQ(info.parameters().at("num_types"), "4");
  EXPECT_EQ(info.parameters().at("num_bins"), "6");
  EXPECT_EQ(info.parameters().at("point_budget"), "300");
  EXPECT_EQ(info.parameters().at("local_feature"), "fpfh");
  EXPECT_EQ(info.parameters().at("weighted_geodesics"), "false");
  EXPECT_EQ(info.parameters().at("gsh_distance"), "surface");
  EXPECT_EQ(info.parameters().at("outlier_distance_ratio"), "3");  // the test bundle has today's default
  EXPECT_EQ(info.parameters().at("descriptors"), "gsh,esf");
  EXPECT_EQ(info.limits().max_points(), 5000u);
  EXPECT_EQ(info.limits().point_budget(), 300u);
  EXPECT_EQ(info.limits().max_message_bytes(), 1u << 20);
  EXPECT_EQ(info.limits().workers(), 3);
  EXPECT_EQ(info.limits().queue_capacity(), 6);
  EXPECT_EQ(info.training_summary().at("cv_accuracy"), "0.875");
  EXPECT_EQ(info.training_summary().at("cv_folds"), "3");
  EXPECT_EQ(info.training_summary().at("command_line"), "test_server.h MakeTestBundle()");
  EXPECT_EQ(info.training_summary().at("samples_per_class"), "box=3,cylinder=3,sphere=3");
  EXPECT_EQ(info.training_summary().at("note.purpose"), "tests");
}

TEST(Logging, TextAndJsonLines) {
  EXPECT_EQ(FormatEvent(LogFormat::kText, "request", {{"method", "ClassifyCloud"}, {"points", 12}, {"ms", 1.5}}),
            "request method=ClassifyCloud points=12 ms=1.500");
  EXPECT_EQ(FormatEvent(LogFormat::kText, "request", {{"message", "two words"}, {"empty", ""}}),
            "request message=\"two words\" empty=\"\"");
  EXPECT_EQ(FormatEvent(LogFormat::kJson, "request", {{"message", "a \"q\"\n\x01"}, {"points", 12}}),
            R"("event":"request","message":"a \"q\"\n\u0001","points":12)");
  EXPECT_FALSE(ParseLogFormat("xml"));
  EXPECT_EQ(*ParseLogFormat("json"), LogFormat::kJson);
  EXPECT_FALSE(ParseLogLevel("loud"));
  EXPECT_EQ(*ParseLogLevel("warn"), LogLevel::kWarn);
}

TEST(Logging, RequestIdsAreKeptWhenSaneAndMadeOtherwise) {
  EXPECT_EQ(RequestIdOrNew("abc-123"), "abc-123");
  EXPECT_EQ(RequestIdOrNew("").size(), 16u);
  EXPECT_EQ(RequestIdOrNew("has space").size(), 16u);
  EXPECT_EQ(RequestIdOrNew(std::string(129, 'a')).size(), 16u);
  EXPECT_NE(NewRequestId(), NewRequestId());
}

}  // namespace
}  // namespace gsh::server
