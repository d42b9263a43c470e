#pragma once
// The object's surface (paper Sec. IV, step 2): greedy projection triangulation (Marton et al.
// 2009, the paper's [24]) and the connected graph of its edges that geodesics run on.

#include <array>
#include <span>
#include <vector>

#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/surface_graph.h"

namespace gsh {

struct SurfaceParams {
  float search_radius_factor = 5.0f;    // longest possible edge, in spacings
  float mu = 2.5f;                      // an edge is at most mu x the point's nearest-neighbour distance
  int max_nearest_neighbors = 100;      // candidates examined per point
  float max_surface_angle_deg = 45.0f;  // neighbours whose normal deviates more are not connected
  float min_angle_deg = 10.0f;          // smallest triangle angle
  float max_angle_deg = 120.0f;         // largest triangle angle
  bool normal_consistency = false;      // true only when normals are consistently oriented

  float SearchRadius(float spacing) const { return search_radius_factor * spacing; }
};

struct Triangulation {
  std::vector<std::array<int, 3>> triangles;  // indices into the input cloud
  int duplicate_points = 0;                   // points equal to an earlier point: left out of GP3, in no triangle
  int degenerate_triangles = 0;               // GP3's triangles with a repeated vertex: left out
};

// pcl::GreedyProjectionTriangulation on the cloud's points and normals. GP3 assumes a point's
// nearest neighbour is itself, which exact duplicates break, so every point equal to an earlier
// one is left out (and so in no triangle; BuildSurfaceGraph joins it to its twin at length 0).
// Points GP3 cannot connect stay in no triangle. Requires unit normals (kInvalidArgument);
// refuses collinear clouds (kFailedPrecondition).
Result<Triangulation> Triangulate(const Cloud& with_normals, float spacing, const SurfaceParams& params = {});

struct SurfaceGraphParams {
  bool join_components = true;  // false: the bare mesh graph, possibly disconnected
};

struct SurfaceDiagnostics {
  int triangles = 0;
  int mesh_edges = 0;                 // distinct triangle edges
  int components_before_joining = 0;  // of the mesh-edge graph, isolated points included
  int isolated_points = 0;            // points in no triangle
  int joining_edges = 0;              // edges added to connect the components
};

struct ConnectedSurface {
  SurfaceGraph graph;  // one vertex per cloud point, Euclidean edge lengths; connected when joined
  SurfaceDiagnostics diagnostics;
};

// The undirected graph of the triangles' edges, lengths = Euclidean distances.
// Component joining, so that every pair of points has a finite geodesic distance: the
// components (isolated points included) are linked by a minimum spanning tree over components,
// built Boruvka-style: each round, every component but the largest adds the shortest
// Euclidean edge from one of its points to a point of any other component. Rounds at least
// halve the number of components, and each round is one nearest-foreign-point query per point
// outside the largest component on a kd-tree that prunes the querying component's subtrees,
// so the cost is O(n log n log c). Ties break by (length, lower index, higher index), so the
// result is deterministic. A joining edge is a jump across a gap of the reconstruction; its
// Euclidean length is the shortest way the surface could continue.
// Fails (kInvalidArgument) on an empty cloud, non-finite points, or a triangle with an index
// out of range or a repeated vertex.
Result<ConnectedSurface> BuildSurfaceGraph(const Cloud& cloud, std::span<const std::array<int, 3>> triangles,
                                           const SurfaceGraphParams& params = {});

// Checked on its own (kInvalidArgument), as ValidateParams in features.h.
Status ValidateParams(const SurfaceParams& params);

}  // namespace gsh
