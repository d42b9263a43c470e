#pragma once
// The surface graph the geodesic stage walks on (paper Sec. IV: the triangulation's edges).

#include <span>
#include <utility>
#include <vector>

#include "gsh/error.h"

namespace gsh {

// Undirected graph in compressed sparse rows; every edge is stored in both directions.
// Vertex v's neighbours are neighbors[offsets[v] .. offsets[v + 1]).
struct SurfaceGraph {
  std::vector<int> offsets;      // num_vertices() + 1 entries, non-decreasing, offsets[0] == 0
  std::vector<int> neighbors;    // offsets.back() entries
  std::vector<float> lengths;    // empty, or one Euclidean edge length per entry of neighbors

  int num_vertices() const { return offsets.empty() ? 0 : static_cast<int>(offsets.size()) - 1; }
  int num_edges() const { return static_cast<int>(neighbors.size()) / 2; }  // undirected edges
  bool HasLengths() const { return !lengths.empty(); }
  std::span<const int> Neighbors(int v) const {
    return std::span<const int>(neighbors).subspan(offsets[v], offsets[v + 1] - offsets[v]);
  }
};

// Builds the graph from undirected edges (either orientation). Self-loops are dropped; repeated
// edges are merged, keeping the shortest length. lengths is empty or one finite, non-negative
// length per edge. Each row comes out sorted by neighbour index. Fails (kInvalidArgument) on a
// negative vertex count, an index outside [0, num_vertices), a lengths size other than 0 or
// edges.size(), or a negative / non-finite length.
Result<SurfaceGraph> GraphFromEdges(int num_vertices, std::span<const std::pair<int, int>> edges,
                                    std::span<const float> lengths = {});

// Checks what the struct promises (sizes, index range, symmetry incl. lengths, finite
// non-negative lengths), for graphs not made by GraphFromEdges. O(V + E log(max degree)).
Status ValidateGraph(const SurfaceGraph& graph);

// Connected components: one id per vertex, ids 0, 1, ... numbered in order of each component's
// smallest vertex, so the result does not depend on traversal details.
struct Components {
  std::vector<int> component_of;  // one id per vertex
  int num_components = 0;
};
Components ConnectedComponents(const SurfaceGraph& graph);

// True when every vertex reaches every other one (also for 0 or 1 vertices).
bool IsConnected(const SurfaceGraph& graph);

}  // namespace gsh
