#pragma once
// Private to gsh_training: random draws that are the same on every platform. mt19937_64's stream
// is fixed by the standard; std::shuffle and the std distributions are not, so the conversions
// are our own (k-means seeding and subsampling, the SVM's grouped folds).

#include <algorithm>
#include <cstddef>
#include <random>
#include <utility>
#include <vector>

namespace gsh::models_detail {

// Uniform in [0, 1), 53 bits.
inline double UniformDouble(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Uniform in [0, n), n >= 1.
inline std::size_t UniformIndex(std::mt19937_64& rng, std::size_t n) {
  const auto i = static_cast<std::size_t>(UniformDouble(rng) * static_cast<double>(n));
  return std::min(i, n - 1);
}

// Fisher-Yates from the back.
template <typename T>
void Shuffle(std::vector<T>& v, std::mt19937_64& rng) {
  for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[UniformIndex(rng, i)]);
}

}  // namespace gsh::models_detail
