#include "gsh/bundle.h"

#include <fstream>

#include <gtest/gtest.h>

#include "gsh/linear_svm.h"
#include "gsh/v1/bundle.pb.h"

namespace gsh {
namespace {

// 12 separable BOW + ESF feature vectors of two classes, one object each.
struct TwoClasses {
  std::vector<std::vector<float>> features;
  std::vector<int> labels, groups;
};

TwoClasses TwoClassFeatures() {
  TwoClasses d;
  for (int i = 0; i < 12; ++i) {
    std::vector<float> f(3 + kEsfSize, 0.001f);
    f[static_cast<std::size_t>(i % 2)] = 1.0f;
    f[3 + static_cast<std::size_t>((i % 2) * 100 + i)] = 1.0f;
    d.features.push_back(f);
    d.labels.push_back(i % 2);
    d.groups.push_back(i);
  }
  return d;
}

SvmTrainParams TwoClassParams() {
  SvmTrainParams params;
  params.kernel.block_sizes = {3, kEsfSize};
  params.folds = 3;
  return params;
}

// A small but complete bundle: BOW + ESF features, a 3-type codebook, a 2-class SVM trained on
// separable synthetic histograms.
ModelBundle SmallBundle() {
  SilenceLibsvmOutput();
  ModelBundle b;
  b.model_id = "test-model";
  b.descriptors = {DescriptorKind::kBow, DescriptorKind::kEsf};
  Codebook codebook;
  codebook.centres = DescriptorMatrix::Constant(3, kFpfhColumns, 1.0f);
  codebook.centres.row(1).setConstant(2.0f);
  codebook.centres.row(2).setConstant(3.0f);
  b.codebook = codebook;
  const TwoClasses data = TwoClassFeatures();
  auto svm = TrainSvm(data.features, data.labels, data.groups, TwoClassParams());
  EXPECT_TRUE(svm) << svm.error().message;
  b.svm = *svm;
  b.classes = {"Bottle", "Mug"};
  b.summary.command_line = "gsh-train --data x --out y";
  b.summary.objects_per_class = {{"Bottle", 6}, {"Mug", 6}};
  b.summary.cv_accuracy = 0.75;
  b.summary.notes = {{"k", "v"}};
  return b;
}

TEST(Bundle, RoundTripKeepsEverything) {
  const ModelBundle original = SmallBundle();
  ASSERT_TRUE(ValidateBundle(original)) << ValidateBundle(original).error().message;
  const std::string bytes = EncodeBundle(original);
  auto decoded = DecodeBundle(bytes);
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->model_id, original.model_id);
  EXPECT_EQ(decoded->descriptors, original.descriptors);
  EXPECT_EQ(decoded->classes, original.classes);
  ASSERT_TRUE(decoded->codebook);
  EXPECT_EQ(decoded->codebook->centres, original.codebook->centres);
  EXPECT_EQ(decoded->svm.support_vectors, original.svm.support_vectors);
  EXPECT_EQ(decoded->svm.coefficients, original.svm.coefficients);
  EXPECT_EQ(decoded->svm.kernel.gammas, original.svm.kernel.gammas);
  EXPECT_EQ(decoded->summary.command_line, original.summary.command_line);
  EXPECT_EQ(decoded->summary.objects_per_class, original.summary.objects_per_class);
  EXPECT_EQ(decoded->pipeline.gsh.num_bins, original.pipeline.gsh.num_bins);
  EXPECT_EQ(decoded->pipeline.fpfh.radius_factor, original.pipeline.fpfh.radius_factor);
  EXPECT_TRUE(EncodeBundle(*decoded) == bytes);  // every field survives, byte for byte
  // And the model predicts the same.
  const auto& sv = original.svm.support_vectors.front();
  EXPECT_EQ(*PredictProbabilities(decoded->svm, sv), *PredictProbabilities(original.svm, sv));
}

// A model of the linear-memory path (one-vs-rest over landmarks) keeps its kind and its answers.
TEST(Bundle, AOneVsRestModelRoundTrips) {
  ModelBundle original = SmallBundle();
  const TwoClasses data = TwoClassFeatures();
  LinearSvmParams linear;
  linear.landmarks = 8;
  auto svm = TrainLinearSvmWithReport(data.features, data.labels, data.groups, TwoClassParams(), linear);
  ASSERT_TRUE(svm) << svm.error().message;
  original.svm = svm->model;
  ASSERT_TRUE(ValidateBundle(original)) << ValidateBundle(original).error().message;
  const std::string bytes = EncodeBundle(original);
  auto decoded = DecodeBundle(bytes);
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->svm.decision, SvmDecision::kOneVsRest);
  EXPECT_EQ(decoded->svm.coefficients.size(), 2u);
  EXPECT_TRUE(EncodeBundle(*decoded) == bytes);
  for (const auto& f : data.features) {
    EXPECT_EQ(*PredictProbabilities(decoded->svm, f), *PredictProbabilities(original.svm, f));
  }
  // An unknown decision kind is refused, not read as either.
  v1::ModelBundle proto;
  ASSERT_TRUE(proto.ParseFromString(bytes.substr(8 + 4 + 4 + 8)));  // after the header (bundle.h)
  proto.mutable_svm()->set_decision(5);
  auto refused = DecodeBundle(FrameBundlePayload(proto.SerializeAsString()));
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("decision"), std::string::npos) << refused.error().message;
}

TEST(Bundle, TheViewConsistentPipelineChoicesRoundTrip) {
  ModelBundle original = SmallBundle();
  original.pipeline.spacing.scale = LocalScale::kObjectExtent;
  original.pipeline.spacing.extent_divisions = 27.0f;
  original.pipeline.spacing.resample_factor = 0.7f;
  original.pipeline.gsh.normalization = GshNormalization::kJoint;
  original.pipeline.gsh.range = GshDistanceRange::kExtent;
  original.pipeline.gsh.range_extents = 1.25f;
  auto decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  const PipelineParams& p = decoded->pipeline;
  EXPECT_EQ(p.spacing.scale, LocalScale::kObjectExtent);
  EXPECT_EQ(p.spacing.extent_divisions, 27.0f);
  EXPECT_EQ(p.spacing.resample_factor, 0.7f);
  EXPECT_EQ(p.gsh.normalization, GshNormalization::kJoint);
  EXPECT_EQ(p.gsh.range, GshDistanceRange::kExtent);
  EXPECT_EQ(p.gsh.range_extents, 1.25f);
  EXPECT_EQ(p.gsh.distance, GshDistance::kSurface);  // not set: the surface, as every bundle before
  EXPECT_EQ(PipelineFingerprint(p), PipelineFingerprint(original.pipeline));
}

TEST(Bundle, TheGshsDistanceRoundTripsAndAnUnknownOneIsRefused) {
  ModelBundle original = SmallBundle();
  original.pipeline.gsh.distance = GshDistance::kEuclidean;
  auto decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->pipeline.gsh.distance, GshDistance::kEuclidean);
  EXPECT_NE(PipelineFingerprint(decoded->pipeline), PipelineFingerprint(SmallBundle().pipeline));
  v1::ModelBundle message;
  ASSERT_TRUE(message.ParseFromString(EncodeBundle(original).substr(8 + 4 + 4 + 8)));  // after the header
  message.mutable_pipeline()->set_gsh_distance(2);
  auto refused = DecodeBundle(FrameBundlePayload(message.SerializeAsString()));
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("out of range"), std::string::npos) << refused.error().message;
}

TEST(Bundle, TheOutlierStageRoundTripsAndAnOldBundleHasNone) {
  ModelBundle original = SmallBundle();
  original.pipeline.outliers = {.distance_ratio = 2.5f, .neighbours = 12, .max_points = 5000};
  auto decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->pipeline.outliers.distance_ratio, 2.5f);
  EXPECT_EQ(decoded->pipeline.outliers.neighbours, 12);
  EXPECT_EQ(decoded->pipeline.outliers.max_points, 5000u);
  EXPECT_EQ(PipelineFingerprint(decoded->pipeline), PipelineFingerprint(original.pipeline));
  // Off writes none of the three, as every bundle made before the stage: it reads as off.
  ModelBundle off = original;
  off.pipeline.outliers.distance_ratio = 0.0f;
  auto plain = DecodeBundle(EncodeBundle(off));
  ASSERT_TRUE(plain) << plain.error().message;
  EXPECT_EQ(plain->pipeline.outliers.distance_ratio, 0.0f);
  EXPECT_NE(PipelineFingerprint(plain->pipeline), PipelineFingerprint(original.pipeline));
  v1::ModelBundle message;
  ASSERT_TRUE(message.ParseFromString(EncodeBundle(off).substr(8 + 4 + 4 + 8)));  // after the header
  EXPECT_EQ(message.pipeline().outlier_neighbours(), 0);
  EXPECT_EQ(message.pipeline().outlier_max_points(), 0u);
  message.mutable_pipeline()->set_outlier_neighbours(8);  // without its ratio: not a bundle we wrote
  auto stray = DecodeBundle(FrameBundlePayload(message.SerializeAsString()));
  ASSERT_FALSE(stray);
  EXPECT_NE(stray.error().message.find("mode the bundle does not use"), std::string::npos) << stray.error().message;
  message.mutable_pipeline()->set_outlier_distance_ratio(1.2f);
  message.mutable_pipeline()->set_outlier_max_points(5000);
  auto bad = DecodeBundle(FrameBundlePayload(message.SerializeAsString()));
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("distance_ratio"), std::string::npos) << bad.error().message;
}

TEST(Bundle, SoftAssignmentRoundTrips) {
  ModelBundle original = SmallBundle();
  original.pipeline.spacing.scale = LocalScale::kObjectExtent;
  original.pipeline.gsh.range = GshDistanceRange::kExtent;
  original.pipeline.types = {.neighbours = 3, .sharpness = 2.5f};
  auto decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->pipeline.types.neighbours, 3);
  EXPECT_EQ(decoded->pipeline.types.sharpness, 2.5f);
  EXPECT_EQ(PipelineFingerprint(decoded->pipeline), PipelineFingerprint(original.pipeline));
  // Hard assignment writes neither field, so older bundles (and their fingerprints) read as hard.
  ModelBundle hard = original;
  hard.pipeline.types.neighbours = 1;
  auto plain = DecodeBundle(EncodeBundle(hard));
  ASSERT_TRUE(plain) << plain.error().message;
  EXPECT_EQ(plain->pipeline.types.neighbours, 1);
  EXPECT_LT(EncodeBundle(hard).size(), EncodeBundle(original).size());
}

TEST(Bundle, TheFpfhNeighbourAngleRoundTrips) {
  ModelBundle original = SmallBundle();
  original.pipeline.fpfh.max_normal_angle_deg = 45.0f;
  auto decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->pipeline.fpfh.max_normal_angle_deg, 45.0f);
  ModelBundle all = original;
  all.pipeline.fpfh.max_normal_angle_deg = 0.0f;
  EXPECT_NE(PipelineFingerprint(all.pipeline), PipelineFingerprint(original.pipeline));
  EXPECT_LT(EncodeBundle(all).size(), EncodeBundle(original).size());  // off is not written
  // A bundle that asks for an angle no normal can have is refused when it loads.
  ModelBundle bad = original;
  bad.pipeline.fpfh.max_normal_angle_deg = 200.0f;
  EXPECT_FALSE(DecodeBundle(EncodeBundle(bad)).has_value());
}

TEST(Bundle, ABundleWithoutTheNewFieldsKeepsItsOldMeaning) {
  // Bundles written before the object-extent scale carry none of its fields (proto3 writes no
  // zero): they must decode to the point-spacing scale, per-row normalisation and the diameter
  // range, and their fingerprint (the feature cache's key) must not move.
  ModelBundle legacy = SmallBundle();
  legacy.pipeline.spacing.scale = LocalScale::kPointSpacing;
  legacy.pipeline.gsh.normalization = GshNormalization::kPerRow;
  legacy.pipeline.gsh.range = GshDistanceRange::kDiameter;
  legacy.pipeline.types.neighbours = 1;
  legacy.pipeline.fpfh.max_normal_angle_deg = 0.0f;
  legacy.pipeline.spacing.extent_divisions = 99.0f;  // meaningless here: not written
  const std::string bytes = EncodeBundle(legacy);
  auto decoded = DecodeBundle(bytes);
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->pipeline.spacing.scale, LocalScale::kPointSpacing);
  EXPECT_EQ(decoded->pipeline.gsh.normalization, GshNormalization::kPerRow);
  EXPECT_EQ(decoded->pipeline.gsh.range, GshDistanceRange::kDiameter);
  EXPECT_EQ(decoded->pipeline.types.neighbours, 1);
  EXPECT_EQ(decoded->pipeline.fpfh.max_normal_angle_deg, 0.0f);  // every neighbour, PCL's FPFH
  EXPECT_EQ(PipelineFingerprint(decoded->pipeline), PipelineFingerprint(legacy.pipeline));
  ModelBundle extent = legacy;
  extent.pipeline.spacing.scale = LocalScale::kObjectExtent;
  EXPECT_GT(EncodeBundle(extent).size(), bytes.size());  // the new fields are there only when used
}

TEST(Bundle, AFieldOfAModeTheBundleDoesNotUseIsRefused) {
  // A payload no encoder of ours writes (divisions set under the point-spacing scale) would not
  // re-encode to the same bytes; it is refused rather than silently dropped.
  ModelBundle b = SmallBundle();
  b.pipeline.spacing.scale = LocalScale::kPointSpacing;
  b.pipeline.gsh.range = GshDistanceRange::kDiameter;
  b.pipeline.types.neighbours = 1;
  v1::ModelBundle message;
  const std::string bytes = EncodeBundle(b);
  ASSERT_TRUE(message.ParseFromString(bytes.substr(8 + 4 + 4 + 8)));  // after the header (bundle.h)
  for (float stray : {30.0f, -0.0f}) {
    v1::ModelBundle edited = message;
    edited.mutable_pipeline()->set_spacing_extent_divisions(stray);
    auto decoded = DecodeBundle(FrameBundlePayload(edited.SerializeAsString()));
    ASSERT_FALSE(decoded) << stray;
    EXPECT_NE(decoded.error().message.find("mode"), std::string::npos) << decoded.error().message;
  }
  v1::ModelBundle edited = message;
  edited.mutable_pipeline()->set_gsh_range_extents(1.5f);
  EXPECT_FALSE(DecodeBundle(FrameBundlePayload(edited.SerializeAsString())));
  // A sharpness without soft assignment, or soft assignment spelled as 1, is not ours either.
  edited = message;
  edited.mutable_pipeline()->set_soft_sharpness(5.0f);
  EXPECT_FALSE(DecodeBundle(FrameBundlePayload(edited.SerializeAsString())));
  edited = message;
  edited.mutable_pipeline()->set_soft_neighbours(1);
  EXPECT_FALSE(DecodeBundle(FrameBundlePayload(edited.SerializeAsString())));
}

TEST(Bundle, SvmCoefficientCountsAreCheckedWithoutIntOverflow) {
  // 2^30 + 2 classes x 4 support vectors: (num_classes - 1) * l = 2^32 + 4 wraps to 4 in int, so
  // 4 coefficients looked right and the copy read a billion rows past them (a crash, not the
  // promised refusal).
  v1::ModelBundle message;
  const std::string bytes = EncodeBundle(SmallBundle());
  ASSERT_TRUE(message.ParseFromString(bytes.substr(8 + 4 + 4 + 8)));
  v1::SvmData* svm = message.mutable_svm();
  svm->set_num_classes((1 << 30) + 2);
  svm->set_dimension(1);
  svm->clear_support_vectors();
  for (int i = 0; i < 4; ++i) svm->add_support_vectors(1.0f);
  svm->clear_coefficients();
  for (int i = 0; i < 4; ++i) svm->add_coefficients(0.5f);
  auto decoded = DecodeBundle(FrameBundlePayload(message.SerializeAsString()));
  ASSERT_FALSE(decoded);
  EXPECT_EQ(decoded.error().code, ErrorCode::kDataLoss);
  EXPECT_NE(decoded.error().message.find("1073741826 classes and"), std::string::npos) << decoded.error().message;

  // As many classes as labels, and coefficients that do not match them: the count check's turn.
  svm->set_num_classes(svm->labels_size());
  svm->add_coefficients(0.5f);  // 5 for (classes - 1) x 4 support vectors
  decoded = DecodeBundle(FrameBundlePayload(message.SerializeAsString()));
  ASSERT_FALSE(decoded);
  EXPECT_EQ(decoded.error().code, ErrorCode::kDataLoss);
  EXPECT_NE(decoded.error().message.find("coefficients"), std::string::npos) << decoded.error().message;
}

TEST(Bundle, AClassCountBeyondTheLabelsIsRefusedBeforeAnyAllocation) {
  // Found by fuzzing: no support vectors, so 0 coefficients match any class count, and 2^30
  // classes made the decoder allocate 2^30 empty coefficient rows (24 GB) before any check.
  v1::ModelBundle message;
  const std::string bytes = EncodeBundle(SmallBundle());
  ASSERT_TRUE(message.ParseFromString(bytes.substr(8 + 4 + 4 + 8)));
  v1::SvmData* svm = message.mutable_svm();
  svm->set_num_classes(1 << 30);
  svm->clear_support_vectors();
  svm->clear_coefficients();
  auto decoded = DecodeBundle(FrameBundlePayload(message.SerializeAsString()));
  ASSERT_FALSE(decoded);
  EXPECT_EQ(decoded.error().code, ErrorCode::kDataLoss);
  EXPECT_NE(decoded.error().message.find("1073741824 classes and"), std::string::npos) << decoded.error().message;
}

TEST(Bundle, TheOodCalibrationRoundTripsAndAMalformedOneIsRefused) {
  ModelBundle original = SmallBundle();
  original.ood = OodCalibration{3, {0.1f, 0.5f, 0.9f}, 0.9, {}, {}};
  auto decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  ASSERT_TRUE(decoded->ood);
  EXPECT_EQ(decoded->ood->k, 3);
  EXPECT_EQ(decoded->ood->held_out, original.ood->held_out);
  EXPECT_EQ(decoded->ood->threshold, 0.9);
  EXPECT_TRUE(decoded->ood->held_out_confidence.empty());  // a similarity-only calibration stays one
  EXPECT_TRUE(decoded->ood->held_out_atypicality.empty());
  EXPECT_FALSE(DecodeBundle(EncodeBundle(SmallBundle()))->ood);  // absent stays absent
  original.ood->held_out_confidence = {0.3f, 0.6f, 0.99f};
  original.ood->held_out_atypicality = {0.0f, 0.5f, 1.5f};
  decoded = DecodeBundle(EncodeBundle(original));
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->ood->held_out_confidence, original.ood->held_out_confidence);
  EXPECT_EQ(decoded->ood->held_out_atypicality, original.ood->held_out_atypicality);
  for (const OodCalibration& bad :
       {OodCalibration{0, {0.1f}, 0.9, {}, {}}, OodCalibration{3, {}, 0.9, {}, {}}, OodCalibration{3, {0.5f, 0.1f}, 0.9, {}, {}},
        OodCalibration{3, {0.1f}, 0.0, {}, {}}, OodCalibration{3, {0.1f}, 1.5, {}, {}},
        OodCalibration{3, {0.1f, 0.2f}, 0.9, {0.5f}, {0.1f, 0.2f}},         // one confidence for two samples
        OodCalibration{3, {0.1f, 0.2f}, 0.9, {0.5f, 0.6f}, {}},             // confidences without atypicality
        OodCalibration{3, {0.1f, 0.2f}, 0.9, {0.6f, 0.5f}, {0.1f, 0.2f}},   // not ascending
        OodCalibration{3, {0.1f, 0.2f}, 0.9, {0.5f, 1.5f}, {0.1f, 0.2f}},   // a probability above 1
        OodCalibration{3, {0.1f, 0.2f}, 0.9, {0.5f, 0.6f}, {0.1f, 2.5f}}}) {  // an atypicality above 2
    ModelBundle b = SmallBundle();
    b.ood = bad;
    EXPECT_FALSE(ValidateBundle(b));
  }
}

TEST(Bundle, FileRoundTripAndMissingFile) {
  const auto path = std::filesystem::temp_directory_path() / "gsh-bundle-test.gshm";
  ASSERT_TRUE(WriteBundle(SmallBundle(), path));
  auto read = ReadBundle(path);
  ASSERT_TRUE(read) << read.error().message;
  EXPECT_EQ(read->model_id, "test-model");
  std::filesystem::remove(path);
  auto missing = ReadBundle(path);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kNotFound);
}

TEST(Bundle, EveryTruncationFails) {
  const std::string bytes = EncodeBundle(SmallBundle());
  for (std::size_t keep : {std::size_t{0}, std::size_t{7}, std::size_t{23}, std::size_t{24}, bytes.size() / 2,
                           bytes.size() - 1}) {
    auto r = DecodeBundle(bytes.substr(0, keep), "cut.gshm");
    ASSERT_FALSE(r) << keep;
    EXPECT_EQ(r.error().code, ErrorCode::kDataLoss) << r.error().message;
    EXPECT_NE(r.error().message.find("cut.gshm"), std::string::npos);
    EXPECT_NE(r.error().message.find("truncated"), std::string::npos) << r.error().message;
  }
}

TEST(Bundle, EveryFlippedPayloadByteIsCaught) {
  const std::string bytes = EncodeBundle(SmallBundle());
  for (std::size_t at = 24; at < bytes.size(); at += 97) {
    std::string corrupt = bytes;
    corrupt[at] = static_cast<char>(corrupt[at] ^ 0x5A);
    auto r = DecodeBundle(corrupt);
    ASSERT_FALSE(r) << at;
    EXPECT_NE(r.error().message.find("checksum"), std::string::npos) << r.error().message;
  }
}

TEST(Bundle, WrongMagicAndWrongVersion) {
  std::string bytes = EncodeBundle(SmallBundle());
  std::string magic = bytes;
  magic[0] = 'X';
  EXPECT_NE(DecodeBundle(magic).error().message.find("not a gsh model bundle"), std::string::npos);
  // Short files too: a 5-byte text file is not "a truncated bundle".
  EXPECT_NE(DecodeBundle("hello").error().message.find("not a gsh model bundle"), std::string::npos);
  std::string version = bytes;
  version[8] = 2;
  auto r = DecodeBundle(version);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(r.error().message.find("format version 2"), std::string::npos) << r.error().message;
}

TEST(Bundle, InconsistentPartsAreRejected) {
  ModelBundle wrong_classes = SmallBundle();
  wrong_classes.classes.push_back("Extra");
  EXPECT_FALSE(ValidateBundle(wrong_classes));
  EXPECT_FALSE(WriteBundle(wrong_classes, std::filesystem::temp_directory_path() / "never.gshm"));
  ModelBundle no_codebook = SmallBundle();
  no_codebook.codebook.reset();
  EXPECT_NE(ValidateBundle(no_codebook).error().message.find("codebook"), std::string::npos);
  ModelBundle wrong_dimension = SmallBundle();
  wrong_dimension.descriptors = {DescriptorKind::kBow, DescriptorKind::kVfh};
  EXPECT_NE(ValidateBundle(wrong_dimension).error().message.find("features"), std::string::npos);
}

}  // namespace
}  // namespace gsh
