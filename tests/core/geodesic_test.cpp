#include "gsh/geodesic.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "bench/synthetic_graph.h"
#include "gsh/surface_graph.h"

namespace gsh {
namespace {

using Edges = std::vector<std::pair<int, int>>;

SurfaceGraph MustGraph(int n, const Edges& edges, const std::vector<float>& lengths = {}) {
  auto graph = GraphFromEdges(n, edges, lengths);
  EXPECT_TRUE(graph.has_value()) << graph.error().message;
  return graph.value_or(SurfaceGraph{});
}

Edges PathEdges(int n) {
  Edges edges;
  for (int i = 0; i + 1 < n; ++i) edges.emplace_back(i, i + 1);
  return edges;
}

Edges CycleEdges(int n) {
  Edges edges = PathEdges(n);
  edges.emplace_back(n - 1, 0);
  return edges;
}

// 4-neighbour grid, vertex r * cols + c.
Edges GridEdges(int rows, int cols) {
  Edges edges;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      if (c + 1 < cols) edges.emplace_back(r * cols + c, r * cols + c + 1);
      if (r + 1 < rows) edges.emplace_back(r * cols + c, (r + 1) * cols + c);
    }
  }
  return edges;
}

// A random spanning tree plus `extra` random edges: connected, with a diameter that ranges
// from long (few extras) to short (many).
Edges RandomConnectedEdges(int n, int extra, std::mt19937& rng) {
  Edges edges;
  for (int v = 1; v < n; ++v) edges.emplace_back(static_cast<int>(rng() % static_cast<unsigned>(v)), v);
  for (int i = 0; i < extra; ++i) {
    edges.emplace_back(static_cast<int>(rng() % static_cast<unsigned>(n)),
                       static_cast<int>(rng() % static_cast<unsigned>(n)));
  }
  return edges;
}

std::vector<int> RandomLabels(int n, int num_types, std::mt19937& rng) {
  std::vector<int> labels(static_cast<std::size_t>(n));
  for (int& label : labels) label = static_cast<int>(rng() % static_cast<unsigned>(num_types));
  return labels;
}

std::uint64_t Total(const std::vector<std::uint64_t>& counts) {
  return std::accumulate(counts.begin(), counts.end(), std::uint64_t{0});
}

std::uint64_t AllPairs(int n) { return static_cast<std::uint64_t>(n) * static_cast<std::uint64_t>(n - 1) / 2; }

PairDistanceCounts MustCount(const SurfaceGraph& graph, const std::vector<int>& labels, int num_types,
                             const GeodesicParams& params = {}) {
  auto counts = CountPairHopDistances(graph, labels, num_types, params);
  EXPECT_TRUE(counts.has_value()) << counts.error().message;
  return counts.value_or(PairDistanceCounts{});
}

void ExpectSameCounts(const PairDistanceCounts& actual, const PairDistanceCounts& expected) {
  EXPECT_EQ(actual.num_types, expected.num_types);
  EXPECT_EQ(actual.max_hops, expected.max_hops);
  EXPECT_EQ(actual.counts, expected.counts);
}

constexpr GeodesicKernel kKernels[] = {GeodesicKernel::kAuto, GeodesicKernel::kBaseline, GeodesicKernel::kPopcnt,
                                       GeodesicKernel::kAvx2};

// ---------------------------------------------------------------------------------------------
// Type pairs and bins.

TEST(TypePairTest, FollowsFigureThreeOrder) {
  constexpr int kTypes = 4;
  int expected = 0;
  for (int a = 0; a < kTypes; ++a) {
    for (int b = a; b < kTypes; ++b) {
      EXPECT_EQ(TypePairIndex(a, b, kTypes), expected);
      EXPECT_EQ(TypePairIndex(b, a, kTypes), expected);
      EXPECT_EQ(TypePairFromIndex(expected, kTypes), std::make_pair(a, b));
      ++expected;
    }
  }
  EXPECT_EQ(expected, NumTypePairs(kTypes));
  static_assert(TypePairIndex(0, 6, 7) == 6 && TypePairIndex(1, 1, 7) == 7 && NumTypePairs(7) == 28);
}

TEST(DistanceBinTest, HalfOpenBinsWithMaximumInLastBin) {
  EXPECT_EQ(DistanceBin(0.0, 10.0, 5), 0);
  EXPECT_EQ(DistanceBin(1.999, 10.0, 5), 0);
  EXPECT_EQ(DistanceBin(2.0, 10.0, 5), 1);
  EXPECT_EQ(DistanceBin(9.999, 10.0, 5), 4);
  EXPECT_EQ(DistanceBin(10.0, 10.0, 5), 4);
  EXPECT_EQ(DistanceBin(3.0, 0.0, 5), 0);  // a zero diameter puts everything in bin 0
  EXPECT_EQ(DistanceBin(7.0, 7.0, 1), 0);
  EXPECT_EQ(DistanceBin(1e30, 10.0, 5), 4);  // beyond the maximum (rounding): the last bin
  EXPECT_EQ(DistanceBin(-1.0, 10.0, 5), 0);
  EXPECT_EQ(DistanceBin(44.0, 88.0, 8), 4);  // hops: exact ratios land on the boundary's upper bin
}

// ---------------------------------------------------------------------------------------------
// The graph type.

TEST(SurfaceGraphTest, GraphFromEdgesMergesRepeatsAndDropsSelfLoops) {
  const Edges edges = {{0, 1}, {1, 0}, {2, 2}, {1, 2}, {0, 1}};
  const std::vector<float> lengths = {3.0f, 2.0f, 9.0f, 1.5f, 4.0f};
  const SurfaceGraph graph = MustGraph(3, edges, lengths);
  EXPECT_EQ(graph.num_vertices(), 3);
  EXPECT_EQ(graph.num_edges(), 2);
  EXPECT_EQ(graph.offsets, (std::vector<int>{0, 1, 3, 4}));
  EXPECT_EQ(graph.neighbors, (std::vector<int>{1, 0, 2, 1}));
  EXPECT_EQ(graph.lengths, (std::vector<float>{2.0f, 2.0f, 1.5f, 1.5f}));  // the shortest of repeats
  EXPECT_TRUE(ValidateGraph(graph).has_value());
}

TEST(SurfaceGraphTest, GraphFromEdgesWithoutLengthsHasNone) {
  const SurfaceGraph graph = MustGraph(4, PathEdges(4));
  EXPECT_FALSE(graph.HasLengths());
  EXPECT_EQ(graph.num_edges(), 3);
  const SurfaceGraph empty = MustGraph(0, {});
  EXPECT_EQ(empty.num_vertices(), 0);
}

TEST(SurfaceGraphTest, GraphFromEdgesRejectsBadInput) {
  const Edges edges = {{0, 1}};
  EXPECT_EQ(GraphFromEdges(-1, {}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(GraphFromEdges(1, edges).error().code, ErrorCode::kInvalidArgument);
  const Edges negative = {{-1, 0}};
  EXPECT_EQ(GraphFromEdges(2, negative).error().code, ErrorCode::kInvalidArgument);
  const std::vector<float> two = {1.0f, 2.0f};
  EXPECT_EQ(GraphFromEdges(2, edges, two).error().code, ErrorCode::kInvalidArgument);
  for (float bad : {-1.0f, std::nanf(""), INFINITY}) {
    const std::vector<float> one = {bad};
    EXPECT_EQ(GraphFromEdges(2, edges, one).error().code, ErrorCode::kInvalidArgument) << bad;
  }
}

TEST(SurfaceGraphTest, ValidateGraphCatchesHandMadeMistakes) {
  SurfaceGraph asymmetric;
  asymmetric.offsets = {0, 1, 1};
  asymmetric.neighbors = {1};
  EXPECT_EQ(ValidateGraph(asymmetric).error().code, ErrorCode::kInvalidArgument);

  SurfaceGraph out_of_range;
  out_of_range.offsets = {0, 1};
  out_of_range.neighbors = {5};
  EXPECT_EQ(ValidateGraph(out_of_range).error().code, ErrorCode::kInvalidArgument);

  SurfaceGraph bad_offsets;
  bad_offsets.offsets = {0, 2, 1};
  bad_offsets.neighbors = {1};
  EXPECT_EQ(ValidateGraph(bad_offsets).error().code, ErrorCode::kInvalidArgument);

  SurfaceGraph uneven_lengths = MustGraph(2, {{0, 1}}, {1.0f});
  uneven_lengths.lengths[0] = 2.0f;
  EXPECT_EQ(ValidateGraph(uneven_lengths).error().code, ErrorCode::kInvalidArgument);

  SurfaceGraph short_lengths = MustGraph(3, PathEdges(3), {1.0f, 1.0f});
  short_lengths.lengths.pop_back();
  EXPECT_EQ(ValidateGraph(short_lengths).error().code, ErrorCode::kInvalidArgument);
}

TEST(SurfaceGraphTest, ComponentsAreNumberedBySmallestVertex) {
  const SurfaceGraph graph = MustGraph(6, {{4, 5}, {1, 3}, {3, 0}});
  const Components components = ConnectedComponents(graph);
  EXPECT_EQ(components.num_components, 3);
  EXPECT_EQ(components.component_of, (std::vector<int>{0, 0, 1, 0, 2, 2}));
  EXPECT_FALSE(IsConnected(graph));
  EXPECT_TRUE(IsConnected(MustGraph(5, PathEdges(5))));
  EXPECT_TRUE(IsConnected(MustGraph(1, {})));
  EXPECT_TRUE(IsConnected(MustGraph(0, {})));
}

// ---------------------------------------------------------------------------------------------
// Hop counts on graphs with known answers.

TEST(HopCountsTest, PathWithOneTypeHasNMinusHPairsAtH) {
  for (int n : {2, 3, 64, 65, 200, 777}) {
    const PairDistanceCounts counts = MustCount(MustGraph(n, PathEdges(n)), std::vector<int>(n, 0), 1);
    ASSERT_EQ(counts.max_hops, n - 1);
    ASSERT_EQ(counts.counts.size(), static_cast<std::size_t>(n));
    EXPECT_EQ(counts.counts[0], 0u);
    for (int h = 1; h < n; ++h) EXPECT_EQ(counts.counts[h], static_cast<std::uint64_t>(n - h)) << n << " " << h;
  }
}

TEST(HopCountsTest, PathWithAlternatingTypes) {
  // Vertex i has type i % 2: odd distances join different types, even ones equal types, and
  // type 0 (the even vertices) owns ceil((n - h) / 2) of the n - h pairs at an even h.
  for (int n : {5, 64, 129, 300}) {
    std::vector<int> labels(n);
    for (int i = 0; i < n; ++i) labels[i] = i % 2;
    const PairDistanceCounts counts = MustCount(MustGraph(n, PathEdges(n)), labels, 2);
    const auto row = [&](int a, int b) { return counts.Row(TypePairIndex(a, b, 2)); };
    for (int h = 1; h < n; ++h) {
      const auto pairs = static_cast<std::uint64_t>(n - h);
      if (h % 2 == 1) {
        EXPECT_EQ(row(0, 1)[h], pairs);
        EXPECT_EQ(row(0, 0)[h] + row(1, 1)[h], 0u);
      } else {
        EXPECT_EQ(row(0, 1)[h], 0u);
        EXPECT_EQ(row(0, 0)[h], (pairs + 1) / 2) << n << " " << h;
        EXPECT_EQ(row(1, 1)[h], pairs / 2) << n << " " << h;
      }
    }
  }
}

TEST(HopCountsTest, CycleHasNPairsPerDistanceAndHalfAtTheAntipode) {
  for (int n : {3, 4, 7, 64, 100, 301}) {
    const PairDistanceCounts counts = MustCount(MustGraph(n, CycleEdges(n)), std::vector<int>(n, 0), 1);
    ASSERT_EQ(counts.max_hops, n / 2);
    for (int h = 1; h <= n / 2; ++h) {
      const bool antipode = n % 2 == 0 && h == n / 2;
      EXPECT_EQ(counts.counts[h], static_cast<std::uint64_t>(antipode ? n / 2 : n)) << n << " " << h;
    }
  }
}

TEST(HopCountsTest, GridDistancesAreManhattan) {
  // Pairs at offset (dx, dy) number (cols - dx)(rows - dy), twice when both are non-zero
  // (the two diagonal orientations).
  for (auto [rows, cols] : {std::pair{1, 9}, std::pair{7, 11}, std::pair{20, 33}}) {
    const int n = rows * cols;
    const PairDistanceCounts counts = MustCount(MustGraph(n, GridEdges(rows, cols)), std::vector<int>(n, 0), 1);
    ASSERT_EQ(counts.max_hops, rows + cols - 2);
    std::vector<std::uint64_t> expected(static_cast<std::size_t>(rows + cols - 1), 0);
    for (int dx = 0; dx < cols; ++dx) {
      for (int dy = 0; dy < rows; ++dy) {
        if (dx == 0 && dy == 0) continue;
        expected[dx + dy] += static_cast<std::uint64_t>((cols - dx) * (rows - dy) * (dx > 0 && dy > 0 ? 2 : 1));
      }
    }
    EXPECT_EQ(counts.counts, expected) << rows << "x" << cols;
  }
}

TEST(HopCountsTest, CompleteGraphHasEveryPairAtOneHop) {
  constexpr int kN = 70;
  Edges edges;
  for (int a = 0; a < kN; ++a) {
    for (int b = a + 1; b < kN; ++b) edges.emplace_back(a, b);
  }
  std::vector<int> labels(kN);
  for (int i = 0; i < kN; ++i) labels[i] = i < 30 ? 0 : 1;
  const PairDistanceCounts counts = MustCount(MustGraph(kN, edges), labels, 2);
  ASSERT_EQ(counts.max_hops, 1);
  EXPECT_EQ(counts.Row(TypePairIndex(0, 0, 2))[1], 30u * 29u / 2u);
  EXPECT_EQ(counts.Row(TypePairIndex(0, 1, 2))[1], 30u * 40u);
  EXPECT_EQ(counts.Row(TypePairIndex(1, 1, 2))[1], 40u * 39u / 2u);
}

TEST(HopCountsTest, SingleVertexHasNoPairs) {
  const PairDistanceCounts counts = MustCount(MustGraph(1, {}), {2}, 3);
  EXPECT_EQ(counts.num_types, 3);
  EXPECT_EQ(counts.max_hops, 0);
  EXPECT_EQ(counts.counts, std::vector<std::uint64_t>(static_cast<std::size_t>(NumTypePairs(3)), 0));
}

// ---------------------------------------------------------------------------------------------
// Hop counts against the Floyd-Warshall oracle.

struct RandomCase {
  int n;
  int extra_edges;
  int num_types;
  unsigned seed;
};

class HopCountsOracleTest : public ::testing::TestWithParam<RandomCase> {};

TEST_P(HopCountsOracleTest, MatchesFloydWarshall) {
  const RandomCase c = GetParam();
  std::mt19937 rng(c.seed);
  const SurfaceGraph graph = MustGraph(c.n, RandomConnectedEdges(c.n, c.extra_edges, rng));
  const std::vector<int> labels = RandomLabels(c.n, c.num_types, rng);
  auto oracle = FloydWarshallCounts(graph, labels, c.num_types);
  ASSERT_TRUE(oracle.has_value()) << oracle.error().message;
  EXPECT_EQ(Total(oracle->counts), AllPairs(c.n));
  for (GeodesicKernel kernel : kKernels) {
    for (bool reorder : {true, false}) {
      auto counts = CountPairHopDistances(graph, labels, c.num_types,
                                          {.reorder_for_locality = reorder, .kernel = kernel});
      if (!counts && counts.error().code == ErrorCode::kUnimplemented) continue;  // not on this CPU
      ASSERT_TRUE(counts.has_value()) << counts.error().message;
      ExpectSameCounts(*counts, *oracle);
    }
  }
}

// Sizes around and beyond one word (64) and one batch, types with zero members (40 types over
// a few dozen vertices), trees (long diameters) and dense graphs (short ones).
INSTANTIATE_TEST_SUITE_P(RandomGraphs, HopCountsOracleTest,
                         ::testing::Values(RandomCase{2, 0, 1, 1}, RandomCase{3, 1, 2, 2}, RandomCase{17, 5, 40, 3},
                                           RandomCase{63, 20, 3, 4}, RandomCase{64, 0, 1, 5},
                                           RandomCase{65, 100, 8, 6}, RandomCase{130, 0, 8, 7},
                                           RandomCase{200, 600, 5, 8}, RandomCase{257, 60, 1, 9},
                                           RandomCase{300, 30, 40, 10}, RandomCase{513, 200, 2, 11},
                                           RandomCase{700, 1500, 8, 12}, RandomCase{1100, 500, 3, 13}));

TEST(HopCountsOracleTest, MatchesFloydWarshallOnSyntheticView) {
  for (int n : {97, 1000, 2000}) {
    const SyntheticView view = MakeSyntheticView(n, 8, 3);
    auto oracle = FloydWarshallCounts(view.graph, view.labels, 8);
    ASSERT_TRUE(oracle.has_value()) << oracle.error().message;
    for (GeodesicKernel kernel : kKernels) {
      auto counts = CountPairHopDistances(view.graph, view.labels, 8, {.kernel = kernel});
      if (!counts && counts.error().code == ErrorCode::kUnimplemented) continue;  // not on this CPU
      ASSERT_TRUE(counts.has_value()) << counts.error().message;
      ExpectSameCounts(*counts, *oracle);
    }
  }
}

TEST(HopCountsTest, KernelsAgreeOnALargeView) {
  // Beyond the oracle's reach: many batches, so early-stopping searches are exercised.
  const SyntheticView view = MakeSyntheticView(6000, 8, 5);
  const PairDistanceCounts expected = MustCount(view.graph, view.labels, 8, {.kernel = GeodesicKernel::kBaseline});
  EXPECT_EQ(Total(expected.counts), AllPairs(6000));
  for (GeodesicKernel kernel : kKernels) {
    for (bool reorder : {true, false}) {
      auto counts = CountPairHopDistances(view.graph, view.labels, 8,
                                          {.reorder_for_locality = reorder, .kernel = kernel});
      if (!counts && counts.error().code == ErrorCode::kUnimplemented) continue;  // not on this CPU
      ASSERT_TRUE(counts.has_value()) << counts.error().message;
      ExpectSameCounts(*counts, expected);
    }
  }
}

TEST(HopCountsTest, RowTotalsArePairsOfTypeMembers) {
  std::mt19937 rng(21);
  constexpr int kN = 450;
  constexpr int kTypes = 6;
  const SurfaceGraph graph = MustGraph(kN, RandomConnectedEdges(kN, 300, rng));
  std::vector<int> labels = RandomLabels(kN, kTypes - 1, rng);  // the last type has no members
  const PairDistanceCounts counts = MustCount(graph, labels, kTypes);
  std::vector<std::uint64_t> members(kTypes, 0);
  for (int label : labels) ++members[label];
  for (int pair = 0; pair < NumTypePairs(kTypes); ++pair) {
    const auto [a, b] = TypePairFromIndex(pair, kTypes);
    const std::uint64_t same = members[a] * (members[a] > 0 ? members[a] - 1 : 0) / 2;
    const std::uint64_t expected = a == b ? same : members[a] * members[b];
    const auto row = counts.Row(pair);
    EXPECT_EQ(std::accumulate(row.begin(), row.end(), std::uint64_t{0}), expected) << a << "-" << b;
  }
}

TEST(HopCountsTest, VertexOrderDoesNotMatter) {
  // Relabelling the vertices permutes nothing in the table.
  std::mt19937 rng(5);
  constexpr int kN = 333;
  const Edges edges = RandomConnectedEdges(kN, 150, rng);
  const std::vector<int> labels = RandomLabels(kN, 4, rng);
  std::vector<int> perm(kN);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  Edges permuted_edges;
  for (auto [a, b] : edges) permuted_edges.emplace_back(perm[a], perm[b]);
  std::vector<int> permuted_labels(kN);
  for (int v = 0; v < kN; ++v) permuted_labels[perm[v]] = labels[v];
  ExpectSameCounts(MustCount(MustGraph(kN, permuted_edges), permuted_labels, 4),
                   MustCount(MustGraph(kN, edges), labels, 4));
}

// ---------------------------------------------------------------------------------------------
// Hop count errors (each error code has a test that triggers it).

TEST(HopCountsErrorTest, DisconnectedGraphIsAFailedPrecondition) {
  const SurfaceGraph graph = MustGraph(5, {{0, 1}, {2, 3}, {3, 4}});
  const std::vector<int> labels(5, 0);
  auto counts = CountPairHopDistances(graph, labels, 1);
  ASSERT_FALSE(counts.has_value());
  EXPECT_EQ(counts.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(counts.error().message.find("disconnected"), std::string::npos) << counts.error().message;
  EXPECT_EQ(FloydWarshallCounts(graph, labels, 1).error().code, ErrorCode::kFailedPrecondition);
}

TEST(HopCountsErrorTest, BadLabelsAreInvalidArguments) {
  const SurfaceGraph graph = MustGraph(4, PathEdges(4));
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>{0, 0, 0}, 1).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>{0, 0, 0, 0, 0}, 1).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>{0, 1, 2, 3}, 3).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>{0, -1, 0, 0}, 3).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>(4, 0), 0).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>(4, 0), 5000).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(FloydWarshallCounts(graph, std::vector<int>{0, 5, 0, 0}, 3).error().code, ErrorCode::kInvalidArgument);
}

TEST(HopCountsErrorTest, EmptyOrMalformedGraphIsAnInvalidArgument) {
  EXPECT_EQ(CountPairHopDistances(SurfaceGraph{}, {}, 1).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(MustGraph(0, {}), {}, 1).error().code, ErrorCode::kInvalidArgument);
  SurfaceGraph asymmetric;
  asymmetric.offsets = {0, 1, 1};
  asymmetric.neighbors = {1};
  EXPECT_EQ(CountPairHopDistances(asymmetric, std::vector<int>{0, 0}, 1).error().code, ErrorCode::kInvalidArgument);
}

TEST(HopCountsErrorTest, TooManyVerticesIsResourceExhausted) {
  const SurfaceGraph graph = MustGraph(10, PathEdges(10));
  auto counts = CountPairHopDistances(graph, std::vector<int>(10, 0), 1, {.max_vertices = 9});
  EXPECT_EQ(counts.error().code, ErrorCode::kResourceExhausted);
  EXPECT_EQ(CountPairHopDistances(graph, std::vector<int>(10, 0), 1, {.max_vertices = 0}).error().code,
            ErrorCode::kInvalidArgument);
  const SurfaceGraph big = MustGraph(9000, PathEdges(9000));
  EXPECT_EQ(FloydWarshallCounts(big, std::vector<int>(9000, 0), 1).error().code, ErrorCode::kResourceExhausted);
}

TEST(HopCountsErrorTest, AnOversizedTableIsResourceExhausted) {
  // 4096 types give 8.4 million type pairs; times 200 hop columns is beyond the 2^27 cap.
  const SurfaceGraph path = MustGraph(200, PathEdges(200));
  auto counts = CountPairHopDistances(path, std::vector<int>(200, 0), 4096);
  ASSERT_FALSE(counts.has_value());
  EXPECT_EQ(counts.error().code, ErrorCode::kResourceExhausted);
}

// ---------------------------------------------------------------------------------------------
// Edge-length-weighted histogram.

PairDistanceHistogram MustHistogram(const SurfaceGraph& graph, const std::vector<int>& labels, int num_types,
                                    int num_bins) {
  auto histogram = HistogramPairDistances(graph, labels, num_types, {.num_bins = num_bins});
  EXPECT_TRUE(histogram.has_value()) << histogram.error().message;
  return histogram.value_or(PairDistanceHistogram{});
}

struct WeightedCase {
  int n;
  int extra_edges;
  int num_types;
  int num_bins;
  bool integer_lengths;  // exact sums, so many distances sit exactly on bin boundaries
  unsigned seed;
};

class WeightedOracleTest : public ::testing::TestWithParam<WeightedCase> {};

TEST_P(WeightedOracleTest, MatchesFloydWarshall) {
  const WeightedCase c = GetParam();
  std::mt19937 rng(c.seed);
  const Edges edges = RandomConnectedEdges(c.n, c.extra_edges, rng);
  std::vector<float> lengths(edges.size());
  for (float& length : lengths) {
    length = c.integer_lengths ? static_cast<float>(1 + rng() % 5) : static_cast<float>(rng() % 100000) / 997.0f;
  }
  const SurfaceGraph graph = MustGraph(c.n, edges, lengths);
  const std::vector<int> labels = RandomLabels(c.n, c.num_types, rng);
  auto oracle = FloydWarshallHistogram(graph, labels, c.num_types, c.num_bins);
  ASSERT_TRUE(oracle.has_value()) << oracle.error().message;
  const PairDistanceHistogram histogram = MustHistogram(graph, labels, c.num_types, c.num_bins);
  if (c.integer_lengths) {
    EXPECT_EQ(histogram.max_distance, oracle->max_distance);
  } else {
    EXPECT_NEAR(histogram.max_distance, oracle->max_distance, 1e-9 * oracle->max_distance);
  }
  EXPECT_EQ(histogram.num_bins, c.num_bins);
  EXPECT_EQ(histogram.counts, oracle->counts);
  EXPECT_EQ(Total(histogram.counts), AllPairs(c.n));
}

INSTANTIATE_TEST_SUITE_P(RandomGraphs, WeightedOracleTest,
                         ::testing::Values(WeightedCase{2, 0, 1, 4, true, 1}, WeightedCase{40, 10, 3, 7, true, 2},
                                           WeightedCase{65, 0, 8, 64, true, 3}, WeightedCase{150, 300, 4, 16, true, 4},
                                           WeightedCase{300, 80, 12, 10, true, 5},
                                           WeightedCase{90, 40, 3, 64, false, 6},
                                           WeightedCase{400, 600, 8, 32, false, 7},
                                           WeightedCase{257, 20, 2, 1, false, 8}));

TEST(WeightedHistogramTest, MatchesFloydWarshallOnSyntheticView) {
  const SyntheticView view = MakeSyntheticView(600, 8, 2);
  auto oracle = FloydWarshallHistogram(view.graph, view.labels, 8, 64);
  ASSERT_TRUE(oracle.has_value()) << oracle.error().message;
  const PairDistanceHistogram histogram = MustHistogram(view.graph, view.labels, 8, 64);
  EXPECT_NEAR(histogram.max_distance, oracle->max_distance, 1e-9);
  EXPECT_EQ(histogram.counts, oracle->counts);
}

TEST(WeightedHistogramTest, UnitLengthsGiveTheHopCountsBinned) {
  // A cycle: every vertex has the same eccentricity, the worst case of the diameter bounds.
  for (int n : {12, 75}) {
    const SurfaceGraph graph = MustGraph(n, CycleEdges(n), std::vector<float>(static_cast<std::size_t>(n), 1.0f));
    std::vector<int> labels(n);
    for (int i = 0; i < n; ++i) labels[i] = i % 3;
    const PairDistanceCounts hops = MustCount(graph, labels, 3);
    constexpr int kBins = 5;
    const PairDistanceHistogram histogram = MustHistogram(graph, labels, 3, kBins);
    EXPECT_EQ(histogram.max_distance, hops.max_hops);
    std::vector<std::uint64_t> binned(static_cast<std::size_t>(NumTypePairs(3) * kBins), 0);
    for (int pair = 0; pair < NumTypePairs(3); ++pair) {
      for (int h = 1; h <= hops.max_hops; ++h)
        binned[pair * kBins + DistanceBin(h, hops.max_hops, kBins)] += hops.Row(pair)[h];
    }
    EXPECT_EQ(histogram.counts, binned);
  }
}

TEST(WeightedHistogramTest, SummingAdjacentBinsRebinsExactly) {
  const SyntheticView view = MakeSyntheticView(500, 8, 4);
  const PairDistanceHistogram fine = MustHistogram(view.graph, view.labels, 8, 64);
  const PairDistanceHistogram coarse = MustHistogram(view.graph, view.labels, 8, 8);
  std::vector<std::uint64_t> rebinned(coarse.counts.size(), 0);
  for (std::size_t i = 0; i < fine.counts.size(); ++i) rebinned[i / 8] += fine.counts[i];
  EXPECT_EQ(rebinned, coarse.counts);
}

TEST(WeightedHistogramTest, ZeroLengthsPutEveryPairInTheFirstBin) {
  const SurfaceGraph graph = MustGraph(4, PathEdges(4), std::vector<float>(3, 0.0f));
  const PairDistanceHistogram histogram = MustHistogram(graph, {0, 0, 0, 0}, 1, 3);
  EXPECT_EQ(histogram.max_distance, 0.0);
  EXPECT_EQ(histogram.counts, (std::vector<std::uint64_t>{6, 0, 0}));
}

TEST(WeightedHistogramTest, SingleVertexHasNoPairs) {
  const PairDistanceHistogram histogram = MustHistogram(MustGraph(1, {}), {0}, 2, 4);
  EXPECT_EQ(histogram.max_distance, 0.0);
  EXPECT_EQ(histogram.counts, std::vector<std::uint64_t>(static_cast<std::size_t>(NumTypePairs(2) * 4), 0));
}

TEST(WeightedHistogramErrorTest, RejectsBadInput) {
  const SurfaceGraph unweighted = MustGraph(3, PathEdges(3));
  const std::vector<int> labels(3, 0);
  EXPECT_EQ(HistogramPairDistances(unweighted, labels, 1).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(FloydWarshallHistogram(unweighted, labels, 1, 4).error().code, ErrorCode::kInvalidArgument);
  const SurfaceGraph weighted = MustGraph(3, PathEdges(3), {1.0f, 2.0f});
  EXPECT_EQ(HistogramPairDistances(weighted, labels, 1, {.num_bins = 0}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(HistogramPairDistances(weighted, std::vector<int>{0, 0}, 1).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(HistogramPairDistances(weighted, labels, 1, {.max_vertices = 2}).error().code,
            ErrorCode::kResourceExhausted);
  EXPECT_EQ(HistogramPairDistances(weighted, labels, 4096, {.num_bins = 1 << 16}).error().code,
            ErrorCode::kResourceExhausted);
  const SurfaceGraph disconnected = MustGraph(3, {{0, 1}}, {1.0f});
  EXPECT_EQ(HistogramPairDistances(disconnected, labels, 1).error().code, ErrorCode::kFailedPrecondition);
}

// ---------------------------------------------------------------------------------------------
// Soft type weights.

// Random weights over `per_point` distinct types per vertex, summing to one unit each.
TypeWeights RandomWeights(int n, int num_types, int per_point, std::mt19937& rng) {
  TypeWeights w;
  w.num_types = num_types;
  w.per_point = per_point;
  for (int v = 0; v < n; ++v) {
    std::vector<int> types(static_cast<std::size_t>(num_types));
    std::iota(types.begin(), types.end(), 0);
    std::shuffle(types.begin(), types.end(), rng);
    int left = kTypeWeightUnit;
    for (int j = 0; j < per_point; ++j) {
      const int weight = j + 1 == per_point ? left : static_cast<int>(rng() % static_cast<unsigned>(left + 1));
      w.types.push_back(types[static_cast<std::size_t>(j)]);
      w.weights.push_back(static_cast<std::uint16_t>(weight));
      left -= weight;
    }
  }
  return w;
}

// Brute force: all-pairs BFS and the definition, pair by pair.
std::vector<std::vector<std::uint64_t>> SoftOracle(const SurfaceGraph& graph, const TypeWeights& w) {
  const int n = graph.num_vertices();
  std::vector<std::vector<std::uint64_t>> table(static_cast<std::size_t>(NumTypePairs(w.num_types)),
                                                std::vector<std::uint64_t>(static_cast<std::size_t>(n), 0));
  for (int s = 0; s < n; ++s) {
    std::vector<int> depth(static_cast<std::size_t>(n), -1);
    std::vector<int> queue{s};
    depth[s] = 0;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      for (int e = graph.offsets[queue[head]]; e < graph.offsets[queue[head] + 1]; ++e) {
        if (depth[graph.neighbors[e]] < 0) {
          depth[graph.neighbors[e]] = depth[queue[head]] + 1;
          queue.push_back(graph.neighbors[e]);
        }
      }
    }
    for (int t = s + 1; t < n; ++t) {
      for (int i = 0; i < w.per_point; ++i) {
        for (int j = 0; j < w.per_point; ++j) {
          const auto a = static_cast<std::size_t>(s * w.per_point + i), b = static_cast<std::size_t>(t * w.per_point + j);
          table[TypePairIndex(w.types[a], w.types[b], w.num_types)][depth[t]] +=
              std::uint64_t{w.weights[a]} * w.weights[b];
        }
      }
    }
  }
  return table;
}

TEST(SoftHopCountsTest, MatchBruteForce) {
  for (const RandomCase c : {RandomCase{2, 0, 2, 1}, RandomCase{40, 10, 5, 2}, RandomCase{150, 300, 7, 3},
                             RandomCase{300, 50, 7, 4}}) {
    std::mt19937 rng(c.seed);
    const SurfaceGraph graph = MustGraph(c.n, RandomConnectedEdges(c.n, c.extra_edges, rng));
    for (int per_point : {1, 2, 3}) {
      const TypeWeights w = RandomWeights(c.n, c.num_types, std::min(per_point, c.num_types), rng);
      auto counts = CountPairHopDistances(graph, w);
      ASSERT_TRUE(counts.has_value()) << counts.error().message;
      const auto oracle = SoftOracle(graph, w);
      std::uint64_t total = 0;
      for (int pair = 0; pair < NumTypePairs(c.num_types); ++pair) {
        for (int h = 0; h <= counts->max_hops; ++h) {
          EXPECT_EQ(counts->Row(pair)[h], oracle[pair][h]) << "n " << c.n << " pair " << pair << " h " << h;
          total += counts->Row(pair)[h];
        }
      }
      EXPECT_EQ(total, AllPairs(c.n) * kTypeWeightUnit * kTypeWeightUnit);
    }
  }
}

TEST(SoftHopCountsTest, HardWeightsScaleTheHardCounts) {
  const SyntheticView view = MakeSyntheticView(500, 8, 3);
  const PairDistanceCounts hard = MustCount(view.graph, view.labels, 8);
  auto soft = CountPairHopDistances(view.graph, HardTypeWeights(view.labels, 8));
  ASSERT_TRUE(soft.has_value()) << soft.error().message;
  EXPECT_EQ(soft->max_hops, hard.max_hops);
  ASSERT_EQ(soft->counts.size(), hard.counts.size());
  for (std::size_t i = 0; i < hard.counts.size(); ++i) {
    EXPECT_EQ(soft->counts[i], hard.counts[i] * kTypeWeightUnit * kTypeWeightUnit);
  }
}

TEST(SoftHistogramTest, HardWeightsScaleTheHardHistogram) {
  std::mt19937 rng(31);
  const int n = 120;
  const Edges edges = RandomConnectedEdges(n, 200, rng);
  std::vector<float> lengths;
  for (std::size_t i = 0; i < edges.size(); ++i) lengths.push_back(0.5f + static_cast<float>(rng() % 100) / 50.0f);
  const SurfaceGraph graph = MustGraph(n, edges, lengths);
  const std::vector<int> labels = RandomLabels(n, 4, rng);
  for (double fixed : {0.0, 3.0}) {
    auto hard = HistogramPairDistances(graph, labels, 4, {.num_bins = 12, .fixed_range = fixed});
    auto soft = HistogramPairDistances(graph, HardTypeWeights(labels, 4), {.num_bins = 12, .fixed_range = fixed});
    ASSERT_TRUE(hard.has_value() && soft.has_value());
    EXPECT_EQ(soft->max_distance, hard->max_distance);
    for (std::size_t i = 0; i < hard->counts.size(); ++i) {
      EXPECT_EQ(soft->counts[i], hard->counts[i] * kTypeWeightUnit * kTypeWeightUnit);
    }
  }
  const TypeWeights spread = RandomWeights(n, 4, 2, rng);
  auto soft = HistogramPairDistances(graph, spread, {.num_bins = 12});
  ASSERT_TRUE(soft.has_value());
  EXPECT_EQ(Total(soft->counts), AllPairs(n) * kTypeWeightUnit * kTypeWeightUnit);
}

TEST(SoftHopCountsTest, RefusesMalformedWeightsAndGraphs) {
  const SurfaceGraph path = MustGraph(4, PathEdges(4));
  TypeWeights w = HardTypeWeights(std::vector<int>{0, 1, 0, 1}, 2);
  w.weights[2] = 255;
  EXPECT_EQ(CountPairHopDistances(path, w).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(path, HardTypeWeights(std::vector<int>{0, 1, 0}, 2)).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(CountPairHopDistances(path, HardTypeWeights(std::vector<int>{0, 1, 0, 2}, 2)).error().code,
            ErrorCode::kInvalidArgument);
  const SurfaceGraph disconnected = MustGraph(4, {{0, 1}, {2, 3}});
  EXPECT_EQ(CountPairHopDistances(disconnected, HardTypeWeights(std::vector<int>{0, 0, 0, 0}, 1)).error().code,
            ErrorCode::kFailedPrecondition);
}

// ---------------------------------------------------------------------------------------------
// Straight-line distances.

std::vector<Eigen::Vector3f> RandomPoints(int n, std::mt19937& rng) {
  std::uniform_real_distribution<float> coordinate(-2.0f, 2.0f);
  std::vector<Eigen::Vector3f> points;
  for (int i = 0; i < n; ++i) points.emplace_back(coordinate(rng), coordinate(rng), coordinate(rng));
  return points;
}

TEST(EuclideanHistogramTest, MatchesThePairByPairDefinition) {
  std::mt19937 rng(17);
  for (const int n : {2, 37, 200}) {
    const std::vector<Eigen::Vector3f> points = RandomPoints(n, rng);
    for (const int per_point : {1, 3}) {
      const TypeWeights w = RandomWeights(n, 5, per_point, rng);
      for (const double fixed : {0.0, 2.5}) {
        auto histogram = HistogramEuclideanDistances(points, w, {.num_bins = 8, .fixed_range = fixed});
        ASSERT_TRUE(histogram.has_value()) << histogram.error().message;
        double longest = 0.0;
        for (int u = 0; u < n; ++u)
          for (int v = u + 1; v < n; ++v) longest = std::max(longest, (points[u].cast<double>() - points[v].cast<double>()).norm());
        const double range = fixed > 0.0 ? fixed : longest;
        EXPECT_DOUBLE_EQ(histogram->max_distance, range);
        std::vector<std::uint64_t> expected(histogram->counts.size(), 0);
        for (int u = 0; u < n; ++u) {
          for (int v = u + 1; v < n; ++v) {
            const int bin = DistanceBin((points[u].cast<double>() - points[v].cast<double>()).norm(), range, 8);
            for (int i = 0; i < per_point; ++i) {
              for (int j = 0; j < per_point; ++j) {
                const auto a = static_cast<std::size_t>(u * per_point + i), b = static_cast<std::size_t>(v * per_point + j);
                expected[static_cast<std::size_t>(TypePairIndex(w.types[a], w.types[b], 5)) * 8 + bin] +=
                    std::uint64_t{w.weights[a]} * w.weights[b];
              }
            }
          }
        }
        EXPECT_EQ(histogram->counts, expected) << "n " << n << " per point " << per_point << " range " << fixed;
        EXPECT_EQ(Total(histogram->counts), AllPairs(n) * kTypeWeightUnit * kTypeWeightUnit);
      }
    }
  }
}

TEST(EuclideanHistogramTest, ASquaresSidesAndDiagonalsFallIntoTheirBins) {
  // Unit square, opposite corners of one type: the four sides (length 1) pair the two types, the
  // diagonals (1.41) pair each type with itself. 8 bins over [0, 1.6]: sides in bin 5, diagonals
  // in bin 7; over [0, 1.2] the diagonals pass the range and stay in the last bin, sides in bin 6.
  const std::vector<Eigen::Vector3f> square{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  const TypeWeights w = HardTypeWeights(std::vector<int>{0, 1, 0, 1}, 2);
  const std::uint64_t unit = std::uint64_t{kTypeWeightUnit} * kTypeWeightUnit;
  for (const auto& [range, side_bin] : {std::pair{1.6, 5}, std::pair{1.2, 6}}) {
    auto h = HistogramEuclideanDistances(square, w, {.num_bins = 8, .fixed_range = range});
    ASSERT_TRUE(h.has_value()) << h.error().message;
    const auto at = [&](int a, int b, int bin) {
      return h->counts[static_cast<std::size_t>(TypePairIndex(a, b, 2)) * 8 + static_cast<std::size_t>(bin)];
    };
    EXPECT_EQ(at(0, 1, side_bin), 4 * unit) << range;
    EXPECT_EQ(at(0, 0, 7), unit) << range;
    EXPECT_EQ(at(1, 1, 7), unit) << range;
    EXPECT_EQ(Total(h->counts), 6 * unit) << range;
  }
  auto single = HistogramEuclideanDistances(std::vector<Eigen::Vector3f>{{1, 2, 3}}, HardTypeWeights(std::vector<int>{0}, 1));
  ASSERT_TRUE(single.has_value());
  EXPECT_EQ(Total(single->counts), 0u);
}

TEST(EuclideanHistogramTest, RefusesBadInputAndTooManyPoints) {
  const std::vector<Eigen::Vector3f> points{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const TypeWeights w = HardTypeWeights(std::vector<int>{0, 1, 0}, 2);
  EXPECT_EQ(HistogramEuclideanDistances({}, HardTypeWeights(std::vector<int>{}, 1)).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(HistogramEuclideanDistances(points, HardTypeWeights(std::vector<int>{0, 1}, 2)).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(HistogramEuclideanDistances(points, w, {.num_bins = 0}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(HistogramEuclideanDistances(points, w, {.fixed_range = -1.0}).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(HistogramEuclideanDistances(points, w, {.fixed_range = std::nan("")}).error().code,
            ErrorCode::kInvalidArgument);
  std::vector<Eigen::Vector3f> bad = points;
  bad[1].x() = std::numeric_limits<float>::infinity();
  auto refused = HistogramEuclideanDistances(bad, w);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(refused.error().message.find("non-finite"), std::string::npos) << refused.error().message;
  auto big = HistogramEuclideanDistances(points, w, {.max_points = 2});
  ASSERT_FALSE(big.has_value());
  EXPECT_EQ(big.error().code, ErrorCode::kResourceExhausted);
  EXPECT_NE(big.error().message.find("3 points"), std::string::npos) << big.error().message;
}

}  // namespace
}  // namespace gsh
