#pragma once
// Deterministic synthetic clouds for tests, made in code. Same numbers on every platform: the
// random shapes draw from SplitMix64 (no std:: distributions, whose output is
// implementation-defined). Every shape comes with its analytic outward unit normals.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <numeric>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gsh/cloud.h"

namespace gsh::test {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  std::size_t Below(std::size_t n) { return static_cast<std::size_t>(Uniform() * static_cast<double>(n)); }

 private:
  std::uint64_t state_;
};

inline void AddPoint(Cloud& cloud, const Eigen::Vector3d& point, const Eigen::Vector3d& normal) {
  cloud.points.push_back(point.cast<float>());
  cloud.normals.push_back(normal.normalized().cast<float>());
}

// Fibonacci lattice: near-uniform, no clumps (every point has ~6 equidistant neighbours).
inline Cloud MakeSphere(int n, float radius = 1.0f, const Eigen::Vector3f& centre = Eigen::Vector3f::Zero()) {
  Cloud cloud;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Eigen::Vector3d u(r * std::cos(golden * i), r * std::sin(golden * i), z);
    AddPoint(cloud, centre.cast<double>() + radius * u, u);
  }
  return cloud;
}

// Closed cylinder along z, centred at the origin, uniformly random over its area.
inline Cloud MakeCylinder(int n, float radius = 0.5f, float height = 2.0f, std::uint64_t seed = 1) {
  Cloud cloud;
  SplitMix64 rng(seed);
  const double side = 2.0 * std::numbers::pi * radius * height;
  const double cap = std::numbers::pi * radius * radius;
  for (int i = 0; i < n; ++i) {
    const double pick = rng.Uniform() * (side + 2.0 * cap);
    const double angle = 2.0 * std::numbers::pi * rng.Uniform();
    if (pick < side) {
      const double z = (rng.Uniform() - 0.5) * height;
      const Eigen::Vector3d radial(std::cos(angle), std::sin(angle), 0.0);
      AddPoint(cloud, radius * radial + Eigen::Vector3d(0, 0, z), radial);
    } else {
      const double r = radius * std::sqrt(rng.Uniform());
      const double sign = pick < side + cap ? 1.0 : -1.0;
      AddPoint(cloud, Eigen::Vector3d(r * std::cos(angle), r * std::sin(angle), sign * height / 2),
               Eigen::Vector3d(0, 0, sign));
    }
  }
  return cloud;
}

// Surface of an axis-aligned box centred at the origin, uniformly random over its area.
inline Cloud MakeBoxSurface(int n, const Eigen::Vector3f& size = Eigen::Vector3f(1.0f, 0.6f, 0.4f),
                            std::uint64_t seed = 1) {
  Cloud cloud;
  SplitMix64 rng(seed);
  const Eigen::Vector3d s = size.cast<double>();
  const double areas[3] = {s.y() * s.z(), s.x() * s.z(), s.x() * s.y()};  // faces normal to x, y, z
  const double total = 2.0 * (areas[0] + areas[1] + areas[2]);
  for (int i = 0; i < n; ++i) {
    double pick = rng.Uniform() * total;
    int axis = 0;
    while (axis < 2 && pick >= 2.0 * areas[axis]) pick -= 2.0 * areas[axis++];
    const double sign = pick < areas[axis] ? 1.0 : -1.0;
    Eigen::Vector3d p((rng.Uniform() - 0.5) * s.x(), (rng.Uniform() - 0.5) * s.y(), (rng.Uniform() - 0.5) * s.z());
    p[axis] = sign * s[axis] / 2;
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    normal[axis] = sign;
    AddPoint(cloud, p, normal);
  }
  return cloud;
}

// Torus around z (major radius R, tube radius r), uniformly random over its area (rejection on
// the tube angle, whose area element grows with R + r cos v).
inline Cloud MakeTorus(int n, float major = 1.0f, float minor = 0.3f, std::uint64_t seed = 1) {
  Cloud cloud;
  SplitMix64 rng(seed);
  while (static_cast<int>(cloud.size()) < n) {
    const double u = 2.0 * std::numbers::pi * rng.Uniform();
    const double v = 2.0 * std::numbers::pi * rng.Uniform();
    if (rng.Uniform() * (major + minor) > major + minor * std::cos(v)) continue;
    const Eigen::Vector3d normal(std::cos(v) * std::cos(u), std::cos(v) * std::sin(u), std::sin(v));
    const Eigen::Vector3d centre(major * std::cos(u), major * std::sin(u), 0.0);
    AddPoint(cloud, centre + minor * normal, normal);
  }
  return cloud;
}

// The part of an ellipsoid (semi-axes `radii`, centred at the origin) a distant viewer in
// direction `view_direction` sees: n points, uniformly random over the ellipsoid's area, whose
// outward normal faces the viewer (n . view_direction > 0).
inline Cloud MakeEllipsoidView(int n, const Eigen::Vector3f& radii = Eigen::Vector3f(1.0f, 0.7f, 0.5f),
                               const Eigen::Vector3f& view_direction = Eigen::Vector3f::UnitZ(),
                               std::uint64_t seed = 1) {
  Cloud cloud;
  SplitMix64 rng(seed);
  const Eigen::Vector3d a = radii.cast<double>();
  const Eigen::Vector3d view = view_direction.cast<double>().normalized();
  // Area element of x = a .* u over the unit sphere: |(bc u_x, ac u_y, ab u_z)|.
  const Eigen::Vector3d weights(a.y() * a.z(), a.x() * a.z(), a.x() * a.y());
  const double max_weight = weights.maxCoeff();
  while (static_cast<int>(cloud.size()) < n) {
    const double z = 2.0 * rng.Uniform() - 1.0;
    const double phi = 2.0 * std::numbers::pi * rng.Uniform();
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d u(r * std::cos(phi), r * std::sin(phi), z);
    if (rng.Uniform() * max_weight > weights.cwiseProduct(u).norm()) continue;
    const Eigen::Vector3d p = a.cwiseProduct(u);
    const Eigen::Vector3d normal = p.cwiseQuotient(a.cwiseProduct(a)).normalized();
    if (normal.dot(view) <= 0.0) continue;
    AddPoint(cloud, p, normal);
  }
  return cloud;
}

// A width x height rectangle in the z = 0 plane centred at the origin, uniformly random.
inline Cloud MakePlanePatch(int n, float width = 1.0f, float height = 1.0f, std::uint64_t seed = 1) {
  Cloud cloud;
  SplitMix64 rng(seed);
  for (int i = 0; i < n; ++i) {
    AddPoint(cloud, Eigen::Vector3d((rng.Uniform() - 0.5) * width, (rng.Uniform() - 0.5) * height, 0.0),
             Eigen::Vector3d::UnitZ());
  }
  return cloud;
}

// n evenly spaced points on the x axis from 0 to length (no normals: a line has none).
inline Cloud MakeLine(int n, float length = 1.0f) {
  Cloud cloud;
  for (int i = 0; i < n; ++i)
    cloud.points.emplace_back(length * static_cast<float>(i) / static_cast<float>(n - 1), 0.0f, 0.0f);
  return cloud;
}

// Uniformly random rotation (Shoemake's unit quaternion).
inline Eigen::Matrix3f RandomRotation(std::uint64_t seed) {
  SplitMix64 rng(seed);
  const double u1 = rng.Uniform(), u2 = 2.0 * std::numbers::pi * rng.Uniform(),
               u3 = 2.0 * std::numbers::pi * rng.Uniform();
  const Eigen::Quaterniond q(std::sqrt(u1) * std::cos(u3), std::sqrt(1.0 - u1) * std::sin(u2),
                             std::sqrt(1.0 - u1) * std::cos(u2), std::sqrt(u1) * std::sin(u3));
  return q.normalized().toRotationMatrix().cast<float>();
}

// p -> scale * R p + t; normals -> R n.
inline Cloud Transformed(const Cloud& cloud, const Eigen::Matrix3f& rotation,
                         const Eigen::Vector3f& translation = Eigen::Vector3f::Zero(), float scale = 1.0f) {
  Cloud out;
  out.points.reserve(cloud.size());
  for (const auto& p : cloud.points) out.points.push_back(scale * (rotation * p) + translation);
  for (const auto& n : cloud.normals) out.normals.push_back((rotation * n).normalized());
  return out;
}

inline Cloud Scaled(const Cloud& cloud, float scale) {
  return Transformed(cloud, Eigen::Matrix3f::Identity(), Eigen::Vector3f::Zero(), scale);
}

// A random order of 0 .. n-1 (Fisher-Yates).
inline std::vector<int> RandomPermutation(int n, std::uint64_t seed) {
  std::vector<int> order(static_cast<std::size_t>(n));
  std::iota(order.begin(), order.end(), 0);
  SplitMix64 rng(seed);
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.Below(i)]);
  return order;
}

// out[i] = cloud[order[i]].
inline Cloud Permuted(const Cloud& cloud, const std::vector<int>& order) {
  Cloud out;
  for (int i : order) out.points.push_back(cloud.points[static_cast<std::size_t>(i)]);
  if (cloud.HasNormals()) {
    for (int i : order) out.normals.push_back(cloud.normals[static_cast<std::size_t>(i)]);
  }
  return out;
}

// a's points then b's; normals kept only when both have them.
inline Cloud Concatenated(const Cloud& a, const Cloud& b) {
  Cloud out = a;
  out.points.insert(out.points.end(), b.points.begin(), b.points.end());
  if (a.HasNormals() && b.HasNormals()) {
    out.normals.insert(out.normals.end(), b.normals.begin(), b.normals.end());
  } else {
    out.normals.clear();
  }
  return out;
}

}  // namespace gsh::test
