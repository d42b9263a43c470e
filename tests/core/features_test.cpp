#include "gsh/features.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "support/expect_error.h"
#include "support/synthetic_shapes.h"

#if __has_include(<pcl/features/fpfh.h>)
#define GSH_HAVE_PCL_HEADERS 1
#include <pcl/features/fpfh.h>
#include <pcl/features/normal_3d.h>
#include <pcl/search/kdtree.h>
#endif

namespace gsh {
namespace {

constexpr int kPoints = 2000;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

using test::ExpectError;

// The stages in pipeline order, failing the test on any error.
struct Features {
  float spacing = 0.0f;
  Cloud with_normals;
  DescriptorMatrix fpfh;
  DescriptorMatrix rsd;
};

Features Compute(const Cloud& cloud) {
  Features f;
  const Result<float> spacing = EstimatePointSpacing(cloud);
  EXPECT_TRUE(spacing.has_value()) << spacing.error().message;
  f.spacing = spacing.value_or(1.0f);
  Result<Cloud> normals = EstimateNormals(cloud, f.spacing);
  EXPECT_TRUE(normals.has_value()) << normals.error().message;
  if (!normals) return f;
  f.with_normals = *std::move(normals);
  Result<DescriptorMatrix> fpfh = ComputeFpfh(f.with_normals, f.spacing);
  EXPECT_TRUE(fpfh.has_value()) << fpfh.error().message;
  if (fpfh) f.fpfh = *std::move(fpfh);
  Result<DescriptorMatrix> rsd = ComputeRsd(f.with_normals, f.spacing);
  EXPECT_TRUE(rsd.has_value()) << rsd.error().message;
  if (rsd) f.rsd = *std::move(rsd);
  return f;
}

// The input's analytic normals are dropped: EstimateNormals must not see them.
Cloud PointsOnly(Cloud cloud) {
  cloud.normals.clear();
  return cloud;
}

double Quantile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  return values[static_cast<std::size_t>(q * static_cast<double>(values.size() - 1))];
}

struct Shape {
  std::string name;
  std::function<Cloud()> make;
};

std::vector<Shape> Shapes() {
  return {
      {"Sphere", [] { return test::MakeSphere(kPoints); }},
      {"Cylinder", [] { return test::MakeCylinder(kPoints); }},
      {"Box", [] { return test::MakeBoxSurface(kPoints); }},
      {"Torus", [] { return test::MakeTorus(kPoints); }},
      {"EllipsoidView", [] { return test::MakeEllipsoidView(kPoints); }},
  };
}

class ShapeTest : public ::testing::TestWithParam<Shape> {};

INSTANTIATE_TEST_SUITE_P(Shapes, ShapeTest, ::testing::ValuesIn(Shapes()),
                         [](const auto& shape) { return shape.param.name; });

// Transformed copy `b` of `a` (b's point i is a's point order[i], rotated by R, scaled):
// checks every stage gave the same answer, to tolerances set from measurements on these shapes.
// Float rounding differs between the copies, so a neighbour lying within ~1e-7 of a search
// radius can fall inside in one and outside in the other: that moves the point's normal by up
// to ~0.04 and the FPFH of the points around it by up to ~7 (L1, of a row's 300). Hence:
// spacing to 1e-5 relative; normals to 1e-4 for 99% of points and 0.1 for all; FPFH rows as
// the 98% quantile of L1 distances (< 1, measured <= 0.45), the mean histogram to 0.02
// (measured <= 0.005); RSD to 1e-3 relative at the 98% quantile and 5e-4 on the mean
// (measured <= 1.7e-4 and 7e-5).
void ExpectSameFeatures(const Features& a, const Features& b, const std::vector<int>& order,
                        const Eigen::Matrix3f& rotation, float scale) {
  ASSERT_EQ(b.fpfh.rows(), a.fpfh.rows());
  ASSERT_EQ(b.rsd.rows(), a.rsd.rows());
  EXPECT_NEAR(b.spacing / (a.spacing * scale), 1.0f, 1e-5f);
  std::vector<double> normal_change;
  std::vector<double> fpfh_l1;
  std::vector<double> rsd_relative;
  for (std::size_t i = 0; i < order.size(); ++i) {
    const auto j = static_cast<std::size_t>(order[i]);
    const auto bi = static_cast<Eigen::Index>(i);
    const auto aj = static_cast<Eigen::Index>(j);
    normal_change.push_back((b.with_normals.normals[i] - rotation * a.with_normals.normals[j]).norm());
    fpfh_l1.push_back((b.fpfh.row(bi) - a.fpfh.row(aj)).cwiseAbs().sum());
    rsd_relative.push_back(
        ((b.rsd.row(bi) - a.rsd.row(aj)).cwiseAbs().array() / a.rsd.row(aj).array().max(1e-3f)).maxCoeff());
  }
  EXPECT_LT(Quantile(normal_change, 0.99), 1e-4);
  EXPECT_LT(Quantile(normal_change, 1.0), 0.1);
  EXPECT_LT(Quantile(fpfh_l1, 0.98), 1.0);
  EXPECT_LT(Quantile(rsd_relative, 0.98), 1e-3);
  // Means do not depend on the row order.
  EXPECT_LT((b.fpfh.colwise().mean() - a.fpfh.colwise().mean()).cwiseAbs().maxCoeff(), 0.02f);
  EXPECT_LT(
      ((b.rsd.colwise().mean() - a.rsd.colwise().mean()).array() / a.rsd.colwise().mean().array()).abs().maxCoeff(),
      5e-4f);
}

std::vector<int> Identity(std::size_t n) {
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  return order;
}

TEST_P(ShapeTest, FeaturesInvariantToRotationAndTranslation) {
  const Cloud cloud = PointsOnly(GetParam().make());
  const Eigen::Matrix3f rotation = test::RandomRotation(7);
  const Features a = Compute(cloud);
  const Features b = Compute(test::Transformed(cloud, rotation, Eigen::Vector3f(3.0f, -2.0f, 5.0f)));
  ExpectSameFeatures(a, b, Identity(cloud.size()), rotation, 1.0f);
}

TEST_P(ShapeTest, FeaturesInvariantToUniformScale) {
  const Cloud cloud = PointsOnly(GetParam().make());
  const Features a = Compute(cloud);
  for (const float scale : {0.01f, 100.0f}) {
    SCOPED_TRACE(scale);
    ExpectSameFeatures(a, Compute(test::Scaled(cloud, scale)), Identity(cloud.size()), Eigen::Matrix3f::Identity(),
                       scale);
  }
}

TEST_P(ShapeTest, FeaturesInvariantToPointOrder) {
  const Cloud cloud = PointsOnly(GetParam().make());
  const std::vector<int> order = test::RandomPermutation(static_cast<int>(cloud.size()), 3);
  ExpectSameFeatures(Compute(cloud), Compute(test::Permuted(cloud, order)), order, Eigen::Matrix3f::Identity(), 1.0f);
}

// Default orientation (propagated): unit normals agreeing in sign with the analytic outward
// normals everywhere, the torus's inner side and the box's faces included; within 25 degrees
// except on the box's and cylinder's edges, where a radius neighbourhood straddles two faces.
TEST_P(ShapeTest, NormalsAreUnitAndOutward) {
  const Cloud cloud = GetParam().make();
  const Features f = Compute(PointsOnly(cloud));
  ASSERT_EQ(f.with_normals.normals.size(), cloud.size());
  int close = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& n = f.with_normals.normals[i];
    EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
    const float agreement = n.dot(cloud.normals[i]);
    EXPECT_GT(agreement, 0.0f) << "point " << i << " points inwards";
    close += agreement > 0.9f ? 1 : 0;
  }
  const bool edges = GetParam().name == "Box" || GetParam().name == "Cylinder";
  EXPECT_GE(close, static_cast<int>((edges ? 0.7 : 0.99) * static_cast<double>(cloud.size())));
}

// Each row of an FPFH is three 11-bin histograms summing to 100 (PCL's normalisation).
TEST_P(ShapeTest, FpfhRowsAreThreeHistograms) {
  const Features f = Compute(PointsOnly(GetParam().make()));
  ASSERT_EQ(f.fpfh.rows(), kPoints);
  ASSERT_EQ(f.fpfh.cols(), kFpfhColumns);
  ASSERT_TRUE(f.fpfh.allFinite());
  for (Eigen::Index i = 0; i < f.fpfh.rows(); ++i) {
    for (int h = 0; h < 3; ++h) EXPECT_NEAR(f.fpfh.row(i).segment(11 * h, 11).sum(), 100.0f, 1e-2f) << "row " << i;
  }
  EXPECT_GE(f.fpfh.minCoeff(), 0.0f);
}

TEST(EstimatePointSpacing, SphereSpacingIsTheSampleDistance) {
  // A Fibonacci sphere's points sit on a near-hexagonal lattice of side ~ sqrt(area / n) * 1.07.
  const Result<float> spacing = EstimatePointSpacing(test::MakeSphere(kPoints));
  ASSERT_TRUE(spacing.has_value()) << spacing.error().message;
  const float lattice = std::sqrt(4.0f * std::numbers::pi_v<float> / kPoints) * 1.07f;
  EXPECT_NEAR(*spacing / lattice, 1.0f, 0.25f);
}

TEST(EstimatePointSpacing, ScalesLinearly) {
  const Cloud cloud = test::MakeTorus(kPoints);
  const float base = EstimatePointSpacing(cloud).value();
  for (const float scale : {0.01f, 100.0f, 1e-6f, 1e6f}) {
    const Result<float> scaled = EstimatePointSpacing(test::Scaled(cloud, scale));
    ASSERT_TRUE(scaled.has_value()) << scaled.error().message;
    EXPECT_NEAR(*scaled / (base * scale), 1.0f, 1e-5f) << scale;
  }
}

TEST(EstimateObjectExtent, InvariantToMotionAndOrderProportionalToScale) {
  const Cloud cloud = test::MakeCylinder(kPoints);  // radius 0.5, height 2: the height is the extent
  const float base = EstimateObjectExtent(cloud).value();
  EXPECT_NEAR(base, 2.0f, 0.1f);  // the 1st-99th percentile span of a uniform 2-unit height
  const Cloud moved = test::Permuted(test::Transformed(cloud, test::RandomRotation(3), Eigen::Vector3f(5, -2, 7)),
                                     test::RandomPermutation(kPoints, 4));
  EXPECT_NEAR(EstimateObjectExtent(moved).value() / base, 1.0f, 1e-4f);
  for (const float scale : {1e-4f, 1e4f}) {
    EXPECT_NEAR(EstimateObjectExtent(test::Scaled(cloud, scale)).value() / (base * scale), 1.0f, 1e-4f) << scale;
  }
}

TEST(EstimateObjectExtent, AViewKeepsTheExtentOfTheObjectAndDensityDoesNotMoveIt) {
  // Unlike the point spacing, which follows the point count, the extent is a property of the
  // object: a view of half an ellipsoid and a dense or sparse sampling of it give nearly one value.
  const Eigen::Vector3f radii(1.0f, 0.7f, 0.5f);
  const Cloud whole = test::MakeEllipsoidView(4000, radii, Eigen::Vector3f::UnitZ(), 1);
  Cloud complete = whole;
  const Cloud other_side = test::MakeEllipsoidView(4000, radii, -Eigen::Vector3f::UnitZ(), 2);
  complete = test::Concatenated(whole, other_side);
  const float full = EstimateObjectExtent(complete).value();
  EXPECT_NEAR(EstimateObjectExtent(whole).value() / full, 1.0f, 0.03f);
  EXPECT_NEAR(EstimateObjectExtent(test::MakeEllipsoidView(500, radii)).value() / full, 1.0f, 0.03f);
  const float dense_spacing = EstimatePointSpacing(complete).value();
  const float sparse_spacing = EstimatePointSpacing(test::MakeEllipsoidView(500, radii)).value();
  EXPECT_GT(sparse_spacing / dense_spacing, 2.0f);
}

TEST(EstimateLocalScale, TheModeChoosesSpacingOrExtentOverDivisions) {
  const Cloud cloud = test::MakeTorus(kPoints);
  const SpacingParams spacing{.scale = LocalScale::kPointSpacing};
  EXPECT_EQ(EstimateLocalScale(cloud, spacing).value(), EstimatePointSpacing(cloud).value());
  const SpacingParams extent{.scale = LocalScale::kObjectExtent, .extent_divisions = 20.0f};
  EXPECT_FLOAT_EQ(EstimateLocalScale(cloud, extent).value(), EstimateObjectExtent(cloud).value() / 20.0f);
  ExpectError(EstimateLocalScale(Cloud{.points = {Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(1, 2, 3)}, .normals = {}}, extent),
              ErrorCode::kFailedPrecondition);
  ExpectError(EstimateLocalScale(Cloud{}, extent), ErrorCode::kInvalidArgument);
  ExpectError(EstimateLocalScale(cloud, SpacingParams{.extent_divisions = 1.0f}), ErrorCode::kInvalidArgument);
  ExpectError(EstimateLocalScale(cloud, SpacingParams{.resample_factor = -1.0f}), ErrorCode::kInvalidArgument);
}

TEST(EstimatePointSpacing, IgnoresExactDuplicates) {
  const Cloud cloud = test::MakeCylinder(kPoints);
  Cloud doubled = test::Concatenated(cloud, cloud);
  EXPECT_EQ(EstimatePointSpacing(doubled).value(), EstimatePointSpacing(cloud).value());
}

TEST(EstimatePointSpacing, LineSpacingIsItsStep) {
  // The 6th nearest distinct neighbour of a point on an evenly spaced line is 3 steps away.
  const Result<float> spacing = EstimatePointSpacing(test::MakeLine(101, 1.0f));
  ASSERT_TRUE(spacing.has_value()) << spacing.error().message;
  EXPECT_NEAR(*spacing, 0.03f, 1e-6f);
}

TEST(EstimatePointSpacing, RejectsDegenerateInput) {
  ExpectError(EstimatePointSpacing(Cloud{}), ErrorCode::kInvalidArgument);
  Cloud cloud = test::MakeSphere(100);
  cloud.points[5].y() = kNaN;
  ExpectError(EstimatePointSpacing(cloud), ErrorCode::kInvalidArgument);
  cloud.points[5].y() = std::numeric_limits<float>::infinity();
  ExpectError(EstimatePointSpacing(cloud), ErrorCode::kInvalidArgument);
  ExpectError(EstimatePointSpacing(test::Scaled(test::MakeSphere(100), 1e30f)), ErrorCode::kInvalidArgument);

  Cloud same;
  same.points.assign(50, Eigen::Vector3f(1.0f, 2.0f, 3.0f));
  ExpectError(EstimatePointSpacing(same), ErrorCode::kFailedPrecondition);
  ExpectError(EstimatePointSpacing(test::MakeSphere(3)), ErrorCode::kFailedPrecondition);
  // An object spaced ~1e-6 of its distance from the origin: float cannot resolve it.
  const Cloud far =
      test::Transformed(test::MakeSphere(500, 0.05f), Eigen::Matrix3f::Identity(), Eigen::Vector3f(1e4f, 0.0f, 0.0f));
  ExpectError(EstimatePointSpacing(far), ErrorCode::kFailedPrecondition);
  // Points 1e-30 apart: distinct, but their spacing cannot be squared in float.
  ExpectError(EstimatePointSpacing(test::Scaled(test::MakeSphere(100), 1e-30f)), ErrorCode::kFailedPrecondition);
  ExpectError(EstimatePointSpacing(test::MakeSphere(100), SpacingParams{.neighbor_rank = 0}),
              ErrorCode::kInvalidArgument);
}

TEST(EstimateNormals, PerPointOrientationModes) {
  const Cloud sphere = PointsOnly(test::MakeSphere(kPoints, 1.0f, Eigen::Vector3f(4.0f, 0.0f, 1.0f)));
  const float spacing = EstimatePointSpacing(sphere).value();
  const Result<Cloud> away =
      EstimateNormals(sphere, spacing, NormalParams{.orientation = NormalOrientation::kAwayFromCentroid});
  ASSERT_TRUE(away.has_value()) << away.error().message;
  for (std::size_t i = 0; i < sphere.size(); ++i) {
    EXPECT_GT(away->normals[i].dot(sphere.points[i] - Eigen::Vector3f(4.0f, 0.0f, 1.0f)), 0.0f);
  }

  const Cloud view = PointsOnly(test::MakeEllipsoidView(kPoints));
  const Eigen::Vector3f sensor(0.5f, 0.0f, 10.0f);
  const Result<Cloud> towards =
      EstimateNormals(view, EstimatePointSpacing(view).value(),
                      NormalParams{.orientation = NormalOrientation::kTowardsViewpoint, .viewpoint = sensor});
  ASSERT_TRUE(towards.has_value()) << towards.error().message;
  for (std::size_t i = 0; i < view.size(); ++i) {
    EXPECT_GE(towards->normals[i].dot(sensor - view.points[i]), 0.0f);
    EXPECT_NEAR(towards->normals[i].norm(), 1.0f, 1e-5f);
  }
}

// On a plane "away from the centroid" is undefined per point; propagation keeps one side.
TEST(EstimateNormals, PlaneNormalsAreConsistent) {
  const Cloud plane = PointsOnly(test::MakePlanePatch(kPoints));
  const Result<Cloud> f = EstimateNormals(plane, EstimatePointSpacing(plane).value());
  ASSERT_TRUE(f.has_value()) << f.error().message;
  const float side = f->normals[0].z();
  for (const auto& n : f->normals) {
    EXPECT_GT(std::abs(n.z()), 0.9999f);
    EXPECT_GT(n.z() * side, 0.0f);
  }
}

// A point with no neighbour within the radius gets a k-nearest-neighbour normal, not NaN.
TEST(EstimateNormals, IsolatedPointGetsFallbackNormal) {
  Cloud cloud = PointsOnly(test::MakeSphere(kPoints));
  cloud.points.emplace_back(0.0f, 0.0f, 1.6f);
  const float spacing = EstimatePointSpacing(cloud).value();
  const Result<Cloud> f = EstimateNormals(cloud, spacing);
  ASSERT_TRUE(f.has_value()) << f.error().message;
  ASSERT_TRUE(f->normals.back().allFinite());
  EXPECT_NEAR(f->normals.back().norm(), 1.0f, 1e-5f);
}

TEST(EstimateNormals, RejectsDegenerateInput) {
  const Cloud sphere = PointsOnly(test::MakeSphere(200));
  const float spacing = EstimatePointSpacing(sphere).value();
  ExpectError(EstimateNormals(Cloud{}, spacing), ErrorCode::kInvalidArgument);
  for (int n = 1; n <= 3; ++n) {
    ExpectError(EstimateNormals(PointsOnly(test::MakeSphere(n)), spacing), ErrorCode::kFailedPrecondition);
  }
  ExpectError(EstimateNormals(test::MakeLine(100), 0.03f), ErrorCode::kFailedPrecondition);
  Cloud same;
  same.points.assign(50, Eigen::Vector3f(1.0f, 2.0f, 3.0f));
  ExpectError(EstimateNormals(same, spacing), ErrorCode::kFailedPrecondition);
  Cloud bad = sphere;
  bad.points[7].x() = kNaN;
  ExpectError(EstimateNormals(bad, spacing), ErrorCode::kInvalidArgument);
  ExpectError(EstimateNormals(test::Scaled(sphere, 1e30f), spacing * 1e30f), ErrorCode::kInvalidArgument);
  for (const float s : {0.0f, -1.0f, kNaN, std::numeric_limits<float>::infinity()}) {
    ExpectError(EstimateNormals(sphere, s), ErrorCode::kInvalidArgument);
  }
  // More copies of an isolated point than fallback neighbours: its plane is undefined.
  Cloud clump = sphere;
  clump.points.insert(clump.points.end(), 12, Eigen::Vector3f(0.0f, 0.0f, 5.0f));
  ExpectError(EstimateNormals(clump, spacing), ErrorCode::kFailedPrecondition);
  ExpectError(EstimateNormals(sphere, spacing, NormalParams{.radius_factor = 0.0f}), ErrorCode::kInvalidArgument);
  ExpectError(EstimateNormals(sphere, spacing, NormalParams{.min_neighbors = 2}), ErrorCode::kInvalidArgument);
  ExpectError(EstimateNormals(sphere, spacing, NormalParams{.viewpoint = Eigen::Vector3f::Constant(kNaN)}),
              ErrorCode::kInvalidArgument);
}

// Exact duplicates are harmless: each copy gets the same normal and FPFH as its twin.
TEST(ComputeFpfh, DuplicatedPointsGetTheirTwinsFeatures) {
  const Cloud cloud = PointsOnly(test::MakeEllipsoidView(kPoints));
  const Features f = Compute(test::Concatenated(cloud, cloud));
  ASSERT_EQ(f.fpfh.rows(), 2 * kPoints);
  ASSERT_TRUE(f.fpfh.allFinite());
  for (int i = 0; i < kPoints; ++i) {
    EXPECT_LT((f.with_normals.normals[static_cast<std::size_t>(i)] -
               f.with_normals.normals[static_cast<std::size_t>(i + kPoints)])
                  .norm(),
              1e-5f);
    EXPECT_LT((f.fpfh.row(i) - f.fpfh.row(i + kPoints)).cwiseAbs().maxCoeff(), 1e-3f);
  }
}

// A point with no other point within the FPFH radius gets its k-nearest-neighbour FPFH.
TEST(ComputeFpfh, IsolatedPointGetsFallbackRow) {
  Cloud cloud = PointsOnly(test::MakeSphere(kPoints));
  cloud.points.emplace_back(0.0f, 0.0f, 3.0f);
  const Features f = Compute(cloud);
  ASSERT_EQ(f.fpfh.rows(), kPoints + 1);
  const auto last = f.fpfh.row(kPoints);
  ASSERT_TRUE(last.allFinite());
  EXPECT_NEAR(last.head(11).sum(), 100.0f, 1e-2f);
}

TEST(ComputeFpfh, RejectsDegenerateInput) {
  const Features sphere = Compute(PointsOnly(test::MakeSphere(300)));
  const float s = sphere.spacing;
  ExpectError(ComputeFpfh(Cloud{}, s), ErrorCode::kInvalidArgument);
  ExpectError(ComputeFpfh(PointsOnly(sphere.with_normals), s), ErrorCode::kInvalidArgument);  // no normals
  Cloud bad = sphere.with_normals;
  bad.normals[3] *= 2.0f;
  ExpectError(ComputeFpfh(bad, s), ErrorCode::kInvalidArgument);
  bad.normals[3] = Eigen::Vector3f::Constant(kNaN);
  ExpectError(ComputeFpfh(bad, s), ErrorCode::kInvalidArgument);
  bad = sphere.with_normals;
  bad.points[3].z() = std::numeric_limits<float>::infinity();
  ExpectError(ComputeFpfh(bad, s), ErrorCode::kInvalidArgument);
  ExpectError(ComputeFpfh(test::MakeSphere(3), s), ErrorCode::kFailedPrecondition);
  Cloud line = test::MakeLine(50);
  line.normals.assign(line.size(), Eigen::Vector3f::UnitZ());
  ExpectError(ComputeFpfh(line, 0.06f), ErrorCode::kFailedPrecondition);
  ExpectError(ComputeFpfh(sphere.with_normals, s, FpfhParams{.radius_factor = -1.0f}), ErrorCode::kInvalidArgument);
  // More copies of an isolated point than fallback neighbours: no FPFH can be formed for it.
  Cloud clump = sphere.with_normals;
  for (int i = 0; i < 12; ++i) {
    clump.points.emplace_back(0.0f, 0.0f, 5.0f);
    clump.normals.push_back(Eigen::Vector3f::UnitZ());
  }
  ExpectError(ComputeFpfh(clump, s), ErrorCode::kFailedPrecondition);
}

// ComputeFpfh is pcl::FPFHEstimation's arithmetic over one radius search per point (PCL does
// two), with nothing lost in conversion: the same numbers, to the bit, as a direct call
// (PointXYZ + Normal, PCL's own default search) with the same radius.
TEST(ComputeFpfh, MatchesPclCalledDirectly) {
#ifdef GSH_HAVE_PCL_HEADERS
  // The box's flat faces and the plane have many pairs whose two angles tie (both normals
  // perpendicular to the line between them): the case where ComputeFpfh computes both orders.
  const std::pair<const char*, Cloud> shapes[] = {
      {"torus", test::MakeTorus(kPoints)},
      {"box", test::MakeBoxSurface(kPoints)},
      {"plane", test::MakePlanePatch(kPoints)},
      {"ellipsoid view", test::MakeEllipsoidView(kPoints)},
  };
  for (const auto& [name, shape] : shapes) {
    SCOPED_TRACE(name);
    Features f = Compute(PointsOnly(shape));
    // Every neighbour in the radius, as PCL takes them.
    f.fpfh = ComputeFpfh(f.with_normals, f.spacing, FpfhParams{.max_normal_angle_deg = 0.0f}).value();
    auto points = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
    auto normals = std::make_shared<pcl::PointCloud<pcl::Normal>>();
    for (std::size_t i = 0; i < f.with_normals.size(); ++i) {
      const auto& p = f.with_normals.points[i];
      const auto& n = f.with_normals.normals[i];
      points->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
      normals->push_back(pcl::Normal(n.x(), n.y(), n.z()));
    }
    pcl::FPFHEstimation<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> estimator;
    estimator.setInputCloud(points);
    estimator.setInputNormals(normals);
    estimator.setRadiusSearch(FpfhParams{}.SearchRadius(f.spacing));
    pcl::PointCloud<pcl::FPFHSignature33> reference;
    estimator.compute(reference);
    ASSERT_EQ(reference.size(), static_cast<std::size_t>(f.fpfh.rows()));
    for (std::size_t i = 0; i < reference.size(); ++i) {
      for (int c = 0; c < kFpfhColumns; ++c) {
        ASSERT_EQ(f.fpfh(static_cast<Eigen::Index>(i), c), reference[i].histogram[c]) << "row " << i << " bin " << c;
      }
    }
  }
#else
  GTEST_FAIL()
      << "features_test needs PCL's include directories for this reference test: add "
         "target_include_directories(features_test SYSTEM PRIVATE ${PCL_INCLUDE_DIRS}) in tests/CMakeLists.txt";
#endif
}

// A thin plate: two sheets closer than FPFH's radius, their normals facing away from each
// other, as a complete object's thin parts are sampled (a partial view sees one of them). With the
// neighbours limited to those facing the point's way, a point of one sheet gets the FPFH it has
// when that sheet is alone; with every neighbour the far sheet changes it.
TEST(ComputeFpfh, KeepsToTheSurfaceFacingThePointsWay) {
  Cloud top = test::MakePlanePatch(kPoints, 1.0f, 1.0f, 3);
  top.normals.assign(top.size(), Eigen::Vector3f::UnitZ());
  for (Eigen::Vector3f& p : top.points) p.z() += 0.02f * p.x() * p.x();  // gently curved: FPFH not trivial
  for (std::size_t i = 0; i < top.size(); ++i) {
    top.normals[i] = Eigen::Vector3f(-0.04f * top.points[i].x(), 0.0f, 1.0f).normalized();
  }
  Cloud plate = top;
  const Cloud bottom = test::MakePlanePatch(kPoints, 1.0f, 1.0f, 4);
  for (const Eigen::Vector3f& p : bottom.points) {
    plate.points.emplace_back(p.x(), p.y(), -0.03f);
    plate.normals.push_back(-Eigen::Vector3f::UnitZ());
  }
  const float spacing = EstimatePointSpacing(top).value();
  ASSERT_GT(FpfhParams{}.SearchRadius(spacing), 0.03f * 2.0f);  // the far sheet is inside the radius
  const FpfhParams facing{.max_normal_angle_deg = 60.0f};
  const DescriptorMatrix alone = ComputeFpfh(top, spacing, facing).value();
  const DescriptorMatrix kept = ComputeFpfh(plate, spacing, facing).value();
  const DescriptorMatrix all = ComputeFpfh(plate, spacing, FpfhParams{.max_normal_angle_deg = 0.0f}).value();
  float kept_difference = 0.0f, all_difference = 0.0f;
  for (Eigen::Index i = 0; i < alone.rows(); ++i) {
    kept_difference = std::max(kept_difference, (kept.row(i) - alone.row(i)).cwiseAbs().maxCoeff());
    all_difference = std::max(all_difference, (all.row(i) - alone.row(i)).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(kept_difference, 1e-3f);
  EXPECT_GT(all_difference, 10.0f);  // bins of a histogram summing to 100
  EXPECT_EQ(FpfhParams{}.max_normal_angle_deg, 60.0f);  // the pipeline's default
}

// EstimateNormals runs PCL's estimator: up to orientation, the normals of a direct
// pcl::NormalEstimation call with the same radius (no point here is sparse enough to fall back).
TEST(EstimateNormals, MatchPclCalledDirectlyUpToSign) {
#ifdef GSH_HAVE_PCL_HEADERS
  const Cloud cloud = PointsOnly(test::MakeBoxSurface(kPoints));
  const float spacing = EstimatePointSpacing(cloud).value();
  const Result<Cloud> ours = EstimateNormals(cloud, spacing);
  ASSERT_TRUE(ours.has_value()) << ours.error().message;
  auto points = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  for (const auto& p : cloud.points) points->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  pcl::NormalEstimation<pcl::PointXYZ, pcl::Normal> estimator;
  estimator.setInputCloud(points);
  estimator.setRadiusSearch(NormalParams{}.SearchRadius(spacing));
  pcl::PointCloud<pcl::Normal> reference;
  estimator.compute(reference);
  ASSERT_EQ(reference.size(), cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f n = reference[i].getNormalVector3fMap();
    EXPECT_GT(std::abs(n.dot(ours->normals[i])), 1.0f - 1e-6f) << "point " << i;
  }
#else
  GTEST_FAIL() << "features_test needs PCL's include directories for this reference test: add "
                  "target_include_directories(features_test SYSTEM PRIVATE ${PCL_INCLUDE_DIRS}) in tests/CMakeLists.txt";
#endif
}

// RSD radii are curvature radii in spacings: a sphere of radius R has both near R / spacing;
// a cylinder's side has r_min near its radius and r_max at the planar cap; a plane has both
// at the cap (x 1.1 and x 0.9: PCL's bias correction).
TEST(ComputeRsd, RadiiAreCurvatureRadiiInSpacings) {
  const Features sphere = Compute(PointsOnly(test::MakeSphere(kPoints, 2.0f)));
  ASSERT_EQ(sphere.rsd.cols(), kRsdColumns);
  const float r = 2.0f / sphere.spacing;
  EXPECT_NEAR(sphere.rsd.col(0).mean() / r, 1.0f, 0.35f);
  EXPECT_NEAR(sphere.rsd.col(1).mean() / r, 1.0f, 0.35f);
  EXPECT_TRUE((sphere.rsd.col(0).array() <= sphere.rsd.col(1).array()).all());

  const Features plane = Compute(PointsOnly(test::MakePlanePatch(kPoints)));
  const float cap = RsdParams{}.plane_radius_factor;
  EXPECT_NEAR(plane.rsd.col(0).mean(), 0.9f * cap, 0.05f * cap);
  EXPECT_NEAR(plane.rsd.col(1).mean(), 1.1f * cap, 0.05f * cap);

  // Side points only, away from the caps' edges.
  const Cloud cylinder = test::MakeCylinder(kPoints, 0.5f, 4.0f);
  const Features c = Compute(PointsOnly(cylinder));
  std::vector<double> r_min;
  for (std::size_t i = 0; i < cylinder.size(); ++i) {
    if (std::abs(cylinder.points[i].z()) < 1.0f) r_min.push_back(c.rsd(static_cast<Eigen::Index>(i), 0));
  }
  EXPECT_NEAR(Quantile(r_min, 0.5) / (0.5 / c.spacing), 1.0, 0.35);
}

TEST(ComputeRsd, RejectsDegenerateInput) {
  const Features sphere = Compute(PointsOnly(test::MakeSphere(300)));
  const float s = sphere.spacing;
  ExpectError(ComputeRsd(Cloud{}, s), ErrorCode::kInvalidArgument);
  ExpectError(ComputeRsd(PointsOnly(sphere.with_normals), s), ErrorCode::kInvalidArgument);
  ExpectError(ComputeRsd(test::MakeSphere(2), s), ErrorCode::kFailedPrecondition);
  ExpectError(ComputeRsd(sphere.with_normals, kNaN), ErrorCode::kInvalidArgument);
  ExpectError(ComputeRsd(sphere.with_normals, s, RsdParams{.num_subdivisions = 0}), ErrorCode::kInvalidArgument);
  ExpectError(ComputeRsd(test::Scaled(sphere.with_normals, 1e30f), s), ErrorCode::kInvalidArgument);
  Cloud clump = sphere.with_normals;
  for (int i = 0; i < 12; ++i) {
    clump.points.emplace_back(0.0f, 0.0f, 5.0f);
    clump.normals.push_back(Eigen::Vector3f::UnitZ());
  }
  ExpectError(ComputeRsd(clump, s), ErrorCode::kFailedPrecondition);
}

TEST(ValidateParams, DefaultsAreValid) {
  EXPECT_TRUE(ValidateParams(SpacingParams{}).has_value());
  EXPECT_TRUE(ValidateParams(NormalParams{}).has_value());
  EXPECT_TRUE(ValidateParams(FpfhParams{}).has_value());
  EXPECT_TRUE(ValidateParams(RsdParams{}).has_value());
  EXPECT_FALSE(ValidateParams(FpfhParams{.radius_factor = 1e9f}).has_value());
  EXPECT_TRUE(ValidateParams(FpfhParams{.max_normal_angle_deg = 180.0f}).has_value());
  EXPECT_FALSE(ValidateParams(FpfhParams{.max_normal_angle_deg = -1.0f}).has_value());
  EXPECT_FALSE(ValidateParams(FpfhParams{.max_normal_angle_deg = 181.0f}).has_value());
  EXPECT_FALSE(ValidateParams(FpfhParams{.max_normal_angle_deg = kNaN}).has_value());
  EXPECT_FALSE(ValidateParams(RsdParams{.plane_radius_factor = kNaN}).has_value());
}

}  // namespace
}  // namespace gsh
