#include "gsh/views.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <initializer_list>
#include <limits>
#include <numbers>
#include <set>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "gsh/features.h"
#include "support/expect_error.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

constexpr int kPoints = 8000;

std::vector<char> Mask(const std::vector<int>& indices, std::size_t n) {
  std::vector<char> mask(n, 0);
  for (int i : indices) mask[static_cast<std::size_t>(i)] = 1;
  return mask;
}

std::vector<int> Visible(const Cloud& cloud, const Eigen::Vector3f& camera, const HprParams& params = {}) {
  auto visible = HiddenPointRemoval(cloud, camera, params);
  EXPECT_TRUE(visible) << visible.error().message;
  return visible ? *visible : std::vector<int>{};
}

Eigen::Vector3f Camera(const Cloud& cloud, const Viewpoint& viewpoint, const ViewParams& params = {}) {
  auto camera = CameraPosition(cloud, viewpoint, params);
  EXPECT_TRUE(camera) << camera.error().message;
  return camera ? *camera : Eigen::Vector3f::Zero();
}

// Exact visibility on MakeTorus's torus (major 1, minor 0.3): p faces the camera and the segment
// camera -> p stays outside the solid torus until p.
bool TorusVisible(const Eigen::Vector3f& camera, const Eigen::Vector3f& point, const Eigen::Vector3f& normal) {
  if (normal.dot(camera - point) <= 0.0f) return false;
  const Eigen::Vector3d c = camera.cast<double>();
  const Eigen::Vector3d q = point.cast<double>();
  constexpr int kSteps = 2000;
  for (int k = 0; k < kSteps; ++k) {
    const Eigen::Vector3d x = c + (static_cast<double>(k) / kSteps) * (q - c);
    if ((q - x).norm() < 0.02) break;
    const double radial = std::hypot(x.x(), x.y()) - 1.0;
    if (radial * radial + x.z() * x.z() < 0.09) return false;
  }
  return true;
}

TEST(PaperViewpoints, AreTheEightOfSectionVA) {
  const std::vector<Viewpoint> views = PaperViewpoints();
  ASSERT_EQ(views.size(), 8u);
  for (std::size_t i = 0; i < views.size(); ++i) {
    EXPECT_EQ(views[i].elevation_deg, i < 4 ? 30.0f : 60.0f);
    EXPECT_EQ(views[i].azimuth_deg, 90.0f * static_cast<float>(i % 4));
  }
}

TEST(RingViewpoints, AreFourAzimuthsPerElevationInTheOrderGiven) {
  const std::vector<float> elevations = {0.0f, -30.0f, 60.0f};
  const std::vector<Viewpoint> views = RingViewpoints(elevations);
  ASSERT_EQ(views.size(), 12u);
  for (std::size_t i = 0; i < views.size(); ++i) {
    EXPECT_EQ(views[i].elevation_deg, elevations[i / 4]);
    EXPECT_EQ(views[i].azimuth_deg, 90.0f * static_cast<float>(i % 4));
  }
  const std::vector<Viewpoint> paper = RingViewpoints(kPaperViewElevations);
  const std::vector<Viewpoint> expected = PaperViewpoints();
  ASSERT_EQ(paper.size(), expected.size());
  for (std::size_t i = 0; i < paper.size(); ++i) {
    EXPECT_EQ(paper[i].elevation_deg, expected[i].elevation_deg);
    EXPECT_EQ(paper[i].azimuth_deg, expected[i].azimuth_deg);
  }
}

TEST(RingViewpoints, IndexOfViewpointMatchesElevationAndAzimuthExactly) {
  const std::vector<float> train = {0.0f, 30.0f, 60.0f};
  const std::vector<Viewpoint> ring = RingViewpoints(train);
  EXPECT_EQ(IndexOfViewpoint(ring, {30.0f, 0.0f}), 4);
  EXPECT_EQ(IndexOfViewpoint(ring, {60.0f, 270.0f}), 11);
  EXPECT_EQ(IndexOfViewpoint(ring, {0.0f, 90.0f}), 1);
  EXPECT_EQ(IndexOfViewpoint(ring, {-30.0f, 0.0f}), -1);   // elevation not in the set
  EXPECT_EQ(IndexOfViewpoint(ring, {30.0f, 45.0f}), -1);   // azimuth not in the set
  EXPECT_EQ(IndexOfViewpoint(ring, {30.001f, 0.0f}), -1);  // exact, not nearest
  EXPECT_EQ(IndexOfViewpoint({}, {30.0f, 0.0f}), -1);
  const std::vector<Viewpoint> twice = {{10.0f, 0.0f}, {20.0f, 0.0f}, {10.0f, 0.0f}};
  EXPECT_EQ(IndexOfViewpoint(twice, {10.0f, 0.0f}), 0);  // the first
}

TEST(RingViewpoints, ElevationsAreValidatedWithAMessage) {
  EXPECT_TRUE(ValidateViewElevations(std::vector<float>{0.0f, 30.0f, 60.0f}));
  EXPECT_TRUE(ValidateViewElevations(std::vector<float>{-89.0f, 89.0f}));
  const auto expect_refused = [](const std::vector<float>& e, std::string_view fragment) {
    test::ExpectError(ValidateViewElevations(e), ErrorCode::kInvalidArgument, fragment);
  };
  expect_refused({}, "1 to 8");
  expect_refused(std::vector<float>(9, 0.0f), "not 9");
  expect_refused({30.0f, 90.0f}, "90 outside (-90, 90)");
  expect_refused({-90.0f}, "outside");
  expect_refused({std::nanf("")}, "outside");
  expect_refused({30.0f, 0.0f, 30.0f}, "30 given twice");
}

TEST(AzimuthReference, IsTheLeastAlignedAxisMadeOrthogonal) {
  EXPECT_TRUE(AzimuthReference(Eigen::Vector3f::UnitZ()).isApprox(Eigen::Vector3f::UnitX()));
  EXPECT_TRUE(AzimuthReference(Eigen::Vector3f::UnitY()).isApprox(Eigen::Vector3f::UnitX()));
  EXPECT_TRUE(AzimuthReference(Eigen::Vector3f::UnitX()).isApprox(Eigen::Vector3f::UnitY()));
  const Eigen::Vector3f up = Eigen::Vector3f(1.0f, 2.0f, 3.0f);
  const Eigen::Vector3f ref = AzimuthReference(up);
  EXPECT_NEAR(ref.norm(), 1.0f, 1e-6f);
  EXPECT_NEAR(ref.dot(up), 0.0f, 1e-6f);
}

TEST(CameraPosition, SitsOnTheSphereAroundTheBoxCentre) {
  // Box centre (1, 2, 3) with points off-centre, so the centroid differs from it.
  Cloud cloud = test::MakeBoxSurface(500, Eigen::Vector3f(2.0f, 1.0f, 1.0f));
  for (auto& p : cloud.points) p += Eigen::Vector3f(1.0f, 2.0f, 3.0f);
  cloud.points.push_back(Eigen::Vector3f(0.5f, 2.0f, 3.0f));  // inside: moves the centroid only
  Eigen::Vector3f lo = cloud.points[0], hi = cloud.points[0];
  for (const auto& p : cloud.points) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Vector3f centre = 0.5f * (lo + hi);
  float radius = 0.0f;
  for (const auto& p : cloud.points) radius = std::max(radius, (p - centre).norm());

  ViewParams params;
  params.distance_factor = 4.0f;
  const Eigen::Vector3f camera = Camera(cloud, {30.0f, 90.0f}, params);
  const Eigen::Vector3f offset = camera - centre;
  EXPECT_NEAR(offset.norm(), 4.0f * radius, 1e-4f);
  EXPECT_NEAR(offset.z() / offset.norm(), 0.5f, 1e-5f);  // sin 30: elevation above the xy plane
  EXPECT_NEAR(offset.x(), 0.0f, 1e-4f);                   // azimuth 90 from +x is +y
  EXPECT_GT(offset.y(), 0.0f);

  params.up = Eigen::Vector3f::UnitY();
  const Eigen::Vector3f top = Camera(cloud, {90.0f, 0.0f}, params) - centre;
  EXPECT_TRUE(top.normalized().isApprox(Eigen::Vector3f::UnitY(), 1e-5f));
  const Eigen::Vector3f side = Camera(cloud, {0.0f, 90.0f}, params) - centre;
  EXPECT_TRUE(side.normalized().isApprox(-Eigen::Vector3f::UnitZ(), 1e-5f));  // up y: 90 is y x x = -z
}

TEST(CameraPosition, MovesWithTheObject) {
  const Cloud cloud = test::MakeTorus(1000);
  const Cloud moved = test::Transformed(cloud, Eigen::Matrix3f::Identity(), Eigen::Vector3f(10, -5, 2), 3.0f);
  for (const Viewpoint& viewpoint : PaperViewpoints()) {
    const Eigen::Vector3f expected = 3.0f * Camera(cloud, viewpoint) + Eigen::Vector3f(10, -5, 2);
    EXPECT_TRUE(Camera(moved, viewpoint).isApprox(expected, 1e-5f));
  }
}

TEST(HiddenPointRemoval, SeesTheNearHalfOfASphereFromFarAway) {
  const Cloud sphere = test::MakeSphere(kPoints, 1.0f);
  ViewParams params;
  params.distance_factor = 1000.0f;
  const Eigen::Vector3f camera = Camera(sphere, {30.0f, 20.0f}, params);
  const Eigen::Vector3f towards = camera.normalized();
  const std::vector<int> visible = Visible(sphere, camera, params.hpr);
  const double fraction = static_cast<double>(visible.size()) / kPoints;
  EXPECT_GT(fraction, 0.47);
  EXPECT_LT(fraction, 0.53);
  EXPECT_TRUE(std::is_sorted(visible.begin(), visible.end()));
  const std::vector<char> mask = Mask(visible, sphere.size());
  for (std::size_t i = 0; i < sphere.size(); ++i) {
    const float facing = sphere.points[i].dot(towards);  // cosine to the camera direction
    if (mask[i]) {
      EXPECT_GT(facing, -0.1f) << "visible point " << i << " faces away";
    }
    if (facing < -0.1f) {
      EXPECT_FALSE(mask[i]) << "far-side point " << i;
    }
    if (facing > 0.1f) {
      EXPECT_TRUE(mask[i]) << "near-side point " << i << " hidden";
    }
  }
}

TEST(HiddenPointRemoval, MatchesTheExactCapOfANearbySphere) {
  // From distance d the visible cap is cos(angle) > r / d: (1 - r/d) / 2 of the sphere (40% at 5).
  const Cloud sphere = test::MakeSphere(kPoints, 2.0f, Eigen::Vector3f(1, 2, 3));
  const Eigen::Vector3f centre(1, 2, 3);
  const Eigen::Vector3f camera = Camera(sphere, {60.0f, 200.0f});
  const Eigen::Vector3f towards = (camera - centre).normalized();
  const float cutoff = 2.0f / (camera - centre).norm();
  const std::vector<char> mask = Mask(Visible(sphere, camera), sphere.size());
  int wrong = 0;
  for (std::size_t i = 0; i < sphere.size(); ++i) {
    const float facing = (sphere.points[i] - centre).normalized().dot(towards);
    if (facing > cutoff + 0.05f) {
      EXPECT_TRUE(mask[i]) << i;
    }
    if (facing < cutoff - 0.1f) {
      EXPECT_FALSE(mask[i]) << i;
    }
    wrong += (facing > cutoff) != (mask[i] != 0);
  }
  EXPECT_LT(wrong, kPoints / 50);  // only a thin rim at the silhouette
}

TEST(HiddenPointRemoval, HidesTheFacesOfABoxThatPointAway) {
  const Cloud box = test::MakeBoxSurface(kPoints);
  const Eigen::Vector3f camera = Camera(box, {30.0f, 20.0f});  // sees +x, +y, +z
  const std::vector<char> mask = Mask(Visible(box, camera), box.size());
  const Eigen::Vector3f half = Eigen::Vector3f(1.0f, 0.6f, 0.4f) / 2.0f;
  int far_face = 0, near_face = 0, near_visible = 0;
  for (std::size_t i = 0; i < box.size(); ++i) {
    const Eigen::Vector3f& p = box.points[i];
    const Eigen::Vector3f& n = box.normals[i];
    // Away from the edges, where the silhouette rim is.
    const Eigen::Vector3f margin = half - p.cwiseAbs();
    const bool interior = (margin.array() > 0.03f || n.cwiseAbs().array() > 0.5f).all();
    if (!interior) continue;
    if (n.dot(camera - p) < 0.0f) {
      ++far_face;
      EXPECT_FALSE(mask[i]) << "point " << i << " on a face pointing away";
    } else {
      ++near_face;
      near_visible += mask[i];
    }
  }
  EXPECT_GT(far_face, kPoints / 3);
  EXPECT_GE(near_visible, near_face * 99 / 100);  // a plane seen from one side is all visible
}

TEST(HiddenPointRemoval, HidesTheInnerFarPartOfATorusSeenFromTheSide) {
  const Cloud torus = test::MakeTorus(kPoints);
  const Eigen::Vector3f camera = Camera(torus, {0.0f, 0.0f});  // on the +x axis
  const std::vector<char> mask = Mask(Visible(torus, camera), torus.size());
  int inner_far = 0, inner_far_visible = 0, truth = 0, agree = 0;
  for (std::size_t i = 0; i < torus.size(); ++i) {
    const Eigen::Vector3f& p = torus.points[i];
    const Eigen::Vector3f& n = torus.normals[i];
    // The far tube's inner wall faces the camera through the hole but lies behind the near tube.
    if (p.x() < -0.2f && std::hypot(p.x(), p.y()) < 1.0f && n.dot(camera - p) > 0.0f) {
      ++inner_far;
      inner_far_visible += mask[i];
    }
    const bool visible = TorusVisible(camera, p, n);
    truth += visible;
    agree += visible == (mask[i] != 0);
  }
  EXPECT_GT(inner_far, 200);
  EXPECT_LE(inner_far_visible, inner_far / 50);
  EXPECT_GT(truth, kPoints / 5);
  EXPECT_GT(agree, kPoints * 97 / 100);  // against ray casting: only silhouette rims differ
}

TEST(HiddenPointRemoval, SeesIntoTheTorusHoleFromAbove) {
  // At the paper's 60 degrees the inner wall of the far side shows through the hole: a
  // concavity HPR must not drop wholesale (what a too-small gamma does).
  const Cloud torus = test::MakeTorus(kPoints);
  const Eigen::Vector3f camera = Camera(torus, {60.0f, 0.0f});
  const std::vector<char> mask = Mask(Visible(torus, camera), torus.size());
  int truth = 0, found = 0, wrong = 0;
  for (std::size_t i = 0; i < torus.size(); ++i) {
    const bool visible = TorusVisible(camera, torus.points[i], torus.normals[i]);
    const bool inner_far = torus.points[i].x() < -0.2f && std::hypot(torus.points[i].x(), torus.points[i].y()) < 1.0f;
    if (visible && inner_far) {
      ++truth;
      found += mask[i];
    }
    wrong += visible != (mask[i] != 0);
  }
  EXPECT_GT(truth, 200);
  EXPECT_GT(found, truth * 9 / 10);
  EXPECT_LT(wrong, kPoints / 25);
}

TEST(RenderPaperViews, GiveEightDifferentViewsCoveringMostOfASphere) {
  const Cloud sphere = test::MakeSphere(kPoints);
  std::set<std::vector<int>> distinct;
  std::vector<char> covered(sphere.size(), 0);
  for (const Viewpoint& viewpoint : PaperViewpoints()) {
    const std::vector<int> visible = Visible(sphere, Camera(sphere, viewpoint));
    EXPECT_GT(visible.size(), kPoints / 3);
    for (int i : visible) covered[static_cast<std::size_t>(i)] = 1;
    distinct.insert(visible);
  }
  EXPECT_EQ(distinct.size(), 8u);
  // Each camera sees a cap of half-angle acos(1/5) = 78 degrees around elevations 30 and 60:
  // all but the bottom, about 13% of the sphere.
  const auto union_size = std::count(covered.begin(), covered.end(), 1);
  EXPECT_GT(union_size, kPoints * 8 / 10);
  EXPECT_LT(union_size, kPoints * 95 / 100);

  auto views = RenderPaperViews(sphere);
  ASSERT_TRUE(views) << views.error().message;
  ASSERT_EQ(views->size(), 8u);
  for (std::size_t k = 0; k < views->size(); ++k) {
    auto one = RenderPartialView(sphere, PaperViewpoints()[k]);
    ASSERT_TRUE(one);
    EXPECT_EQ((*views)[k].points, one->points);
  }
}

TEST(RenderPartialView, KeepsTheVisiblePointsWithTheirNormals) {
  const Cloud torus = test::MakeTorus(2000);
  const Viewpoint viewpoint{30.0f, 90.0f};
  const std::vector<int> visible = Visible(torus, Camera(torus, viewpoint));
  auto view = RenderPartialView(torus, viewpoint);
  ASSERT_TRUE(view) << view.error().message;
  ASSERT_EQ(view->size(), visible.size());
  ASSERT_TRUE(view->HasNormals());
  for (std::size_t k = 0; k < visible.size(); ++k) {
    EXPECT_EQ(view->points[k], torus.points[static_cast<std::size_t>(visible[k])]);
    EXPECT_EQ(view->normals[k], torus.normals[static_cast<std::size_t>(visible[k])]);
  }
  Cloud bare = torus;
  bare.normals.clear();
  auto bare_view = RenderPartialView(bare, viewpoint);
  ASSERT_TRUE(bare_view);
  EXPECT_EQ(bare_view->points, view->points);
  EXPECT_TRUE(bare_view->normals.empty());
}

TEST(RenderPartialView, InTheSensorFrameTheCameraIsTheOrigin) {
  const Cloud torus = test::MakeTorus(2000);
  const Viewpoint viewpoint{60.0f, 180.0f};
  ViewParams sensor;
  sensor.sensor_frame = true;
  auto world = RenderPartialView(torus, viewpoint);
  auto local = RenderPartialView(torus, viewpoint, sensor);
  ASSERT_TRUE(world && local);
  const Eigen::Vector3f camera = Camera(torus, viewpoint);
  ASSERT_EQ(local->size(), world->size());
  for (std::size_t k = 0; k < world->size(); ++k) {
    EXPECT_EQ(local->points[k], (world->points[k] - camera).eval()) << k;
    EXPECT_EQ(local->normals[k], world->normals[k]) << k;
  }
}

// A seeded view setting: the same seed gives the same view, the next seed another one.
void ExpectSeeded(const Cloud& complete, const Viewpoint& viewpoint, ViewParams params, const Cloud& seen) {
  auto again = RenderPartialView(complete, viewpoint, params);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(again->points, seen.points);
  ++params.noise_seed;
  auto other = RenderPartialView(complete, viewpoint, params);
  ASSERT_TRUE(other) << other.error().message;
  EXPECT_NE(other->points, seen.points);
}

// Values of one ViewParams field refused by name.
void ExpectRefused(const Cloud& complete, const Viewpoint& viewpoint, ViewParams params, float ViewParams::*field,
                   std::initializer_list<float> bad_values, const std::string& name) {
  for (float bad : bad_values) {
    params.*field = bad;
    test::ExpectError(RenderPartialView(complete, viewpoint, params), ErrorCode::kInvalidArgument, name);
  }
}

// Depth noise as a depth camera adds it: each visible point moves along its own camera ray, by
// offsets whose spread is depth_noise object extents; the same seed gives the same view.
TEST(RenderPartialView, DepthNoiseMovesPointsAlongTheirCameraRays) {
  const Cloud torus = test::MakeTorus(4000);
  const Viewpoint viewpoint{30.0f, 45.0f};
  const Eigen::Vector3d camera = Camera(torus, viewpoint).cast<double>();
  auto clean = RenderPartialView(torus, viewpoint);
  ASSERT_TRUE(clean) << clean.error().message;
  ViewParams noisy_params;
  noisy_params.depth_noise = 0.01f;
  noisy_params.noise_seed = 7;
  auto noisy = RenderPartialView(torus, viewpoint, noisy_params);
  ASSERT_TRUE(noisy) << noisy.error().message;
  ASSERT_EQ(noisy->size(), clean->size());
  EXPECT_TRUE(noisy->normals.empty());  // moved points: the normals no longer fit
  const double extent = *EstimateObjectExtent(torus);
  double sum = 0.0, sum_sq = 0.0;
  std::size_t moved = 0;
  for (std::size_t k = 0; k < clean->size(); ++k) {
    const Eigen::Vector3d before = clean->points[k].cast<double>() - camera;
    const Eigen::Vector3d after = noisy->points[k].cast<double>() - camera;
    // On the same ray: the offset is along `before`, nothing across it.
    EXPECT_LT(before.normalized().cross(after).norm(), 1e-5 * after.norm()) << k;
    const double offset = after.norm() - before.norm();
    sum += offset;
    sum_sq += offset * offset;
    moved += offset != 0.0 ? 1 : 0;
  }
  const double n = static_cast<double>(clean->size());
  EXPECT_EQ(moved, clean->size());
  EXPECT_NEAR(sum / n, 0.0, 0.002 * extent);  // unbiased
  EXPECT_NEAR(std::sqrt(sum_sq / n), 0.01 * extent, 0.001 * extent);
  ExpectSeeded(torus, viewpoint, noisy_params, *noisy);
  ExpectRefused(torus, viewpoint, noisy_params, &ViewParams::depth_noise,
                {-0.01f, 0.3f, std::numeric_limits<float>::quiet_NaN()}, "depth_noise");
}

// Flying pixels: copies of the view's most grazing points, each pushed back along its own ray by
// at most 0.3 extents, after the view's own points (unchanged); none asked, none added.
TEST(RenderPartialView, FlyingPixelsTrailBehindTheSilhouette) {
  const Cloud torus = test::MakeTorus(4000);
  const Viewpoint viewpoint{30.0f, 45.0f};
  const Eigen::Vector3f camera = Camera(torus, viewpoint);
  auto clean = RenderPartialView(torus, viewpoint);
  ASSERT_TRUE(clean) << clean.error().message;
  ViewParams params;
  params.flying_pixels = 0.05f;
  params.noise_seed = 3;
  auto flying = RenderPartialView(torus, viewpoint, params);
  ASSERT_TRUE(flying) << flying.error().message;
  const std::size_t n = clean->size();
  const auto added = static_cast<std::size_t>(std::lround(0.05 * static_cast<double>(n)));
  ASSERT_EQ(flying->size(), n + added);
  EXPECT_TRUE(flying->normals.empty());
  for (std::size_t k = 0; k < n; ++k) ASSERT_EQ(flying->points[k], clean->points[k]);
  // The grazing half of the view (|normal . ray| below its median) is where every copy starts.
  std::vector<float> grazing(n);
  for (std::size_t k = 0; k < n; ++k) {
    grazing[k] = std::abs(clean->normals[k].dot((clean->points[k] - camera).normalized()));
  }
  std::vector<float> sorted = grazing;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted.end());
  const float median = sorted[n / 2];
  const double extent = *EstimateObjectExtent(torus);
  for (std::size_t k = n; k < flying->size(); ++k) {
    const Eigen::Vector3f ray = flying->points[k] - camera;
    // The visible point on the same ray, nearer the camera by at most 0.3 extents.
    std::size_t source = n;
    for (std::size_t j = 0; j < n && source == n; ++j) {
      const Eigen::Vector3f to = clean->points[j] - camera;
      if (to.normalized().cross(ray.normalized()).norm() < 1e-5f && to.norm() <= ray.norm()) source = j;
    }
    ASSERT_LT(source, n) << k;
    EXPECT_LE(grazing[source], median) << k;
    EXPECT_LE(static_cast<double>(ray.norm() - (clean->points[source] - camera).norm()), 0.3 * extent + 1e-4) << k;
  }
  ExpectSeeded(torus, viewpoint, params, *flying);
  ExpectRefused(torus, viewpoint, params, &ViewParams::flying_pixels,
                {-0.01f, 0.6f, std::numeric_limits<float>::quiet_NaN()}, "flying_pixels");
}

// Holes: a subset of the view's own points (normals kept), at least the fraction asked and at most
// one ball more, and what is gone lies in a few balls of kViewHoleRadius extents: every removed
// point has a removed neighbour within that radius, and the kept points are untouched.
TEST(RenderPartialView, HolesCutBallsOutOfTheView) {
  const Cloud torus = test::MakeTorus(4000);
  const Viewpoint viewpoint{30.0f, 45.0f};
  auto whole = RenderPartialView(torus, viewpoint);
  ASSERT_TRUE(whole) << whole.error().message;
  ViewParams params;
  params.holes = 0.2f;
  params.noise_seed = 5;
  auto holed = RenderPartialView(torus, viewpoint, params);
  ASSERT_TRUE(holed) << holed.error().message;
  const std::size_t n = whole->size();
  ASSERT_EQ(holed->normals.size(), holed->size());
  EXPECT_LE(holed->size(), n - static_cast<std::size_t>(std::ceil(0.2 * static_cast<double>(n))));
  EXPECT_GE(holed->size(), static_cast<std::size_t>(0.6 * static_cast<double>(n)));
  const float radius = kViewHoleRadius * *EstimateObjectExtent(torus);
  std::vector<char> kept(n, 0);
  std::size_t next = 0;
  for (std::size_t k = 0; k < n && next < holed->size(); ++k) {  // a subset in order
    if (whole->points[k] == holed->points[next] && whole->normals[k] == holed->normals[next]) {
      kept[k] = 1;
      ++next;
    }
  }
  ASSERT_EQ(next, holed->size()) << "the kept points are the view's own, in order";
  std::size_t removed = 0, clustered = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (kept[k]) continue;
    ++removed;
    for (std::size_t j = 0; j < n; ++j) {
      if (j != k && !kept[j] && (whole->points[j] - whole->points[k]).norm() <= 2.0f * radius) {
        ++clustered;
        break;
      }
    }
  }
  EXPECT_GE(static_cast<double>(clustered), 0.98 * static_cast<double>(removed)) << "holes, not scattered points";
  ExpectSeeded(torus, viewpoint, params, *holed);
  params.holes = 0.0f;
  auto none = RenderPartialView(torus, viewpoint, params);
  ASSERT_TRUE(none);
  EXPECT_EQ(none->points, whole->points);
  ExpectRefused(torus, viewpoint, params, &ViewParams::holes, {-0.01f, 0.6f, std::numeric_limits<float>::quiet_NaN()},
                "holes");
}

// What a segmentation leaves of the table: points of the plane under the object, near its base,
// outside its footprint and in sight of the camera, after the view's own points.
TEST(RenderPartialView, SupportPlaneAddsTablePointsAroundTheBase) {
  const Cloud torus = test::MakeTorus(4000);  // lying flat: its base is the ring at z = -0.3
  const Viewpoint viewpoint{30.0f, 45.0f};
  auto whole = RenderPartialView(torus, viewpoint);
  ASSERT_TRUE(whole) << whole.error().message;
  ViewParams params;
  params.support_plane = 0.1f;
  params.noise_seed = 3;
  auto seen = RenderPartialView(torus, viewpoint, params);
  ASSERT_TRUE(seen) << seen.error().message;
  const std::size_t n = whole->size();
  ASSERT_GT(seen->size(), n + n / 20) << "most of the points asked are placed";
  ASSERT_LE(seen->size(), n + static_cast<std::size_t>(std::ceil(0.1 * static_cast<double>(n))));
  ASSERT_EQ(seen->normals.size(), seen->size());
  const float extent = *EstimateObjectExtent(torus);
  const Eigen::Vector3f camera = Camera(torus, viewpoint);
  for (std::size_t k = 0; k < seen->size(); ++k) {
    if (k < n) {
      ASSERT_EQ(seen->points[k], whole->points[k]) << "the view's own points first, unchanged";
      continue;
    }
    const Eigen::Vector3f& q = seen->points[k];
    EXPECT_NEAR(q.z(), -0.3f, 1e-3f) << "on the plane under the object";
    EXPECT_EQ(seen->normals[k], Eigen::Vector3f::UnitZ());
    float nearest_base = std::numeric_limits<float>::infinity();
    for (const Eigen::Vector3f& p : torus.points) {
      if (p.z() < -0.3f + 0.05f * extent) nearest_base = std::min(nearest_base, (p - q).norm());
    }
    EXPECT_GE(nearest_base, 0.03f * extent) << "outside the footprint";
    EXPECT_LE(nearest_base, (kSupportPlaneReach + 0.01f) * extent) << "near the base";
    // In sight: no point of the view near the segment from q to the camera (past q's own surroundings).
    const Eigen::Vector3f ray = (camera - q).normalized();
    for (std::size_t j = 0; j < n; ++j) {
      const Eigen::Vector3f d = seen->points[j] - q;
      const float t = d.dot(ray);
      if (t > 0.04f * extent && t < (camera - q).norm()) {
        ASSERT_GE((d - t * ray).norm(), 0.0199f * extent) << "table point " << k << " is hidden by view point " << j;
      }
    }
  }
  ExpectSeeded(torus, viewpoint, params, *seen);
  auto below = RenderPartialView(torus, Viewpoint{-30.0f, 45.0f}, params);
  ASSERT_TRUE(below) << below.error().message;
  auto below_whole = RenderPartialView(torus, Viewpoint{-30.0f, 45.0f});
  ASSERT_TRUE(below_whole);
  EXPECT_EQ(below->points, below_whole->points) << "a camera below the table does not see it";
  params.support_plane = 0.0f;
  auto none = RenderPartialView(torus, viewpoint, params);
  ASSERT_TRUE(none);
  EXPECT_EQ(none->points, whole->points);
  ExpectRefused(torus, viewpoint, params, &ViewParams::support_plane,
                {-0.01f, 0.6f, std::numeric_limits<float>::quiet_NaN()}, "support_plane");
}

// The table removed again as a client that knows its plane would: the table's points go, with the
// view's own points within the distance of the plane, and nothing else; in the sensor frame too.
TEST(RenderPartialView, SupportPlaneRemovalTakesTheTableBack) {
  const Cloud torus = test::MakeTorus(4000);  // its base on z = -0.3
  const Viewpoint viewpoint{30.0f, 45.0f};
  const float extent = *EstimateObjectExtent(torus);
  for (const bool sensor_frame : {false, true}) {
    ViewParams params;
    params.sensor_frame = sensor_frame;
    auto whole = RenderPartialView(torus, viewpoint, params);
    params.support_plane = 0.25f;
    params.support_plane_removal = 0.02f;
    auto removed = RenderPartialView(torus, viewpoint, params);
    ASSERT_TRUE(whole && removed) << (removed ? "" : removed.error().message);
    const Eigen::Vector3f shift = sensor_frame ? Camera(torus, viewpoint) : Eigen::Vector3f::Zero();
    std::vector<Eigen::Vector3f> expected;
    for (const Eigen::Vector3f& p : whole->points) {
      if ((p + shift).z() > -0.3f + 0.02f * extent) expected.push_back(p);
    }
    ASSERT_LT(expected.size(), whole->size()) << "the torus has points at its base";
    EXPECT_EQ(removed->points, expected) << (sensor_frame ? "sensor frame" : "object frame");
  }
  ViewParams params;
  params.support_plane = 0.25f;
  ExpectRefused(torus, viewpoint, params, &ViewParams::support_plane_removal,
                {-0.01f, 0.3f, std::numeric_limits<float>::quiet_NaN()}, "support_plane_removal");
}

// Another object in front: the view loses the given fraction of its points and keeps the others
// as they were, and what it loses lies on one side of a straight edge across the image, i.e. of a
// plane through the camera (searched over a grid of normals: at most 1% of the points on its wrong
// side, where dropping points at random leaves about half there); the seed draws the edge's angle.
TEST(RenderPartialView, OcclusionHidesOneSideOfTheImage) {
  const Cloud torus = test::MakeTorus(4000);
  const Viewpoint viewpoint{30.0f, 45.0f};
  auto whole = RenderPartialView(torus, viewpoint);
  ViewParams params;
  params.occlusion = 0.3f;
  params.noise_seed = 5;
  auto seen = RenderPartialView(torus, viewpoint, params);
  ASSERT_TRUE(whole && seen) << (seen ? "" : seen.error().message);
  const std::size_t n = whole->size();
  EXPECT_EQ(seen->size(), n - static_cast<std::size_t>(std::floor(0.3f * static_cast<float>(n))));
  std::set<std::tuple<float, float, float>> all;
  for (const Eigen::Vector3f& p : whole->points) all.insert({p.x(), p.y(), p.z()});
  for (const Eigen::Vector3f& p : seen->points) ASSERT_TRUE(all.contains({p.x(), p.y(), p.z()})) << "a subset";
  std::set<std::tuple<float, float, float>> kept;
  for (const Eigen::Vector3f& p : seen->points) kept.insert({p.x(), p.y(), p.z()});
  const Eigen::Vector3f camera = Camera(torus, viewpoint);
  std::size_t fewest_wrong = n;
  for (int a = 0; a < 180; ++a) {
    for (int b = 0; b < 360; ++b) {
      const float theta = std::numbers::pi_v<float> * static_cast<float>(a) / 180.0f;
      const float phi = std::numbers::pi_v<float> * static_cast<float>(b) / 180.0f;
      const Eigen::Vector3f normal(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      std::size_t wrong = 0;
      for (const Eigen::Vector3f& p : whole->points) {
        const bool in_front = normal.dot(p - camera) >= 0.0f;
        wrong += in_front != kept.contains({p.x(), p.y(), p.z()}) ? 1 : 0;
      }
      fewest_wrong = std::min(fewest_wrong, wrong);
    }
  }
  EXPECT_LE(fewest_wrong, n / 100) << "the dropped points lie beyond one plane through the camera";
  ExpectSeeded(torus, viewpoint, params, *seen);
  ExpectRefused(torus, viewpoint, params, &ViewParams::occlusion,
                {-0.1f, 0.8f, std::numeric_limits<float>::quiet_NaN()}, "occlusion");
}

// A view smaller than one hole (a thin part seen end-on) is not emptied: a ball that would leave
// fewer than half of what the fraction keeps is passed over, and the cut stops short.
TEST(CutHoles, PassesOverABallThatWouldTakeMostOfTheView) {
  Cloud view;
  for (int i = 0; i < 90; ++i) {  // a cluster well inside one ball
    view.points.emplace_back(0.001f * static_cast<float>(i % 10), 0.001f * static_cast<float>(i / 10), 0.0f);
  }
  for (int i = 0; i < 10; ++i) view.points.emplace_back(1.0f + static_cast<float>(i), 5.0f, 0.0f);  // lone points
  const Cloud holed = CutHoles(view, 0.25f, 0.1f, 7);
  ASSERT_EQ(holed.size(), 90u) << "the lone points are cut, the cluster kept";
  for (std::size_t k = 0; k < holed.size(); ++k) EXPECT_EQ(holed.points[k], view.points[k]);
  Cloud one;
  one.points.emplace_back(0.0f, 0.0f, 0.0f);
  EXPECT_EQ(CutHoles(one, 0.5f, 0.1f, 7).size(), 1u);
  EXPECT_EQ(CutHoles(view, 0.0f, 0.1f, 7).points, view.points);
  const Cloud spread = CutHoles(view, 0.0625f, 0.1f, 7);  // 7 of the lone points are enough (6.25 asked)
  EXPECT_EQ(spread.size(), 93u);
  EXPECT_EQ(CutHoles(view, 0.0625f, 0.1f, 7).points, spread.points) << "seeded";
}

TEST(RenderPaperViews, SamplesAMeshOnceAndViewsIt) {
  Mesh cube;
  for (int i = 0; i < 8; ++i) cube.vertices.emplace_back(i & 1 ? 1.0f : 0.0f, i & 2 ? 1.0f : 0.0f, i & 4 ? 1.0f : 0.0f);
  cube.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                    {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  auto views = RenderPaperViews(cube);
  ASSERT_TRUE(views) << views.error().message;
  ASSERT_EQ(views->size(), 8u);
  auto dense = SampleSurface(cube, {.num_points = kDenseViewSamples});
  ASSERT_TRUE(dense);
  for (std::size_t k = 0; k < views->size(); ++k) {
    auto expected = RenderPartialView(*dense, PaperViewpoints()[k]);
    ASSERT_TRUE(expected);
    EXPECT_EQ((*views)[k].points, expected->points);
    EXPECT_TRUE((*views)[k].HasNormals());
    // Every paper camera lies in a plane of the cube's symmetry through two faces' normals (the
    // azimuths are multiples of 90), so it sees the top and one side face: a third of the area.
    EXPECT_GT((*views)[k].size(), kDenseViewSamples * 30 / 100);
    EXPECT_LT((*views)[k].size(), kDenseViewSamples * 37 / 100);
  }
}

Mesh UnitCube(Eigen::Vector3f offset = Eigen::Vector3f::Zero(), float size = 1.0f) {
  Mesh cube;
  for (int i = 0; i < 8; ++i) {
    cube.vertices.push_back(offset + size * Eigen::Vector3f(i & 1 ? 1.0f : 0.0f, i & 2 ? 1.0f : 0.0f, i & 4 ? 1.0f : 0.0f));
  }
  cube.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                    {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return cube;
}

Mesh Joined(const Mesh& a, const Mesh& b) {
  Mesh out = a;
  const int base = static_cast<int>(a.vertices.size());
  out.vertices.insert(out.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (auto t : b.triangles) out.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  return out;
}

// A camera on the +x axis sees the +x face of a cube and nothing else: the side faces point away
// from it, however close to the edge a sample lies.
TEST(MeshVisibility, SeesExactlyTheFaceTowardsTheCamera) {
  const Mesh cube = UnitCube();
  auto samples = SampleSurface(cube, {.num_points = 6000, .seed = 3});
  ASSERT_TRUE(samples);
  auto visible = MeshVisibility(cube, *samples, Eigen::Vector3f(6.0f, 0.5f, 0.5f));
  ASSERT_TRUE(visible) << visible.error().message;
  std::vector<char> seen(samples->size(), 0);
  for (int i : *visible) seen[static_cast<std::size_t>(i)] = 1;
  EXPECT_TRUE(std::is_sorted(visible->begin(), visible->end()));
  int front = 0, wrong = 0, missed = 0;
  for (std::size_t i = 0; i < samples->size(); ++i) {
    const bool on_front = samples->points[i].x() > 1.0f - 1e-5f;
    front += on_front ? 1 : 0;
    if (on_front && !seen[i]) ++missed;
    if (!on_front && seen[i] && samples->points[i].x() < 0.99f) ++wrong;
  }
  EXPECT_GT(front, 800);
  EXPECT_EQ(missed, 0);
  EXPECT_EQ(wrong, 0);
  // From a corner direction, three faces, and of the others only samples within a few pixels of
  // a silhouette edge (1 pixel is about 0.0025 here).
  auto corner = MeshVisibility(cube, *samples, Eigen::Vector3f(5.0f, 5.0f, 5.0f));
  ASSERT_TRUE(corner);
  for (int i : *corner) EXPECT_GT(samples->points[static_cast<std::size_t>(i)].maxCoeff(), 0.99f);
  EXPECT_GT(corner->size(), samples->size() * 45 / 100);
}

// A small cube in front of a large one hides the part of the large one's face behind it, which
// HPR, seeing points only, cannot know exactly.
TEST(MeshVisibility, ANearerObjectHidesWhatIsBehindIt) {
  const Mesh scene = Joined(UnitCube({0.0f, 0.0f, 0.0f}, 2.0f), UnitCube({2.5f, 0.75f, 0.75f}, 0.5f));
  auto samples = SampleSurface(scene, {.num_points = 20000, .seed = 5});
  ASSERT_TRUE(samples);
  const Eigen::Vector3f camera(20.0f, 1.0f, 1.0f);
  auto visible = MeshVisibility(scene, *samples, camera);
  ASSERT_TRUE(visible) << visible.error().message;
  std::vector<char> seen(samples->size(), 0);
  for (int i : *visible) seen[static_cast<std::size_t>(i)] = 1;
  int shadowed = 0, lit = 0;
  for (std::size_t i = 0; i < samples->size(); ++i) {
    const Eigen::Vector3f& p = samples->points[i];
    if (p.x() < 2.0f - 1e-5f) continue;  // only the large cube's front face (x = 2) and the small cube
    if (p.x() > 2.0f + 1e-5f) continue;
    // The small cube's shadow on the face, seen from the camera: a square a little smaller than
    // the small cube's back face [0.75, 1.25]^2 scaled towards the camera axis.
    const float scale = (20.0f - 2.0f) / (20.0f - 2.5f);
    const Eigen::Vector2f q(1.0f + (p.y() - 1.0f) / scale, 1.0f + (p.z() - 1.0f) / scale);
    const bool inside = q.x() > 0.77f && q.x() < 1.23f && q.y() > 0.77f && q.y() < 1.23f;
    const bool outside = q.x() < 0.7f || q.x() > 1.3f || q.y() < 0.7f || q.y() > 1.3f;
    if (inside) shadowed += seen[i] ? 100000 : 1;
    if (outside && !seen[i]) ++lit;
  }
  EXPECT_GT(shadowed, 20);      // samples in the shadow, none of them seen
  EXPECT_LT(shadowed, 100000);
  EXPECT_EQ(lit, 0);            // every other sample of the face is seen
}

TEST(MeshVisibility, RefusesWhatItCannotDoWithAMessage) {
  const Mesh cube = UnitCube();
  auto samples = SampleSurface(cube, {.num_points = 500, .seed = 1});
  ASSERT_TRUE(samples);
  const Eigen::Vector3f camera(6.0f, 0.5f, 0.5f);
  test::ExpectError(MeshVisibility(cube, *samples, Eigen::Vector3f(0.5f, 0.5f, 0.6f)), ErrorCode::kFailedPrecondition,
                    "outside the sphere");
  test::ExpectError(MeshVisibility(cube, Cloud{}, camera), ErrorCode::kInvalidArgument, "no points");
  Mesh broken = cube;
  broken.triangles.push_back({0, 1, 8});
  test::ExpectError(MeshVisibility(broken, *samples, camera), ErrorCode::kInvalidArgument, "out of range");
  Cloud nan = *samples;
  nan.points[3].x() = std::numeric_limits<float>::quiet_NaN();
  test::ExpectError(MeshVisibility(cube, nan, camera), ErrorCode::kInvalidArgument, "not finite");
  test::ExpectError(MeshVisibility(cube, *samples, camera, {.resolution = 8}), ErrorCode::kInvalidArgument,
                    "resolution");
  // The work is bounded before anything is drawn: many triangles over the whole image.
  Mesh heavy = cube;
  for (int k = 0; k < 2000; ++k) heavy.triangles.push_back({0, 3, 5});
  test::ExpectError(MeshVisibility(heavy, *samples, camera, {.max_pixel_visits_per_pixel = 16.0f}),
                    ErrorCode::kResourceExhausted, "images' worth of pixels");
}

// The mesh's views are subsets of the cloud, with its normals, in the sensor frame when asked.
TEST(RenderPartialView, WithTheMeshKeepsTheSamplesItsCameraSees) {
  const Mesh cube = UnitCube();
  auto dense = SampleSurface(cube, {.num_points = kDenseViewSamples});
  ASSERT_TRUE(dense);
  ViewParams params = SensorFrameViews();
  for (const Viewpoint& viewpoint : PaperViewpoints()) {
    auto view = RenderPartialView(*dense, cube, viewpoint, params);
    ASSERT_TRUE(view) << view.error().message;
    EXPECT_TRUE(view->HasNormals());
    auto camera = CameraPosition(*dense, viewpoint, params);
    ASSERT_TRUE(camera);
    auto visible = MeshVisibility(cube, *dense, *camera);
    ASSERT_TRUE(visible);
    ASSERT_EQ(view->size(), visible->size());
    for (std::size_t k = 0; k < view->size(); ++k) {
      EXPECT_TRUE((view->points[k] + *camera).isApprox(dense->points[static_cast<std::size_t>((*visible)[k])], 1e-5f));
    }
    // The top and one side face, as HPR finds (RenderPaperViews.SamplesAMeshOnceAndViewsIt).
    EXPECT_GT(view->size(), kDenseViewSamples * 30 / 100);
    EXPECT_LT(view->size(), kDenseViewSamples * 37 / 100);
  }
}

// Which points are visible depends on the camera relative to the object, not on units or place.
class ViewInvariance : public ::testing::TestWithParam<int> {};

Cloud Shape(int which) {
  switch (which) {
    case 0: return test::MakeSphere(4000);
    case 1: return test::MakeBoxSurface(4000);
    default: return test::MakeTorus(4000);
  }
}

TEST_P(ViewInvariance, ScaleAndTranslation) {
  const Cloud object = Shape(GetParam());
  for (const float scale : {0.001f, 3.7f, 250.0f, 0.125f, 64.0f}) {
    // A power-of-two scale without a shift moves every float exactly: the same indices. Otherwise
    // rounding of the moved points may tip a point lying on a hull facet (1 in 30000 here).
    const bool exact = scale == 0.125f || scale == 64.0f;
    const Eigen::Vector3f shift = exact ? Eigen::Vector3f(Eigen::Vector3f::Zero()) : Eigen::Vector3f(Eigen::Vector3f(40, -7, 13) * scale);
    const Cloud moved = test::Transformed(object, Eigen::Matrix3f::Identity(), shift, scale);
    for (const Viewpoint& viewpoint : PaperViewpoints()) {
      const std::vector<int> a = Visible(object, Camera(object, viewpoint));
      const std::vector<int> b = Visible(moved, Camera(moved, viewpoint));
      std::vector<int> differ;
      std::set_symmetric_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(differ));
      EXPECT_LE(differ.size(), exact ? 0u : a.size() / 1000) << "scale " << scale << " azimuth " << viewpoint.azimuth_deg;
    }
  }
}

TEST_P(ViewInvariance, RotationWithTheCamera) {
  const Cloud object = Shape(GetParam());
  const Eigen::Matrix3f rotation = test::RandomRotation(7);
  const Cloud rotated = test::Transformed(object, rotation);
  for (const Viewpoint& viewpoint : PaperViewpoints()) {
    const Eigen::Vector3f camera = Camera(object, viewpoint);
    const std::vector<int> a = Visible(object, camera);
    const std::vector<int> b = Visible(rotated, rotation * camera);
    std::vector<int> differ;
    std::set_symmetric_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(differ));
    EXPECT_EQ(differ.size(), 0u);
  }
}

TEST_P(ViewInvariance, PointOrder) {
  const Cloud object = Shape(GetParam());
  const std::vector<int> order = test::RandomPermutation(static_cast<int>(object.size()), 3);
  const Cloud shuffled = test::Permuted(object, order);
  const Eigen::Vector3f camera = Camera(object, {30.0f, 45.0f});
  const std::vector<char> a = Mask(Visible(object, camera), object.size());
  const std::vector<char> b = Mask(Visible(shuffled, camera), object.size());
  std::size_t differ = 0;
  for (std::size_t k = 0; k < order.size(); ++k) differ += a[static_cast<std::size_t>(order[k])] != b[k];
  EXPECT_EQ(differ, 0u);
}

INSTANTIATE_TEST_SUITE_P(Shapes, ViewInvariance, ::testing::Values(0, 1, 2));

TEST(HiddenPointRemoval, IsDeterministic) {
  const Cloud torus = test::MakeTorus(kPoints);
  const Eigen::Vector3f camera = Camera(torus, {60.0f, 270.0f});
  const std::vector<int> first = Visible(torus, camera);
  for (int run = 0; run < 3; ++run) EXPECT_EQ(Visible(torus, camera), first);
}

TEST(HiddenPointRemoval, DuplicatesShareTheirVerdict) {
  const Cloud sphere = test::MakeSphere(2000);
  Cloud doubled = test::Concatenated(sphere, sphere);
  const Eigen::Vector3f camera = Camera(sphere, {30.0f, 0.0f});
  const std::vector<int> once = Visible(sphere, camera);
  std::vector<int> expected = once;
  for (int i : once) expected.push_back(i + 2000);
  EXPECT_EQ(Visible(doubled, camera), expected);
}

TEST(HiddenPointRemoval, SeesAllOfAFlatPatchFromAbove) {
  const Cloud patch = test::MakePlanePatch(1000);
  EXPECT_EQ(Visible(patch, Eigen::Vector3f(0.3f, -0.2f, 2.0f)).size(), 1000u);
}

// Every error comes back as a value, at once (no qhull call on a rejected input).
void ExpectError(const Result<std::vector<int>>& result, ErrorCode code, std::chrono::steady_clock::time_point start) {
  test::ExpectError(result, code);
  const std::chrono::duration<double, std::milli> elapsed = std::chrono::steady_clock::now() - start;
  EXPECT_LT(elapsed.count(), 5000.0);  // a hang guard, not a speed check (that is gsh_bench's job)
}

TEST(HiddenPointRemovalErrors, BadInputs) {
  const Cloud sphere = test::MakeSphere(1000);
  const Eigen::Vector3f camera(0.0f, 0.0f, 5.0f);
  auto start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(Cloud{}, camera), ErrorCode::kInvalidArgument, start);

  Cloud three;
  three.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(three, camera), ErrorCode::kFailedPrecondition, start);

  Cloud nan = sphere;
  nan.points[10].y() = std::numeric_limits<float>::quiet_NaN();
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(nan, camera), ErrorCode::kInvalidArgument, start);

  Cloud huge = sphere;
  huge.points[3].x() = 1e30f;
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(huge, camera), ErrorCode::kInvalidArgument, start);

  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(sphere, Eigen::Vector3f(0.0f, std::numeric_limits<float>::infinity(), 0.0f)),
              ErrorCode::kInvalidArgument, start);
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(sphere, Eigen::Vector3f(0.0f, 0.0f, 1e20f)), ErrorCode::kInvalidArgument, start);

  for (const float gamma : {0.0f, -1.0f, 6.5f, std::numeric_limits<float>::quiet_NaN()}) {
    start = std::chrono::steady_clock::now();
    ExpectError(HiddenPointRemoval(sphere, camera, {.radius_exponent = gamma}), ErrorCode::kInvalidArgument, start);
  }
}

TEST(HiddenPointRemovalErrors, BadCameras) {
  const Cloud sphere = test::MakeSphere(1000);
  auto start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(sphere, sphere.points[17]), ErrorCode::kFailedPrecondition, start);
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(sphere, Eigen::Vector3f(0.1f, 0.2f, -0.3f)), ErrorCode::kFailedPrecondition, start);
  // Inside the torus's hole is outside the object but inside its convex hull.
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(test::MakeTorus(1000), Eigen::Vector3f::Zero()), ErrorCode::kFailedPrecondition,
              start);
}

TEST(HiddenPointRemovalErrors, DegenerateGeometry) {
  const Cloud patch = test::MakePlanePatch(500);
  auto start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(patch, Eigen::Vector3f(3.0f, 1.0f, 0.0f)), ErrorCode::kFailedPrecondition, start);
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(test::MakeLine(100), Eigen::Vector3f(0.5f, 2.0f, 1.0f)),
              ErrorCode::kFailedPrecondition, start);
  Cloud same;
  same.points.assign(50, Eigen::Vector3f(1.0f, 2.0f, 3.0f));
  start = std::chrono::steady_clock::now();
  ExpectError(HiddenPointRemoval(same, Eigen::Vector3f::Zero()), ErrorCode::kFailedPrecondition, start);
}

TEST(CameraPositionErrors, BadParametersAndObjects) {
  const Cloud sphere = test::MakeSphere(100);
  const auto expect = [](const Result<Eigen::Vector3f>& result, ErrorCode code) { test::ExpectError(result, code); };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  expect(CameraPosition(Cloud{}, {30.0f, 0.0f}), ErrorCode::kInvalidArgument);
  for (const float factor : {1.0f, 0.5f, 2e4f, nan}) {
    ViewParams params;
    params.distance_factor = factor;
    expect(CameraPosition(sphere, {30.0f, 0.0f}, params), ErrorCode::kInvalidArgument);
  }
  ViewParams zero_up;
  zero_up.up = Eigen::Vector3f::Zero();
  expect(CameraPosition(sphere, {30.0f, 0.0f}, zero_up), ErrorCode::kInvalidArgument);
  ViewParams bad_gamma;
  bad_gamma.hpr.radius_exponent = 0.0f;
  expect(CameraPosition(sphere, {30.0f, 0.0f}, bad_gamma), ErrorCode::kInvalidArgument);
  expect(CameraPosition(sphere, {91.0f, 0.0f}), ErrorCode::kInvalidArgument);
  expect(CameraPosition(sphere, {nan, 0.0f}), ErrorCode::kInvalidArgument);
  expect(CameraPosition(sphere, {30.0f, std::numeric_limits<float>::infinity()}), ErrorCode::kInvalidArgument);
  Cloud same;
  same.points.assign(10, Eigen::Vector3f(1.0f, 2.0f, 3.0f));
  expect(CameraPosition(same, {30.0f, 0.0f}), ErrorCode::kFailedPrecondition);

  auto view = RenderPartialView(same, {30.0f, 0.0f});
  ASSERT_FALSE(view);
  EXPECT_EQ(view.error().code, ErrorCode::kFailedPrecondition);
  auto mesh_views = RenderPaperViews(Mesh{});
  ASSERT_FALSE(mesh_views);
  EXPECT_EQ(mesh_views.error().code, ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace gsh

namespace gsh {
namespace {

TEST(HprRadiusExponentFor, FollowsTheDensityOfTheMeasuredOptimum) {
  EXPECT_FLOAT_EQ(HprRadiusExponentFor(kDenseViewSamples), 2.25f);
  EXPECT_FLOAT_EQ(HprRadiusExponentFor(4000), 2.0f);
  EXPECT_FLOAT_EQ(HprRadiusExponentFor(16000), 2.5f);
  EXPECT_FLOAT_EQ(HprRadiusExponentFor(10), 1.5f);
  EXPECT_FLOAT_EQ(HprRadiusExponentFor(0), 1.5f);
  EXPECT_FLOAT_EQ(HprRadiusExponentFor(10'000'000), 3.0f);
}

// A closed object shows each camera a part of itself; one view of it shows nearly all of its
// points to every camera (a thin sheet seen from either side).
TEST(LooksComplete, TellsWholeObjectsFromViews) {
  const std::vector<Cloud> whole{test::MakeSphere(kPoints), test::MakeBoxSurface(kPoints), test::MakeTorus(kPoints),
                                 test::MakeCylinder(kPoints)};
  for (std::size_t s = 0; s < whole.size(); ++s) {
    SCOPED_TRACE(s);
    auto fraction = MaxVisibleFraction(whole[s]);
    ASSERT_TRUE(fraction) << fraction.error().message;
    EXPECT_GT(*fraction, 0.2);
    EXPECT_LT(*fraction, 0.6);
    EXPECT_TRUE(LooksComplete(whole[s]).value());
    for (const Viewpoint& viewpoint : {PaperViewpoints()[0], PaperViewpoints()[6]}) {
      auto view = RenderPartialView(whole[s], viewpoint, SensorFrameViews());
      ASSERT_TRUE(view) << view.error().message;
      auto view_fraction = MaxVisibleFraction(*view);
      ASSERT_TRUE(view_fraction) << view_fraction.error().message;
      EXPECT_GT(*view_fraction, 0.7);
      EXPECT_FALSE(LooksComplete(*view).value());
    }
  }
  EXPECT_FALSE(LooksComplete(test::MakePlanePatch(3000)).value_or(true));  // all of it seen from above
}

TEST(LooksComplete, DoesNotDependOnDensityOrPlacement) {
  const Cloud sphere = test::MakeSphere(20000, 3.0f, Eigen::Vector3f(100.0f, -40.0f, 7.0f));
  const double dense = MaxVisibleFraction(sphere).value();
  const double sparse = MaxVisibleFraction(test::MakeSphere(1500)).value();
  EXPECT_NEAR(dense, sparse, 0.08);
}

TEST(LooksComplete, RefusesBadParametersAndClouds) {
  test::ExpectError(LooksComplete(test::MakeSphere(500), {.max_visible_fraction = 1.5}), ErrorCode::kInvalidArgument,
                    "max_visible_fraction");
  test::ExpectError(MaxVisibleFraction(test::MakeSphere(500), {.max_points = 3}), ErrorCode::kInvalidArgument,
                    "max_points");
  EXPECT_FALSE(MaxVisibleFraction(Cloud{}));
  EXPECT_FALSE(MaxVisibleFraction(test::MakeLine(100)));
}

}  // namespace
}  // namespace gsh
