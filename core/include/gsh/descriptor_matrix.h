#pragma once
// Local surface descriptors of a cloud: one row per point, one column per descriptor bin
// (FPFH: 33, RSD: 2, any D). Row-major so that a point's descriptor is contiguous.

#include <Eigen/Core>

#include <cstddef>
#include <span>

namespace gsh {

using DescriptorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Row r of m as a contiguous span (row-major: no copy).
inline std::span<const float> RowSpan(const DescriptorMatrix& m, Eigen::Index r) {
  return {m.data() + r * m.cols(), static_cast<std::size_t>(m.cols())};
}

}  // namespace gsh
