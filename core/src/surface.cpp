#include "gsh/surface.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <pcl/surface/gp3.h>

#include "checked_stages.h"
#include "pcl_convert.h"

namespace gsh {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

// A kd-tree over all points whose nodes know whether every point below them carries the same
// label; a nearest-foreign-point query skips such subtrees when the label is its own, so a
// point deep inside a large component does not visit that component's points.
class LabelledKdTree {
 public:
  explicit LabelledKdTree(const std::vector<Eigen::Vector3f>& points)
      : points_(points), order_(points.size()), labels_(points.size(), -1) {
    for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int>(i);
    nodes_.reserve(2 * points.size() / kLeafSize + 2);
    if (!points.empty()) Build(0, static_cast<int>(points.size()));
  }

  void SetLabels(const std::vector<int>& labels) {
    labels_ = labels;
    // Children come after their parent in nodes_, so one backward sweep is bottom-up.
    for (auto node = nodes_.rbegin(); node != nodes_.rend(); ++node) {
      if (node->left < 0) {
        const int first = labels_[order_[node->begin]];
        const bool uniform = std::all_of(order_.begin() + node->begin, order_.begin() + node->end,
                                         [&](int p) { return labels_[p] == first; });
        node->label = uniform ? first : -1;
      } else {
        const int left = nodes_[node->left].label;
        node->label = left == nodes_[node->right].label ? left : -1;
      }
    }
  }

  // Nearest point (ties: lower index) whose label differs from the query's, among those within
  // sqrt(bound) of it; -1 if none. The bound lets a query that cannot beat its component's best
  // candidate stop at the first box.
  std::pair<int, double> NearestForeign(int query, double bound) const {
    std::pair<int, double> best(-1, bound);
    if (!nodes_.empty()) Search(0, points_[query].cast<double>(), labels_[query], best);
    return best;
  }

 private:
  static constexpr int kLeafSize = 8;

  struct Node {
    int begin = 0, end = 0;     // range of order_
    int left = -1, right = -1;  // children; -1 in a leaf
    int axis = 0;
    double split = 0.0;  // left holds coordinates <= split, right >= split
    int label = -1;      // the label of every point below, or -1 when mixed
    // Bounding box: a query far from a component must not descend into every node of it, as
    // split-plane pruning alone would let it (all of the component lies within the slab).
    Eigen::Vector3d lo, hi;
  };

  static double SqrDistanceToBox(const Node& node, const Eigen::Vector3d& q) {
    return (node.lo - q).cwiseMax(q - node.hi).cwiseMax(0.0).squaredNorm();
  }

  int Build(int begin, int end) {
    const int id = static_cast<int>(nodes_.size());
    Eigen::Vector3f lo = points_[order_[begin]];
    Eigen::Vector3f hi = lo;
    for (int i = begin; i < end; ++i) {
      lo = lo.cwiseMin(points_[order_[i]]);
      hi = hi.cwiseMax(points_[order_[i]]);
    }
    nodes_.push_back(Node{.begin = begin, .end = end, .lo = lo.cast<double>(), .hi = hi.cast<double>()});
    if (end - begin <= kLeafSize) return id;
    int axis = 0;
    (hi - lo).maxCoeff(&axis);
    const int mid = begin + (end - begin) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](int a, int b) { return points_[a][axis] < points_[b][axis]; });
    const double split = points_[order_[mid]][axis];
    const int left = Build(begin, mid);
    const int right = Build(mid, end);
    nodes_[id].axis = axis;
    nodes_[id].split = split;
    nodes_[id].left = left;
    nodes_[id].right = right;
    return id;
  }

  void Search(int id, const Eigen::Vector3d& q, int label, std::pair<int, double>& best) const {
    const Node& node = nodes_[id];
    if (node.label == label || SqrDistanceToBox(node, q) > best.second) return;
    if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const int p = order_[i];
        if (labels_[p] == label) continue;
        const double d2 = (points_[p].cast<double>() - q).squaredNorm();
        if (d2 < best.second || (d2 == best.second && p < best.first)) best = {p, d2};
      }
      return;
    }
    const double diff = q[node.axis] - node.split;
    const int near = diff < 0.0 ? node.left : node.right;
    const int far = diff < 0.0 ? node.right : node.left;
    Search(near, q, label, best);
    Search(far, q, label, best);
  }

  const std::vector<Eigen::Vector3f>& points_;
  std::vector<int> order_;
  std::vector<int> labels_;
  std::vector<Node> nodes_;
};

class UnionFind {
 public:
  explicit UnionFind(int n) : parent_(static_cast<std::size_t>(n)) {
    for (int i = 0; i < n; ++i) parent_[static_cast<std::size_t>(i)] = i;
  }
  int Find(int x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  bool Unite(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return false;
    parent_[std::max(a, b)] = std::min(a, b);
    return true;
  }

 private:
  std::vector<int> parent_;
};

struct Candidate {
  double sqr_length = std::numeric_limits<double>::infinity();
  int a = -1, b = -1;  // a < b

  bool operator<(const Candidate& o) const {
    if (sqr_length != o.sqr_length) return sqr_length < o.sqr_length;
    return a != o.a ? a < o.a : b < o.b;
  }
};

// Boruvka over components (see BuildSurfaceGraph): returns the joining edges, c - 1 of them.
std::vector<std::pair<int, int>> JoinComponents(const std::vector<Eigen::Vector3f>& points, const Components& mesh) {
  const int n = static_cast<int>(points.size());
  UnionFind sets(mesh.num_components);
  LabelledKdTree tree(points);
  std::vector<std::pair<int, int>> joins;
  std::vector<int> labels(points.size());
  std::vector<int> sizes(static_cast<std::size_t>(mesh.num_components));
  std::vector<Candidate> best(static_cast<std::size_t>(mesh.num_components));
  for (int remaining = mesh.num_components; remaining > 1;) {
    std::fill(sizes.begin(), sizes.end(), 0);
    for (int p = 0; p < n; ++p) {
      labels[p] = sets.Find(mesh.component_of[p]);
      ++sizes[labels[p]];
    }
    tree.SetLabels(labels);
    // The largest component need not look outwards: every other one does, and each edge found
    // is the shortest leaving some component, hence in the minimum spanning tree.
    const int largest = static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
    std::fill(best.begin(), best.end(), Candidate{});
    for (int p = 0; p < n; ++p) {
      if (labels[p] == largest) continue;
      const auto [q, sqr_length] = tree.NearestForeign(p, best[labels[p]].sqr_length);
      const Candidate c{sqr_length, std::min(p, q), std::max(p, q)};
      if (q >= 0 && c < best[labels[p]]) best[labels[p]] = c;
    }
    for (const Candidate& c : best) {
      if (c.a >= 0 && sets.Unite(mesh.component_of[c.a], mesh.component_of[c.b])) {
        joins.emplace_back(c.a, c.b);
        --remaining;
      }
    }
  }
  return joins;
}

float Length(const std::vector<Eigen::Vector3f>& points, const std::pair<int, int>& e) {
  return static_cast<float>((points[e.first].cast<double>() - points[e.second].cast<double>()).norm());
}

}  // namespace

Status ValidateParams(const SurfaceParams& params) {
  const auto invalid = [](const char* why) {
    return MakeError(ErrorCode::kInvalidArgument, std::string("SurfaceParams: ") + why);
  };
  if (!std::isfinite(params.search_radius_factor) || params.search_radius_factor <= 0.0f ||
      params.search_radius_factor > 100.0f) {
    return invalid("search_radius_factor must be in (0, 100]");
  }
  if (!std::isfinite(params.mu) || params.mu <= 0.0f) return invalid("mu must be finite and positive");
  if (params.max_nearest_neighbors < 3 || params.max_nearest_neighbors > 1000) {
    return invalid("max_nearest_neighbors must be in [3, 1000]");
  }
  const auto angle = [](float a) { return std::isfinite(a) && a > 0.0f && a < 180.0f; };
  if (!angle(params.max_surface_angle_deg) || !angle(params.min_angle_deg) || !angle(params.max_angle_deg)) {
    return invalid("angles must be in (0, 180) degrees");
  }
  if (params.min_angle_deg >= 60.0f || params.max_angle_deg <= 60.0f || params.min_angle_deg >= params.max_angle_deg) {
    return invalid("need min_angle_deg < 60 < max_angle_deg (a triangle's angles average 60)");
  }
  return {};
}

namespace {

// GP3 on a tree it is given, built on its input already: PCL's MeshConstruction otherwise
// re-indexes the input on every reconstruct().
class SharedTreeGp3 : public pcl::GreedyProjectionTriangulation<pcl::PointNormal> {
 public:
  SharedTreeGp3() { check_tree_ = false; }
};

}  // namespace

Result<Triangulation> internal::TriangulateOn(const Cloud& with_normals, float spacing, const SurfaceParams& params,
                                              SearchSpace& search) {
  constexpr std::string_view kStage = "Triangulate";
  // GP3 needs distinct points ("my nearest neighbour is me"): duplicates are left out, and the
  // shared tree serves only when there are none.
  const bool shared = search.size() == with_normals.size() && !search.HasDuplicates();
  const std::vector<int> own_first = shared ? std::vector<int>() : FirstOccurrence(with_normals);
  const std::vector<int>& first = shared ? search.first() : own_first;
  std::vector<int> kept;  // GP3 vertex -> cloud index
  Cloud distinct;
  for (std::size_t i = 0; i < with_normals.size(); ++i) {
    if (first[i] != static_cast<int>(i)) continue;
    kept.push_back(static_cast<int>(i));
    if (shared) continue;
    distinct.points.push_back(with_normals.points[i]);
    distinct.normals.push_back(with_normals.normals[i]);
  }
  Triangulation out;
  out.duplicate_points = static_cast<int>(with_normals.size() - kept.size());

  std::optional<SearchSpace> own;
  if (!shared) own.emplace(distinct);
  SearchSpace& space = shared ? search : *own;
  SharedTreeGp3 gp3;
  gp3.setSearchRadius(params.SearchRadius(spacing));
  gp3.setMu(params.mu);
  gp3.setMaximumNearestNeighbors(params.max_nearest_neighbors);
  gp3.setMaximumSurfaceAngle(params.max_surface_angle_deg * kDegToRad);
  gp3.setMinimumAngle(params.min_angle_deg * kDegToRad);
  gp3.setMaximumAngle(params.max_angle_deg * kDegToRad);
  gp3.setNormalConsistency(params.normal_consistency);
  gp3.setInputCloud(space.cloud());
  // Sorted: GP3 reads its nearest neighbour at position 1 and the farthest at the end.
  gp3.setSearchMethod(space.tree(/*sorted=*/true));
  std::vector<pcl::Vertices> polygons;
  gp3.reconstruct(polygons);

  out.triangles.reserve(polygons.size());
  const auto num_kept = static_cast<pcl::index_t>(kept.size());
  for (const pcl::Vertices& polygon : polygons) {
    const auto& v = polygon.vertices;
    if (v.size() != 3 || std::any_of(v.begin(), v.end(), [&](auto i) { return i < 0 || i >= num_kept; })) {
      return MakeError(ErrorCode::kInternal, std::string(kStage) + ": PCL returned a malformed triangle");
    }
    // GP3 now and then closes a triangle on a vertex it already holds (a view with holes showed it);
    // such a triangle has no area: left out, and counted.
    if (v[0] == v[1] || v[1] == v[2] || v[0] == v[2]) {
      ++out.degenerate_triangles;
      continue;
    }
    out.triangles.push_back({kept[v[0]], kept[v[1]], kept[v[2]]});
  }
  return out;
}

Result<Triangulation> Triangulate(const Cloud& with_normals, float spacing, const SurfaceParams& params) {
  constexpr std::string_view kStage = "Triangulate";
  if (Status s = ValidateParams(params); !s) return std::unexpected(s.error());
  const Result<float> max_abs = internal::CheckCloud(with_normals, kMinStagePoints, true, kStage);
  if (!max_abs) return std::unexpected(max_abs.error());
  if (Status s = internal::CheckSpacing(spacing, *max_abs, kStage); !s) return std::unexpected(s.error());
  if (Status s = internal::CheckNotCollinear(with_normals, kStage); !s) return std::unexpected(s.error());
  internal::SearchSpace search(with_normals);
  return internal::TriangulateOn(with_normals, spacing, params, search);
}

Result<ConnectedSurface> BuildSurfaceGraph(const Cloud& cloud, std::span<const std::array<int, 3>> triangles,
                                           const SurfaceGraphParams& params) {
  if (const Result<float> checked = internal::CheckCloud(cloud, 1, false, "BuildSurfaceGraph"); !checked) {
    return std::unexpected(checked.error());
  }
  return internal::SurfaceGraphOf(cloud, triangles, params);
}

Result<ConnectedSurface> internal::SurfaceGraphOf(const Cloud& cloud, std::span<const std::array<int, 3>> triangles,
                                                  const SurfaceGraphParams& params) {
  constexpr std::string_view kStage = "BuildSurfaceGraph";
  const int n = static_cast<int>(cloud.size());
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * triangles.size());
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    const auto& tri = triangles[t];
    const bool in_range = std::all_of(tri.begin(), tri.end(), [n](int v) { return v >= 0 && v < n; });
    if (!in_range || tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      return MakeError(ErrorCode::kInvalidArgument, std::string(kStage) + ": triangle " + std::to_string(t) +
                                                        " has an index out of range or a repeated vertex");
    }
    for (int j = 0; j < 3; ++j) edges.emplace_back(std::minmax(tri[j], tri[(j + 1) % 3]));
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  std::vector<float> lengths;
  lengths.reserve(edges.size());
  for (const auto& e : edges) lengths.push_back(Length(cloud.points, e));

  Result<SurfaceGraph> mesh = GraphFromEdges(n, edges, lengths);
  if (!mesh) return std::unexpected(mesh.error());
  ConnectedSurface out;
  out.diagnostics.triangles = static_cast<int>(triangles.size());
  out.diagnostics.mesh_edges = static_cast<int>(edges.size());
  for (int v = 0; v < n; ++v) out.diagnostics.isolated_points += mesh->offsets[v + 1] == mesh->offsets[v] ? 1 : 0;
  const Components components = ConnectedComponents(*mesh);
  out.diagnostics.components_before_joining = components.num_components;
  if (!params.join_components || components.num_components <= 1) {
    out.graph = *std::move(mesh);
    return out;
  }

  const std::vector<std::pair<int, int>> joins = JoinComponents(cloud.points, components);
  for (const auto& e : joins) {
    edges.push_back(e);
    lengths.push_back(Length(cloud.points, e));
  }
  out.diagnostics.joining_edges = static_cast<int>(joins.size());
  Result<SurfaceGraph> joined = GraphFromEdges(n, edges, lengths);
  if (!joined) return std::unexpected(joined.error());
  out.graph = *std::move(joined);
  return out;
}

}  // namespace gsh
