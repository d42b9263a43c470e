#include "gsh/preprocess.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "gsh/sampling.h"
#include "support/expect_error.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

Cloud RandomCloud(std::size_t n, std::uint64_t seed, bool normals = false) {
  std::mt19937_64 rng(seed);
  auto u = [&] { return static_cast<float>(static_cast<double>(rng() >> 11) * 0x1.0p-53); };
  Cloud cloud;
  for (std::size_t i = 0; i < n; ++i) {
    cloud.points.emplace_back(u(), u(), u());
    if (normals) cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  return cloud;
}

TEST(RemoveNonFinite, DropsBadPointsWithTheirNormals) {
  Cloud cloud = RandomCloud(5, 1, true);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  cloud.points[1].x() = nan;
  cloud.points[3].z() = std::numeric_limits<float>::infinity();
  const Cloud out = RemoveNonFinite(cloud);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_TRUE(out.HasNormals());
  EXPECT_EQ(out.points[1], cloud.points[2]);
}

TEST(RemoveNonFinite, ANonFiniteNormalDropsAllNormals) {
  Cloud cloud = RandomCloud(4, 2, true);
  cloud.normals[2].y() = std::numeric_limits<float>::quiet_NaN();
  const Cloud out = RemoveNonFinite(cloud);
  EXPECT_EQ(out.size(), 4u);
  EXPECT_FALSE(out.HasNormals());
  EXPECT_TRUE(out.normals.empty());
}

TEST(Centre, MovesCentroidToOrigin) {
  Cloud cloud = RandomCloud(100, 3);
  for (auto& p : cloud.points) p += Eigen::Vector3f(1000, -50, 3);
  const Cloud out = Centre(cloud);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& p : out.points) sum += p.cast<double>();
  EXPECT_LT((sum / 100.0).norm(), 1e-3);
  EXPECT_TRUE(Centre(Cloud{}).empty());
}

// A can standing on a table (z = -1) with a ring of the table around it and a few points under the
// table, seen from a sensor above: the given plane takes the ring and what lies beyond it.
TEST(RemoveSupportPlane, DropsThePlaneAndWhatLiesBeyondIt) {
  const Cloud can = test::MakeCylinder(2000);  // radius 0.5, z in [-1, 1]
  Cloud table;
  for (int i = 0; i < 600; ++i) {
    const double angle = 0.01 * i, r = 0.6 + 0.4 * ((i * 37) % 100) / 100.0;
    test::AddPoint(table, Eigen::Vector3d(r * std::cos(angle), r * std::sin(angle), -1.0 + 0.004 * ((i % 5) - 2)),
                   Eigen::Vector3d::UnitZ());
  }
  for (int i = 0; i < 20; ++i) test::AddPoint(table, Eigen::Vector3d(0.7, 0.01 * i, -1.3), Eigen::Vector3d::UnitZ());
  const Cloud scene = test::Concatenated(can, table);
  const Eigen::Vector3f sensor(3.0f, 0.0f, 4.0f);
  // 2 z + 2 = 0: z = -1, the normal not of unit length; distance 0.02.
  const SupportPlane plane{.normal = {0.0f, 0.0f, 2.0f}, .offset = 2.0f, .distance = 0.02f};
  auto kept = RemoveSupportPlane(scene, plane, sensor);
  ASSERT_TRUE(kept) << kept.error().message;
  std::size_t can_kept = 0;
  for (std::size_t i = 0; i < kept->size(); ++i) {
    EXPECT_GT(kept->points[i].z(), -0.98f) << "nothing within 0.02 of the table or under it";
    can_kept += std::abs(std::hypot(kept->points[i].x(), kept->points[i].y()) - 0.5f) < 1e-3f ||
                        kept->points[i].z() > 0.999f
                    ? 1
                    : 0;
  }
  EXPECT_EQ(can_kept, kept->size()) << "every point kept is the can's";
  const auto off_the_table = static_cast<std::size_t>(
      std::ranges::count_if(can.points, [](const Eigen::Vector3f& p) { return p.z() > -0.98f; }));
  EXPECT_EQ(kept->size(), off_the_table) << "the can loses only its points at the table (its bottom, unseen)";
  ASSERT_TRUE(kept->HasNormals());
  // The same plane written the other way round, and the sensor on the other side, which keeps
  // what lies under the table instead.
  auto flipped = RemoveSupportPlane(scene, {.normal = {0.0f, 0.0f, -1.0f}, .offset = -1.0f, .distance = 0.02f}, sensor);
  ASSERT_TRUE(flipped);
  EXPECT_EQ(flipped->points, kept->points);
  auto below = RemoveSupportPlane(scene, plane, Eigen::Vector3f(0.0f, 0.0f, -5.0f));
  ASSERT_TRUE(below);
  EXPECT_EQ(below->size(), 20u) << "seen from under the table, only the points under it are left";
}

TEST(RemoveSupportPlane, RefusesABadPlaneAndASensorOnIt) {
  const Cloud can = test::MakeCylinder(200);
  const Eigen::Vector3f above(0.0f, 0.0f, 5.0f);
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  const std::pair<SupportPlane, const char*> bad[] = {
      {{.normal = {0.0f, 0.0f, 0.0f}, .offset = 1.0f, .distance = 0.01f}, "finite and non-zero"},
      {{.normal = {0.0f, nan, 1.0f}, .offset = 1.0f, .distance = 0.01f}, "finite and non-zero"},
      {{.normal = {0.0f, 0.0f, 1.0f}, .offset = inf, .distance = 0.01f}, "offset d is not finite"},
      {{.normal = {0.0f, 0.0f, 1.0f}, .offset = 1.0f, .distance = -0.01f}, "distance -0.01"},
      {{.normal = {0.0f, 0.0f, 1.0f}, .offset = 1.0f, .distance = nan}, "is not finite and >= 0"},
      {{.normal = {0.0f, 0.0f, 1.0f}, .offset = -4.99f, .distance = 0.02f}, "sensor lies within the distance"},
      {{.normal = {0.0f, 0.0f, 1.0f}, .offset = -2.0f, .distance = 0.02f}, "none of the 200 points"},
  };
  for (const auto& [plane, message] : bad) {
    test::ExpectError(RemoveSupportPlane(can, plane, above), ErrorCode::kInvalidArgument, message);
  }
  auto nothing = RemoveSupportPlane(can, {.normal = {0.0f, 0.0f, 1.0f}, .offset = 3.0f, .distance = 0.0f}, above);
  ASSERT_TRUE(nothing);
  EXPECT_EQ(nothing->points, can.points) << "a plane under everything takes nothing";
}

TEST(ReduceToBudget, SmallCloudsUnchangedAndBudgetZeroMeansOff) {
  const Cloud cloud = RandomCloud(50, 4);
  EXPECT_EQ(ReduceToBudget(cloud, {.max_points = 100})->points, cloud.points);
  EXPECT_EQ(ReduceToBudget(RandomCloud(500, 4), {.max_points = 0})->size(), 500u);
}

TEST(ReduceToBudget, FarthestPointHitsTheBudgetDeterministically) {
  const Cloud cloud = RandomCloud(30000, 5, true);
  BudgetParams params{.max_points = 1000};
  auto a = ReduceToBudget(cloud, params);
  auto b = ReduceToBudget(cloud, params);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->size(), 1000u);
  EXPECT_TRUE(a->HasNormals());
  EXPECT_EQ(a->points, b->points);
  params.seed = 9;
  EXPECT_NE(ReduceToBudget(cloud, params)->points, a->points);
}

TEST(ReduceToBudget, FarthestPointCoversThinParts) {
  // A dense blob plus a sparse far-away line: random sampling would nearly miss the line.
  Cloud cloud = RandomCloud(20000, 6);
  for (int i = 0; i < 40; ++i) cloud.points.emplace_back(10.0f + static_cast<float>(i) * 0.5f, 0.0f, 0.0f);
  auto out = ReduceToBudget(cloud, {.max_points = 200});
  ASSERT_TRUE(out);
  const auto far = std::count_if(out->points.begin(), out->points.end(), [](const auto& p) { return p.x() > 5; });
  EXPECT_GE(far, 30);
}

TEST(ReduceToBudget, VoxelGridFitsTheBudgetClosely) {
  const Cloud cloud = RandomCloud(50000, 7, true);
  auto out = ReduceToBudget(cloud, {.max_points = 2000, .method = BudgetMethod::kVoxelGrid});
  ASSERT_TRUE(out);
  EXPECT_LE(out->size(), 2000u);
  EXPECT_GE(out->size(), 1000u);  // the leaf search lands near the budget, not far below it
  EXPECT_TRUE(out->HasNormals());
}

TEST(ReduceToBudget, RejectsNonFinite) {
  Cloud cloud = RandomCloud(10, 8);
  cloud.points[0].x() = std::numeric_limits<float>::quiet_NaN();
  auto out = ReduceToBudget(cloud, {.max_points = 5});
  ASSERT_FALSE(out);
  EXPECT_EQ(out.error().code, ErrorCode::kInvalidArgument);
}

Mesh UnitSquare() {
  return Mesh{{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {{0, 1, 2}, {0, 2, 3}}};
}

TEST(SampleSurface, AreaWeightedAndUniform) {
  // Two triangles: one of area 0.5 (unit square half) and one of area 4.5 elsewhere.
  Mesh mesh{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {10, 0, 0}, {13, 0, 0}, {10, 3, 0}}, {{0, 1, 2}, {3, 4, 5}}};
  auto cloud = SampleSurface(mesh, {.num_points = 20000, .seed = 3});
  ASSERT_TRUE(cloud);
  const auto big = std::count_if(cloud->points.begin(), cloud->points.end(), [](const auto& p) { return p.x() >= 10; });
  EXPECT_NEAR(static_cast<double>(big) / 20000.0, 0.9, 0.01);
  // Uniform within the unit square: each quadrant about a quarter.
  auto square = SampleSurface(UnitSquare(), {.num_points = 20000, .seed = 4});
  ASSERT_TRUE(square);
  int quadrant[4] = {0, 0, 0, 0};
  for (const auto& p : square->points) ++quadrant[(p.x() > 0.5f ? 1 : 0) + (p.y() > 0.5f ? 2 : 0)];
  for (int q : quadrant) EXPECT_NEAR(q / 20000.0, 0.25, 0.015);
  for (const auto& n : square->normals) EXPECT_NEAR(n.z(), 1.0f, 1e-6f);
}

TEST(SampleSurface, RejectsBadMeshes) {
  EXPECT_EQ(SampleSurface(Mesh{}).error().code, ErrorCode::kInvalidArgument);
  Mesh out_of_range = UnitSquare();
  out_of_range.triangles.push_back({0, 1, 7});
  EXPECT_NE(SampleSurface(out_of_range).error().message.find("vertex 7"), std::string::npos);
  Mesh degenerate{{{0, 0, 0}, {1, 1, 1}, {2, 2, 2}}, {{0, 1, 2}}};
  EXPECT_NE(SampleSurface(degenerate).error().message.find("zero"), std::string::npos);
  Mesh nan = UnitSquare();
  nan.vertices[2].x() = std::numeric_limits<float>::quiet_NaN();
  EXPECT_FALSE(SampleSurface(nan));
  EXPECT_FALSE(SampleSurface(UnitSquare(), {.num_points = 0}));
}

TEST(ReduceToBudget, ThinningToADistanceGivesOneDensityWhateverTheInputs) {
  // Two samplings of one sphere, 8000 and 3000 points: thinned to one minimum distance they
  // come out at nearly the same count, every pair at least that far apart.
  const float min_distance = 0.12f;
  const Cloud dense = test::MakeSphere(8000);
  const Cloud sparse = test::MakeSphere(3000);
  const BudgetParams params{.max_points = 4000};
  const Cloud a = ReduceToBudget(dense, params, min_distance).value();
  const Cloud b = ReduceToBudget(sparse, params, min_distance).value();
  EXPECT_LT(a.size(), 3000u);
  EXPECT_NEAR(static_cast<double>(a.size()) / static_cast<double>(b.size()), 1.0, 0.1);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = i + 1; j < a.size(); ++j) ASSERT_GE((a.points[i] - a.points[j]).norm(), min_distance * 0.999f);
  }
  // The budget still caps, and a cloud already sparser than the distance is kept whole.
  EXPECT_EQ(ReduceToBudget(dense, {.max_points = 100}, min_distance)->size(), 100u);
  EXPECT_EQ(ReduceToBudget(test::MakeSphere(50), params, min_distance)->size(), 50u);
  EXPECT_EQ(ReduceToBudget(dense, {.max_points = 0}, min_distance)->size(), a.size());
  EXPECT_FALSE(ReduceToBudget(dense, params, -1.0f));
  EXPECT_FALSE(ReduceToBudget(dense, params, std::numeric_limits<float>::quiet_NaN()));
}

// ---- Bounded work whatever the distribution (issue 14) --------------------------------------------

// The number of times the budget stage asks whether to stop: once before every voxel pass and
// every 64 farthest points, so it bounds the passes without timing anything.
struct CountingStop {
  int calls = 0;
  StopCheck Check() {
    return [this]() -> Status {
      ++calls;
      return {};
    };
  }
};

// 28^3 clumps of identical points on a lattice, and the probe the seed will draw all at one spot:
// the first guess is as fine as the grid allows and no leaf short of the clumps' spacing merges
// them, so the passes cannot fit 16384 voxels and the random fallback answers.
Cloud ClumpsAroundTheProbe(const BudgetParams& params) {
  Cloud cloud;
  for (int copy = 0; copy < 4; ++copy)
    for (int x = 0; x < 28; ++x)
      for (int y = 0; y < 28; ++y)
        for (int z = 0; z < 28; ++z) {
          cloud.points.emplace_back(static_cast<float>(x) / 27.0f, static_cast<float>(y) / 27.0f,
                                    static_cast<float>(z) / 27.0f);
        }
  for (std::size_t i : internal::BudgetProbe(cloud.size(), params)) cloud.points[i] = {0.5f, 0.5f, 0.5f};
  return cloud;
}

TEST(ReduceToBudget, AdversarialCloudsTakeABoundedNumberOfPasses) {
  const BudgetParams params;  // 2048 points from a pool of 16384 voxels
  std::vector<std::pair<const char*, Cloud>> cases;
  cases.emplace_back("uniform", RandomCloud(200000, 30));
  Cloud spot = RandomCloud(40000, 31);
  spot.points.resize(200000, Eigen::Vector3f(0.5f, 0.5f, 0.5f));
  cases.emplace_back("spot", std::move(spot));
  Cloud probe = RandomCloud(200000, 32);
  for (std::size_t i : internal::BudgetProbe(probe.size(), params)) probe.points[i] = {0.5f, 0.5f, 0.5f};
  cases.emplace_back("around the probe", std::move(probe));
  cases.emplace_back("clumps", ClumpsAroundTheProbe(params));
  for (const auto& [name, cloud] : cases) {
    CountingStop stop;
    auto out = ReduceToBudget(cloud, params, 0.0f, stop.Check());
    ASSERT_TRUE(out) << name << ": " << out.error().message;
    EXPECT_LE(out->size(), params.max_points) << name;
    EXPECT_GE(out->size(), 100u) << name;
    EXPECT_LE(stop.calls, kMaxGridPasses + static_cast<int>(params.max_points) / 64) << name;
    auto again = ReduceToBudget(cloud, params, 0.0f);
    ASSERT_TRUE(again);
    EXPECT_EQ(again->points, out->points) << name << ": not deterministic";
  }
}

TEST(ReduceToBudget, AStopCheckEndsTheStage) {
  const Cloud cloud = RandomCloud(100000, 33);
  int calls = 0;
  const StopCheck stop = [&calls]() -> Status {
    if (++calls == 2) return MakeError(ErrorCode::kDeadlineExceeded, "deadline");
    return {};
  };
  auto out = ReduceToBudget(cloud, {}, 0.0f, stop);
  ASSERT_FALSE(out);
  EXPECT_EQ(out.error().code, ErrorCode::kDeadlineExceeded);
  EXPECT_EQ(calls, 2);
}

TEST(ReduceToBudget, HugeExtentsAndOutliersNeedNoOverflowingKeys) {
  // All points identical but one 10^30 away (and one at -10^30): a grid of int keys over that
  // box overflows; the stage must still answer within its budget.
  for (float far : {1e30f, 3e38f}) {
    Cloud cloud = RandomCloud(30000, 34);
    for (auto& p : cloud.points) p *= 1e-6f;
    cloud.points[5] = {far, far, -far};
    cloud.points[7] = {-far, 0.0f, far};
    auto out = ReduceToBudget(cloud, {.max_points = 500});
    ASSERT_TRUE(out) << out.error().message;
    EXPECT_LE(out->size(), 500u);
    auto voxel = ReduceToBudget(cloud, {.max_points = 500, .method = BudgetMethod::kVoxelGrid});
    ASSERT_TRUE(voxel) << voxel.error().message;
    EXPECT_LE(voxel->size(), 500u);
    for (const auto& p : voxel->points) EXPECT_TRUE(p.allFinite());
  }
}

TEST(ReduceToBudget, TheVoxelGridFallbackKeepsTheBudgetAndItsNormals) {
  BudgetParams params{.max_points = 2048, .method = BudgetMethod::kVoxelGrid};
  Cloud cloud = ClumpsAroundTheProbe(params);
  cloud.normals.assign(cloud.size(), Eigen::Vector3f(0.0f, 0.0f, 1.0f));
  CountingStop stop;
  auto out = ReduceToBudget(cloud, params, 0.0f, stop.Check());
  ASSERT_TRUE(out) << out.error().message;
  EXPECT_LE(out->size(), 2048u);
  EXPECT_GE(out->size(), 1000u);
  EXPECT_TRUE(out->HasNormals());
  EXPECT_EQ(stop.calls, kMaxGridPasses);  // every pass ran, none fitted: the fallback answered
}

}  // namespace
}  // namespace gsh

namespace gsh {
namespace {

TEST(SelectPoints, TakesTheIndexedPointsWithTheirNormalsInOrder) {
  const Cloud sphere = test::MakeSphere(50);
  const std::vector<int> indices = {7, 3, 3, 49};
  const Cloud picked = SelectPoints<int>(sphere, indices);
  ASSERT_EQ(picked.size(), 4u);
  ASSERT_TRUE(picked.HasNormals());
  for (std::size_t i = 0; i < indices.size(); ++i) {
    EXPECT_EQ(picked.points[i], sphere.points[static_cast<std::size_t>(indices[i])]);
    EXPECT_EQ(picked.normals[i], sphere.normals[static_cast<std::size_t>(indices[i])]);
  }
  Cloud bare;
  bare.points = sphere.points;
  EXPECT_FALSE(SelectPoints<std::size_t>(bare, std::vector<std::size_t>{1, 2}).HasNormals());
  EXPECT_TRUE(SelectPoints<std::size_t>(sphere, std::vector<std::size_t>{}).points.empty());
}

TEST(RandomSubset, KeepsOrderAndNormalsAndIsDeterministic) {
  const Cloud sphere = test::MakeSphere(5000);
  const Cloud a = RandomSubset(sphere, 1000, 7);
  ASSERT_EQ(a.size(), 1000u);
  ASSERT_TRUE(a.HasNormals());
  const Cloud b = RandomSubset(sphere, 1000, 7);
  EXPECT_EQ(a.points, b.points);
  EXPECT_NE(a.points, RandomSubset(sphere, 1000, 8).points);
  // In input order, each point with its own normal, no point twice.
  std::size_t next = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    while (next < sphere.size() && sphere.points[next] != a.points[i]) ++next;
    ASSERT_LT(next, sphere.size()) << "point " << i << " out of order or not in the cloud";
    EXPECT_EQ(a.normals[i], sphere.normals[next]);
    ++next;
  }
  EXPECT_EQ(RandomSubset(sphere, 5000, 1).points, sphere.points);
  EXPECT_EQ(RandomSubset(sphere, 9000, 1).points, sphere.points);
  EXPECT_EQ(RandomSubset(sphere, 0, 1).size(), 0u);
}

// A surface with sparse points behind its rim, as a depth camera's flying pixels: every one of
// them goes, and no point of the surface.
TEST(RemoveSparseOutliers, DropsFlyingPixelsBehindASurfaceAndKeepsTheSurface) {
  const Cloud surface = test::MakePlanePatch(3000, 1.0f, 1.0f, 7);
  Cloud cloud = surface;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> along(-0.5f, 0.5f), depth(0.15f, 0.45f);
  for (int i = 0; i < 40; ++i) {  // 1.3%, scattered over a 0.3-deep veil behind one edge
    cloud.points.emplace_back(0.5f, along(rng), -depth(rng));
    cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  auto kept = RemoveSparseOutliers(cloud);
  ASSERT_TRUE(kept) << kept.error().message;
  ASSERT_EQ(kept->size(), surface.size());
  for (std::size_t i = 0; i < surface.size(); ++i) {
    ASSERT_EQ(kept->points[i], surface.points[i]);
    ASSERT_EQ(kept->normals[i], surface.normals[i]);
  }
}

// Clean samplings of closed and open surfaces, uneven ones included, lose nothing or next to
// nothing: the stage is safe to run on every cloud, training and queries alike.
TEST(RemoveSparseOutliers, CleanSurfacesKeepTheirPoints) {
  const std::vector<Cloud> clouds = {test::MakeSphere(2000), test::MakeCylinder(4000), test::MakeTorus(3000),
                                     test::MakeBoxSurface(2500), test::MakeEllipsoidView(2000),
                                     test::MakePlanePatch(500)};
  for (const Cloud& cloud : clouds) {
    auto kept = RemoveSparseOutliers(cloud);
    ASSERT_TRUE(kept) << kept.error().message;
    EXPECT_GE(kept->size(), cloud.size() - cloud.size() / 200) << cloud.size() << " points";
  }
}

TEST(RemoveSparseOutliers, OffTinyAndCoincidentCloudsComeBackAsTheyAre) {
  Cloud cloud = test::MakePlanePatch(400);
  cloud.points.emplace_back(10.0f, 10.0f, 10.0f);
  cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  OutlierParams off;
  off.distance_ratio = 0.0f;
  auto same = RemoveSparseOutliers(cloud, off);
  ASSERT_TRUE(same);
  EXPECT_EQ(same->size(), cloud.size());
  auto filtered = RemoveSparseOutliers(cloud);
  ASSERT_TRUE(filtered);
  EXPECT_EQ(filtered->size(), cloud.size() - 1);  // the far point
  const Cloud tiny = test::MakeLine(8);
  auto tiny_kept = RemoveSparseOutliers(tiny);
  ASSERT_TRUE(tiny_kept);
  EXPECT_EQ(tiny_kept->size(), tiny.size());
  Cloud coincident;
  for (int i = 0; i < 100; ++i) coincident.points.emplace_back(1.0f, 2.0f, 3.0f);
  coincident.points.emplace_back(5.0f, 2.0f, 3.0f);
  auto coincident_kept = RemoveSparseOutliers(coincident);
  ASSERT_TRUE(coincident_kept);
  EXPECT_EQ(coincident_kept->size(), coincident.size());  // two distinct points: nothing to measure against
}

// Copies of a point count once: a surface sampled twice over keeps every point, and a pile of
// copies far from the surface is as sparse as one point there.
TEST(RemoveSparseOutliers, CopiesOfAPointCountOnce) {
  const Cloud surface = test::MakePlanePatch(1000, 1.0f, 1.0f, 5);
  Cloud cloud = surface;
  cloud.points.insert(cloud.points.end(), surface.points.begin(), surface.points.end());
  cloud.normals.insert(cloud.normals.end(), surface.normals.begin(), surface.normals.end());
  for (int i = 0; i < 500; ++i) {
    cloud.points.emplace_back(3.0f, 3.0f, 3.0f);
    cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  auto kept = RemoveSparseOutliers(cloud);
  ASSERT_TRUE(kept) << kept.error().message;
  EXPECT_EQ(kept->size(), 2 * surface.size());
  for (const Eigen::Vector3f& p : kept->points) ASSERT_LT(p.norm(), 1.0f);
}

// A large cloud is first cut to a random subset: the work is bounded, the same every call.
TEST(RemoveSparseOutliers, LargeCloudsAreBoundedAndDeterministic) {
  const Cloud cloud = test::MakeCylinder(50000);
  OutlierParams params;
  params.max_points = 5000;
  auto a = RemoveSparseOutliers(cloud, params);
  auto b = RemoveSparseOutliers(cloud, params);
  ASSERT_TRUE(a && b);
  EXPECT_LE(a->size(), 5000u);
  EXPECT_GE(a->size(), 4950u);
  EXPECT_EQ(a->points, b->points);
  int calls = 0;
  const StopCheck stop = [&calls]() -> Status {
    if (++calls == 1) return MakeError(ErrorCode::kDeadlineExceeded, "deadline");
    return {};
  };
  test::ExpectError(RemoveSparseOutliers(cloud, params, stop), ErrorCode::kDeadlineExceeded);
}

// The subset follows from the cloud, not from a public seed: a cloud whose points at a fixed
// seed's subset all sit at one spot still gives a subset of its surface.
TEST(RemoveSparseOutliers, NoCloudCanBeBuiltAroundTheSubset) {
  Cloud cloud = test::MakePlanePatch(5000, 1.0f, 1.0f, 9);
  OutlierParams params;
  params.max_points = 1000;
  for (std::uint64_t seed : {0u, 1u, 2u}) {
    const Cloud chosen = RandomSubset(cloud, params.max_points, seed);
    for (Eigen::Vector3f& p : cloud.points) {
      if (std::find(chosen.points.begin(), chosen.points.end(), p) != chosen.points.end()) p = {0.25f, 0.25f, 0.0f};
    }
  }
  auto kept = RemoveSparseOutliers(cloud, params);
  ASSERT_TRUE(kept) << kept.error().message;
  const auto at_spot = std::count(kept->points.begin(), kept->points.end(), Eigen::Vector3f(0.25f, 0.25f, 0.0f));
  EXPECT_GE(kept->size() - static_cast<std::size_t>(at_spot), 400u);  // about 1000 x 2/3 of the points
}

// The kd-tree's neighbour distances are exact: equal, to the bit, to a brute-force search that
// sums the same squared distances in the same order, on layouts that stress a kd-tree (a lattice
// full of equal distances and split values, clumps far apart, a thin line) and for every k.
TEST(RemoveSparseOutliers, NeighbourDistancesMatchABruteForceSearch) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  std::vector<std::vector<Eigen::Vector3f>> layouts(3);
  for (int i = 0; i < 1500; ++i) layouts[0].emplace_back(unit(rng), unit(rng), unit(rng));
  for (int x = 0; x < 12; ++x) {
    for (int y = 0; y < 12; ++y) {
      for (int z = 0; z < 8; ++z) {
        layouts[1].emplace_back(0.1f * static_cast<float>(x), 0.1f * static_cast<float>(y),
                                0.1f * static_cast<float>(z));
      }
    }
  }
  for (int i = 0; i < 900; ++i) {
    const float far = i % 3 == 0 ? 50.0f : 0.0f;
    const float line = i < 300 ? 0.002f * static_cast<float>(i) : 0.0f;
    layouts[2].emplace_back(far + 0.01f * unit(rng), 0.01f * unit(rng), line);
  }
  for (const auto& points : layouts) {
    for (std::size_t k : {1u, 8u, 64u}) {
      auto tree = internal::MeanNeighbourDistances(points, k);
      ASSERT_TRUE(tree) << tree.error().message;
      ASSERT_EQ(tree->size(), points.size());
      for (std::size_t q = 0; q < points.size(); ++q) {
        std::vector<float> d;
        for (const Eigen::Vector3f& p : points) {
          const Eigen::Vector3f diff = points[q] - p;
          float s = 0.0f;
          s += diff.x() * diff.x();
          s += diff.y() * diff.y();
          s += diff.z() * diff.z();
          d.push_back(s);
        }
        std::sort(d.begin(), d.end());
        double sum = 0.0;
        for (std::size_t j = 0; j <= k; ++j) sum += std::sqrt(static_cast<double>(d[j]));
        ASSERT_EQ((*tree)[q], static_cast<float>(sum / static_cast<double>(k))) << "point " << q << ", k " << k;
      }
    }
  }
  test::ExpectError(internal::MeanNeighbourDistances(layouts[0], 65), ErrorCode::kInvalidArgument, "over 64");
}

TEST(RemoveSparseOutliers, RefusesBadParams) {
  const Cloud cloud = test::MakeSphere(200);
  for (float ratio : {-1.0f, 1.0f, 1000.0f, std::numeric_limits<float>::quiet_NaN()}) {
    OutlierParams params;
    params.distance_ratio = ratio;
    test::ExpectError(RemoveSparseOutliers(cloud, params), ErrorCode::kInvalidArgument, "distance_ratio");
  }
  for (int k : {0, 65}) {
    OutlierParams params;
    params.neighbours = k;
    test::ExpectError(RemoveSparseOutliers(cloud, params), ErrorCode::kInvalidArgument, "neighbours");
  }
  for (std::size_t m : {std::size_t{10}, std::size_t{1} << 21}) {
    OutlierParams params;
    params.max_points = m;
    test::ExpectError(RemoveSparseOutliers(cloud, params), ErrorCode::kInvalidArgument, "max_points");
  }
}

// A non-finite coordinate is refused by name (the sorts inside would be undefined on a NaN);
// with the stage off the cloud passes through untouched, as every other cloud does.
TEST(RemoveSparseOutliers, RefusesNonFiniteCoordinates) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    Cloud cloud = test::MakeSphere(200);
    cloud.points[17].y() = bad;
    test::ExpectError(RemoveSparseOutliers(cloud), ErrorCode::kInvalidArgument, "point 17 has a non-finite");
    OutlierParams off;
    off.distance_ratio = 0.0f;
    auto same = RemoveSparseOutliers(cloud, off);
    ASSERT_TRUE(same);
    EXPECT_EQ(same->size(), cloud.size());
  }
}

}  // namespace
}  // namespace gsh
