// The all-pairs geodesic stage (gsh/geodesic.h), and the surface graph's functions
// (gsh/surface_graph.h), which live here with their first user.

#include "gsh/geodesic.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "gsh/surface_graph.h"

namespace gsh {
namespace {

constexpr int kMaxTypes = 4096;           // keeps NumTypePairs() and the table well inside int
constexpr int kMaxOracleVertices = 8192;  // Floyd-Warshall: 8192^2 doubles = 512 MiB
constexpr std::size_t kMaxTableEntries = std::size_t{1} << 27;  // 1 GiB of counts

std::string Describe(std::string_view where, const std::string& what) {
  return std::string(where) + ": " + what;
}

// The output tables are dense (type pairs x columns); refuse what would not fit in memory.
Status CheckTableSize(std::string_view where, int num_types, std::size_t columns) {
  const auto rows = static_cast<std::size_t>(NumTypePairs(num_types));
  if (columns > kMaxTableEntries / rows) {
    return MakeError(ErrorCode::kResourceExhausted,
                     Describe(where, "a table of " + std::to_string(rows) + " x " + std::to_string(columns) +
                                         " counts is too large"));
  }
  return {};
}

// A distance histogram's own parameters: positive bins, a table that fits, a finite range >= 0.
Status CheckHistogramParams(std::string_view where, int num_types, int num_bins, double fixed_range) {
  if (num_bins < 1) return MakeError(ErrorCode::kInvalidArgument, Describe(where, "num_bins must be positive"));
  if (auto size = CheckTableSize(where, num_types, static_cast<std::size_t>(num_bins)); !size) return size;
  if (!std::isfinite(fixed_range) || fixed_range < 0.0) {
    return MakeError(ErrorCode::kInvalidArgument, Describe(where, "fixed_range must be finite and >= 0"));
  }
  return {};
}

// ---------------------------------------------------------------------------------------------
// Graph construction and checks.

struct DirectedEntry {
  int from;
  int to;
  float length;
};

bool ValidLength(float length) { return std::isfinite(length) && length >= 0.0f; }

SurfaceGraph GraphFromSortedEntries(int num_vertices, const std::vector<DirectedEntry>& entries, bool lengths) {
  SurfaceGraph graph;
  graph.offsets.assign(static_cast<std::size_t>(num_vertices) + 1, 0);
  graph.neighbors.reserve(entries.size());
  if (lengths) graph.lengths.reserve(entries.size());
  for (const DirectedEntry& e : entries) {
    ++graph.offsets[static_cast<std::size_t>(e.from) + 1];
    graph.neighbors.push_back(e.to);
    if (lengths) graph.lengths.push_back(e.length);
  }
  for (int v = 0; v < num_vertices; ++v) graph.offsets[v + 1] += graph.offsets[v];
  return graph;
}

// Sizes and index ranges; everything except symmetry.
Status ValidateLayout(const SurfaceGraph& graph) {
  if (graph.offsets.empty()) {
    if (!graph.neighbors.empty() || !graph.lengths.empty())
      return MakeError(ErrorCode::kInvalidArgument, "graph has edges but no offsets");
    return {};
  }
  const int n = graph.num_vertices();
  if (graph.offsets.front() != 0) return MakeError(ErrorCode::kInvalidArgument, "graph offsets must start at 0");
  for (int v = 0; v < n; ++v) {
    if (graph.offsets[v + 1] < graph.offsets[v])
      return MakeError(ErrorCode::kInvalidArgument, "graph offsets decrease at vertex " + std::to_string(v));
  }
  if (static_cast<std::size_t>(graph.offsets.back()) != graph.neighbors.size())
    return MakeError(ErrorCode::kInvalidArgument, "graph offsets do not end at the neighbour count");
  if (!graph.lengths.empty() && graph.lengths.size() != graph.neighbors.size())
    return MakeError(ErrorCode::kInvalidArgument, "graph has a lengths size other than 0 or the neighbour count");
  for (int u : graph.neighbors) {
    if (u < 0 || u >= n)
      return MakeError(ErrorCode::kInvalidArgument, "graph neighbour index " + std::to_string(u) + " out of range");
  }
  for (float length : graph.lengths) {
    if (!ValidLength(length))
      return MakeError(ErrorCode::kInvalidArgument, "graph has a negative or non-finite edge length");
  }
  return {};
}

// Each row as sorted (neighbour, length) pairs; rows of the transpose compared to the rows.
Status ValidateSymmetry(const SurfaceGraph& graph) {
  const int n = graph.num_vertices();
  const bool lengths = graph.HasLengths();
  std::vector<int> fill(graph.offsets.begin(), graph.offsets.end() - 1);
  std::vector<std::pair<int, float>> transposed(graph.neighbors.size());
  for (int v = 0; v < n; ++v) {
    for (int e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const int u = graph.neighbors[e];
      if (fill[u] == graph.offsets[u + 1])
        return MakeError(ErrorCode::kInvalidArgument, "graph is not symmetric (vertex " + std::to_string(u) + ")");
      transposed[fill[u]++] = {v, lengths ? graph.lengths[e] : 0.0f};
    }
  }
  std::vector<std::pair<int, float>> row;
  for (int v = 0; v < n; ++v) {
    row.clear();
    for (int e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e)
      row.emplace_back(graph.neighbors[e], lengths ? graph.lengths[e] : 0.0f);
    const auto first = transposed.begin() + graph.offsets[v];
    const auto last = transposed.begin() + graph.offsets[v + 1];
    std::sort(row.begin(), row.end());
    std::sort(first, last);
    if (!std::equal(row.begin(), row.end(), first, last))
      return MakeError(ErrorCode::kInvalidArgument, "graph is not symmetric (vertex " + std::to_string(v) + ")");
  }
  return {};
}

// Everything the geodesic functions need from their inputs, checked once.
Status ValidateInputs(std::string_view where, const SurfaceGraph& graph, std::span<const int> labels, int num_types,
                      int max_vertices) {
  if (auto layout = ValidateLayout(graph); !layout)
    return MakeError(layout.error().code, Describe(where, layout.error().message));
  const int n = graph.num_vertices();
  if (n == 0) return MakeError(ErrorCode::kInvalidArgument, Describe(where, "graph has no vertices"));
  if (max_vertices < 1) return MakeError(ErrorCode::kInvalidArgument, Describe(where, "max_vertices must be positive"));
  if (n > max_vertices) {
    return MakeError(ErrorCode::kResourceExhausted, Describe(where, "graph has " + std::to_string(n) +
                                                                         " vertices, more than the limit of " +
                                                                         std::to_string(max_vertices)));
  }
  if (num_types < 1 || num_types > kMaxTypes) {
    return MakeError(ErrorCode::kInvalidArgument,
                     Describe(where, "num_types must be in [1, " + std::to_string(kMaxTypes) + "]"));
  }
  if (labels.size() != static_cast<std::size_t>(n)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     Describe(where, "got " + std::to_string(labels.size()) + " labels for " + std::to_string(n) +
                                         " vertices"));
  }
  for (int label : labels) {
    if (label < 0 || label >= num_types) {
      return MakeError(ErrorCode::kInvalidArgument, Describe(where, "label " + std::to_string(label) + " outside [0, " +
                                                                         std::to_string(num_types) + ")"));
    }
  }
  if (auto symmetry = ValidateSymmetry(graph); !symmetry)
    return MakeError(symmetry.error().code, Describe(where, symmetry.error().message));
  const Components components = ConnectedComponents(graph);
  if (components.num_components > 1) {
    return MakeError(ErrorCode::kFailedPrecondition,
                     Describe(where, "graph is disconnected (" + std::to_string(components.num_components) +
                                         " components); join its components before the geodesic stage"));
  }
  return {};
}

// ---------------------------------------------------------------------------------------------
// Hop counts: multi-source bit-parallel BFS (Then et al. 2015).
//
// Vertices are tiled into batches of up to kBatchSources nearby sources; one breadth-first
// search per batch carries one bit per source, and a source's bit enters vertex u's `seen` set
// at u's depth from that source, so popcount(new bits) counts (source, u) pairs at that depth.
// Each unordered pair is counted once, from the end in the earlier batch (within a batch, from
// the source with the lower bit). A search therefore stops as soon as every vertex of its own
// and later batches has been reached by all its sources; batches follow a breadth-first sweep
// of the graph, so later batches lie ahead and the late searches stop early.

// A vertex's bits for one search: kLanes vectors of four words (one AVX2 register each, or two
// SSE2 ones), so 256 * kLanes sources share a search. Wider batches amortise the per-edge index
// work over more sources; narrower ones are reached at fewer distinct depths per vertex and
// keep the bitsets in cache. 512 sources measured fastest on the benchmark mesh.
using Lane = std::uint64_t __attribute__((vector_size(32)));
constexpr int kLanes = 2;
constexpr int kWords = 4 * kLanes;
constexpr int kBatchSources = 64 * kWords;

// alignas: a translation unit built for baseline x86-64 aligns Lane to 16 only, while the AVX2
// build of the search expects 32.
struct alignas(32) VertexBits {
  Lane lane[kLanes];
};

inline bool AllZero(const VertexBits& bits) {
  Lane any = bits.lane[0];
  for (int l = 1; l < kLanes; ++l) any |= bits.lane[l];
  return (any[0] | any[1] | any[2] | any[3]) == 0;
}

inline void SetBit(VertexBits& bits, int k) {
  bits.lane[k / 256][(k / 64) % 4] |= std::uint64_t{1} << (k % 64);
}

// Bits 0 .. k-1.
VertexBits LowerBits(int k) {
  VertexBits bits{};
  for (int w = 0; w < kWords; ++w) {
    const int in_word = std::clamp(k - 64 * w, 0, 64);
    bits.lane[w / 4][w % 4] = in_word == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << in_word) - 1;
  }
  return bits;
}

// The graph renumbered breadth-first from a peripheral vertex: neighbours' bitsets share cache
// lines, and index order is a sweep from one end of the surface to the other.
struct Renumbered {
  std::vector<int> offsets;
  std::vector<int> neighbors;
  std::vector<int> labels;
  int types = 0;
  int num_vertices() const { return static_cast<int>(labels.size()); }
  std::size_t num_types() const { return static_cast<std::size_t>(types); }
};

std::vector<int> BreadthFirstOrder(const SurfaceGraph& graph, int root) {
  std::vector<int> order;
  order.reserve(static_cast<std::size_t>(graph.num_vertices()));
  std::vector<char> visited(static_cast<std::size_t>(graph.num_vertices()), 0);
  order.push_back(root);
  visited[root] = 1;
  for (std::size_t head = 0; head < order.size(); ++head) {
    for (int u : graph.Neighbors(order[head])) {
      if (!visited[u]) {
        visited[u] = 1;
        order.push_back(u);
      }
    }
  }
  return order;  // the graph is connected: every vertex
}

Renumbered Renumber(const SurfaceGraph& graph, std::span<const int> labels, int num_types, bool reorder) {
  const int n = graph.num_vertices();
  std::vector<int> order(static_cast<std::size_t>(n));  // new index -> old index
  if (reorder) {
    order = BreadthFirstOrder(graph, BreadthFirstOrder(graph, 0).back());
  } else {
    for (int v = 0; v < n; ++v) order[v] = v;
  }
  std::vector<int> rank(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) rank[order[i]] = i;
  Renumbered out;
  out.types = num_types;
  out.offsets.reserve(static_cast<std::size_t>(n) + 1);
  out.neighbors.reserve(graph.neighbors.size());
  out.labels.reserve(static_cast<std::size_t>(n));
  out.offsets.push_back(0);
  for (int v : order) {  // rows sorted, which PushFrontier relies on
    const auto row_begin = out.neighbors.end() - out.neighbors.begin();
    for (int u : graph.Neighbors(v)) out.neighbors.push_back(rank[u]);
    std::sort(out.neighbors.begin() + row_begin, out.neighbors.end());
    out.offsets.push_back(static_cast<int>(out.neighbors.size()));
    out.labels.push_back(labels[v]);
  }
  return out;
}

// Batches: sources[begin[i] .. begin[i + 1]) is batch i, sorted by type so that each type owns
// a contiguous run of bits; vertex v is bit bit_of[v] of batch batch_of[v].
struct Batches {
  std::vector<int> sources;
  std::vector<int> begin;
  std::vector<int> batch_of;
  std::vector<int> bit_of;
  int size() const { return static_cast<int>(begin.size()) - 1; }
};

// Tiles the graph with balls of kBatchSources vertices, each grown breadth-first from the first
// unassigned vertex. Nearby sources reach a vertex at few distinct depths, so its bitset is
// pushed on few levels; that is also why batches mix types (a one-type batch would spread over
// num_types times the area).
Batches FormBatches(const Renumbered& g) {
  const int n = static_cast<int>(g.labels.size());
  Batches out;
  out.sources.reserve(static_cast<std::size_t>(n));
  out.batch_of.assign(static_cast<std::size_t>(n), -1);
  out.bit_of.assign(static_cast<std::size_t>(n), -1);
  std::vector<int> stamp(static_cast<std::size_t>(n), -1);
  std::vector<int> queue(static_cast<std::size_t>(n));
  int seed = 0;
  out.begin.push_back(0);
  while (static_cast<int>(out.sources.size()) < n) {
    while (out.batch_of[seed] >= 0) ++seed;
    const int id = out.size();
    const int begin = out.begin.back();
    const int want = std::min(kBatchSources, n - begin);
    int head = 0;
    int tail = 0;
    queue[tail++] = seed;
    stamp[seed] = id;
    while (static_cast<int>(out.sources.size()) - begin < want) {  // connected: the ball gets there
      const int v = queue[head++];
      if (out.batch_of[v] < 0) {
        out.batch_of[v] = id;
        out.sources.push_back(v);
      }
      for (int e = g.offsets[v]; e < g.offsets[v + 1]; ++e) {
        const int u = g.neighbors[e];
        if (stamp[u] != id) {
          stamp[u] = id;
          queue[tail++] = u;
        }
      }
    }
    const auto first = out.sources.begin() + begin;
    std::sort(first, out.sources.end(),
              [&](int a, int b) { return g.labels[a] != g.labels[b] ? g.labels[a] < g.labels[b] : a < b; });
    for (int k = begin; k < static_cast<int>(out.sources.size()); ++k) out.bit_of[out.sources[k]] = k - begin;
    out.begin.push_back(static_cast<int>(out.sources.size()));
  }
  return out;
}

// A batch's bits cut into runs, each run the bits of one source type within one word; the runs
// of word w are [word_begin[w], word_begin[w + 1]).
struct TypeRuns {
  std::vector<std::uint64_t> mask;
  std::vector<int> type;
  int word_begin[kWords + 1] = {};
  int size() const { return static_cast<int>(mask.size()); }
};

TypeRuns CutRuns(std::span<const int> batch_sources, std::span<const int> labels) {
  TypeRuns out;
  for (int k = 0; k < static_cast<int>(batch_sources.size()); ++k) {
    const int type = labels[batch_sources[k]];
    if (k % 64 == 0 || out.type.back() != type) {
      out.mask.push_back(0);
      out.type.push_back(type);
    }
    out.mask.back() |= std::uint64_t{1} << (k % 64);
    out.word_begin[k / 64 + 1] = out.size();
  }
  for (int w = 1; w <= kWords; ++w) out.word_begin[w] = std::max(out.word_begin[w], out.word_begin[w - 1]);
  return out;
}

// Counts by type pair and depth, grown as deeper levels appear.
struct HopTable {
  std::vector<std::vector<std::uint64_t>> rows;
  std::vector<int> pair_base;  // TypePairIndex(a, b) == pair_base[a] + b for a <= b

  explicit HopTable(int num_types) : rows(static_cast<std::size_t>(NumTypePairs(num_types))) {
    for (int a = 0; a < num_types; ++a) pair_base.push_back(TypePairIndex(a, a, num_types) - a);
  }

  int Pair(int a, int b) const { return a <= b ? pair_base[a] + b : pair_base[b] + a; }

  void Add(int pair, int depth, std::uint64_t count) {
    std::vector<std::uint64_t>& row = rows[pair];
    if (row.size() <= static_cast<std::size_t>(depth)) row.resize(static_cast<std::size_t>(depth) + 1, 0);
    row[depth] += count;
  }
};

// Per-search state, allocated once for all batches. Between searches every bitset is zero.
struct BfsScratch {
  std::vector<VertexBits> seen, frontier_bits, next_bits;
  std::vector<std::uint8_t> touched;        // per vertex: bits were pushed to it this level
  std::vector<int> frontier;                // in index order
  std::vector<std::uint64_t> run_counts;    // per (target type, run), for the current depth
  std::vector<std::uint8_t> label_dirty;    // per target type: has run_counts this depth
  std::vector<int> dirty_labels;

  explicit BfsScratch(std::size_t n, std::size_t num_types)
      : seen(n), frontier_bits(n), next_bits(n), touched(n, 0), frontier(n), label_dirty(num_types, 0),
        dirty_labels(num_types) {}
};

// The vertices [lo, hi) that a push may have touched.
struct IndexRange {
  int lo;
  int hi;
};

// Top-down step (Then et al., Listing 2): ORs each frontier vertex's bits into its neighbours'
// next bits, flags the neighbours as touched, and clears the frontier's bits. The frontier is in
// index order and rows are sorted, so the writes sweep the bitsets nearly sequentially.
[[gnu::always_inline]] inline IndexRange PushFrontier(const Renumbered& g, BfsScratch& s, int num_frontier,
                                                      VertexBits* cur, VertexBits* next) {
  const int* offsets = g.offsets.data();
  const int* neighbors = g.neighbors.data();
  std::uint8_t* touched = s.touched.data();
  const int* frontier = s.frontier.data();
  IndexRange range{g.num_vertices(), 0};
  for (int i = 0; i < num_frontier; ++i) {
    const int v = frontier[i];
    const VertexBits bits_v = cur[v];
    cur[v] = VertexBits{};
    const int begin = offsets[v];
    const int end = offsets[v + 1];
    if (begin == end) continue;
    range.lo = std::min(range.lo, neighbors[begin]);
    range.hi = std::max(range.hi, neighbors[end - 1] + 1);
    for (int e = begin; e < end; ++e) {
      const int u = neighbors[e];
      touched[u] = 1;
      for (int l = 0; l < kLanes; ++l) next[u].lane[l] |= bits_v.lane[l];
    }
  }
  return range;
}

// One batch's view for counting: its bit runs and where its sources stand in the batch order.
struct BatchCounting {
  const TypeRuns& runs;
  const Batches& batches;
  int batch;
};

// Adds the pairs that vertex u's fresh bits close at this depth to run_counts (row labels[u]):
// none for a vertex of an earlier batch, whose search counted them; within the batch, only
// sources below u's own bit.
[[gnu::always_inline]] inline void CountArrival(const Renumbered& g, const BatchCounting& c, int u,
                                                const VertexBits& fresh, BfsScratch& s, int& num_dirty) {
  std::uint64_t words[kWords];
  std::memcpy(words, &fresh, sizeof words);
  if (c.batches.batch_of[u] == c.batch) {
    const int below = c.batches.bit_of[u];
    const std::uint64_t low = (std::uint64_t{1} << (below % 64)) - 1;
    for (int w = 0; w < kWords; ++w) words[w] &= w < below / 64 ? ~std::uint64_t{0} : w == below / 64 ? low : 0;
  }
  const int label = g.labels[u];
  if (!s.label_dirty[label]) {
    s.label_dirty[label] = 1;
    s.dirty_labels[num_dirty++] = label;
  }
  const std::uint64_t* run_mask = c.runs.mask.data();
  std::uint64_t* counts = s.run_counts.data() + static_cast<std::size_t>(label) * c.runs.size();
  // A vertex's fresh bits are the sources at one depth from it: most words are empty.
  for (int w = 0; w < kWords; ++w) {
    const std::uint64_t bits = words[w];
    if (bits == 0) continue;
    for (int r = c.runs.word_begin[w]; r < c.runs.word_begin[w + 1]; ++r)
      counts[r] += static_cast<std::uint64_t>(std::popcount(bits & run_mask[r]));
  }
}

// Moves one depth's run_counts into the table and clears them.
void FlushDepth(const TypeRuns& runs, int depth, int num_dirty, BfsScratch& s, HopTable& table) {
  for (int i = 0; i < num_dirty; ++i) {
    const int label = s.dirty_labels[i];
    s.label_dirty[label] = 0;
    std::uint64_t* counts = s.run_counts.data() + static_cast<std::size_t>(label) * runs.size();
    for (int r = 0; r < runs.size(); ++r) {
      if (counts[r] != 0) table.Add(table.Pair(runs.type[r], label), depth, counts[r]);
      counts[r] = 0;
    }
  }
}

// The search from one batch, level by level, until every vertex of this and later batches has
// been reached by all of the batch's sources.
[[gnu::always_inline]] inline void SearchBatch(const Renumbered& g, const Batches& batches, int batch, BfsScratch& s,
                                               HopTable& table) {
  const int first_source = batches.begin[batch];
  const std::span<const int> sources =
      std::span<const int>(batches.sources).subspan(first_source, batches.begin[batch + 1] - first_source);
  const TypeRuns runs = CutRuns(sources, g.labels);
  const BatchCounting counting{runs, batches, batch};
  s.run_counts.resize(std::max(s.run_counts.size(), g.num_types() * static_cast<std::size_t>(runs.size())), 0);
  VertexBits* seen = s.seen.data();
  VertexBits* cur = s.frontier_bits.data();
  VertexBits* next = s.next_bits.data();
  const VertexBits full = LowerBits(static_cast<int>(sources.size()));
  const auto is_full = [&](int u) {
    VertexBits missing;
    for (int l = 0; l < kLanes; ++l) missing.lane[l] = full.lane[l] & ~seen[u].lane[l];
    return AllZero(missing);
  };

  int unfinished = g.num_vertices() - first_source;  // this and later batches' vertices
  int num_frontier = 0;
  for (int k = 0; k < static_cast<int>(sources.size()); ++k) {
    SetBit(seen[sources[k]], k);
    SetBit(cur[sources[k]], k);
    s.frontier[num_frontier++] = sources[k];
  }
  std::sort(s.frontier.begin(), s.frontier.begin() + num_frontier);
  for (int source : sources) unfinished -= is_full(source) ? 1 : 0;

  const int* batch_of = batches.batch_of.data();
  std::uint8_t* touched = s.touched.data();
  int* frontier = s.frontier.data();
  for (int depth = 1; num_frontier > 0 && unfinished > 0; ++depth) {
    const IndexRange range = PushFrontier(g, s, num_frontier, cur, next);
    num_frontier = 0;
    int num_dirty = 0;
    for (int u = range.lo; u < range.hi; ++u) {  // in index order, so the next frontier is sorted
      if (!touched[u]) continue;
      touched[u] = 0;
      VertexBits& fresh = next[u];
      for (int l = 0; l < kLanes; ++l) {
        fresh.lane[l] &= ~seen[u].lane[l];
        seen[u].lane[l] |= fresh.lane[l];
      }
      if (AllZero(fresh)) continue;
      frontier[num_frontier++] = u;
      if (batch_of[u] < batch) continue;
      unfinished -= is_full(u) ? 1 : 0;
      CountArrival(g, counting, u, fresh, s, num_dirty);
    }
    std::swap(cur, next);
    FlushDepth(runs, depth, num_dirty, s, table);
  }
  // A search that stops early leaves its frontier's bits; next is all zero either way.
  for (int i = 0; i < num_frontier; ++i) cur[frontier[i]] = VertexBits{};
  std::fill(s.seen.begin(), s.seen.end(), VertexBits{});
}

[[gnu::always_inline]] inline void SearchAll(const Renumbered& g, const Batches& batches, BfsScratch& s,
                                             HopTable& table) {
  for (int batch = 0; batch < batches.size(); ++batch) SearchBatch(g, batches, batch, s, table);
}

// The baseline x86-64 ISA has neither a popcount instruction (std::popcount becomes a dozen
// instructions) nor 256-bit registers; the same search is also compiled for CPUs with them
// and picked at run time.
using SearchFunction = void (*)(const Renumbered&, const Batches&, BfsScratch&, HopTable&);

void SearchAllBaseline(const Renumbered& g, const Batches& batches, BfsScratch& s, HopTable& table) {
  SearchAll(g, batches, s, table);
}

#if defined(__GNUC__) && defined(__x86_64__)
[[gnu::target("popcnt")]] void SearchAllPopcnt(const Renumbered& g, const Batches& batches, BfsScratch& s,
                                               HopTable& table) {
  SearchAll(g, batches, s, table);
}

[[gnu::target("avx2,popcnt")]] void SearchAllAvx2(const Renumbered& g, const Batches& batches, BfsScratch& s,
                                                  HopTable& table) {
  SearchAll(g, batches, s, table);
}

Result<SearchFunction> SelectSearch(GeodesicKernel kernel) {
  const bool popcnt = __builtin_cpu_supports("popcnt");
  const bool avx2 = popcnt && __builtin_cpu_supports("avx2");
  switch (kernel) {
    case GeodesicKernel::kAuto:
      return SearchFunction{avx2 ? SearchAllAvx2 : popcnt ? SearchAllPopcnt : SearchAllBaseline};
    case GeodesicKernel::kBaseline:
      return SearchFunction{SearchAllBaseline};
    case GeodesicKernel::kPopcnt:
      if (popcnt) return SearchFunction{SearchAllPopcnt};
      break;
    case GeodesicKernel::kAvx2:
      if (avx2) return SearchFunction{SearchAllAvx2};
      break;
  }
  return MakeError(ErrorCode::kUnimplemented, "CountPairHopDistances: this CPU lacks the requested kernel's ISA");
}
#else
Result<SearchFunction> SelectSearch(GeodesicKernel kernel) {
  if (kernel == GeodesicKernel::kAuto || kernel == GeodesicKernel::kBaseline) return SearchFunction{SearchAllBaseline};
  return MakeError(ErrorCode::kUnimplemented, "CountPairHopDistances: x86-64 kernels are not built here");
}
#endif

Result<PairDistanceCounts> TableToCounts(const HopTable& table, int num_types, int num_vertices,
                                        std::uint64_t pair_weight) {
  PairDistanceCounts out;
  out.num_types = num_types;
  out.num_vertices = num_vertices;
  out.pair_weight = pair_weight;
  const auto n = static_cast<std::uint64_t>(num_vertices);
  const std::uint64_t expected_total = n * (n - 1) / 2 * pair_weight;
  for (const std::vector<std::uint64_t>& row : table.rows) {
    for (int h = static_cast<int>(row.size()) - 1; h > out.max_hops; --h) {
      if (row[h] != 0) out.max_hops = h;
    }
  }
  const std::size_t columns = static_cast<std::size_t>(out.num_columns());
  if (auto size = CheckTableSize("CountPairHopDistances", num_types, columns); !size)
    return std::unexpected(size.error());
  out.counts.assign(table.rows.size() * columns, 0);
  std::uint64_t total = 0;
  for (std::size_t pair = 0; pair < table.rows.size(); ++pair) {
    for (std::size_t h = 0; h < table.rows[pair].size(); ++h) {
      out.counts[pair * columns + h] = table.rows[pair][h];
      total += table.rows[pair][h];
    }
  }
  if (total != expected_total)
    return MakeError(ErrorCode::kInternal, "geodesic search did not count every vertex pair exactly once");
  return out;
}

// ---------------------------------------------------------------------------------------------
// Edge-length-weighted distances.

struct DijkstraScratch {
  std::vector<double> dist;
  std::vector<std::pair<double, int>> heap;
};

// Shortest-path lengths from `source` into scratch.dist, summed in double so that rounding is
// far below any bin width.
void Dijkstra(const SurfaceGraph& graph, int source, DijkstraScratch& s) {
  s.dist.assign(static_cast<std::size_t>(graph.num_vertices()), std::numeric_limits<double>::infinity());
  s.heap.clear();
  s.dist[source] = 0.0;
  s.heap.emplace_back(0.0, source);
  const auto later = [](const std::pair<double, int>& a, const std::pair<double, int>& b) { return a > b; };
  while (!s.heap.empty()) {
    std::pop_heap(s.heap.begin(), s.heap.end(), later);
    const auto [d, v] = s.heap.back();
    s.heap.pop_back();
    if (d > s.dist[v]) continue;  // stale entry
    for (int e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const int u = graph.neighbors[e];
      const double through = d + static_cast<double>(graph.lengths[e]);
      if (through < s.dist[u]) {
        s.dist[u] = through;
        s.heap.emplace_back(through, u);
        std::push_heap(s.heap.begin(), s.heap.end(), later);
      }
    }
  }
}

// The exact weighted diameter by eccentricity bounding (Takes & Kosters 2011, BoundingDiameters
// restricted to the lower bound): after a Dijkstra from v, every w has ecc(w) <= ecc(v) + d(v, w),
// and w is dropped once that bound cannot beat the largest eccentricity found. Sources alternate
// between the largest upper bound (likely peripheral) and the smallest lower bound (likely
// central: its bounds drop many vertices at once).
double ExactDiameter(const SurfaceGraph& graph, DijkstraScratch& s) {
  // Relative slack so that rounding in the double sums never drops a vertex that matters.
  constexpr double kSlack = 1e-9;
  const int n = graph.num_vertices();
  std::vector<double> lower(static_cast<std::size_t>(n), 0.0);
  std::vector<double> upper(static_cast<std::size_t>(n), std::numeric_limits<double>::infinity());
  std::vector<int> candidates(static_cast<std::size_t>(n));
  for (int v = 0; v < n; ++v) candidates[v] = v;
  double diameter = 0.0;
  bool pick_upper = true;
  int v = 0;
  while (!candidates.empty()) {
    Dijkstra(graph, v, s);
    const double eccentricity = *std::max_element(s.dist.begin(), s.dist.end());
    diameter = std::max(diameter, eccentricity);
    std::erase(candidates, v);
    std::erase_if(candidates, [&](int w) {
      const double d = s.dist[w];
      lower[w] = std::max({lower[w], d, eccentricity - d});
      upper[w] = std::min(upper[w], eccentricity + d);
      return upper[w] * (1.0 + kSlack) <= diameter;
    });
    if (candidates.empty()) break;
    const auto by_upper = [&](int a, int b) { return upper[a] < upper[b] || (upper[a] == upper[b] && a > b); };
    const auto by_lower = [&](int a, int b) { return lower[a] < lower[b] || (lower[a] == lower[b] && a < b); };
    v = pick_upper ? *std::max_element(candidates.begin(), candidates.end(), by_upper)
                   : *std::min_element(candidates.begin(), candidates.end(), by_lower);
    pick_upper = !pick_upper;
  }
  return diameter;
}

PairDistanceHistogram EmptyHistogram(int num_types, int num_bins, double max_distance) {
  PairDistanceHistogram out;
  out.num_types = num_types;
  out.num_bins = num_bins;
  out.max_distance = max_distance;
  out.counts.assign(static_cast<std::size_t>(NumTypePairs(num_types)) * static_cast<std::size_t>(num_bins), 0);
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public: graph.

Result<SurfaceGraph> GraphFromEdges(int num_vertices, std::span<const std::pair<int, int>> edges,
                                    std::span<const float> lengths) {
  if (num_vertices < 0) return MakeError(ErrorCode::kInvalidArgument, "GraphFromEdges: negative vertex count");
  if (!lengths.empty() && lengths.size() != edges.size()) {
    return MakeError(ErrorCode::kInvalidArgument, "GraphFromEdges: " + std::to_string(lengths.size()) +
                                                      " lengths for " + std::to_string(edges.size()) + " edges");
  }
  if (edges.size() > static_cast<std::size_t>(std::numeric_limits<int>::max() / 2))
    return MakeError(ErrorCode::kInvalidArgument, "GraphFromEdges: too many edges");
  std::vector<DirectedEntry> entries;
  entries.reserve(2 * edges.size());
  for (std::size_t i = 0; i < edges.size(); ++i) {
    const auto [a, b] = edges[i];
    if (a < 0 || a >= num_vertices || b < 0 || b >= num_vertices) {
      return MakeError(ErrorCode::kInvalidArgument, "GraphFromEdges: edge " + std::to_string(i) + " (" +
                                                        std::to_string(a) + ", " + std::to_string(b) +
                                                        ") has an index outside [0, " +
                                                        std::to_string(num_vertices) + ")");
    }
    const float length = lengths.empty() ? 0.0f : lengths[i];
    if (!ValidLength(length)) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "GraphFromEdges: edge " + std::to_string(i) + " has a negative or non-finite length");
    }
    if (a == b) continue;
    entries.push_back({a, b, length});
    entries.push_back({b, a, length});
  }
  std::sort(entries.begin(), entries.end(), [](const DirectedEntry& x, const DirectedEntry& y) {
    return x.from != y.from ? x.from < y.from : x.to != y.to ? x.to < y.to : x.length < y.length;
  });
  // Sorted by length within a repeated edge, so keeping the first keeps the shortest.
  const auto last = std::unique(entries.begin(), entries.end(), [](const DirectedEntry& x, const DirectedEntry& y) {
    return x.from == y.from && x.to == y.to;
  });
  entries.erase(last, entries.end());
  return GraphFromSortedEntries(num_vertices, entries, !lengths.empty());
}

Status ValidateGraph(const SurfaceGraph& graph) {
  if (auto layout = ValidateLayout(graph); !layout) return layout;
  return ValidateSymmetry(graph);
}

Components ConnectedComponents(const SurfaceGraph& graph) {
  const int n = graph.num_vertices();
  Components out;
  out.component_of.assign(static_cast<std::size_t>(n), -1);
  std::vector<int> queue;
  queue.reserve(static_cast<std::size_t>(n));
  for (int root = 0; root < n; ++root) {
    if (out.component_of[root] >= 0) continue;
    const int id = out.num_components++;
    queue.assign(1, root);
    out.component_of[root] = id;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      for (int u : graph.Neighbors(queue[head])) {
        if (out.component_of[u] < 0) {
          out.component_of[u] = id;
          queue.push_back(u);
        }
      }
    }
  }
  return out;
}

bool IsConnected(const SurfaceGraph& graph) { return ConnectedComponents(graph).num_components <= 1; }

// ---------------------------------------------------------------------------------------------
// Public: geodesic distances.

Result<PairDistanceCounts> CountPairHopDistances(const SurfaceGraph& graph, std::span<const int> labels,
                                                 int num_types, const GeodesicParams& params) {
  if (auto ok = ValidateInputs("CountPairHopDistances", graph, labels, num_types, params.max_vertices); !ok)
    return std::unexpected(ok.error());
  const Result<SearchFunction> search = SelectSearch(params.kernel);
  if (!search) return std::unexpected(search.error());
  const Renumbered g = Renumber(graph, labels, num_types, params.reorder_for_locality);
  const Batches batches = FormBatches(g);
  BfsScratch scratch(static_cast<std::size_t>(graph.num_vertices()), static_cast<std::size_t>(num_types));
  HopTable table(num_types);
  (*search)(g, batches, scratch, table);
  return TableToCounts(table, num_types, graph.num_vertices(), 1);
}

Result<PairDistanceHistogram> HistogramPairDistances(const SurfaceGraph& graph, std::span<const int> labels,
                                                     int num_types, const WeightedGeodesicParams& params) {
  constexpr std::string_view kWhere = "HistogramPairDistances";
  if (auto ok = ValidateInputs(kWhere, graph, labels, num_types, params.max_vertices); !ok)
    return std::unexpected(ok.error());
  if (auto ok = CheckHistogramParams(kWhere, num_types, params.num_bins, params.fixed_range); !ok)
    return std::unexpected(ok.error());
  const int n = graph.num_vertices();
  if (n > 1 && !graph.HasLengths())
    return MakeError(ErrorCode::kInvalidArgument, Describe(kWhere, "graph has no edge lengths"));

  DijkstraScratch scratch;
  const double diameter = params.fixed_range > 0.0 ? params.fixed_range : n > 1 ? ExactDiameter(graph, scratch) : 0.0;
  PairDistanceHistogram out = EmptyHistogram(num_types, params.num_bins, diameter);
  const std::size_t bins = static_cast<std::size_t>(params.num_bins);
  for (int source = 0; source + 1 < n; ++source) {
    Dijkstra(graph, source, scratch);
    for (int target = source + 1; target < n; ++target) {  // each unordered pair once
      const std::size_t row = static_cast<std::size_t>(TypePairIndex(labels[source], labels[target], num_types));
      ++out.counts[row * bins + static_cast<std::size_t>(DistanceBin(scratch.dist[target], diameter, params.num_bins))];
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Soft type weights: per source, the weight of each type among the later vertices at each
// distance column, then one outer product with the source's own weights per column.

namespace {

// Checks the graph as for hard labels (with each vertex's nearest type) and the weights.
Status ValidateSoftInputs(std::string_view where, const SurfaceGraph& graph, const TypeWeights& weights,
                          int max_vertices) {
  if (auto ok = ValidateTypeWeights(weights, static_cast<std::size_t>(std::max(graph.num_vertices(), 0))); !ok)
    return MakeError(ok.error().code, Describe(where, ok.error().message));
  return ValidateInputs(where, graph, NearestTypes(weights), weights.num_types, max_vertices);
}

class SoftTable {
 public:
  explicit SoftTable(const TypeWeights& w) : w_(w), hops_(w.num_types) {}

  // Adds the pairs {source, t} for every t > source; column[t] is t's distance column.
  void AddSource(int source, std::span<const int> column) {
    const auto types = static_cast<std::size_t>(w_.num_types);
    const auto k = static_cast<std::size_t>(w_.per_point);
    int top = 0;
    for (std::size_t t = static_cast<std::size_t>(source) + 1; t < column.size(); ++t) top = std::max(top, column[t]);
    frontier_.assign((static_cast<std::size_t>(top) + 1) * types, 0);
    for (std::size_t t = static_cast<std::size_t>(source) + 1; t < column.size(); ++t) {
      std::uint64_t* at = frontier_.data() + static_cast<std::size_t>(column[t]) * types;
      for (std::size_t j = t * k; j < (t + 1) * k; ++j) at[w_.types[j]] += w_.weights[j];
    }
    const std::size_t self = static_cast<std::size_t>(source) * k;
    for (int c = 0; c <= top; ++c) {
      const std::uint64_t* at = frontier_.data() + static_cast<std::size_t>(c) * types;
      for (std::size_t j = self; j < self + k; ++j) {
        const int a = w_.types[j];
        const std::uint64_t wa = w_.weights[j];
        for (std::size_t b = 0; b < types; ++b) {
          if (at[b] != 0) hops_.Add(hops_.Pair(a, static_cast<int>(b)), c, wa * at[b]);
        }
      }
    }
  }

  const HopTable& table() const { return hops_; }
  int num_types() const { return w_.num_types; }

 private:
  const TypeWeights& w_;
  HopTable hops_;
  std::vector<std::uint64_t> frontier_;  // (column, type) weight sums for the current source
};

void Bfs(const SurfaceGraph& graph, int source, std::vector<int>& depth, std::vector<int>& queue) {
  depth.assign(static_cast<std::size_t>(graph.num_vertices()), -1);
  queue.clear();
  depth[source] = 0;
  queue.push_back(source);
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const int v = queue[head];
    for (int e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      const int u = graph.neighbors[e];
      if (depth[u] < 0) {
        depth[u] = depth[v] + 1;
        queue.push_back(u);
      }
    }
  }
}

// Soft hop counts, 64 sources at a time: one bit per source in every vertex's frontier word, so a
// hop's pass over the frontier's edges serves the whole batch (as the hard search does, without
// its per-type counting). Each vertex a source reaches at hop h adds its weights to that
// source's (h, type) sums, if its index is above the source's (each pair once); then one outer
// product per source and hop with the source's own weights. Sources are batched in BFS order
// from vertex 0, so a batch's sources are close and a vertex is in its frontier for few hops.
// One batch's per-source (hop, type) sums into the table: the outer product with each source's own
// weights.
void AddSourceSums(const TypeWeights& w, std::span<const int> sources,
                   const std::vector<std::vector<std::uint64_t>>& sums, HopTable& table) {
  const auto types = static_cast<std::size_t>(w.num_types);
  const auto k = static_cast<std::size_t>(w.per_point);
  for (std::size_t i = 0; i < sources.size(); ++i) {
    const std::size_t self = static_cast<std::size_t>(sources[i]) * k;
    const std::vector<std::uint64_t>& at = sums[i];
    for (std::size_t h = 1; h * types < at.size(); ++h) {
      for (std::size_t j = self; j < self + k; ++j) {
        const int a = w.types[j];
        const std::uint64_t wa = w.weights[j];
        for (std::size_t b = 0; b < types; ++b) {
          const std::uint64_t sum = at[h * types + b];
          if (sum != 0) table.Add(table.Pair(a, static_cast<int>(b)), static_cast<int>(h), wa * sum);
        }
      }
    }
  }
}

void SoftHopSearch(const SurfaceGraph& graph, const TypeWeights& w, HopTable& table) {
  const int n = graph.num_vertices();
  const auto types = static_cast<std::size_t>(w.num_types);
  const auto k = static_cast<std::size_t>(w.per_point);
  std::vector<int> order;
  {
    std::vector<int> depth;
    Bfs(graph, 0, depth, order);
  }
  std::vector<std::uint64_t> seen(static_cast<std::size_t>(n), 0), cur(seen.size(), 0), reached(seen.size(), 0);
  std::vector<std::uint8_t> marked(seen.size(), 0);
  std::vector<int> frontier, touched;
  std::vector<std::vector<std::uint64_t>> sums(64);  // per batch source: (hop, type) weight sums
  for (std::size_t first = 0; first < order.size(); first += 64) {
    const std::size_t count = std::min<std::size_t>(64, order.size() - first);
    std::fill(seen.begin(), seen.end(), 0);
    frontier.clear();
    for (std::size_t i = 0; i < count; ++i) {
      const int s = order[first + i];
      cur[s] = seen[s] = std::uint64_t{1} << i;
      frontier.push_back(s);
      sums[i].clear();
    }
    for (std::size_t h = 1; !frontier.empty(); ++h) {
      touched.clear();
      for (int u : frontier) {
        const std::uint64_t bits = cur[u];
        for (int e = graph.offsets[u]; e < graph.offsets[u + 1]; ++e) {
          const int v = graph.neighbors[e];
          if (!marked[v]) {
            marked[v] = 1;
            touched.push_back(v);
          }
          reached[v] |= bits;
        }
      }
      for (int u : frontier) cur[u] = 0;
      frontier.clear();
      for (int v : touched) {
        marked[v] = 0;
        std::uint64_t fresh = reached[v] & ~seen[v];
        reached[v] = 0;
        if (fresh == 0) continue;
        seen[v] |= fresh;
        cur[v] = fresh;
        frontier.push_back(v);
        const std::size_t row = static_cast<std::size_t>(v) * k;
        for (; fresh != 0; fresh &= fresh - 1) {
          const auto i = static_cast<std::size_t>(std::countr_zero(fresh));
          if (v < order[first + i]) continue;  // the pair is counted from its lower end
          std::vector<std::uint64_t>& at = sums[i];
          if (at.size() < (h + 1) * types) at.resize((h + 1) * types, 0);
          for (std::size_t j = row; j < row + k; ++j) at[h * types + static_cast<std::size_t>(w.types[j])] += w.weights[j];
        }
      }
    }
    AddSourceSums(w, std::span<const int>(order).subspan(first, count), sums, table);
  }
}

// What one pair adds to a soft table in all; the table sums to this x n(n-1)/2.
constexpr std::uint64_t kSoftPairWeight = std::uint64_t{kTypeWeightUnit} * kTypeWeightUnit;

std::uint64_t SoftTotal(int num_vertices) {
  const auto n = static_cast<std::uint64_t>(num_vertices);
  return n * (n - 1) / 2 * kSoftPairWeight;
}

}  // namespace

Result<PairDistanceCounts> CountPairHopDistances(const SurfaceGraph& graph, const TypeWeights& weights,
                                                 const GeodesicParams& params) {
  constexpr std::string_view kWhere = "CountPairHopDistances";
  if (auto ok = ValidateSoftInputs(kWhere, graph, weights, params.max_vertices); !ok) return std::unexpected(ok.error());
  HopTable table(weights.num_types);
  SoftHopSearch(graph, weights, table);
  return TableToCounts(table, weights.num_types, graph.num_vertices(), kSoftPairWeight);
}

namespace {

// A soft table binned at num_bins as a histogram, checked to hold every one of the n(n-1)/2
// pairs exactly once.
Result<PairDistanceHistogram> SoftHistogram(std::string_view where, const SoftTable& table, int num_bins,
                                            double max_distance, int n) {
  PairDistanceHistogram out = EmptyHistogram(table.num_types(), num_bins, max_distance);
  const std::size_t bins = static_cast<std::size_t>(num_bins);
  std::uint64_t total = 0;
  for (std::size_t pair = 0; pair < table.table().rows.size(); ++pair) {
    const std::vector<std::uint64_t>& row = table.table().rows[pair];
    for (std::size_t b = 0; b < row.size() && b < bins; ++b) {
      out.counts[pair * bins + b] = row[b];
      total += row[b];
    }
  }
  if (total != SoftTotal(n))
    return MakeError(ErrorCode::kInternal, Describe(where, "did not weigh every vertex pair exactly once"));
  return out;
}

}  // namespace

Result<PairDistanceHistogram> HistogramPairDistances(const SurfaceGraph& graph, const TypeWeights& weights,
                                                     const WeightedGeodesicParams& params) {
  constexpr std::string_view kWhere = "HistogramPairDistances";
  if (auto ok = ValidateSoftInputs(kWhere, graph, weights, params.max_vertices); !ok) return std::unexpected(ok.error());
  if (auto ok = CheckHistogramParams(kWhere, weights.num_types, params.num_bins, params.fixed_range); !ok)
    return std::unexpected(ok.error());
  const int n = graph.num_vertices();
  if (n > 1 && !graph.HasLengths())
    return MakeError(ErrorCode::kInvalidArgument, Describe(kWhere, "graph has no edge lengths"));
  DijkstraScratch scratch;
  const double diameter = params.fixed_range > 0.0 ? params.fixed_range : n > 1 ? ExactDiameter(graph, scratch) : 0.0;
  SoftTable table(weights);
  std::vector<int> column(static_cast<std::size_t>(n), 0);
  for (int source = 0; source + 1 < n; ++source) {
    Dijkstra(graph, source, scratch);
    for (int target = source + 1; target < n; ++target)
      column[target] = DistanceBin(scratch.dist[target], diameter, params.num_bins);
    table.AddSource(source, column);
  }
  return SoftHistogram(kWhere, table, params.num_bins, diameter, n);
}

Result<PairDistanceHistogram> HistogramEuclideanDistances(std::span<const Eigen::Vector3f> points,
                                                          const TypeWeights& weights,
                                                          const EuclideanPairParams& params) {
  constexpr std::string_view kWhere = "HistogramEuclideanDistances";
  if (points.empty()) return MakeError(ErrorCode::kInvalidArgument, Describe(kWhere, "no points"));
  if (points.size() > static_cast<std::size_t>(std::max(params.max_points, 0))) {
    return MakeError(ErrorCode::kResourceExhausted,
                     Describe(kWhere, std::to_string(points.size()) + " points, more than the " +
                                          std::to_string(params.max_points) + " allowed"));
  }
  if (auto ok = ValidateTypeWeights(weights, points.size()); !ok)
    return MakeError(ok.error().code, Describe(kWhere, ok.error().message));
  if (auto ok = CheckHistogramParams(kWhere, weights.num_types, params.num_bins, params.fixed_range); !ok)
    return std::unexpected(ok.error());
  if (!std::all_of(points.begin(), points.end(), [](const Eigen::Vector3f& p) { return p.allFinite(); })) {
    return MakeError(ErrorCode::kInvalidArgument, Describe(kWhere, "a point has a non-finite coordinate"));
  }
  const auto distance = [&](std::size_t u, std::size_t v) {
    return (points[u].cast<double>() - points[v].cast<double>()).norm();
  };
  const std::size_t n = points.size();
  double range = params.fixed_range;
  if (range == 0.0) {
    for (std::size_t u = 0; u < n; ++u)
      for (std::size_t v = u + 1; v < n; ++v) range = std::max(range, distance(u, v));
  }
  SoftTable table(weights);
  std::vector<int> column(n, 0);
  for (std::size_t source = 0; source + 1 < n; ++source) {
    for (std::size_t target = source + 1; target < n; ++target)
      column[target] = DistanceBin(distance(source, target), range, params.num_bins);
    table.AddSource(static_cast<int>(source), column);
  }
  return SoftHistogram(kWhere, table, params.num_bins, range, static_cast<int>(n));
}

// ---------------------------------------------------------------------------------------------
// Public: Floyd-Warshall oracles.

Result<PairDistanceCounts> FloydWarshallCounts(const SurfaceGraph& graph, std::span<const int> labels,
                                               int num_types) {
  if (auto ok = ValidateInputs("FloydWarshallCounts", graph, labels, num_types, kMaxOracleVertices); !ok)
    return std::unexpected(ok.error());
  const std::size_t n = static_cast<std::size_t>(graph.num_vertices());
  constexpr int kUnreached = std::numeric_limits<int>::max() / 2;  // sum of two stays below max
  std::vector<int> dist(n * n, kUnreached);
  for (std::size_t v = 0; v < n; ++v) {
    dist[v * n + v] = 0;
    for (int u : graph.Neighbors(static_cast<int>(v))) dist[v * n + static_cast<std::size_t>(u)] = 1;
  }
  for (std::size_t k = 0; k < n; ++k) {
    const int* row_k = &dist[k * n];
    for (std::size_t i = 0; i < n; ++i) {
      int* row_i = &dist[i * n];
      const int via = row_i[k];
      if (via == kUnreached) continue;
      for (std::size_t j = 0; j < n; ++j) row_i[j] = std::min(row_i[j], via + row_k[j]);
    }
  }
  int max_hops = 0;
  for (int d : dist) max_hops = std::max(max_hops, d);
  PairDistanceCounts out;
  out.num_types = num_types;
  out.max_hops = max_hops;
  out.num_vertices = static_cast<int>(n);
  const std::size_t columns = static_cast<std::size_t>(out.num_columns());
  out.counts.assign(static_cast<std::size_t>(NumTypePairs(num_types)) * columns, 0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const std::size_t row = static_cast<std::size_t>(TypePairIndex(labels[i], labels[j], num_types));
      ++out.counts[row * columns + static_cast<std::size_t>(dist[i * n + j])];
    }
  }
  return out;
}

Result<PairDistanceHistogram> FloydWarshallHistogram(const SurfaceGraph& graph, std::span<const int> labels,
                                                     int num_types, int num_bins) {
  constexpr std::string_view kWhere = "FloydWarshallHistogram";
  if (auto ok = ValidateInputs(kWhere, graph, labels, num_types, kMaxOracleVertices); !ok)
    return std::unexpected(ok.error());
  if (auto ok = CheckHistogramParams(kWhere, num_types, num_bins, 0.0); !ok) return std::unexpected(ok.error());
  const std::size_t n = static_cast<std::size_t>(graph.num_vertices());
  if (n > 1 && !graph.HasLengths())
    return MakeError(ErrorCode::kInvalidArgument, Describe(kWhere, "graph has no edge lengths"));
  std::vector<double> dist(n * n, std::numeric_limits<double>::infinity());
  for (std::size_t v = 0; v < n; ++v) {
    dist[v * n + v] = 0.0;
    for (int e = graph.offsets[v]; e < graph.offsets[v + 1]; ++e) {
      double& d = dist[v * n + static_cast<std::size_t>(graph.neighbors[e])];
      d = std::min(d, static_cast<double>(graph.lengths[e]));
    }
  }
  for (std::size_t k = 0; k < n; ++k) {
    for (std::size_t i = 0; i < n; ++i) {
      const double via = dist[i * n + k];
      for (std::size_t j = 0; j < n; ++j) dist[i * n + j] = std::min(dist[i * n + j], via + dist[k * n + j]);
    }
  }
  double diameter = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) diameter = std::max(diameter, dist[i * n + j]);
  }
  PairDistanceHistogram out = EmptyHistogram(num_types, num_bins, diameter);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const std::size_t row = static_cast<std::size_t>(TypePairIndex(labels[i], labels[j], num_types));
      ++out.counts[row * static_cast<std::size_t>(num_bins) +
                   static_cast<std::size_t>(DistanceBin(dist[i * n + j], diameter, num_bins))];
    }
  }
  return out;
}

}  // namespace gsh
