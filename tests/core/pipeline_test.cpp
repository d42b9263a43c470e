#include "gsh/pipeline.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include <gtest/gtest.h>

#include "support/synthetic_codebook.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

using namespace gsh::test;

float L1(const std::vector<float>& a, const std::vector<float>& b) {
  float sum = 0.0f;
  for (std::size_t i = 0; i < a.size(); ++i) sum += std::abs(a[i] - b[i]);
  return sum;
}

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    auto codebook =
        TrainSyntheticCodebook({MakeSphere(1500), MakeBoxSurface(1500), MakeCylinder(1500), MakeTorus(1500)});
    ASSERT_TRUE(codebook) << codebook.error().message;
    codebook_ = new Codebook(std::move(*codebook));
  }
  static void TearDownTestSuite() { delete codebook_; }

  static Descriptor Compute(const Cloud& cloud, DescriptorKind kind = DescriptorKind::kGsh,
                            const PipelineParams& params = {}) {
    auto d = ComputeDescriptor(cloud, kind, codebook_, params);
    EXPECT_TRUE(d) << DescriptorKindName(kind) << ": " << d.error().message;
    return d ? std::move(*d) : Descriptor{};
  }

  static Codebook* codebook_;
};

Codebook* PipelineTest::codebook_ = nullptr;

TEST_F(PipelineTest, GshShapeAndRowSums) {
  const Descriptor d = Compute(MakeTorus(2000));
  ASSERT_EQ(d.rows, NumTypePairs(7));  // 28 type pairs
  ASSERT_EQ(d.cols, 10);
  ASSERT_EQ(d.values.size(), 280u);
  // Joint normalisation (the default): the whole matrix sums to 1.
  int populated = 0;
  for (int r = 0; r < d.rows; ++r) {
    populated += std::accumulate(d.values.begin() + r * d.cols, d.values.begin() + (r + 1) * d.cols, 0.0f) > 0.0f;
  }
  EXPECT_GT(populated, 1);
  EXPECT_NEAR(std::accumulate(d.values.begin(), d.values.end(), 0.0f), 1.0f, 1e-4f);
  // The object-extent scale thins the 2000 points to about one point per 0.65 scales (~300 at
  // 12 divisions of the torus's extent).
  EXPECT_EQ(d.diagnostics.points_in, 2000u);
  EXPECT_EQ(d.labels.size(), d.diagnostics.points_used);
  EXPECT_GT(d.diagnostics.points_used, 200u);
  EXPECT_LT(d.diagnostics.points_used, 1000u);
  EXPECT_GT(d.diagnostics.max_geodesic_hops, 5);
  EXPECT_GT(d.diagnostics.surface.triangles, 200);
  std::vector<std::string> stages;
  for (const auto& s : d.diagnostics.stages) stages.push_back(s.stage);
  EXPECT_EQ(stages, (std::vector<std::string>{"outliers",
                                              "spacing", "budget", "index", "normals", "local_features", "triangulate",
                                              "surface_graph", "assign", "geodesics", "gsh"}));

  // The point-spacing scale (bundles made before) keeps every point and measures the spacing
  // after the budget.
  PipelineParams legacy;
  legacy.spacing.scale = LocalScale::kPointSpacing;
  legacy.gsh.normalization = GshNormalization::kPerRow;
  legacy.gsh.range = GshDistanceRange::kDiameter;
  const Descriptor old = Compute(MakeTorus(2000), DescriptorKind::kGsh, legacy);
  EXPECT_EQ(old.labels.size(), 2000u);
  for (int r = 0; r < old.rows; ++r) {  // per row: each row sums to 1, or 0 for an absent pair
    const float sum =
        std::accumulate(old.values.begin() + r * old.cols, old.values.begin() + (r + 1) * old.cols, 0.0f);
    ASSERT_TRUE(std::abs(sum - 1.0f) < 1e-5f || sum == 0.0f) << "row " << r << " sums to " << sum;
  }
  stages.clear();
  for (const auto& s : old.diagnostics.stages) stages.push_back(s.stage);
  EXPECT_EQ(stages, (std::vector<std::string>{"outliers",
                                              "budget", "index", "spacing", "normals", "local_features", "triangulate",
                                              "surface_graph", "assign", "geodesics", "gsh"}));
}

TEST_F(PipelineTest, TheExtentScaleGivesOneDensityAndOneScaleForDenseAndSparseSamplings) {
  // A sensor may send 8000 points of an object or 2500: at the object-extent scale both become
  // the same cloud density (~1000 points at 15 divisions) and the same radii, so their
  // descriptors agree far better than under the point-spacing scale, where the radii follow
  // the point count.
  const Cloud dense = MakeTorus(8000, 1.0f, 0.3f, 1);
  const Cloud sparse = MakeTorus(2500, 1.0f, 0.3f, 2);
  PipelineParams extent;
  extent.budget.max_points = 4000;
  extent.spacing.extent_divisions = 15.0f;
  PipelineParams legacy = extent;
  legacy.spacing.scale = LocalScale::kPointSpacing;
  legacy.gsh.range = GshDistanceRange::kDiameter;
  const Descriptor a = Compute(dense, DescriptorKind::kBow, extent);
  const Descriptor b = Compute(sparse, DescriptorKind::kBow, extent);
  EXPECT_NEAR(a.diagnostics.spacing / b.diagnostics.spacing, 1.0f, 0.03f);
  // Farthest-point sampling from more candidates fills a little more densely.
  EXPECT_NEAR(static_cast<double>(a.diagnostics.points_used) / static_cast<double>(b.diagnostics.points_used), 1.0,
              0.2);
  const Descriptor old_a = Compute(dense, DescriptorKind::kBow, legacy);
  const Descriptor old_b = Compute(sparse, DescriptorKind::kBow, legacy);
  EXPECT_GT(old_b.diagnostics.spacing / old_a.diagnostics.spacing, 1.15f);  // 2500 points against 4000
  EXPECT_LT(L1(a.values, b.values), L1(old_a.values, old_b.values));
}

TEST_F(PipelineTest, EveryKindGivesAFiniteDescriptorOfItsSize) {
  const Cloud cloud = MakeEllipsoidView(1500, Eigen::Vector3f(1.0f, 0.7f, 0.5f), Eigen::Vector3f(0, 0, 1));
  const std::pair<DescriptorKind, int> kinds[] = {{DescriptorKind::kGsh, 280},   {DescriptorKind::kBow, 7},
                                                  {DescriptorKind::kVfh, kVfhSize}, {DescriptorKind::kEsf, kEsfSize},
                                                  {DescriptorKind::kGfpfh, kGfpfhSize}};
  for (const auto& [kind, size] : kinds) {
    const Descriptor d = Compute(cloud, kind);
    ASSERT_EQ(static_cast<int>(d.values.size()), size) << DescriptorKindName(kind);
    for (float v : d.values) ASSERT_TRUE(std::isfinite(v) && v >= 0.0f) << DescriptorKindName(kind);
  }
}

TEST_F(PipelineTest, WeightedGeodesicsGiveTheSameShape) {
  PipelineParams params;
  params.weighted_geodesics = true;
  const Descriptor d = Compute(MakeTorus(1500), DescriptorKind::kGsh, params);
  EXPECT_EQ(d.rows, 28);
  EXPECT_EQ(d.cols, 10);
  EXPECT_GT(d.diagnostics.max_geodesic_length, 0.0);
}

TEST_F(PipelineTest, EuclideanDistancesNeedNoSurfaceAndStayInvariant) {
  PipelineParams params;
  params.gsh.distance = GshDistance::kEuclidean;
  const Cloud torus = MakeTorus(2000);
  const Descriptor d = Compute(torus, DescriptorKind::kGsh, params);
  EXPECT_EQ(d.rows, 28);
  EXPECT_EQ(d.cols, 10);
  EXPECT_NEAR(std::accumulate(d.values.begin(), d.values.end(), 0.0f), 1.0f, 1e-4f);
  std::vector<std::string> stages;
  for (const auto& s : d.diagnostics.stages) stages.push_back(s.stage);
  EXPECT_EQ(stages, (std::vector<std::string>{"outliers",
                                              "spacing", "budget", "index", "normals", "local_features", "assign",
                                              "geodesics", "gsh"}));
  EXPECT_EQ(d.diagnostics.surface.triangles, 0);
  // The range is 1.5 object extents, so the torus's pairs (at most one extent apart) leave the
  // last bins empty; surface paths, longer than the chords, reach further.
  const Descriptor surface = Compute(torus, DescriptorKind::kGsh, PipelineParams{});
  EXPECT_EQ(d.labels, surface.labels);  // the same surface types, only the distances differ
  EXPECT_NE(d.values, surface.values);
  float last_bins = 0.0f;
  for (int r = 0; r < d.rows; ++r) last_bins += d.values[r * d.cols + 9] + d.values[r * d.cols + 8];
  EXPECT_EQ(last_bins, 0.0f);
  // No triangulation: rotation, translation and order change nothing but float rounding.
  const Descriptor moved =
      Compute(Transformed(Permuted(torus, RandomPermutation(static_cast<int>(torus.size()), 5)), RandomRotation(7),
                          Eigen::Vector3f(3, 1, -4)),
              DescriptorKind::kGsh, params);
  EXPECT_LT(L1(d.values, moved.values), 0.25f * L1(d.values, Compute(MakeBoxSurface(2000), DescriptorKind::kGsh, params).values));
  PipelineParams both = params;
  both.weighted_geodesics = true;
  EXPECT_EQ(ValidatePipelineParams(both).error().code, ErrorCode::kInvalidArgument);
  PipelineParams unknown;
  unknown.gsh.distance = static_cast<GshDistance>(7);
  EXPECT_FALSE(ValidatePipelineParams(unknown));
}

TEST_F(PipelineTest, SoftAssignmentSpreadsTypesAndKeepsTheShape) {
  const Cloud torus = MakeTorus(1500);
  PipelineParams hard_params;
  hard_params.types.neighbours = 1;
  const Descriptor hard = Compute(torus, DescriptorKind::kGsh, hard_params);
  for (bool weighted : {false, true}) {
    PipelineParams params;
    params.weighted_geodesics = weighted;
    params.types = {.neighbours = 3, .sharpness = 2.0f};
    const Descriptor soft = Compute(torus, DescriptorKind::kGsh, params);
    ASSERT_EQ(soft.values.size(), hard.values.size());
    EXPECT_NEAR(std::accumulate(soft.values.begin(), soft.values.end(), 0.0f), 1.0f, 1e-4f);
    EXPECT_EQ(soft.labels, hard.labels);  // the nearest type is still each point's label
    int populated_hard = 0, populated_soft = 0;
    for (std::size_t i = 0; i < hard.values.size(); ++i) {
      populated_hard += hard.values[i] > 0.0f;
      populated_soft += soft.values[i] > 0.0f;
    }
    EXPECT_GE(populated_soft, populated_hard);
  }
  PipelineParams soft;
  soft.types = {.neighbours = 3, .sharpness = 2.0f};
  const Descriptor bow = Compute(torus, DescriptorKind::kBow, soft);
  EXPECT_NEAR(std::accumulate(bow.values.begin(), bow.values.end(), 0.0f), 1.0f, 1e-5f);
  EXPECT_NE(bow.values, Compute(torus, DescriptorKind::kBow, hard_params).values);
  PipelineParams bad;
  bad.types.neighbours = 0;
  EXPECT_FALSE(ValidatePipelineParams(bad));
}

// GP3 and the budget depend on point order and on float rounding, so invariance is approximate;
// the tolerance is relative to how far apart two different shapes are.
TEST_F(PipelineTest, GshInvariantToRigidMotionScaleAndOrder) {
  const Cloud torus = MakeTorus(2000);
  const Descriptor base = Compute(torus);
  const Descriptor other = Compute(MakeBoxSurface(2000));
  const float between_shapes = L1(base.values, other.values);
  ASSERT_GT(between_shapes, 1.0f);
  const Cloud variants[] = {
      Transformed(torus, RandomRotation(3), Eigen::Vector3f(5, -2, 7)),
      Scaled(torus, 0.01f),
      Scaled(torus, 100.0f),
      Permuted(torus, RandomPermutation(static_cast<int>(torus.size()), 11)),
  };
  for (const auto& variant : variants) {
    const Descriptor d = Compute(variant);
    EXPECT_LT(L1(base.values, d.values), 0.25f * between_shapes);
  }
}

TEST_F(PipelineTest, DegenerateInputsFailFastWithClearErrors) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  Cloud with_nan = MakeSphere(200);
  with_nan.points[17].y() = nan;
  Cloud with_inf = MakeSphere(200);
  with_inf.points[3].x() = inf;
  Cloud identical;
  identical.points.assign(100, Eigen::Vector3f(1, 2, 3));
  Cloud huge = MakeSphere(200, 1e30f);
  Cloud two;
  two.points = {{0, 0, 0}, {1, 0, 0}};
  Cloud three = two;
  three.points.emplace_back(0, 1, 0);
  const std::pair<const char*, Cloud> cases[] = {
      {"empty", Cloud{}},      {"one point", Cloud{{{0, 0, 0}}, {}}}, {"two points", two},
      {"three points", three}, {"collinear", MakeLine(100)},          {"identical", identical},
      {"NaN", with_nan},       {"Inf", with_inf},                     {"1e30", huge},
  };
  for (const auto& [name, cloud] : cases) {
    for (auto kind : {DescriptorKind::kGsh, DescriptorKind::kBow, DescriptorKind::kVfh, DescriptorKind::kEsf,
                      DescriptorKind::kGfpfh}) {
      const auto start = std::chrono::steady_clock::now();
      auto d = ComputeDescriptor(cloud, kind, codebook_);
      const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      ASSERT_FALSE(d) << name << " accepted by " << DescriptorKindName(kind);
      EXPECT_TRUE(d.error().code == ErrorCode::kInvalidArgument || d.error().code == ErrorCode::kFailedPrecondition)
          << name << ": " << d.error().message;
      EXPECT_FALSE(d.error().message.empty());
      EXPECT_LT(seconds, 5.0) << name << " (generous bound: a hang, not a speed check)";
    }
  }
  auto nan_error = ComputeDescriptor(with_nan, DescriptorKind::kGsh, codebook_);
  EXPECT_NE(nan_error.error().message.find("point 17"), std::string::npos) << nan_error.error().message;
}

TEST_F(PipelineTest, CoplanarPatchIsAValidObject) {
  for (auto kind : {DescriptorKind::kGsh, DescriptorKind::kVfh, DescriptorKind::kEsf}) {
    auto d = ComputeDescriptor(MakePlanePatch(800), kind, codebook_);
    EXPECT_TRUE(d) << DescriptorKindName(kind) << ": " << d.error().message;
  }
}

TEST_F(PipelineTest, CodebookRequiredAndMustMatchTheLocalFeature) {
  auto missing = ComputeDescriptor(MakeSphere(500), DescriptorKind::kGsh, nullptr);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_TRUE(ComputeDescriptor(MakeSphere(500), DescriptorKind::kEsf, nullptr));
  PipelineParams rsd;
  rsd.local_feature = LocalFeature::kRsd;  // 2 columns against a 33-column codebook
  auto mismatch = ComputeDescriptor(MakeSphere(500), DescriptorKind::kGsh, codebook_, rsd);
  ASSERT_FALSE(mismatch);
  EXPECT_NE(mismatch.error().message.find("assign"), std::string::npos) << mismatch.error().message;
}

TEST_F(PipelineTest, StopCheckAbandonsTheWorkBetweenStages) {
  int calls = 0;
  const StopCheck stop = [&]() -> Status {
    if (++calls > 3) return MakeError(ErrorCode::kDeadlineExceeded, "deadline passed");
    return {};
  };
  auto d = ComputeDescriptor(MakeTorus(1500), DescriptorKind::kGsh, codebook_, {}, stop);
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, ErrorCode::kDeadlineExceeded);
  EXPECT_EQ(calls, 4);
}

TEST_F(PipelineTest, BudgetBoundsThePointsUsed) {
  PipelineParams params;
  params.budget.max_points = 300;  // below the ~600 points the scale's thinning keeps
  const Descriptor d = Compute(MakeSphere(5000), DescriptorKind::kGsh, params);
  EXPECT_EQ(d.diagnostics.points_in, 5000u);
  EXPECT_EQ(d.diagnostics.points_used, 300u);
  EXPECT_EQ(d.labels.size(), 300u);
}

TEST_F(PipelineTest, OnePreparationGivesEveryKindItsOwnDescriptor) {
  const Cloud cloud = MakeTorus(1800);
  const std::vector<DescriptorKind> kinds = {DescriptorKind::kGsh, DescriptorKind::kBow, DescriptorKind::kVfh,
                                             DescriptorKind::kEsf, DescriptorKind::kGfpfh};
  auto prepared = PrepareCloud(cloud, kinds);
  ASSERT_TRUE(prepared) << prepared.error().message;
  EXPECT_EQ(prepared->local_features.rows(), static_cast<Eigen::Index>(prepared->cloud.size()));
  for (DescriptorKind kind : kinds) {
    auto shared = DescribePrepared(*prepared, kind, codebook_);
    ASSERT_TRUE(shared) << DescriptorKindName(kind) << ": " << shared.error().message;
    const Descriptor alone = Compute(cloud, kind);
    EXPECT_EQ(shared->rows, alone.rows) << DescriptorKindName(kind);
    EXPECT_EQ(shared->cols, alone.cols) << DescriptorKindName(kind);
    EXPECT_EQ(shared->values, alone.values) << DescriptorKindName(kind);
    EXPECT_EQ(shared->labels, alone.labels) << DescriptorKindName(kind);
  }
}

TEST_F(PipelineTest, DescribingAKindThePreparationSkippedIsAnError) {
  const DescriptorKind esf_only[] = {DescriptorKind::kEsf};
  Cloud bare = MakeSphere(800);
  bare.normals.clear();
  auto prepared = PrepareCloud(bare, esf_only);
  ASSERT_TRUE(prepared) << prepared.error().message;
  EXPECT_FALSE(prepared->has_local_features);
  EXPECT_TRUE(prepared->cloud.normals.empty());  // ESF needs no normals: none estimated
  EXPECT_TRUE(DescribePrepared(*prepared, DescriptorKind::kEsf, nullptr));
  for (DescriptorKind kind : {DescriptorKind::kGsh, DescriptorKind::kBow, DescriptorKind::kVfh, DescriptorKind::kGfpfh}) {
    auto d = DescribePrepared(*prepared, kind, codebook_);
    ASSERT_FALSE(d) << DescriptorKindName(kind);
    EXPECT_EQ(d.error().code, ErrorCode::kFailedPrecondition);
    EXPECT_NE(d.error().message.find("not prepared"), std::string::npos) << d.error().message;
  }
  auto none = PrepareCloud(MakeSphere(800), std::span<const DescriptorKind>{});
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ErrorCode::kInvalidArgument);
}

// The pipeline checks a request's cloud once and shares one kd-tree between its stages
// (core/src/checked_stages.h); the public stage functions check their own input and index it
// themselves. Both must give the same numbers, to the bit: with the object-extent scale
// (thinned, distinct points: the shared tree serves GP3 too) and with the point-spacing scale
// on a cloud with duplicated points (where the spacing and GP3 take the distinct points apart).
TEST(PipelineStagesTest, OneSharedSearchGivesWhatTheStagesGiveAlone) {
  Cloud with_duplicates = MakeTorus(1500);
  for (int i = 0; i < 40; ++i) with_duplicates.points.push_back(with_duplicates.points[static_cast<std::size_t>(7 * i)]);
  with_duplicates.normals.clear();
  PipelineParams legacy;
  legacy.spacing.scale = LocalScale::kPointSpacing;
  legacy.gsh.range = GshDistanceRange::kDiameter;
  const std::pair<Cloud, PipelineParams> cases[] = {{MakeEllipsoidView(3000), PipelineParams{}},
                                                    {with_duplicates, legacy}};
  for (const auto& [input, params] : cases) {
    SCOPED_TRACE(params.spacing.scale == LocalScale::kObjectExtent ? "object extent" : "point spacing");
    const DescriptorKind kinds[] = {DescriptorKind::kGsh, DescriptorKind::kVfh, DescriptorKind::kEsf};
    auto prepared = PrepareCloud(input, kinds, params);
    ASSERT_TRUE(prepared) << prepared.error().message;

    // The same stages, each called alone.
    const bool extent = params.spacing.scale == LocalScale::kObjectExtent;
    float spacing = extent ? *EstimateLocalScale(input, params.spacing) : 0.0f;
    auto budgeted = ReduceToBudget(input, params.budget, extent ? params.spacing.resample_factor * spacing : 0.0f);
    ASSERT_TRUE(budgeted) << budgeted.error().message;
    if (!extent) spacing = *EstimatePointSpacing(*budgeted, params.spacing);
    EXPECT_EQ(prepared->spacing, spacing);
    auto normals = EstimateNormals(*budgeted, spacing, params.normals);
    ASSERT_TRUE(normals) << normals.error().message;
    ASSERT_EQ(prepared->cloud.points, normals->points);
    ASSERT_EQ(prepared->cloud.normals, normals->normals);
    auto fpfh = ComputeFpfh(*normals, spacing, params.fpfh);
    ASSERT_TRUE(fpfh) << fpfh.error().message;
    EXPECT_TRUE(prepared->local_features == *fpfh);
    auto triangles = Triangulate(*normals, spacing, params.surface);
    ASSERT_TRUE(triangles) << triangles.error().message;
    EXPECT_EQ(triangles->duplicate_points, extent ? 0 : 40);
    auto surface = BuildSurfaceGraph(*normals, triangles->triangles, params.graph);
    ASSERT_TRUE(surface) << surface.error().message;
    EXPECT_EQ(prepared->surface.graph.offsets, surface->graph.offsets);
    EXPECT_EQ(prepared->surface.graph.neighbors, surface->graph.neighbors);
    EXPECT_EQ(prepared->surface.graph.lengths, surface->graph.lengths);
    EXPECT_EQ(prepared->diagnostics.surface.triangles, static_cast<int>(triangles->triangles.size()));
    EXPECT_EQ(prepared->vfh, *ComputeVfh(*normals, params.vfh));
    EXPECT_EQ(prepared->esf, *ComputeEsf(*normals, params.esf));
  }
}

TEST(PipelineParamsTest, DefaultsValidateAndBadValuesDoNot) {
  EXPECT_TRUE(ValidatePipelineParams({}));
  PipelineParams bad;
  bad.gsh.num_bins = 0;
  EXPECT_FALSE(ValidatePipelineParams(bad));
  PipelineParams tiny_budget;
  tiny_budget.budget.max_points = 2;
  EXPECT_FALSE(ValidatePipelineParams(tiny_budget));
}

}  // namespace
}  // namespace gsh
