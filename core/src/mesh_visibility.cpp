// Visibility against the mesh itself (gsh/views.h, MeshVisibility): a depth buffer of the mesh
// seen from the camera, then a depth test for every sampled point.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "gsh/text.h"
#include "gsh/views.h"

namespace gsh {
namespace {

constexpr std::string_view kStage = "MeshVisibility: ";

// A pinhole camera at `camera` looking at `target`, whose image spans the sphere of `radius`
// around the target: pixel (u, v) and depth z of a point in front of it.
struct Pinhole {
  Eigen::Vector3d origin, forward, right, down;
  double scale = 0.0;  // pixels per unit of tangent
  double centre = 0.0;

  Pinhole(const Eigen::Vector3d& camera, const Eigen::Vector3d& target, double radius, int resolution)
      : origin(camera) {
    forward = (target - camera).normalized();
    const Eigen::Vector3d helper =
        std::abs(forward.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
    right = forward.cross(helper).normalized();
    down = forward.cross(right);
    const double distance = (target - camera).norm();
    const double half_tangent = radius / std::sqrt(std::max(distance * distance - radius * radius, 1e-30));
    scale = 0.5 * resolution / half_tangent;
    centre = 0.5 * resolution;
  }

  // x, y in pixels, z the depth along the optical axis.
  Eigen::Vector3d Project(const Eigen::Vector3f& p) const {
    const Eigen::Vector3d q = p.cast<double>() - origin;
    const double z = q.dot(forward);
    return {centre + scale * q.dot(right) / z, centre + scale * q.dot(down) / z, z};
  }
};

double EdgeFunction(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double x, double y) {
  return (b.x() - a.x()) * (y - a.y()) - (b.y() - a.y()) * (x - a.x());
}

// The nearest depth at every pixel centre a triangle covers (infinity where none does); 1/z is
// interpolated across a triangle, which is exact under perspective.
void Rasterise(const std::array<Eigen::Vector3d, 3>& v, int resolution, std::vector<float>& depth) {
  const double area = EdgeFunction(v[0], v[1], v[2].x(), v[2].y());
  if (!(std::abs(area) > 1e-12)) return;  // edge-on or degenerate: covers no pixel centre
  const auto first = [&](double lo) { return std::max(0, static_cast<int>(std::ceil(lo - 0.5))); };
  const auto last = [&](double hi) { return std::min(resolution - 1, static_cast<int>(std::floor(hi - 0.5))); };
  const int x0 = first(std::min({v[0].x(), v[1].x(), v[2].x()}));
  const int x1 = last(std::max({v[0].x(), v[1].x(), v[2].x()}));
  const int y0 = first(std::min({v[0].y(), v[1].y(), v[2].y()}));
  const int y1 = last(std::max({v[0].y(), v[1].y(), v[2].y()}));
  for (int y = y0; y <= y1; ++y) {
    const double py = y + 0.5;
    for (int x = x0; x <= x1; ++x) {
      const double px = x + 0.5;
      const double w0 = EdgeFunction(v[1], v[2], px, py) / area;
      const double w1 = EdgeFunction(v[2], v[0], px, py) / area;
      const double w2 = 1.0 - w0 - w1;
      if (w0 < 0.0 || w1 < 0.0 || w2 < 0.0) continue;
      const double z = 1.0 / (w0 / v[0].z() + w1 / v[1].z() + w2 / v[2].z());
      const std::size_t at = static_cast<std::size_t>(y) * static_cast<std::size_t>(resolution) +
                             static_cast<std::size_t>(x);
      depth[at] = std::min(depth[at], static_cast<float>(z));
    }
  }
}

Status CheckInputs(const Mesh& mesh, const Cloud& samples, const Eigen::Vector3f& camera,
                   const MeshVisibilityParams& params) {
  if (params.resolution < 16 || params.resolution > 4096) {
    return MakeError(ErrorCode::kInvalidArgument,
                     std::string(kStage) + "resolution " + std::to_string(params.resolution) + " is not in [16, 4096]");
  }
  if (!(params.depth_tolerance > 0.0f && params.depth_tolerance <= 100.0f) ||
      !(params.max_pixel_visits_per_pixel > 0.0f && params.max_pixel_visits_per_pixel <= 4096.0f)) {
    return MakeError(ErrorCode::kInvalidArgument, std::string(kStage) + "depth_tolerance must be in (0, 100] and " +
                                                      "max_pixel_visits_per_pixel in (0, 4096]");
  }
  if (!camera.allFinite()) {
    return MakeError(ErrorCode::kInvalidArgument, std::string(kStage) + "the camera is not finite");
  }
  if (samples.empty()) return MakeError(ErrorCode::kInvalidArgument, std::string(kStage) + "no points to test");
  for (const Eigen::Vector3f& p : samples.points) {
    if (!p.allFinite()) return MakeError(ErrorCode::kInvalidArgument, std::string(kStage) + "a point is not finite");
  }
  for (const auto& t : mesh.triangles) {
    for (int i : t) {
      if (i < 0 || static_cast<std::size_t>(i) >= mesh.vertices.size()) {
        return MakeError(ErrorCode::kInvalidArgument,
                         std::string(kStage) + "triangle vertex index " + std::to_string(i) + " out of range");
      }
      if (!mesh.vertices[static_cast<std::size_t>(i)].allFinite()) {
        return MakeError(ErrorCode::kInvalidArgument, std::string(kStage) + "a vertex is not finite");
      }
    }
  }
  return {};
}

// The sphere around the samples' bounding-box centre that holds every sample and every vertex
// used: nothing that can occlude a sample falls outside it.
std::pair<Eigen::Vector3d, double> BoundingSphere(const Mesh& mesh, const Cloud& samples) {
  Eigen::Vector3d lo = samples.points.front().cast<double>(), hi = lo;
  for (const Eigen::Vector3f& p : samples.points) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  double radius = 0.0;
  for (const Eigen::Vector3f& p : samples.points) radius = std::max(radius, (p.cast<double>() - centre).norm());
  for (const auto& t : mesh.triangles) {
    for (int i : t) {
      radius = std::max(radius, (mesh.vertices[static_cast<std::size_t>(i)].cast<double>() - centre).norm());
    }
  }
  return {centre, radius};
}

// The nearest depth per pixel of the projected triangles; the pixels their boxes cover are
// bounded before any is drawn.
Result<std::vector<float>> DepthBuffer(const Mesh& mesh, const Pinhole& pinhole, const MeshVisibilityParams& params) {
  const int n = params.resolution;
  std::vector<std::array<Eigen::Vector3d, 3>> projected;
  projected.reserve(mesh.triangles.size());
  double visits = 0.0;
  for (const auto& t : mesh.triangles) {
    std::array<Eigen::Vector3d, 3> v;
    for (int k = 0; k < 3; ++k) v[k] = pinhole.Project(mesh.vertices[static_cast<std::size_t>(t[k])]);
    const auto [xmin, xmax] = std::minmax({v[0].x(), v[1].x(), v[2].x()});
    const auto [ymin, ymax] = std::minmax({v[0].y(), v[1].y(), v[2].y()});
    visits += std::max(0.0, std::min(xmax, static_cast<double>(n)) - std::max(xmin, 0.0) + 1.0) *
              std::max(0.0, std::min(ymax, static_cast<double>(n)) - std::max(ymin, 0.0) + 1.0);
    projected.push_back(v);
  }
  const double budget = static_cast<double>(params.max_pixel_visits_per_pixel) * n * n;
  if (visits > budget) {
    return MakeError(ErrorCode::kResourceExhausted,
                     std::string(kStage) + "the mesh's triangles cover " +
                         FormatNumber("%g", visits / (double(n) * n)) + " images' worth of pixels (at most " +
                         FormatNumber("%g", params.max_pixel_visits_per_pixel) + ")");
  }
  std::vector<float> depth(static_cast<std::size_t>(n) * static_cast<std::size_t>(n),
                           std::numeric_limits<float>::infinity());
  for (const auto& v : projected) Rasterise(v, n, depth);
  return depth;
}

// The samples no deeper than the buffer at their pixel. A sample on the visible surface lies up
// to ~0.7 pixel from the pixel centre whose depth the buffer holds, so it may be deeper by that
// much times the surface's depth slope: the tolerance follows the buffer's own slope at the
// pixel (the smaller one-sided difference along each axis, so that a silhouette's jump does not
// count), not the sample's surface, which may be a face seen edge-on behind the visible one.
std::vector<int> SamplesInFront(const Cloud& samples, const Pinhole& pinhole, const std::vector<float>& depth,
                                const MeshVisibilityParams& params) {
  const int n = params.resolution;
  const auto at = [&](int x, int y) -> double {
    return depth[static_cast<std::size_t>(y) * static_cast<std::size_t>(n) + static_cast<std::size_t>(x)];
  };
  const auto slope = [&](int x, int y, int dx, int dy) {
    const double here = at(x, y);
    double best = std::numeric_limits<double>::infinity();
    for (int side : {-1, 1}) {
      const int xs = x + side * dx, ys = y + side * dy;
      if (xs >= 0 && ys >= 0 && xs < n && ys < n) best = std::min(best, std::abs(at(xs, ys) - here));
    }
    return std::isfinite(best) ? best : 0.0;
  };
  const double footprint_per_depth = 1.0 / pinhole.scale;  // a pixel's width at depth 1
  std::vector<int> visible;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Eigen::Vector3d q = pinhole.Project(samples.points[i]);
    const int x = std::clamp(static_cast<int>(std::floor(q.x())), 0, n - 1);
    const int y = std::clamp(static_cast<int>(std::floor(q.y())), 0, n - 1);
    const double nearest = at(x, y);
    if (!std::isfinite(nearest)) {  // no triangle covers the pixel centre: nothing in front
      visible.push_back(static_cast<int>(i));
      continue;
    }
    const double tolerance =
        params.depth_tolerance * (footprint_per_depth * q.z() + slope(x, y, 1, 0) + slope(x, y, 0, 1));
    if (q.z() <= nearest + tolerance) visible.push_back(static_cast<int>(i));
  }
  return visible;
}

}  // namespace

Result<std::vector<int>> MeshVisibility(const Mesh& mesh, const Cloud& samples, const Eigen::Vector3f& camera,
                                        const MeshVisibilityParams& params) {
  if (Status ok = CheckInputs(mesh, samples, camera, params); !ok) return std::unexpected(ok.error());
  const auto [centre, radius] = BoundingSphere(mesh, samples);
  const Eigen::Vector3d eye = camera.cast<double>();
  if (!(radius > 0.0) || (eye - centre).norm() <= radius * (1.0 + 1e-6)) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     std::string(kStage) + "the camera must lie outside the sphere around the object (radius " +
                         FormatNumber("%g", radius) + ")");
  }
  const Pinhole pinhole(eye, centre, radius, params.resolution);
  const Result<std::vector<float>> depth = DepthBuffer(mesh, pinhole, params);
  if (!depth) return std::unexpected(depth.error());
  return SamplesInFront(samples, pinhole, *depth, params);
}

}  // namespace gsh
