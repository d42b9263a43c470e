#pragma once
// A synthetic data set of meshes written as OBJ files (3 classes: box, cylinder, sphere, with
// random proportions, size and rotation), for the trainer and evaluator tests.

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "gsh/cloud.h"
#include "gsh/sampling.h"
#include "gsh/views.h"
#include "gsh/training.h"

namespace gsh::test {

namespace fs = std::filesystem;

// Training options small enough for unit tests: complete clouds thinned to ~500 points, n_C = 5, B = 6,
// a 3 x 3 grid and 2 folds.
inline TrainOptions SmallOptions() {
  TrainOptions options;
  options.views = ViewMode::kComplete;
  options.num_points = 600;
  options.codebook.num_types = 5;
  options.pipeline.gsh.num_bins = 6;
  options.pipeline.spacing.extent_divisions = 20.0f;  // ~500 points a complete cloud after thinning
  options.svm.c_grid = {1.0, 10.0, 100.0};
  options.svm.gamma_factor_grid = {0.5, 1.0, 2.0};
  options.svm.folds = 2;
  options.threads = 2;
  return options;
}

inline const std::vector<std::string> kClasses = {"box", "cylinder", "sphere"};

inline Mesh Box(const Eigen::Vector3f& size) {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back((i & 1 ? 0.5f : -0.5f) * size.x(), (i & 2 ? 0.5f : -0.5f) * size.y(),
                            (i & 4 ? 0.5f : -0.5f) * size.z());
  }
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

inline Mesh Cylinder(float radius, float height, int sides = 24) {
  Mesh m;
  for (int i = 0; i < sides; ++i) {
    const float a = 2.0f * std::numbers::pi_v<float> * static_cast<float>(i) / static_cast<float>(sides);
    m.vertices.emplace_back(radius * std::cos(a), radius * std::sin(a), -0.5f * height);
    m.vertices.emplace_back(radius * std::cos(a), radius * std::sin(a), 0.5f * height);
  }
  const int bottom = 2 * sides, top = bottom + 1;
  m.vertices.emplace_back(0.0f, 0.0f, -0.5f * height);
  m.vertices.emplace_back(0.0f, 0.0f, 0.5f * height);
  for (int i = 0; i < sides; ++i) {
    const int j = (i + 1) % sides;
    m.triangles.push_back({2 * i, 2 * j, 2 * i + 1});
    m.triangles.push_back({2 * i + 1, 2 * j, 2 * j + 1});
    m.triangles.push_back({bottom, 2 * j, 2 * i});
    m.triangles.push_back({top, 2 * i + 1, 2 * j + 1});
  }
  return m;
}

// An icosahedron subdivided twice onto an ellipsoid with the given radii.
inline Mesh Ellipsoid(const Eigen::Vector3f& radii) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  Mesh m;
  m.vertices = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < 2; ++level) {
    std::vector<std::array<int, 3>> next;
    for (const auto& tri : m.triangles) {
      int mid[3];
      for (int e = 0; e < 3; ++e) {
        m.vertices.push_back(0.5f * (m.vertices[static_cast<std::size_t>(tri[static_cast<std::size_t>(e)])] +
                                     m.vertices[static_cast<std::size_t>(tri[static_cast<std::size_t>((e + 1) % 3)])]));
        mid[e] = static_cast<int>(m.vertices.size()) - 1;
      }
      next.push_back({tri[0], mid[0], mid[2]});
      next.push_back({tri[1], mid[1], mid[0]});
      next.push_back({tri[2], mid[2], mid[1]});
      next.push_back({mid[0], mid[1], mid[2]});
    }
    m.triangles = std::move(next);
  }
  for (Eigen::Vector3f& v : m.vertices) v = v.normalized().cwiseProduct(radii);
  return m;
}

// Shape of class c with random proportions, size and rotation.
inline Mesh RandomShape(int c, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Mesh m;
  if (c == 0) m = Box({0.6f + u(rng), 0.6f + u(rng), 0.6f + u(rng)});
  if (c == 1) m = Cylinder(0.3f + 0.3f * u(rng), 1.2f + u(rng));
  if (c == 2) m = Ellipsoid({0.9f + 0.2f * u(rng), 0.9f + 0.2f * u(rng), 0.9f + 0.2f * u(rng)});
  std::normal_distribution<float> n;
  const Eigen::Quaternionf q = Eigen::Quaternionf(n(rng), n(rng), n(rng), n(rng)).normalized();
  const float scale = 0.5f + 2.0f * u(rng);
  for (Eigen::Vector3f& v : m.vertices) v = scale * (q * v);
  return m;
}

inline void WriteObj(const Mesh& m, const fs::path& path) {
  std::ofstream out(path);
  for (const Eigen::Vector3f& v : m.vertices) out << "v " << v.x() << ' ' << v.y() << ' ' << v.z() << '\n';
  for (const auto& t : m.triangles) out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
}

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() / ("gsh_models_test_" + std::to_string(::getpid()) + "_" +
                                         std::to_string(counter_++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  static inline int counter_ = 0;
  fs::path path_;
};

inline void WriteDataset(const fs::path& root, int per_class, unsigned seed) {
  std::mt19937 rng(seed);
  for (int c = 0; c < 3; ++c) {
    fs::create_directories(root / kClasses[static_cast<std::size_t>(c)]);
    for (int i = 0; i < per_class; ++i) {
      WriteObj(RandomShape(c, rng), root / kClasses[static_cast<std::size_t>(c)] / ("obj" + std::to_string(i) + ".obj"));
    }
  }
}

inline void WriteXyz(const Cloud& cloud, const fs::path& path) {
  std::ofstream out(path);
  for (const Eigen::Vector3f& p : cloud.points) out << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
}

// The shapes of WriteDataset as point files: each object's complete surface sampling
// (obj<i>.xyz) and, with `views`, its paper view 0 in the sensor frame (obj<i>_view.xyz).
inline void WritePointDataset(const fs::path& root, int per_class, unsigned seed, bool views, int points = 3000) {
  std::mt19937 rng(seed);
  for (int c = 0; c < 3; ++c) {
    const fs::path dir = root / kClasses[static_cast<std::size_t>(c)];
    fs::create_directories(dir);
    for (int i = 0; i < per_class; ++i) {
      const Cloud cloud = SampleSurface(RandomShape(c, rng), {.num_points = static_cast<std::size_t>(points)}).value();
      WriteXyz(cloud, dir / ("obj" + std::to_string(i) + ".xyz"));
      if (views) {
        WriteXyz(RenderPartialView(cloud, PaperViewpoints()[0], SensorFrameViews()).value(),
                 dir / ("obj" + std::to_string(i) + "_view.xyz"));
      }
    }
  }
}

}  // namespace gsh::test
