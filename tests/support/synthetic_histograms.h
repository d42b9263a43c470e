#pragma once
// Synthetic labelled histograms for the classifier tests (core's exact SVM, the trainer's linear
// one): classes of Dirichlet-like histograms around prototypes, object instances as groups.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace gsh::test_data {

// Test data from mt19937_64 bits only, so it is the same on every standard library.
inline double Uniform(std::mt19937_64& rng) { return (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53; }

// Gamma(shape, 1) for an integer shape: a sum of exponentials.
inline double GammaInt(std::mt19937_64& rng, int shape) {
  double s = 0.0;
  for (int i = 0; i < shape; ++i) s -= std::log(Uniform(rng));
  return s;
}

// Dirichlet-like histograms: each class has a prototype, each object instance (group) perturbs
// it, each view draws Gamma noise around the instance and is normalised to sum 1.
struct HistogramSet {
  std::vector<std::vector<float>> features;
  std::vector<int> labels;
  std::vector<int> groups;
};

struct DataShape {
  int classes = 3;
  int objects_per_class = 6;
  int views_per_object = 5;
  int dims = 24;
  int concentration = 8;     // Gamma shape per bin: larger = less view noise
  double instance_spread = 0.3;
  int first_group = 0;
};

inline std::vector<std::vector<double>> Prototypes(int classes, int dims, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<std::vector<double>> p(static_cast<std::size_t>(classes));
  for (auto& v : p) {
    v.resize(static_cast<std::size_t>(dims));
    for (double& x : v) x = 0.2 + Uniform(rng) * (Uniform(rng) < 0.25 ? 3.0 : 1.0);
  }
  return p;
}

inline HistogramSet MakeData(const DataShape& shape, std::uint64_t prototype_seed, std::uint64_t seed) {
  const auto proto = Prototypes(shape.classes, shape.dims, prototype_seed);
  std::mt19937_64 rng(seed);
  HistogramSet d;
  int group = shape.first_group;
  for (int o = 0; o < shape.objects_per_class; ++o) {
    for (int c = 0; c < shape.classes; ++c, ++group) {
      std::vector<double> instance = proto[static_cast<std::size_t>(c)];
      for (double& x : instance) x *= 1.0 + shape.instance_spread * (2.0 * Uniform(rng) - 1.0);
      for (int v = 0; v < shape.views_per_object; ++v) {
        std::vector<float> h(instance.size());
        double sum = 0.0;
        for (std::size_t i = 0; i < h.size(); ++i) {
          const double x = instance[i] * GammaInt(rng, shape.concentration) / shape.concentration;
          h[i] = static_cast<float>(x);
          sum += x;
        }
        for (float& x : h) x = static_cast<float>(x / sum);
        d.features.push_back(std::move(h));
        d.labels.push_back(c);
        d.groups.push_back(group);
      }
    }
  }
  return d;
}

}  // namespace gsh::test_data
