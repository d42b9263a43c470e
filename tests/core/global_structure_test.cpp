#include "gsh/global_structure.h"

#include <limits>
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
  auto gsh = ComputeGsh(*counts, {.num_bins = 2, .normalization = GshNormalization::kPerRow});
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
  auto gsh = ComputeGsh(*counts, {.num_bins = 4, .normalization = GshNormalization::kPerRow});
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

TEST(ComputeGsh, JointNormalisationWeighsRowsByTheirPairs) {
  // The 12-point path of two alternating types: 15 + 36 + 15 = 66 pairs; the whole matrix sums
  // to 1 and each row to its share of the pairs.
  std::vector<int> labels(12);
  for (int i = 0; i < 12; ++i) labels[static_cast<std::size_t>(i)] = i % 2;
  auto counts = CountPairHopDistances(PathGraph(12), labels, 2);
  ASSERT_TRUE(counts);
  auto joint = ComputeGsh(*counts, {.num_bins = 4, .normalization = GshNormalization::kJoint});
  auto per_row = ComputeGsh(*counts, {.num_bins = 4, .normalization = GshNormalization::kPerRow});
  ASSERT_TRUE(joint && per_row);
  EXPECT_NEAR(std::accumulate(joint->values.begin(), joint->values.end(), 0.0f), 1.0f, 1e-6f);
  for (int r = 0; r < joint->rows; ++r) {
    const auto begin = joint->values.begin() + r * joint->cols;
    const double share = static_cast<double>(joint->pair_counts[static_cast<std::size_t>(r)]) / 66.0;
    EXPECT_NEAR(std::accumulate(begin, begin + joint->cols, 0.0f), share, 1e-6) << r;
    for (int c = 0; c < joint->cols; ++c) {
      const auto i = static_cast<std::size_t>(r * joint->cols + c);
      EXPECT_NEAR(joint->values[i], per_row->values[i] * share, 1e-6) << r << "," << c;
    }
  }
}

TEST(ComputeGsh, AFixedRangeBinsTheSamePathsAlikeWhateverTheDiameter) {
  // A path of 5 points and one of 9: over a fixed range of 4 hops, the pairs 1-4 hops apart fall
  // into the same bins in both, and the 9-point path's longer pairs all go to the last bin.
  const std::vector<int> five(5, 0), nine(9, 0);
  auto short_counts = CountPairHopDistances(PathGraph(5), five, 1);
  auto long_counts = CountPairHopDistances(PathGraph(9), nine, 1);
  ASSERT_TRUE(short_counts && long_counts);
  const GshParams params{.num_bins = 4, .normalization = GshNormalization::kJoint};
  auto a = ComputeGsh(*short_counts, params, 4.0);
  auto b = ComputeGsh(*long_counts, params, 4.0);
  ASSERT_TRUE(a && b);
  // 5 points: 4, 3, 2, 1 pairs at 1..4 hops (of 10); bin k holds [k, k + 1) hops, 4 in the last.
  EXPECT_FLOAT_EQ(a->values[0], 0.0f);
  EXPECT_FLOAT_EQ(a->values[1], 0.4f);
  EXPECT_FLOAT_EQ(a->values[2], 0.3f);
  EXPECT_FLOAT_EQ(a->values[3], 0.3f);
  // 9 points, 36 pairs: 8 at 1 hop, 7 at 2, 6 at 3, and 5+4+3+2+1 = 15 at 4 hops or more.
  EXPECT_FLOAT_EQ(b->values[1], 8.0f / 36.0f);
  EXPECT_FLOAT_EQ(b->values[2], 7.0f / 36.0f);
  EXPECT_FLOAT_EQ(b->values[3], 21.0f / 36.0f);
  // Under the diameter range the same 1-hop pairs land in different bins.
  const GshParams diameter{.num_bins = 4, .range = GshDistanceRange::kDiameter};
  auto a_diameter = ComputeGsh(*short_counts, diameter);
  auto b_diameter = ComputeGsh(*long_counts, diameter);
  ASSERT_TRUE(a_diameter && b_diameter);
  EXPECT_FLOAT_EQ(a_diameter->values[1], 0.4f);  // 1 hop of a diameter of 4: bin 1
  EXPECT_FLOAT_EQ(b_diameter->values[0], 8.0f / 36.0f);  // 1 hop of a diameter of 8: bin 0
  EXPECT_FLOAT_EQ(b_diameter->values[1], 13.0f / 36.0f);  // 2 and 3 hops of 8
}

TEST(ComputeGsh, BadParametersAreRefused) {
  const std::vector<int> labels(5, 0);
  auto counts = CountPairHopDistances(PathGraph(5), labels, 1);
  ASSERT_TRUE(counts);
  EXPECT_FALSE(ComputeGsh(*counts, {.num_bins = 4}, -1.0));
  EXPECT_FALSE(ComputeGsh(*counts, {.num_bins = 4}, std::numeric_limits<double>::infinity()));
  EXPECT_FALSE(ComputeGsh(*counts, {.num_bins = 4, .range_extents = 0.0f}));
  EXPECT_FALSE(ComputeGsh(*counts, {.num_bins = 4, .normalization = static_cast<GshNormalization>(7)}));
  EXPECT_FALSE(ValidateParams(GshParams{.range = static_cast<GshDistanceRange>(5)}));
  EXPECT_TRUE(ValidateParams(GshParams{}));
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
