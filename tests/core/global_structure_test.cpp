#include "gsh/global_structure.h"

#include <numeric>

#include <gtest/gtest.h>

#include "gsh/surface_graph.h"

namespace gsh {
namespace {

SurfaceGraph PathGraph(int n, bool lengths = false) {
  std::vector<std::pair<int, int>> edges;
  std::vector<float> edge_lengths;
  for (int i = 0; i + 1 < n; ++i) {
    edges.emplace_back(i, i + 1);
    edge_lengths.push_back(1.0f);
  }
  return *GraphFromEdges(n, edges, lengths ? std::span<const float>(edge_lengths) : std::span<const float>());
}

TEST(ComputeGsh, PathGraphByHand) {
  // Five points on a path, one type: 4 pairs at 1 hop, 3 at 2, 2 at 3, 1 at 4; diameter 4.
  // With B = 2, bin 0 holds hops [0, 2) and bin 1 holds [2, 4].
  const std::vector<int> labels(5, 0);
  auto counts = CountPairHopDistances(PathGraph(5), labels, 1);
  ASSERT_TRUE(counts);
  auto gsh = ComputeGsh(*counts, {.num_bins = 2});
  ASSERT_TRUE(gsh) << gsh.error().message;
  EXPECT_EQ(gsh->rows, 1);
  EXPECT_EQ(gsh->cols, 2);
  EXPECT_EQ(gsh->pair_counts[0], 10u);
  EXPECT_FLOAT_EQ(gsh->values[0], 0.4f);
  EXPECT_FLOAT_EQ(gsh->values[1], 0.6f);
}

TEST(ComputeGsh, RowsInFigureThreeOrderSumToOneOrZero) {
  // Types 0,1,0,1,... on a 12-point path; type 2 absent: rows 0-2, 1-2 and 2-2 are all zero.
  std::vector<int> labels(12);
  for (int i = 0; i < 12; ++i) labels[static_cast<std::size_t>(i)] = i % 2;
  auto counts = CountPairHopDistances(PathGraph(12), labels, 3);
  ASSERT_TRUE(counts);
  auto gsh = ComputeGsh(*counts, {.num_bins = 4});
  ASSERT_TRUE(gsh);
  ASSERT_EQ(gsh->rows, 6);
  for (int r = 0; r < gsh->rows; ++r) {
    const auto begin = gsh->values.begin() + r * gsh->cols;
    const float sum = std::accumulate(begin, begin + gsh->cols, 0.0f);
    const auto [a, b] = TypePairFromIndex(r, 3);
    if (a == 2 || b == 2) {
      EXPECT_EQ(sum, 0.0f) << r;
      EXPECT_EQ(gsh->pair_counts[static_cast<std::size_t>(r)], 0u);
    } else {
      EXPECT_NEAR(sum, 1.0f, 1e-6f) << r;
    }
  }
  // 6 points of each type: 15 pairs of 0-0, 36 of 0-1, 15 of 1-1.
  EXPECT_EQ(gsh->pair_counts[static_cast<std::size_t>(TypePairIndex(0, 0, 3))], 15u);
  EXPECT_EQ(gsh->pair_counts[static_cast<std::size_t>(TypePairIndex(0, 1, 3))], 36u);
  EXPECT_EQ(gsh->pair_counts[static_cast<std::size_t>(TypePairIndex(1, 1, 3))], 15u);
  // Same-type points on this path are an even number of hops apart, so never at 1 hop.
  EXPECT_EQ(counts->Row(TypePairIndex(0, 0, 3))[1], 0u);
}

TEST(ComputeGsh, WeightedHistogramRebinsExactly) {
  const std::vector<int> labels(5, 0);
  auto histogram = HistogramPairDistances(PathGraph(5, true), labels, 1, {.num_bins = 4});
  ASSERT_TRUE(histogram) << histogram.error().message;
  auto gsh = ComputeGsh(*histogram, {.num_bins = 2});
  ASSERT_TRUE(gsh) << gsh.error().message;
  EXPECT_FLOAT_EQ(gsh->values[0], 0.4f);
  EXPECT_FLOAT_EQ(gsh->values[1], 0.6f);
  EXPECT_FALSE(ComputeGsh(*histogram, {.num_bins = 3}));  // 3 does not divide 4
}

TEST(ComputeGsh, RejectsBadInput) {
  PairDistanceCounts empty;
  EXPECT_EQ(ComputeGsh(empty).error().code, ErrorCode::kFailedPrecondition);
  const std::vector<int> labels(5, 0);
  auto counts = CountPairHopDistances(PathGraph(5), labels, 1);
  ASSERT_TRUE(counts);
  EXPECT_EQ(ComputeGsh(*counts, {.num_bins = 0}).error().code, ErrorCode::kInvalidArgument);
  auto single = CountPairHopDistances(PathGraph(1), std::vector<int>{0}, 1);
  ASSERT_TRUE(single);
  EXPECT_EQ(ComputeGsh(*single).error().code, ErrorCode::kFailedPrecondition);
}

}  // namespace
}  // namespace gsh
