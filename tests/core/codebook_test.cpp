#include "gsh/codebook.h"
#include "gsh/codebook_training.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <set>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace gsh {
namespace {

using Index = Eigen::Index;

// Test data from mt19937_64 bits only, so it is the same on every standard library.
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

std::vector<float> RandomHistogram(std::mt19937_64& rng, std::size_t size) {
  std::vector<float> h(size);
  for (float& v : h) v = static_cast<float>(100.0 * Uniform(rng));
  return h;
}

// Separated clusters: type t puts its mass in bins [t * width, (t + 1) * width), every bin gets
// noise. Row order interleaves the types.
struct Blobs {
  DescriptorMatrix samples;
  std::vector<int> truth;
};

Blobs MakeBlobs(int types, int per_type, Index dims, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const Index width = dims / types;
  Blobs b{DescriptorMatrix(types * per_type, dims), {}};
  for (int p = 0; p < types * per_type; ++p) {
    const int t = p % types;
    b.truth.push_back(t);
    for (Index i = 0; i < dims; ++i) {
      const bool peak = i >= t * width && i < (t + 1) * width;
      b.samples(p, i) = static_cast<float>((peak ? 100.0 : 0.0) + noise * Uniform(rng));
    }
  }
  return b;
}

// FPFH-like rows: each of `types` prototypes has a peak bin in each of three 11-bin parts (with
// spill into the neighbours) and skewed noise everywhere; each part sums to 100 as in PCL.
DescriptorMatrix MakeFpfhLike(int rows, int types, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<std::array<int, 3>> peaks(static_cast<std::size_t>(types));
  for (auto& peak : peaks) {
    for (int& bin : peak) bin = static_cast<int>(Uniform(rng) * 11.0);
  }
  DescriptorMatrix m(rows, 33);
  for (int r = 0; r < rows; ++r) {
    const auto& peak = peaks[static_cast<std::size_t>(r % types)];
    for (int part = 0; part < 3; ++part) {
      double sum = 0.0;
      for (int i = 0; i < 11; ++i) {
        const double u = Uniform(rng);
        double v = u * u * u * 30.0;
        const int from_peak = std::abs(i - peak[static_cast<std::size_t>(part)]);
        if (from_peak == 0) v += 30.0 + 40.0 * Uniform(rng);
        if (from_peak == 1) v += 15.0 * Uniform(rng);
        m(r, part * 11 + i) = static_cast<float>(v);
        sum += v;
      }
      m.block(r, part * 11, 1, 11) *= static_cast<float>(100.0 / sum);
    }
  }
  return m;
}

// Labels equal up to a permutation of the types: the mapping found -> truth is a bijection.
bool SameUpToPermutation(const std::vector<int>& found, const std::vector<int>& truth) {
  if (found.size() != truth.size()) return false;
  std::map<int, int> to_truth;
  std::map<int, int> to_found;
  for (std::size_t p = 0; p < found.size(); ++p) {
    auto [a, new_a] = to_truth.emplace(found[p], truth[p]);
    auto [b, new_b] = to_found.emplace(truth[p], found[p]);
    if (a->second != truth[p] || b->second != found[p]) return false;
  }
  return true;
}

std::span<const float> RowSpan(const DescriptorMatrix& m, Index r) {
  return {m.data() + r * m.cols(), static_cast<std::size_t>(m.cols())};
}

float Distance(std::span<const float> a, std::span<const float> b, float offset = 1e-6f) {
  auto d = PartialHistogramDistance(a, b, offset);
  EXPECT_TRUE(d.has_value());
  return d.value_or(std::numeric_limits<float>::quiet_NaN());
}

bool BitwiseEqual(const DescriptorMatrix& a, const DescriptorMatrix& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::equal(a.data(), a.data() + a.size(), b.data(), [](float x, float y) {
           return std::bit_cast<std::uint32_t>(x) == std::bit_cast<std::uint32_t>(y);
         });
}

// ---- Eq. 1 --------------------------------------------------------------------------------------

TEST(PartialHistogramDistance, KnownValuesByHand) {
  // max = {3, 2, 3} sums to 8, min = {1, 2, 1} sums to 4: (8 - 4) / (8 + 1).
  const std::vector<float> a{1, 2, 3};
  const std::vector<float> b{3, 2, 1};
  EXPECT_FLOAT_EQ(Distance(a, b, 1.0f), 4.0f / 9.0f);
  // Disjoint supports: sum min = 0, so d = 2 / (2 + offset).
  EXPECT_FLOAT_EQ(Distance(std::vector<float>{1, 0}, std::vector<float>{0, 1}, 0.5f), 2.0f / 2.5f);
  // b = 2a: (2S - S) / (2S + offset) with S = 6.
  EXPECT_FLOAT_EQ(Distance(std::vector<float>{1, 2, 3}, std::vector<float>{2, 4, 6}, 1.0f),
                  6.0f / 13.0f);
}

TEST(PartialHistogramDistance, OffsetMakesAllZeroRowsIdentical) {
  const std::vector<float> zero(33, 0.0f);
  EXPECT_EQ(Distance(zero, zero), 0.0f);
  // Against a tiny non-zero row the distance stays defined and below 1.
  std::vector<float> tiny(33, 0.0f);
  tiny[5] = 1e-6f;
  const float d = Distance(zero, tiny);
  EXPECT_GT(d, 0.0f);
  EXPECT_LT(d, 1.0f);
}

TEST(PartialHistogramDistance, MatchesEquationOneOnNonNegativeInputs) {
  std::mt19937_64 rng(7);
  for (std::size_t size : {1u, 2u, 7u, 8u, 9u, 33u, 100u}) {
    const auto a = RandomHistogram(rng, size);
    const auto b = RandomHistogram(rng, size);
    double max = 0.0;
    double min = 0.0;
    for (std::size_t i = 0; i < size; ++i) {
      max += std::abs(std::max(a[i], b[i]));
      min += std::abs(std::min(a[i], b[i]));
    }
    const double offset = 1e-3;
    EXPECT_NEAR(Distance(a, b, 1e-3f), (max - min) / (max + offset), 1e-6) << "size " << size;
  }
}

TEST(PartialHistogramDistance, IsZeroOnSelfSymmetricAndInUnitInterval) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const auto a = RandomHistogram(rng, 33);
    auto b = RandomHistogram(rng, 33);
    if (trial % 4 == 0) std::fill(b.begin() + 10, b.end(), 0.0f);  // sparse histograms too
    EXPECT_EQ(Distance(a, a), 0.0f);
    const float ab = Distance(a, b);
    EXPECT_EQ(ab, Distance(b, a));
    EXPECT_GE(ab, 0.0f);
    EXPECT_LE(ab, 1.0f);
  }
}

TEST(PartialHistogramDistance, SignedEntriesUseAbsoluteValues) {
  // |a - b| = 2, max(|a|, |b|) = 1: a and -a are far apart, never at distance 0.
  EXPECT_FLOAT_EQ(Distance(std::vector<float>{-1}, std::vector<float>{1}, 1.0f), 1.0f);
  EXPECT_EQ(Distance(std::vector<float>{-2, 3}, std::vector<float>{-2, 3}), 0.0f);
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 100; ++trial) {
    std::vector<float> a(9);
    std::vector<float> b(9);
    for (std::size_t i = 0; i < 9; ++i) {
      a[i] = static_cast<float>(2.0 * Uniform(rng) - 1.0);
      b[i] = static_cast<float>(2.0 * Uniform(rng) - 1.0);
    }
    const float d = Distance(a, b);
    EXPECT_GT(d, 0.0f);
    EXPECT_LE(d, 2.0f);
    EXPECT_EQ(d, Distance(b, a));
  }
}

TEST(PartialHistogramDistance, RejectsBadInput) {
  const std::vector<float> a{1, 2};
  const std::vector<float> b{1, 2, 3};
  EXPECT_EQ(PartialHistogramDistance(a, b).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PartialHistogramDistance(a, a, 0.0f).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PartialHistogramDistance(a, a, -1.0f).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PartialHistogramDistance(a, a, std::nanf("")).error().code,
            ErrorCode::kInvalidArgument);
  const std::vector<float> bad{1, std::numeric_limits<float>::infinity()};
  EXPECT_EQ(PartialHistogramDistance(a, bad).error().code, ErrorCode::kInvalidArgument);
}

// ---- Training -----------------------------------------------------------------------------------

TEST(TrainCodebook, RecoversWellSeparatedClusters) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Blobs blobs = MakeBlobs(5, 60, 33, 10.0, 100 + seed);
    for (auto update : {CentroidUpdate::kJaccardMedian, CentroidUpdate::kMean}) {
      CodebookParams params;
      params.num_types = 5;
      params.seed = seed;
      params.update = update;
      auto trained = TrainCodebookWithReport(blobs.samples, params);
      ASSERT_TRUE(trained.has_value()) << trained.error().message;
      EXPECT_TRUE(trained->report.converged);
      EXPECT_EQ(trained->codebook.NumTypes(), 5);
      EXPECT_EQ(trained->codebook.Dimension(), 33);
      EXPECT_TRUE(ValidateCodebook(trained->codebook).has_value());
      auto labels = AssignTypes(trained->codebook, blobs.samples);
      ASSERT_TRUE(labels.has_value());
      EXPECT_TRUE(SameUpToPermutation(*labels, blobs.truth)) << "seed " << seed;
    }
  }
}

TEST(TrainCodebook, WorksForTwoColumnDescriptors) {
  // RSD-like rows (r_min, r_max in metres) around three surface types.
  const std::array<std::array<double, 2>, 3> types{{{0.02, 0.05}, {0.08, 0.3}, {0.25, 2.0}}};
  std::mt19937_64 rng(29);
  DescriptorMatrix samples(300, 2);
  std::vector<int> truth;
  for (Index p = 0; p < 300; ++p) {
    const auto& type = types[static_cast<std::size_t>(p % 3)];
    truth.push_back(static_cast<int>(p % 3));
    for (Index i = 0; i < 2; ++i) {
      samples(p, i) =
          static_cast<float>(type[static_cast<std::size_t>(i)] * (0.9 + 0.2 * Uniform(rng)));
    }
  }
  CodebookParams params;
  params.num_types = 3;
  auto codebook = TrainCodebook(samples, params);
  ASSERT_TRUE(codebook.has_value()) << codebook.error().message;
  auto labels = AssignTypes(*codebook, samples);
  ASSERT_TRUE(labels.has_value());
  EXPECT_TRUE(SameUpToPermutation(*labels, truth));
}

TEST(TrainCodebook, SameSeedGivesBitwiseSameCentres) {
  const Blobs blobs = MakeBlobs(4, 300, 33, 80.0, 11);  // overlapping: many iterations
  CodebookParams params;
  params.num_types = 9;
  auto first = TrainCodebook(blobs.samples, params);
  auto second = TrainCodebook(blobs.samples, params);
  ASSERT_TRUE(first.has_value() && second.has_value());
  EXPECT_TRUE(BitwiseEqual(first->centres, second->centres));
}

TEST(TrainCodebook, ThreadCountDoesNotChangeTheResult) {
  const Blobs blobs = MakeBlobs(4, 3000, 12, 80.0, 12);  // enough rows to split the assignment
  CodebookParams params;
  params.num_types = 6;
  params.max_iterations = 10;
  auto single = TrainCodebookWithReport(blobs.samples, params);
  params.threads = 2;
  auto dual = TrainCodebookWithReport(blobs.samples, params);
  ASSERT_TRUE(single.has_value() && dual.has_value());
  EXPECT_TRUE(BitwiseEqual(single->codebook.centres, dual->codebook.centres));
  EXPECT_EQ(single->report.mean_cost, dual->report.mean_cost);
}

TEST(TrainCodebook, SeedsArePinnedAcrossPlatforms) {
  // The seeding consumes mt19937_64 bits through our own conversions only, so these row indices
  // are the same with every standard library. A change here changes every trained codebook.
  const Blobs blobs = MakeBlobs(4, 50, 16, 50.0, 13);
  CodebookParams params;
  params.num_types = 4;
  params.max_iterations = 0;
  auto seeds = TrainCodebook(blobs.samples, params);
  ASSERT_TRUE(seeds.has_value());
  std::vector<int> rows;
  for (Index j = 0; j < 4; ++j) {
    for (Index p = 0; p < blobs.samples.rows(); ++p) {
      if (blobs.samples.row(p) == seeds->centres.row(j)) rows.push_back(static_cast<int>(p));
    }
  }
  EXPECT_EQ(rows, (std::vector<int>{26, 27, 92, 3}));
}

TEST(TrainCodebook, PlusPlusSeedsAreDistinctSampleRows) {
  // Three distinct rows, each repeated many times: three seeds must be exactly those rows.
  DescriptorMatrix samples(300, 4);
  for (Index p = 0; p < 300; ++p) {
    samples.row(p) << static_cast<float>(p % 3), 1.0f, 0.0f, static_cast<float>(2 * (p % 3));
  }
  CodebookParams params;
  params.num_types = 3;
  params.max_iterations = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    params.seed = seed;
    auto seeds = TrainCodebook(samples, params);
    ASSERT_TRUE(seeds.has_value()) << seeds.error().message;
    std::set<float> first_column;
    for (Index j = 0; j < 3; ++j) first_column.insert(seeds->centres(j, 0));
    EXPECT_EQ(first_column, (std::set<float>{0.0f, 1.0f, 2.0f})) << "seed " << seed;
  }
  // On noisy data every seed is one of the sample rows and no two coincide.
  const Blobs blobs = MakeBlobs(3, 100, 9, 60.0, 14);
  params.num_types = 12;
  auto seeds = TrainCodebook(blobs.samples, params);
  ASSERT_TRUE(seeds.has_value());
  std::set<Index> rows;
  for (Index j = 0; j < 12; ++j) {
    for (Index p = 0; p < blobs.samples.rows(); ++p) {
      if (blobs.samples.row(p) == seeds->centres.row(j)) rows.insert(p);
    }
  }
  EXPECT_EQ(rows.size(), 12u);
}

TEST(TrainCodebook, CostNeverRises) {
  // Overlapping noisy histograms, where neither update is an exact minimiser: the guarded
  // updates must still give a non-increasing cost.
  const Blobs blobs{MakeFpfhLike(2000, 5, 15), {}};
  for (auto update : {CentroidUpdate::kJaccardMedian, CentroidUpdate::kMean}) {
    for (int types : {3, 7, 20}) {
      CodebookParams params;
      params.num_types = types;
      params.update = update;
      params.tolerance = 0.0;
      auto trained = TrainCodebookWithReport(blobs.samples, params);
      ASSERT_TRUE(trained.has_value());
      const auto& cost = trained->report.mean_cost;
      ASSERT_GE(cost.size(), 2u);
      EXPECT_LT(cost.back(), cost.front());
      for (std::size_t t = 1; t < cost.size(); ++t) {
        EXPECT_LE(cost[t], cost[t - 1] * (1.0 + 1e-12)) << "iteration " << t;
      }
    }
  }
}

TEST(TrainCodebook, JaccardMedianEndsBelowMean) {
  // The evidence for the default update on FPFH-like data (the header has the numbers on real
  // FPFH): the same seeds end at a lower eq.-1 cost than with the mean.
  const DescriptorMatrix samples = MakeFpfhLike(2000, 6, 1);
  for (int types : {1, 4, 7}) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
      CodebookParams params;
      params.num_types = types;
      params.seed = seed;
      params.update = CentroidUpdate::kMean;
      auto mean = TrainCodebookWithReport(samples, params);
      params.update = CentroidUpdate::kJaccardMedian;
      auto median = TrainCodebookWithReport(samples, params);
      ASSERT_TRUE(mean.has_value() && median.has_value());
      EXPECT_LT(median->report.mean_cost.back(), mean->report.mean_cost.back())
          << types << " types, seed " << seed;
    }
  }
}

TEST(TrainCodebook, SignedDescriptorsWork) {
  // Columns with negative entries take the weighted-median path of the update.
  Blobs blobs = MakeBlobs(4, 80, 12, 20.0, 28);
  blobs.samples.array() -= 40.0f;
  CodebookParams params;
  params.num_types = 4;
  params.tolerance = 0.0;
  auto trained = TrainCodebookWithReport(blobs.samples, params);
  ASSERT_TRUE(trained.has_value()) << trained.error().message;
  const auto& cost = trained->report.mean_cost;
  for (std::size_t t = 1; t < cost.size(); ++t) EXPECT_LE(cost[t], cost[t - 1] * (1.0 + 1e-12));
  auto labels = AssignTypes(trained->codebook, blobs.samples);
  ASSERT_TRUE(labels.has_value());
  EXPECT_TRUE(SameUpToPermutation(*labels, blobs.truth));
}

TEST(TrainCodebook, SubsamplesDeterministically) {
  const Blobs blobs = MakeBlobs(3, 400, 9, 30.0, 17);
  CodebookParams params;
  params.num_types = 3;
  params.max_samples = 500;
  auto first = TrainCodebookWithReport(blobs.samples, params);
  auto second = TrainCodebookWithReport(blobs.samples, params);
  ASSERT_TRUE(first.has_value() && second.has_value());
  EXPECT_EQ(first->report.samples_used, 500u);
  EXPECT_TRUE(BitwiseEqual(first->codebook.centres, second->codebook.centres));
  auto labels = AssignTypes(first->codebook, blobs.samples);
  ASSERT_TRUE(labels.has_value());
  EXPECT_TRUE(SameUpToPermutation(*labels, blobs.truth));
  params.max_samples = 0;
  auto all = TrainCodebookWithReport(blobs.samples, params);
  ASSERT_TRUE(all.has_value());
  EXPECT_EQ(all->report.samples_used, 1200u);
}

TEST(TrainCodebook, StoresTheOffset) {
  const Blobs blobs = MakeBlobs(2, 20, 4, 1.0, 18);
  CodebookParams params;
  params.num_types = 2;
  params.offset = 0.25f;
  auto codebook = TrainCodebook(blobs.samples, params);
  ASSERT_TRUE(codebook.has_value());
  EXPECT_EQ(codebook->offset, 0.25f);
}

// ---- Empty clusters -----------------------------------------------------------------------------

TEST(RefineCodebook, ReseedsAClusterThatGetsNoPoints) {
  const Blobs blobs = MakeBlobs(3, 50, 9, 5.0, 19);
  // Centre 1 duplicates centre 0 (ties go to 0) and centre 2 is far from every sample: both start
  // empty and take the two samples farthest from centre 0.
  DescriptorMatrix initial(3, 9);
  initial.row(0) = blobs.samples.row(0);
  initial.row(1) = blobs.samples.row(0);
  initial.row(2).setConstant(1e6f);
  std::vector<std::pair<float, Index>> far;
  for (Index p = 0; p < blobs.samples.rows(); ++p) {
    far.emplace_back(-Distance(RowSpan(blobs.samples, p), RowSpan(initial, 0)), p);
  }
  std::sort(far.begin(), far.end());  // farthest first, ties by the lower row
  CodebookParams params;
  params.num_types = 3;
  params.max_iterations = 0;
  auto reseeded = RefineCodebook(blobs.samples, initial, params);
  ASSERT_TRUE(reseeded.has_value()) << reseeded.error().message;
  EXPECT_EQ(reseeded->report.reseeded_clusters, 2);
  EXPECT_EQ(reseeded->codebook.centres.row(0), initial.row(0));
  EXPECT_EQ(reseeded->codebook.centres.row(1), blobs.samples.row(far[0].second));
  EXPECT_EQ(reseeded->codebook.centres.row(2), blobs.samples.row(far[1].second));

  params.max_iterations = 100;
  auto trained = RefineCodebook(blobs.samples, initial, params);
  ASSERT_TRUE(trained.has_value()) << trained.error().message;
  EXPECT_GE(trained->report.reseeded_clusters, 2);
  EXPECT_LT(trained->report.mean_cost.back(), trained->report.mean_cost.front());
  auto labels = AssignTypes(trained->codebook, blobs.samples);
  ASSERT_TRUE(labels.has_value());
  EXPECT_EQ(std::set<int>(labels->begin(), labels->end()).size(), 3u);
}

TEST(RefineCodebook, EveryClusterKeepsMembers) {
  const Blobs blobs = MakeBlobs(2, 200, 8, 100.0, 20);
  DescriptorMatrix initial(10, 8);
  for (Index j = 0; j < 10; ++j) initial.row(j) = blobs.samples.row(0);  // all identical
  CodebookParams params;
  params.num_types = 10;
  auto trained = RefineCodebook(blobs.samples, initial, params);
  ASSERT_TRUE(trained.has_value()) << trained.error().message;
  EXPECT_EQ(trained->report.reseeded_clusters, 9);
  auto labels = AssignTypes(trained->codebook, blobs.samples);
  ASSERT_TRUE(labels.has_value());
  EXPECT_EQ(std::set<int>(labels->begin(), labels->end()).size(), 10u);
}

// ---- Assignment ---------------------------------------------------------------------------------

TEST(AssignTypes, IsTheNearestCentreTiesToLowestIndex) {
  std::mt19937_64 rng(21);
  Codebook codebook{DescriptorMatrix(8, 33), 1e-6f};
  for (Index j = 0; j < 8; ++j) {
    const auto h = RandomHistogram(rng, 33);
    for (Index i = 0; i < 33; ++i) codebook.centres(j, i) = h[static_cast<std::size_t>(i)];
  }
  codebook.centres.row(5) = codebook.centres.row(2);  // an exact tie: 2 must win
  DescriptorMatrix points(300, 33);
  for (Index p = 0; p < 300; ++p) {
    const auto h = RandomHistogram(rng, 33);
    for (Index i = 0; i < 33; ++i) points(p, i) = h[static_cast<std::size_t>(i)];
  }
  points.row(0) = codebook.centres.row(2);
  auto labels = AssignTypes(codebook, points);
  ASSERT_TRUE(labels.has_value());
  for (Index p = 0; p < 300; ++p) {
    int best = 0;
    for (int j = 1; j < 8; ++j) {
      if (Distance(RowSpan(points, p), RowSpan(codebook.centres, j)) <
          Distance(RowSpan(points, p), RowSpan(codebook.centres, best))) {
        best = j;
      }
    }
    EXPECT_EQ((*labels)[static_cast<std::size_t>(p)], best) << "row " << p;
    EXPECT_NE((*labels)[static_cast<std::size_t>(p)], 5);
  }
  EXPECT_EQ((*labels)[0], 2);
}

TEST(AssignTypes, InvariantToRowOrder) {
  const Blobs blobs = MakeBlobs(4, 100, 33, 120.0, 22);
  CodebookParams params;
  params.num_types = 7;
  auto codebook = TrainCodebook(blobs.samples, params);
  ASSERT_TRUE(codebook.has_value());
  std::vector<Index> order(static_cast<std::size_t>(blobs.samples.rows()));
  std::iota(order.begin(), order.end(), Index{0});
  std::mt19937_64 rng(23);
  for (std::size_t i = order.size() - 1; i > 0; --i) {
    std::swap(order[i], order[static_cast<std::size_t>(Uniform(rng) * static_cast<double>(i + 1))]);
  }
  DescriptorMatrix shuffled(blobs.samples.rows(), blobs.samples.cols());
  for (std::size_t p = 0; p < order.size(); ++p) {
    shuffled.row(static_cast<Index>(p)) = blobs.samples.row(order[p]);
  }
  auto labels = AssignTypes(*codebook, blobs.samples);
  auto shuffled_labels = AssignTypes(*codebook, shuffled);
  ASSERT_TRUE(labels.has_value() && shuffled_labels.has_value());
  for (std::size_t p = 0; p < order.size(); ++p) {
    EXPECT_EQ((*shuffled_labels)[p], (*labels)[static_cast<std::size_t>(order[p])]);
  }
}

TEST(AssignTypes, EmptyMatrixGivesNoLabels) {
  Codebook codebook{DescriptorMatrix::Ones(3, 5), 1e-6f};
  auto labels = AssignTypes(codebook, DescriptorMatrix(0, 5));
  ASSERT_TRUE(labels.has_value());
  EXPECT_TRUE(labels->empty());
}

TEST(AssignTypes, RejectsBadInput) {
  Codebook codebook{DescriptorMatrix::Ones(3, 5), 1e-6f};
  EXPECT_EQ(AssignTypes(codebook, DescriptorMatrix::Ones(4, 6)).error().code,
            ErrorCode::kInvalidArgument);
  DescriptorMatrix nan_row = DescriptorMatrix::Ones(4, 5);
  nan_row(2, 3) = std::nanf("");
  auto nan_labels = AssignTypes(codebook, nan_row);
  ASSERT_FALSE(nan_labels.has_value());
  EXPECT_EQ(nan_labels.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(nan_labels.error().message.find("row 2"), std::string::npos);
  Codebook broken{DescriptorMatrix(0, 5), 1e-6f};
  EXPECT_EQ(AssignTypes(broken, DescriptorMatrix::Ones(4, 5)).error().code,
            ErrorCode::kInvalidArgument);
}

// ---- Validation ---------------------------------------------------------------------------------

TEST(ValidateCodebook, AcceptsATrainedCodebookAndRejectsEachDefect) {
  EXPECT_TRUE(ValidateCodebook(Codebook{DescriptorMatrix::Ones(7, 33), 1e-6f}).has_value());
  std::vector<Codebook> bad;
  bad.push_back({DescriptorMatrix(0, 33), 1e-6f});
  bad.push_back({DescriptorMatrix(7, 0), 1e-6f});
  bad.push_back({DescriptorMatrix::Ones(7, 33), 0.0f});
  bad.push_back({DescriptorMatrix::Ones(7, 33), -1e-6f});
  bad.push_back({DescriptorMatrix::Ones(7, 33), std::numeric_limits<float>::infinity()});
  bad.push_back({DescriptorMatrix::Ones(7, 33), 1e-6f});
  bad.back().centres(3, 4) = std::nanf("");
  bad.push_back({DescriptorMatrix::Ones(7, 33), 1e-6f});
  bad.back().centres(6, 0) = -std::numeric_limits<float>::infinity();
  for (std::size_t i = 0; i < bad.size(); ++i) {
    auto status = ValidateCodebook(bad[i]);
    ASSERT_FALSE(status.has_value()) << "case " << i;
    EXPECT_EQ(status.error().code, ErrorCode::kInvalidArgument) << "case " << i;
  }
}

// ---- Training errors ----------------------------------------------------------------------------

ErrorCode TrainError(const DescriptorMatrix& samples, const CodebookParams& params) {
  auto trained = TrainCodebook(samples, params);
  EXPECT_FALSE(trained.has_value());
  return trained ? ErrorCode::kInternal : trained.error().code;
}

TEST(TrainCodebook, RejectsBadParams) {
  const Blobs blobs = MakeBlobs(2, 20, 4, 1.0, 24);
  auto with = [](auto change) {
    CodebookParams params;
    params.num_types = 2;
    change(params);
    return params;
  };
  const std::vector<CodebookParams> bad{
      with([](CodebookParams& p) { p.num_types = 0; }),
      with([](CodebookParams& p) { p.num_types = -3; }),
      with([](CodebookParams& p) { p.offset = 0.0f; }),
      with([](CodebookParams& p) { p.offset = std::nanf(""); }),
      with([](CodebookParams& p) { p.max_iterations = -1; }),
      with([](CodebookParams& p) { p.median_iterations = 0; }),
      with([](CodebookParams& p) { p.tolerance = -1.0; }),
      with([](CodebookParams& p) { p.tolerance = std::nan(""); }),
      with([](CodebookParams& p) { p.threads = 0; }),
  };
  for (std::size_t i = 0; i < bad.size(); ++i) {
    EXPECT_EQ(TrainError(blobs.samples, bad[i]), ErrorCode::kInvalidArgument) << "case " << i;
  }
}

TEST(TrainCodebook, RejectsBadSamples) {
  CodebookParams params;
  params.num_types = 2;
  EXPECT_EQ(TrainError(DescriptorMatrix(0, 33), params), ErrorCode::kInvalidArgument);
  EXPECT_EQ(TrainError(DescriptorMatrix(10, 0), params), ErrorCode::kInvalidArgument);
  DescriptorMatrix samples = MakeBlobs(2, 20, 4, 1.0, 25).samples;
  samples(17, 1) = std::numeric_limits<float>::infinity();
  auto trained = TrainCodebook(samples, params);
  ASSERT_FALSE(trained.has_value());
  EXPECT_EQ(trained.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(trained.error().message.find("row 17"), std::string::npos);
  samples(17, 1) = std::nanf("");
  EXPECT_EQ(TrainError(samples, params), ErrorCode::kInvalidArgument);
}

TEST(TrainCodebook, FailsWithFewerDistinctSamplesThanTypes) {
  CodebookParams params;
  params.num_types = 4;
  EXPECT_EQ(TrainError(DescriptorMatrix::Ones(3, 5), params), ErrorCode::kFailedPrecondition);
  DescriptorMatrix samples(100, 5);
  for (Index p = 0; p < 100; ++p) samples.row(p).setConstant(static_cast<float>(p % 3));
  auto trained = TrainCodebook(samples, params);
  ASSERT_FALSE(trained.has_value());
  EXPECT_EQ(trained.error().code, ErrorCode::kFailedPrecondition);
  EXPECT_NE(trained.error().message.find("only 3 distinct"), std::string::npos)
      << trained.error().message;
  params.num_types = 3;
  EXPECT_TRUE(TrainCodebook(samples, params).has_value());
}

TEST(RefineCodebook, RejectsBadInitialCentres) {
  const Blobs blobs = MakeBlobs(2, 20, 4, 1.0, 26);
  CodebookParams params;
  params.num_types = 2;
  EXPECT_EQ(RefineCodebook(blobs.samples, DescriptorMatrix::Ones(3, 4), params).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(RefineCodebook(blobs.samples, DescriptorMatrix::Ones(2, 5), params).error().code,
            ErrorCode::kInvalidArgument);
  DescriptorMatrix nan_centres = DescriptorMatrix::Ones(2, 4);
  nan_centres(1, 1) = std::nanf("");
  EXPECT_EQ(RefineCodebook(blobs.samples, nan_centres, params).error().code,
            ErrorCode::kInvalidArgument);
  // One distinct sample cannot fill two clusters: the empty one cannot be re-seeded.
  DescriptorMatrix initial(2, 4);
  initial << 1, 1, 1, 1, 5, 0, 0, 0;
  EXPECT_EQ(RefineCodebook(DescriptorMatrix::Ones(30, 4), initial, params).error().code,
            ErrorCode::kFailedPrecondition);
}

// ---- Bag of words -------------------------------------------------------------------------------

TEST(ComputeBow, CountsAndSumsToOne) {
  const std::vector<int> labels{0, 2, 2, 3, 2, 0, 2, 3};
  auto bow = ComputeBow(labels, 5);
  ASSERT_TRUE(bow.has_value());
  EXPECT_EQ(*bow, (std::vector<float>{0.25f, 0.0f, 0.5f, 0.25f, 0.0f}));
  std::mt19937_64 rng(27);
  std::vector<int> many(1999);
  for (int& l : many) l = static_cast<int>(Uniform(rng) * 30.0);
  auto big = ComputeBow(many, 30);
  ASSERT_TRUE(big.has_value());
  EXPECT_NEAR(std::accumulate(big->begin(), big->end(), 0.0), 1.0, 1e-6);
  EXPECT_FLOAT_EQ((*big)[4], static_cast<float>(std::count(many.begin(), many.end(), 4)) / 1999.0f);
}

TEST(ComputeBow, RejectsBadInput) {
  const std::vector<int> labels{0, 1, 2};
  EXPECT_EQ(ComputeBow(labels, 0).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(ComputeBow({}, 3).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(ComputeBow(labels, 2).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(ComputeBow(std::vector<int>{0, -1}, 2).error().code, ErrorCode::kInvalidArgument);
}

// ---- Soft assignment ---------------------------------------------------------------------------

Codebook RandomCodebook(int types, Index dims, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Codebook codebook{DescriptorMatrix(types, dims), 1e-6f};
  for (Index j = 0; j < types; ++j) {
    const auto h = RandomHistogram(rng, static_cast<std::size_t>(dims));
    for (Index i = 0; i < dims; ++i) codebook.centres(j, i) = h[static_cast<std::size_t>(i)];
  }
  return codebook;
}

DescriptorMatrix RandomRows(int rows, Index dims, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  DescriptorMatrix points(rows, dims);
  for (Index p = 0; p < rows; ++p) {
    const auto h = RandomHistogram(rng, static_cast<std::size_t>(dims));
    for (Index i = 0; i < dims; ++i) points(p, i) = h[static_cast<std::size_t>(i)];
  }
  return points;
}

TEST(AssignSoftTypes, OneNeighbourIsAssignTypes) {
  const Codebook codebook = RandomCodebook(7, 33, 40);
  const DescriptorMatrix points = RandomRows(200, 33, 41);
  auto labels = AssignTypes(codebook, points);
  auto soft = AssignSoftTypes(codebook, points, {.neighbours = 1});
  ASSERT_TRUE(labels.has_value() && soft.has_value());
  EXPECT_EQ(soft->per_point, 1);
  EXPECT_EQ(soft->types, *labels);
  EXPECT_EQ(soft->weights, std::vector<std::uint16_t>(200, kTypeWeightUnit));
  auto hard_bow = ComputeBow(*labels, 7);
  auto soft_bow = ComputeBow(*soft);
  ASSERT_TRUE(hard_bow.has_value() && soft_bow.has_value());
  EXPECT_EQ(*soft_bow, *hard_bow);
}

TEST(AssignSoftTypes, NearestFirstWeightsFollowDistanceAndSumToOneUnit) {
  const Codebook codebook = RandomCodebook(7, 33, 42);
  const DescriptorMatrix points = RandomRows(300, 33, 43);
  auto labels = AssignTypes(codebook, points);
  auto soft = AssignSoftTypes(codebook, points, {.neighbours = 3, .sharpness = 5.0f});
  ASSERT_TRUE(labels.has_value() && soft.has_value());
  ASSERT_EQ(soft->per_point, 3);
  ASSERT_TRUE(ValidateTypeWeights(*soft, 300).has_value());
  int spread = 0;
  for (Index p = 0; p < 300; ++p) {
    const auto at = static_cast<std::size_t>(p) * 3;
    EXPECT_EQ(soft->types[at], (*labels)[static_cast<std::size_t>(p)]);
    const double d1 = Distance(RowSpan(points, p), RowSpan(codebook.centres, soft->types[at]));
    for (std::size_t j = 1; j < 3; ++j) {
      const double dj = Distance(RowSpan(points, p), RowSpan(codebook.centres, soft->types[at + j]));
      const double dprev = Distance(RowSpan(points, p), RowSpan(codebook.centres, soft->types[at + j - 1]));
      EXPECT_GE(dj, dprev);
      // The stated rule, to the rounding of whole units.
      const double ratio = std::exp(-5.0 * (dj - d1) / d1);
      EXPECT_NEAR(static_cast<double>(soft->weights[at + j]) / soft->weights[at], ratio, 2.0 / soft->weights[at]);
      if (soft->weights[at + j] > 0) ++spread;
    }
  }
  EXPECT_GT(spread, 300);  // random rows sit between centres: weight really is spread
  EXPECT_EQ(NearestTypes(*soft), *labels);  // the first of each point's types is AssignTypes' label
  EXPECT_EQ(NearestTypes(HardTypeWeights(*labels, 7)), *labels);
  auto bow = ComputeBow(*soft);
  ASSERT_TRUE(bow.has_value());
  EXPECT_NEAR(std::accumulate(bow->begin(), bow->end(), 0.0), 1.0, 1e-6);
}

TEST(AssignSoftTypes, MidpointSplitsEvenlyAndSharpnessTendsToHard) {
  Codebook codebook{DescriptorMatrix(2, 2), 1e-6f};
  codebook.centres << 100.0f, 0.0f, 0.0f, 100.0f;
  DescriptorMatrix points(2, 2);
  points << 50.0f, 50.0f, 60.0f, 40.0f;
  auto even = AssignSoftTypes(codebook, points, {.neighbours = 2, .sharpness = 5.0f});
  ASSERT_TRUE(even.has_value());
  EXPECT_EQ(even->types[0], 0);  // tie to the lower label
  EXPECT_EQ(even->weights[0], kTypeWeightUnit / 2);
  EXPECT_EQ(even->weights[1], kTypeWeightUnit / 2);
  EXPECT_GT(even->weights[2], even->weights[3]);
  EXPECT_GT(even->weights[3], 0);
  auto sharp = AssignSoftTypes(codebook, points, {.neighbours = 2, .sharpness = 1000.0f});
  ASSERT_TRUE(sharp.has_value());
  EXPECT_EQ(sharp->weights[2], kTypeWeightUnit);
  EXPECT_EQ(sharp->weights[3], 0);
  // On a centre: that type alone, whatever the sharpness.
  DescriptorMatrix on(1, 2);
  on << 100.0f, 0.0f;
  auto exact = AssignSoftTypes(codebook, on, {.neighbours = 2, .sharpness = 0.001f});
  ASSERT_TRUE(exact.has_value());
  EXPECT_EQ(exact->weights[0], kTypeWeightUnit);
  // More neighbours than types: all of them.
  auto all = AssignSoftTypes(codebook, points, {.neighbours = 5});
  ASSERT_TRUE(all.has_value());
  EXPECT_EQ(all->per_point, 2);
}

TEST(AssignSoftTypes, RefusesBadParamsAndWeights) {
  const Codebook codebook = RandomCodebook(3, 4, 44);
  const DescriptorMatrix points = RandomRows(5, 4, 45);
  for (SoftAssignParams bad : {SoftAssignParams{.neighbours = 0}, SoftAssignParams{.neighbours = kMaxSoftNeighbours + 1},
                               SoftAssignParams{.neighbours = 2, .sharpness = 0.0f},
                               SoftAssignParams{.neighbours = 2, .sharpness = std::nanf("")}}) {
    auto soft = AssignSoftTypes(codebook, points, bad);
    ASSERT_FALSE(soft.has_value());
    EXPECT_EQ(soft.error().code, ErrorCode::kInvalidArgument);
  }
  auto soft = AssignSoftTypes(codebook, points, {.neighbours = 2});
  ASSERT_TRUE(soft.has_value());
  TypeWeights broken = *soft;
  broken.weights[0] += 1;
  EXPECT_FALSE(ValidateTypeWeights(broken, 5).has_value());
  EXPECT_FALSE(ComputeBow(broken).has_value());
  broken = *soft;
  broken.types[3] = 3;
  EXPECT_FALSE(ValidateTypeWeights(broken, 5).has_value());
  EXPECT_FALSE(ValidateTypeWeights(*soft, 4).has_value());
}

}  // namespace
}  // namespace gsh
