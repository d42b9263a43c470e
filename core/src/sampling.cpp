// Area-weighted uniform surface sampling: a triangle is drawn with probability proportional to
// its area, then a point uniformly inside it (Osada et al. 2002, eq. 1).
#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "gsh/sampling.h"

namespace gsh {
namespace {

// A uniform double in [0, 1) from the top 53 bits: mt19937_64 is specified exactly by the
// standard, unlike the std distributions, so the same seed gives the same cloud everywhere.
double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

}  // namespace

Result<Cloud> SampleSurface(const Mesh& mesh, const SampleParams& params) {
  if (params.num_points == 0) return MakeError(ErrorCode::kInvalidArgument, "sampling: num_points must be > 0");
  if (mesh.triangles.empty()) return MakeError(ErrorCode::kInvalidArgument, "mesh has no triangles");
  const auto n = static_cast<int>(mesh.vertices.size());
  std::vector<double> cumulative;
  cumulative.reserve(mesh.triangles.size());
  double total = 0.0;
  for (const auto& t : mesh.triangles) {
    for (int index : t) {
      if (index < 0 || index >= n) {
        return MakeError(ErrorCode::kInvalidArgument, "mesh triangle refers to vertex " + std::to_string(index) +
                                                          " of " + std::to_string(n));
      }
      if (!mesh.vertices[static_cast<std::size_t>(index)].allFinite()) {
        return MakeError(ErrorCode::kInvalidArgument, "mesh has a non-finite vertex (" + std::to_string(index) + ")");
      }
    }
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])].cast<double>();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    total += std::isfinite(area) ? area : 0.0;
    cumulative.push_back(total);
  }
  if (!(total > 0.0) || !std::isfinite(total)) {
    return MakeError(ErrorCode::kInvalidArgument, "mesh has zero (or non-finite) surface area");
  }

  std::mt19937_64 rng(params.seed);
  Cloud cloud;
  cloud.points.reserve(params.num_points);
  cloud.normals.reserve(params.num_points);
  for (std::size_t i = 0; i < params.num_points; ++i) {
    const double target = Uniform01(rng) * total;
    auto it = std::upper_bound(cumulative.begin(), cumulative.end(), target);
    if (it == cumulative.end()) --it;
    const auto& t = mesh.triangles[static_cast<std::size_t>(it - cumulative.begin())];
    const Eigen::Vector3d a = mesh.vertices[static_cast<std::size_t>(t[0])].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[static_cast<std::size_t>(t[1])].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[static_cast<std::size_t>(t[2])].cast<double>();
    const double r1 = std::sqrt(Uniform01(rng));
    const double r2 = Uniform01(rng);
    const Eigen::Vector3d p = (1.0 - r1) * a + r1 * (1.0 - r2) * b + r1 * r2 * c;
    cloud.points.push_back(p.cast<float>());
    cloud.normals.push_back((b - a).cross(c - a).normalized().cast<float>());
  }
  return cloud;
}

}  // namespace gsh
