#pragma once
// A deterministic stand-in for a triangulated partial view: the visible half of an ellipsoid,
// sampled as a latitude/longitude grid and triangulated with one diagonal per quad (six
// neighbours inside), vertex ids shuffled the way farthest-point sampling leaves them, and
// surface types in stripes that recur across the view plus 10% label noise, as k-means types
// of FPFH descriptors do. Header-only so that benchmarks and tests share it.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "gsh/surface_graph.h"

namespace gsh {

struct SyntheticView {
  SurfaceGraph graph;  // with Euclidean edge lengths
  std::vector<int> labels;
  std::vector<Eigen::Vector3f> points;
};

namespace synthetic_detail {

// splitmix64: the same stream on every platform (std distributions are not).
inline std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace synthetic_detail

inline SyntheticView MakeSyntheticView(int num_points, int num_types = 8, std::uint64_t seed = 1) {
  using synthetic_detail::Mix;
  const int rows = std::max(1, static_cast<int>(std::lround(std::sqrt(static_cast<double>(num_points)))));
  const int cols = (num_points + rows - 1) / rows;
  const auto grid_index = [&](int r, int c) { return r * cols + c; };
  const auto exists = [&](int r, int c) { return r < rows && c < cols && grid_index(r, c) < num_points; };

  // Shuffled ids: id[grid index].
  std::vector<int> id(static_cast<std::size_t>(num_points));
  for (int i = 0; i < num_points; ++i) id[i] = i;
  for (int i = num_points - 1; i > 0; --i) {
    const std::uint64_t draw = Mix(seed * 7919u + static_cast<std::uint64_t>(i));
    const auto j = static_cast<int>(draw % static_cast<std::uint64_t>(i + 1));
    std::swap(id[i], id[j]);
  }

  SyntheticView view;
  view.points.resize(static_cast<std::size_t>(num_points));
  view.labels.resize(static_cast<std::size_t>(num_points));
  constexpr double kPi = std::numbers::pi;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols && exists(r, c); ++c) {
      const double u = cols > 1 ? static_cast<double>(c) / (cols - 1) : 0.5;  // longitude in [-90, 90] deg
      const double w = rows > 1 ? static_cast<double>(r) / (rows - 1) : 0.5;  // latitude in [-75, 75] deg
      const double lon = (u - 0.5) * kPi;
      const double lat = (w - 0.5) * kPi * 150.0 / 180.0;
      const int v = id[grid_index(r, c)];
      view.points[v] = Eigen::Vector3f(static_cast<float>(1.0 * std::cos(lat) * std::sin(lon)),
                                       static_cast<float>(0.7 * std::sin(lat)),
                                       static_cast<float>(0.5 * std::cos(lat) * std::cos(lon)));
      const double stripe = 2.0 * (3.0 * u + 2.0 * w + 0.25 * std::sin(9.0 * u) * std::cos(7.0 * w));
      int type = static_cast<int>(std::floor(stripe)) % num_types;
      const std::uint64_t h = Mix(seed * 104729u + static_cast<std::uint64_t>(v));
      if (h % 10 == 0) type = static_cast<int>((h >> 8) % static_cast<std::uint64_t>(num_types));
      view.labels[v] = type;
    }
  }

  std::vector<std::pair<int, int>> edges;
  std::vector<float> lengths;
  const auto add = [&](int r0, int c0, int r1, int c1) {
    if (!exists(r1, c1)) return;
    const int a = id[grid_index(r0, c0)];
    const int b = id[grid_index(r1, c1)];
    edges.emplace_back(a, b);
    lengths.push_back((view.points[a] - view.points[b]).norm());
  };
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols && exists(r, c); ++c) {
      add(r, c, r, c + 1);
      add(r, c, r + 1, c);
      add(r, c, r + 1, c + 1);  // the quad's diagonal
    }
  }
  view.graph = std::move(GraphFromEdges(num_points, edges, lengths)).value();
  return view;
}

}  // namespace gsh
