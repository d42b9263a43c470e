#pragma once
// Local surface descriptors of a cloud: one row per point, one column per descriptor bin
// (FPFH: 33, RSD: 2, any D). Row-major so that a point's descriptor is contiguous.

#include <Eigen/Core>

namespace gsh {

using DescriptorMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

}  // namespace gsh
