#include "gsh/views.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <numbers>
#include <numeric>
#include <random>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <pcl/PointIndices.h>
#include <pcl/surface/convex_hull.h>
#include <Eigen/Eigenvalues>

#include "gsh/preprocess.h"
#include "gsh/text.h"
#include "pcl_convert.h"

namespace gsh {
namespace {

using internal::G;
using internal::Prefix;

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr float kMaxRadiusExponent = 6.0f;
constexpr float kMaxDistanceFactor = 1e4f;
// A point nearer the camera than this fraction of the farthest one is "at" the camera: float
// coordinates cannot tell the two apart.
constexpr double kMinPointDistance = 1e-6;
// Principal variances of flipped points + camera below this ratio are flat for qhull, whose
// input is float (pcl::PointXYZ): a 1e-6 ratio of spreads is float rounding.
constexpr double kFlatVarianceRatio = 1e-12;

Status CheckHprParams(const HprParams& params, std::string_view stage) {
  if (!std::isfinite(params.radius_exponent) || params.radius_exponent <= 0.0f ||
      params.radius_exponent > kMaxRadiusExponent) {
    return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "radius_exponent " + G(params.radius_exponent) +
                                                      " is not in (0, " + G(kMaxRadiusExponent) + "]");
  }
  return {};
}

Status CheckViewParams(const ViewParams& params, const Viewpoint& viewpoint, std::string_view stage) {
  if (!std::isfinite(params.distance_factor) || params.distance_factor <= 1.0f ||
      params.distance_factor > kMaxDistanceFactor) {
    return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "distance_factor " + G(params.distance_factor) +
                                                      " is not in (1, " + G(kMaxDistanceFactor) + "]");
  }
  if (!params.up.allFinite() || !(params.up.squaredNorm() > 0.0f)) {
    return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "the up vector is not finite and non-zero");
  }
  if (!std::isfinite(viewpoint.elevation_deg) || std::abs(viewpoint.elevation_deg) > 90.0f) {
    return MakeError(ErrorCode::kInvalidArgument,
                     Prefix(stage) + "elevation " + G(viewpoint.elevation_deg) + " is not in [-90, 90] degrees");
  }
  if (!std::isfinite(viewpoint.azimuth_deg)) {
    return MakeError(ErrorCode::kInvalidArgument, Prefix(stage) + "the azimuth is not finite");
  }
  return CheckHprParams(params.hpr, stage);
}

// Unit vector from the object's centre to the camera.
Eigen::Vector3d ViewDirection(const Viewpoint& viewpoint, const Eigen::Vector3f& up) {
  const Eigen::Vector3d u = up.cast<double>().normalized();
  const Eigen::Vector3d x = AzimuthReference(up).cast<double>();
  const Eigen::Vector3d y = u.cross(x);
  const double elevation = kDegToRad * viewpoint.elevation_deg;
  const double azimuth = kDegToRad * viewpoint.azimuth_deg;
  return std::cos(elevation) * (std::cos(azimuth) * x + std::sin(azimuth) * y) + std::sin(elevation) * u;
}

// Katz et al. Eq. 1 on the distinct points, camera at the origin, in double. Returns the
// flipped points; fails when a point sits at the camera.
Result<std::vector<Eigen::Vector3d>> FlipPoints(const Cloud& cloud, const std::vector<int>& distinct,
                                                const Eigen::Vector3f& camera, float radius_exponent,
                                                std::string_view stage) {
  std::vector<Eigen::Vector3d> p(distinct.size());
  std::vector<double> norms(distinct.size());
  double max_norm = 0.0;
  for (std::size_t i = 0; i < distinct.size(); ++i) {
    p[i] = cloud.points[static_cast<std::size_t>(distinct[i])].cast<double>() - camera.cast<double>();
    norms[i] = p[i].norm();
    max_norm = std::max(max_norm, norms[i]);
  }
  const auto nearest = std::min_element(norms.begin(), norms.end());
  if (!(*nearest > kMinPointDistance * max_norm)) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     Prefix(stage) + "the camera is at point " +
                         std::to_string(distinct[static_cast<std::size_t>(nearest - norms.begin())]));
  }
  const double radius = max_norm * std::pow(10.0, static_cast<double>(radius_exponent));
  for (std::size_t i = 0; i < p.size(); ++i) p[i] *= 2.0 * radius / norms[i] - 1.0;
  return p;
}

// qhull fails on a flat input (QH6154) and pcl::ConvexHull would print that to stderr: we
// reject it before.
Status CheckNotFlat(const std::vector<Eigen::Vector3d>& points, std::string_view stage) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const auto& p : points) covariance.noalias() += (p - mean) * (p - mean).transpose();
  const Eigen::Vector3d variances =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance, Eigen::EigenvaluesOnly).eigenvalues();
  if (!(variances[0] > kFlatVarianceRatio * variances[2])) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     Prefix(stage) + "the points and the camera are coplanar (a flat cloud seen edge-on, or "
                                     "collinear or identical points): they span no 3D hull");
  }
  return {};
}

// Indices (into `points`) of the convex hull's vertices, via qhull inside pcl::ConvexHull.
Result<std::vector<int>> HullVertices(const std::vector<Eigen::Vector3d>& points, std::string_view stage) {
  auto input = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  input->resize(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) (*input)[i].getVector3fMap() = points[i].cast<float>();
  pcl::ConvexHull<pcl::PointXYZ> hull;
  hull.setDimension(3);
  hull.setInputCloud(input);
  pcl::PointCloud<pcl::PointXYZ> vertices;
  hull.reconstruct(vertices);
  pcl::PointIndices indices;
  hull.getHullPointIndices(indices);
  // pcl::ConvexHull reports a qhull failure only as an empty output.
  if (vertices.size() < 4 || indices.indices.size() != vertices.size()) {
    return MakeError(ErrorCode::kInternal, Prefix(stage) + "qhull computed no 3D hull of " +
                                               std::to_string(points.size()) + " flipped points");
  }
  std::vector<int> out(indices.indices.begin(), indices.indices.end());
  std::sort(out.begin(), out.end());
  if (out.front() < 0 || static_cast<std::size_t>(out.back()) >= points.size() ||
      std::adjacent_find(out.begin(), out.end()) != out.end()) {
    return MakeError(ErrorCode::kInternal, Prefix(stage) + "qhull returned invalid vertex indices");
  }
  return out;
}

}  // namespace

std::vector<Viewpoint> PaperViewpoints() { return RingViewpoints(kPaperViewElevations); }

std::vector<Viewpoint> RingViewpoints(std::span<const float> elevations_deg) {
  std::vector<Viewpoint> out;
  out.reserve(elevations_deg.size() * 4);
  for (float elevation : elevations_deg) {
    for (float azimuth : {0.0f, 90.0f, 180.0f, 270.0f}) out.push_back({elevation, azimuth});
  }
  return out;
}

int IndexOfViewpoint(std::span<const Viewpoint> set, const Viewpoint& viewpoint) {
  for (std::size_t i = 0; i < set.size(); ++i) {
    if (set[i].elevation_deg == viewpoint.elevation_deg && set[i].azimuth_deg == viewpoint.azimuth_deg) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

std::string ViewElevationsText(std::span<const float> elevations_deg) {
  std::string out;
  for (float e : elevations_deg) {
    if (!out.empty()) out += ',';
    out += FormatNumber("%g", e);
  }
  return out;
}

Status ValidateViewElevations(std::span<const float> elevations_deg) {
  if (elevations_deg.empty() || elevations_deg.size() > kMaxViewElevations) {
    return MakeError(ErrorCode::kInvalidArgument, "view elevations: give 1 to " + std::to_string(kMaxViewElevations) +
                                                      ", not " + std::to_string(elevations_deg.size()));
  }
  for (std::size_t i = 0; i < elevations_deg.size(); ++i) {
    const float e = elevations_deg[i];
    if (!std::isfinite(e) || !(e > -90.0f && e < 90.0f)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "view elevation " + FormatNumber("%g", e) + " outside (-90, 90) degrees");
    }
    if (std::find(elevations_deg.begin(), elevations_deg.begin() + static_cast<std::ptrdiff_t>(i), e) !=
        elevations_deg.begin() + static_cast<std::ptrdiff_t>(i)) {
      return MakeError(ErrorCode::kInvalidArgument, "view elevation " + FormatNumber("%g", e) + " given twice");
    }
  }
  return {};
}

Eigen::Vector3f AzimuthReference(const Eigen::Vector3f& up) {
  const Eigen::Vector3f u = up.normalized();
  Eigen::Index axis = 0;
  u.cwiseAbs().minCoeff(&axis);  // the first minimum on ties
  const Eigen::Vector3f e = Eigen::Vector3f::Unit(axis);
  return (e - e.dot(u) * u).normalized();
}

Result<Eigen::Vector3f> CameraPosition(const Cloud& object, const Viewpoint& viewpoint, const ViewParams& params) {
  constexpr std::string_view kStage = "CameraPosition";
  if (auto ok = CheckViewParams(params, viewpoint, kStage); !ok) return std::unexpected(ok.error());
  if (auto ok = internal::CheckCloud(object, 1, false, kStage); !ok) return std::unexpected(ok.error());
  Eigen::Vector3f lo = object.points.front();
  Eigen::Vector3f hi = lo;
  for (const auto& p : object.points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3d centre = 0.5 * (lo.cast<double>() + hi.cast<double>());
  double radius = 0.0;
  for (const auto& p : object.points) radius = std::max(radius, (p.cast<double>() - centre).norm());
  if (!(radius > 0.0)) {
    return MakeError(ErrorCode::kFailedPrecondition, Prefix(kStage) + "all points coincide: the object has no size");
  }
  const Eigen::Vector3d camera =
      centre + static_cast<double>(params.distance_factor) * radius * ViewDirection(viewpoint, params.up);
  return camera.cast<float>();
}

Result<std::vector<int>> HiddenPointRemoval(const Cloud& cloud, const Eigen::Vector3f& camera,
                                            const HprParams& params) {
  constexpr std::string_view kStage = "HiddenPointRemoval";
  if (auto ok = CheckHprParams(params, kStage); !ok) return std::unexpected(ok.error());
  if (!camera.allFinite() || camera.cwiseAbs().maxCoeff() > kMaxCoordinate) {
    return MakeError(ErrorCode::kInvalidArgument,
                     Prefix(kStage) + "the camera is not finite or has a coordinate beyond " + G(kMaxCoordinate));
  }
  if (auto ok = internal::CheckCloud(cloud, kMinStagePoints, false, kStage); !ok) return std::unexpected(ok.error());

  // qhull keeps one of two coincident points as a vertex; duplicates take their first's verdict.
  const std::vector<int> first = internal::FirstOccurrence(cloud);
  std::vector<int> distinct;
  for (std::size_t i = 0; i < first.size(); ++i) {
    if (first[i] == static_cast<int>(i)) distinct.push_back(static_cast<int>(i));
  }
  auto flipped = FlipPoints(cloud, distinct, camera, params.radius_exponent, kStage);
  if (!flipped) return std::unexpected(flipped.error());
  std::vector<Eigen::Vector3d>& points = *flipped;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  // The hull's vertices do not change under translation; centred, the flipped points reach
  // qhull (in float) with coordinates the size of the flipped cap rather than of 2R, and float
  // rounding moves them by a fraction of that.
  for (auto& p : points) p -= mean;
  points.push_back(-mean);  // the camera, last
  if (auto ok = CheckNotFlat(points, kStage); !ok) return std::unexpected(ok.error());

  auto hull = HullVertices(points, kStage);
  if (!hull) return std::unexpected(hull.error());
  // A camera outside the cloud's convex hull has a plane through it with every point on one
  // side; flipping keeps directions from the camera, so it is then a vertex, and only then.
  const int camera_index = static_cast<int>(distinct.size());
  if (hull->back() != camera_index) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     Prefix(kStage) + "the camera is on or inside the cloud's convex hull: HPR needs a viewpoint "
                                      "outside the object");
  }
  std::vector<char> visible(cloud.size(), 0);
  for (std::size_t k = 0; k + 1 < hull->size(); ++k) visible[static_cast<std::size_t>(distinct[(*hull)[k]])] = 1;
  std::vector<int> out;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (visible[static_cast<std::size_t>(first[i])]) out.push_back(static_cast<int>(i));
  }
  return out;
}

namespace {

// Each point moved along its camera ray by a Gaussian of this standard deviation.
void AddDepthNoise(std::vector<Eigen::Vector3f>& points, const Eigen::Vector3f& camera, float sd,
                   std::mt19937_64& rng) {
  std::normal_distribution<double> offset(0.0, static_cast<double>(sd));
  for (Eigen::Vector3f& p : points) {
    const Eigen::Vector3d ray = (p - camera).cast<double>();
    const double length = ray.norm();
    if (length > 0.0) p = (p.cast<double>() + offset(rng) * ray / length).cast<float>();
  }
}

// ViewParams::flying_pixels: round(fraction x points) copies of points drawn at random from the
// twice as many most grazing ones (smallest |normal . ray|), each pushed back along its ray.
std::vector<Eigen::Vector3f> FlyingPixels(const Cloud& view, const Eigen::Vector3f& camera, float fraction,
                                          float extent, std::mt19937_64& rng) {
  const double wanted = static_cast<double>(fraction) * static_cast<double>(view.size());
  const auto count = static_cast<std::size_t>(std::lround(wanted));
  if (count == 0) return {};
  std::vector<std::pair<float, int>> grazing(view.size());
  for (std::size_t i = 0; i < view.size(); ++i) {
    const Eigen::Vector3f ray = (view.points[i] - camera).normalized();
    const float cosine = view.HasNormals() ? std::abs(view.normals[i].normalized().dot(ray)) : 0.0f;
    grazing[i] = {std::isfinite(cosine) ? cosine : 1.0f, static_cast<int>(i)};
  }
  const std::size_t pool = std::min(view.size(), 2 * count);
  std::partial_sort(grazing.begin(), grazing.begin() + static_cast<std::ptrdiff_t>(pool), grazing.end());
  std::shuffle(grazing.begin(), grazing.begin() + static_cast<std::ptrdiff_t>(pool), rng);
  std::uniform_real_distribution<double> push(0.0, 0.3 * static_cast<double>(extent));
  std::vector<Eigen::Vector3f> out;
  out.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const Eigen::Vector3d at = view.points[static_cast<std::size_t>(grazing[k].second)].cast<double>();  // k < pool
    const Eigen::Vector3d ray = at - camera.cast<double>();
    const double length = ray.norm();
    const Eigen::Vector3d pushed = length > 0.0 ? Eigen::Vector3d(at + push(rng) * ray / length) : at;
    out.push_back(pushed.cast<float>());
  }
  return out;
}

// The plane orthogonal to `up` through the complete cloud's lowest point: the table under it.
SupportPlane TablePlane(const Cloud& complete, const Eigen::Vector3f& up, float distance) {
  float floor = std::numeric_limits<float>::infinity();
  for (const Eigen::Vector3f& p : complete.points) floor = std::min(floor, p.dot(up));
  return {.normal = up, .offset = -floor, .distance = distance};
}

// ViewParams::occlusion: the points on the far side of a straight edge across the image, at an
// angle drawn from `seed`, the fraction of the view's points with the lowest image coordinate
// across the edge.
Cloud Occlude(const Cloud& view, const Eigen::Vector3f& camera, float fraction, std::uint64_t seed) {
  if (fraction == 0.0f || view.empty()) return view;
  Eigen::Vector3f centre = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& p : view.points) centre += p / static_cast<float>(view.size());
  const Eigen::Vector3f axis = (centre - camera).normalized(), u = axis.unitOrthogonal(), v = axis.cross(u);
  std::mt19937_64 rng(seed);
  const float angle = std::uniform_real_distribution<float>(0.0f, 2.0f * std::numbers::pi_v<float>)(rng);
  const Eigen::Vector3f across = std::cos(angle) * u + std::sin(angle) * v;
  std::vector<float> image(view.size());
  for (std::size_t i = 0; i < view.size(); ++i) {
    const Eigen::Vector3f ray = view.points[i] - camera;
    image[i] = across.dot(ray) / std::max(axis.dot(ray), 1e-6f);
  }
  std::vector<float> sorted = image;
  const auto cut = static_cast<std::size_t>(std::floor(fraction * static_cast<float>(view.size())));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(cut), sorted.end());
  const float edge = sorted[cut];
  std::vector<std::size_t> kept;
  for (std::size_t i = 0; i < view.size(); ++i) {
    if (image[i] >= edge) kept.push_back(i);
  }
  return SelectPoints<std::size_t>(view, kept);
}

// ViewParams::support_plane's points for a view: candidates drawn around random base points,
// kept when they lie outside the footprint and in sight of the camera; at most 50 draws a point.
std::vector<Eigen::Vector3f> SupportPlane(const Cloud& complete, const Cloud& view, const Eigen::Vector3f& camera,
                                          const ViewParams& params, float extent, std::mt19937_64& rng) {
  const Eigen::Vector3f up = params.up.normalized();
  const float floor = -TablePlane(complete, up, 0.0f).offset;
  const auto count = static_cast<std::size_t>(std::ceil(params.support_plane * static_cast<double>(view.size())));
  if (count == 0 || !(camera.dot(up) > floor + 0.05f * extent)) return {};
  std::vector<Eigen::Vector3f> base;  // on the plane
  for (const Eigen::Vector3f& p : complete.points) {
    if (p.dot(up) <= floor + 0.05f * extent) base.push_back(p - (p.dot(up) - floor) * up);
  }
  const Eigen::Vector3f side = up.unitOrthogonal(), across = up.cross(side);
  std::uniform_int_distribution<std::size_t> pick(0, base.size() - 1);
  std::uniform_real_distribution<float> angle(0.0f, 2.0f * std::numbers::pi_v<float>), reach(0.0f, kSupportPlaneReach);
  const float footprint = 0.03f * extent, sight = 0.02f * extent;
  const auto hidden = [&](const Eigen::Vector3f& q) {
    const Eigen::Vector3f ray = camera - q;
    const float length = ray.norm();
    for (const Eigen::Vector3f& p : view.points) {
      const float t = (p - q).dot(ray) / length;
      if (t > 2.0f * sight && t < length && (p - q).squaredNorm() - t * t < sight * sight) return true;
    }
    return false;
  };
  std::vector<Eigen::Vector3f> out;
  for (std::size_t draw = 0; draw < 50 * count && out.size() < count; ++draw) {
    const float a = angle(rng), r = reach(rng) * extent;
    const Eigen::Vector3f q = base[pick(rng)] + r * (std::cos(a) * side + std::sin(a) * across);
    const bool under = std::ranges::any_of(base, [&](const Eigen::Vector3f& b) {
      return (b - q).squaredNorm() < footprint * footprint;
    });
    if (!under && !hidden(q)) out.push_back(q);
  }
  return out;
}

}  // namespace

Cloud CutHoles(const Cloud& view, float fraction, float radius, std::uint64_t seed) {
  const double n = static_cast<double>(view.size());
  const auto wanted = static_cast<std::size_t>(std::ceil(static_cast<double>(fraction) * n));
  if (wanted == 0) return view;
  const auto least = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil((1.0 - fraction) * n / 2.0)));
  std::mt19937_64 rng(seed);
  std::vector<int> left(view.size());
  std::iota(left.begin(), left.end(), 0);
  std::vector<char> passed(view.size(), 0);  // centres whose ball would cut too much
  std::size_t centres = left.size();         // points left that are not passed over
  const float squared = radius * radius;
  while (view.size() - left.size() < wanted && centres > 0) {
    std::uniform_int_distribution<std::size_t> pick(0, left.size() - 1);
    const auto c = static_cast<std::size_t>(left[pick(rng)]);
    if (passed[c]) continue;
    const Eigen::Vector3f centre = view.points[c];
    const auto inside = [&](int i) {
      return (view.points[static_cast<std::size_t>(i)] - centre).squaredNorm() <= squared;
    };
    std::size_t cut = 0, cut_centres = 0;
    for (int i : left) {
      if (!inside(i)) continue;
      ++cut;
      cut_centres += passed[static_cast<std::size_t>(i)] ? 0 : 1;
    }
    if (left.size() - cut < least) {
      passed[c] = 1;
      --centres;
      continue;
    }
    std::erase_if(left, inside);
    centres -= cut_centres;
  }
  return SelectPoints<int>(view, left);
}

namespace {

// The visible subset as a depth camera and a segmentation deliver it: the table under it, another
// object in front, holes, flying pixels, depth noise, and the table removed again.
Result<Cloud> AsDelivered(const Cloud& complete, Cloud view, const Eigen::Vector3f& camera,
                          const ViewParams& params) {
  auto extent = EstimateObjectExtent(complete);
  if (!extent) return std::unexpected(extent.error());
  if (params.support_plane > 0.0f) {  // a generator of its own, so that views without keep their noise and holes
    std::mt19937_64 plane_rng(params.noise_seed ^ 0x3c6ef372fe94f82bULL);
    const std::vector<Eigen::Vector3f> plane = SupportPlane(complete, view, camera, params, *extent, plane_rng);
    view.points.insert(view.points.end(), plane.begin(), plane.end());
    if (!view.normals.empty()) view.normals.resize(view.points.size(), params.up.normalized());
  }
  // A generator of its own, so that views without keep their noise and holes.
  view = Occlude(view, camera, params.occlusion, params.noise_seed ^ 0xbb67ae8584caa73bULL);
  if (params.holes > 0.0f) {  // a generator of its own, so that views without holes keep their noise
    view = CutHoles(view, params.holes, kViewHoleRadius * *extent, params.noise_seed ^ 0x6a09e667f3bcc909ULL);
  }
  std::mt19937_64 rng(params.noise_seed);
  const std::vector<Eigen::Vector3f> flying = FlyingPixels(view, camera, params.flying_pixels, *extent, rng);
  if (params.depth_noise > 0.0f) AddDepthNoise(view.points, camera, params.depth_noise * *extent, rng);
  view.points.insert(view.points.end(), flying.begin(), flying.end());
  if (params.depth_noise > 0.0f || params.flying_pixels > 0.0f) view.normals.clear();  // holes keep them
  if (params.support_plane_removal > 0.0f) {  // last: the client sees the noisy cloud
    const auto table = TablePlane(complete, params.up.normalized(), params.support_plane_removal * *extent);
    auto removed = RemoveSupportPlane(view, table, camera);
    if (!removed) return std::unexpected(removed.error());
    view = std::move(*removed);
  }
  return view;
}

// The view both visibility tests share: the camera, the visible subset, the table under it,
// holes, flying pixels, depth noise and frame.
template <typename Visible>
Result<Cloud> RenderView(const Cloud& complete, const Viewpoint& viewpoint, const ViewParams& params,
                         Visible visible_from) {
  if (!(params.depth_noise >= 0.0f && params.depth_noise <= 0.2f)) {
    return MakeError(ErrorCode::kInvalidArgument, "RenderPartialView: depth_noise " + G(params.depth_noise) +
                                                      " is not in [0, 0.2] (a fraction of the object's extent)");
  }
  if (!(params.flying_pixels >= 0.0f && params.flying_pixels <= 0.5f)) {
    return MakeError(ErrorCode::kInvalidArgument, "RenderPartialView: flying_pixels " + G(params.flying_pixels) +
                                                      " is not in [0, 0.5] (a fraction of the visible points)");
  }
  if (!(params.holes >= 0.0f && params.holes <= 0.5f)) {
    return MakeError(ErrorCode::kInvalidArgument, "RenderPartialView: holes " + G(params.holes) +
                                                      " is not in [0, 0.5] (a fraction of the visible points)");
  }
  if (!(params.support_plane >= 0.0f && params.support_plane <= 0.5f)) {
    return MakeError(ErrorCode::kInvalidArgument, "RenderPartialView: support_plane " + G(params.support_plane) +
                                                      " is not in [0, 0.5] (a fraction of the visible points)");
  }
  if (!(params.occlusion >= 0.0f && params.occlusion <= 0.7f)) {
    return MakeError(ErrorCode::kInvalidArgument, "RenderPartialView: occlusion " + G(params.occlusion) +
                                                      " is not in [0, 0.7] (a fraction of the visible points)");
  }
  if (!(params.support_plane_removal >= 0.0f && params.support_plane_removal <= 0.2f)) {
    return MakeError(ErrorCode::kInvalidArgument, "RenderPartialView: support_plane_removal " +
                                                      G(params.support_plane_removal) +
                                                      " is not in [0, 0.2] (object extents)");
  }
  auto camera = CameraPosition(complete, viewpoint, params);
  if (!camera) return std::unexpected(camera.error());
  Result<std::vector<int>> visible = visible_from(*camera);
  if (!visible) return std::unexpected(visible.error());
  Cloud view = SelectPoints<int>(complete, *visible);
  if (params.holes > 0.0f || params.depth_noise > 0.0f || params.flying_pixels > 0.0f || params.support_plane > 0.0f ||
      params.occlusion > 0.0f || params.support_plane_removal > 0.0f) {
    auto changed = AsDelivered(complete, std::move(view), *camera, params);
    if (!changed) return changed;
    view = std::move(*changed);
  }
  if (params.sensor_frame) {
    for (Eigen::Vector3f& p : view.points) p -= *camera;
  }
  return view;
}

}  // namespace

Result<Cloud> RenderPartialView(const Cloud& complete, const Viewpoint& viewpoint, const ViewParams& params) {
  return RenderView(complete, viewpoint, params,
                    [&](const Eigen::Vector3f& camera) { return HiddenPointRemoval(complete, camera, params.hpr); });
}

Result<Cloud> RenderPartialView(const Cloud& complete, const Mesh& mesh, const Viewpoint& viewpoint,
                                const ViewParams& params, const MeshVisibilityParams& visibility) {
  return RenderView(complete, viewpoint, params, [&](const Eigen::Vector3f& camera) {
    return MeshVisibility(mesh, complete, camera, visibility);
  });
}

Result<std::vector<Cloud>> RenderPaperViews(const Cloud& complete, const ViewParams& params) {
  std::vector<Cloud> views;
  for (const Viewpoint& viewpoint : PaperViewpoints()) {
    auto view = RenderPartialView(complete, viewpoint, params);
    if (!view) return std::unexpected(view.error());
    views.push_back(std::move(*view));
  }
  return views;
}

float HprRadiusExponentFor(std::size_t num_points) {
  if (num_points == 0) return 1.5f;
  const double doublings = std::log2(static_cast<double>(num_points) / static_cast<double>(kDenseViewSamples));
  return static_cast<float>(std::clamp(2.25 + 0.25 * doublings, 1.5, 3.0));
}

namespace {

// The largest visible fraction, the origin's camera first; it stops as soon as one exceeds
// stop_above (LooksComplete needs no more).
Result<double> LargestVisibleFraction(const Cloud& cloud, const CompletenessParams& params, double stop_above) {
  if (params.max_points < 4 || params.directions < 1 || params.directions > 10000) {
    return MakeError(ErrorCode::kInvalidArgument, "completeness test: max_points " + std::to_string(params.max_points) +
                                                      " below 4 or directions " + std::to_string(params.directions) +
                                                      " not in [1, 10000]");
  }
  const Cloud subset = RandomSubset(cloud, params.max_points, params.seed);
  ViewParams view;
  view.hpr.radius_exponent = HprRadiusExponentFor(subset.size());
  const auto fraction = [&](const std::vector<int>& visible) {
    return static_cast<double>(visible.size()) / static_cast<double>(subset.size());
  };
  double best = 0.0;
  // The sensor of a cloud in its frame; refused (and left out) when the origin is inside or on
  // the cloud's hull or at a point, as for a whole object centred on it.
  if (auto visible = HiddenPointRemoval(subset, Eigen::Vector3f::Zero(), view.hpr); visible) {
    best = fraction(*visible);
  }
  // A Fibonacci sphere: direction k at height z_k = 1 - (2k + 1) / n, turned by the golden angle.
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < params.directions && best <= stop_above; ++k) {
    const double z = 1.0 - (2.0 * k + 1.0) / params.directions;
    const Viewpoint viewpoint{static_cast<float>(std::asin(z) / kDegToRad),
                              static_cast<float>(std::fmod(golden * k, 2.0 * std::numbers::pi) / kDegToRad)};
    auto camera = CameraPosition(subset, viewpoint, view);
    if (!camera) return std::unexpected(camera.error());
    auto visible = HiddenPointRemoval(subset, *camera, view.hpr);
    if (!visible) return std::unexpected(visible.error());
    best = std::max(best, fraction(*visible));
  }
  return best;
}

}  // namespace

Result<double> MaxVisibleFraction(const Cloud& cloud, const CompletenessParams& params) {
  return LargestVisibleFraction(cloud, params, 1.0);
}

Result<bool> LooksComplete(const Cloud& cloud, const CompletenessParams& params) {
  if (!(params.max_visible_fraction >= 0.0 && params.max_visible_fraction <= 1.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "completeness test: max_visible_fraction " +
                                                      G(params.max_visible_fraction) + " is not in [0, 1]");
  }
  auto fraction = LargestVisibleFraction(cloud, params, params.max_visible_fraction);
  if (!fraction) return std::unexpected(fraction.error());
  return *fraction <= params.max_visible_fraction;
}

Result<std::vector<Cloud>> RenderPaperViews(const Mesh& mesh, const ViewParams& params, const SampleParams& sample) {
  auto dense = SampleSurface(mesh, sample);
  if (!dense) return std::unexpected(dense.error());
  return RenderPaperViews(*dense, params);
}

}  // namespace gsh
