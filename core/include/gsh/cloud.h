#pragma once
// The core's own geometry types: plain std + Eigen, no PCL.

#include <array>
#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace gsh {

// A point cloud: xyz and, when known, one unit normal per point.
struct Cloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Eigen::Vector3f> normals;  // empty, or exactly points.size()

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool HasNormals() const { return !normals.empty() && normals.size() == points.size(); }
};

// A triangle mesh: vertices and counter-clockwise triangles indexing them.
struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<int, 3>> triangles;
};

}  // namespace gsh
