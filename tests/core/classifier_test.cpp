#include "gsh/classifier.h"
#include "gsh/svm_training.h"
#include "support/synthetic_histograms.h"

#include <iostream>

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <span>
#include <string>
#include <vector>

namespace gsh {
namespace {

using test_data::DataShape;
using test_data::GammaInt;
using test_data::MakeData;
using test_data::Uniform;
using Dataset = test_data::HistogramSet;

class Classifier : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { SilenceLibsvmOutput(); }
};

const std::vector<float> kA = {1.0f, 2.0f, 0.0f, 3.0f};
const std::vector<float> kB = {3.0f, 2.0f, 0.0f, 1.0f};

// ---- Kernel -------------------------------------------------------------------------------------

TEST_F(Classifier, ChiSquaredDistanceByHand) {
  // (1-3)^2/4 + 0/4 + (0+0: skipped) + (3-1)^2/4 = 2.
  auto d = ChiSquaredDistance(kA, kB);
  ASSERT_TRUE(d);
  EXPECT_DOUBLE_EQ(*d, 2.0);
  EXPECT_EQ(*ChiSquaredDistance(kA, kB), *ChiSquaredDistance(kB, kA));
  EXPECT_EQ(*ChiSquaredDistance(kA, kA), 0.0);
  const std::vector<float> zeros(4, 0.0f);
  EXPECT_EQ(*ChiSquaredDistance(zeros, zeros), 0.0);
  EXPECT_DOUBLE_EQ(*ChiSquaredDistance(kA, zeros), 6.0);  // sum of kA
}

TEST_F(Classifier, ChiSquaredKernelByHand) {
  KernelSpec one{{4}, {1.0}, {0.5}};
  EXPECT_DOUBLE_EQ(*ChiSquaredKernel(one, kA, kB), std::exp(-1.0));
  EXPECT_DOUBLE_EQ(*ChiSquaredKernel(one, kA, kA), 1.0);
  // Blocks [1 2 | 0 3] and [3 2 | 0 1]: chi2 = 1 and 1.
  KernelSpec two{{2, 2}, {0.25, 0.75}, {1.0, 2.0}};
  EXPECT_DOUBLE_EQ(*ChiSquaredKernel(two, kA, kB), 0.25 * std::exp(-1.0) + 0.75 * std::exp(-2.0));
}

TEST_F(Classifier, KernelRejectsBadInput) {
  const KernelSpec spec{{4}, {1.0}, {1.0}};
  const std::vector<float> negative = {1.0f, -1.0f, 0.0f, 0.0f};
  const std::vector<float> nan = {1.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f};
  const std::vector<float> inf = {std::numeric_limits<float>::infinity(), 0.0f, 0.0f, 0.0f};
  const std::vector<float> short_one = {1.0f, 2.0f};
  for (const auto* bad : {&negative, &nan, &inf}) {
    EXPECT_EQ(ChiSquaredDistance(kA, *bad).error().code, ErrorCode::kInvalidArgument);
    EXPECT_EQ(ChiSquaredDistance(*bad, kA).error().code, ErrorCode::kInvalidArgument);
    EXPECT_EQ(ChiSquaredKernel(spec, kA, *bad).error().code, ErrorCode::kInvalidArgument);
  }
  EXPECT_EQ(ChiSquaredDistance(kA, short_one).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(ChiSquaredKernel(spec, kA, short_one).error().code, ErrorCode::kInvalidArgument);
}

TEST_F(Classifier, ValidateKernelSpecRejectsIncompleteOrInconsistentSpecs) {
  EXPECT_TRUE(ValidateKernelSpec({{2, 2}, {0.5, 0.5}, {1.0, 1.0}}, 4));
  const std::vector<KernelSpec> bad = {
      {},                                     // no blocks
      {{4}, {1.0}, {}},                       // no gamma
      {{4}, {}, {1.0}},                       // no weight
      {{3}, {1.0}, {1.0}},                    // does not cover 4 entries
      {{4, 0}, {0.5, 0.5}, {1.0, 1.0}},       // empty block
      {{2, 2}, {0.5, 0.6}, {1.0, 1.0}},       // weights do not sum to 1
      {{2, 2}, {1.5, -0.5}, {1.0, 1.0}},      // negative weight
      {{2, 2}, {0.5, 0.5}, {1.0, 0.0}},       // gamma 0
      {{2, 2}, {0.5, 0.5}, {1.0, std::numeric_limits<double>::quiet_NaN()}},
      {{2, 2}, {0.5, 0.5}, {1.0}},            // one gamma short
  };
  for (const auto& spec : bad) {
    EXPECT_EQ(ValidateKernelSpec(spec, 4).error().code, ErrorCode::kInvalidArgument);
    EXPECT_EQ(ChiSquaredKernel(spec, kA, kB).error().code, ErrorCode::kInvalidArgument);
  }
}

TEST_F(Classifier, ResolveKernelSpecUsesOneOverMeanDistance) {
  const std::vector<std::vector<float>> x = {{1, 2, 0, 3}, {3, 2, 0, 1}, {1, 2, 0, 3}};
  // Pairs: (0,1) 2, (0,2) 0, (1,2) 2: mean 4/3.
  auto spec = ResolveKernelSpec({}, x);
  ASSERT_TRUE(spec) << spec.error().message;
  EXPECT_EQ(spec->block_sizes, std::vector<int>{4});
  EXPECT_EQ(spec->weights, std::vector<double>{1.0});
  ASSERT_EQ(spec->gammas.size(), 1u);
  EXPECT_DOUBLE_EQ(spec->gammas[0], 0.75);
  EXPECT_TRUE(ValidateKernelSpec(*spec, 4));

  // Two blocks, weights normalised: block 0 chi2 (0,1) = 1, block 1 likewise.
  auto two = ResolveKernelSpec({{2, 2}, {1.0, 3.0}, {}}, x);
  ASSERT_TRUE(two);
  EXPECT_EQ(two->weights, (std::vector<double>{0.25, 0.75}));
  EXPECT_DOUBLE_EQ(two->gammas[0], 1.5);
  EXPECT_DOUBLE_EQ(two->gammas[1], 1.5);

  // Given gammas are kept.
  auto given = ResolveKernelSpec({{4}, {}, {2.0}}, x);
  ASSERT_TRUE(given);
  EXPECT_EQ(given->gammas, std::vector<double>{2.0});

  const std::vector<std::vector<float>> constant_block = {{1, 1, 0, 3}, {1, 1, 2, 1}};
  EXPECT_EQ(ResolveKernelSpec({{2, 2}, {}, {}}, constant_block).error().code,
            ErrorCode::kFailedPrecondition);
  EXPECT_EQ(ResolveKernelSpec({{3}, {}, {}}, x).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(ResolveKernelSpec({{2, 2}, {1.0}, {}}, x).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(ResolveKernelSpec({}, std::vector<std::vector<float>>{}).error().code,
            ErrorCode::kInvalidArgument);
}

TEST_F(Classifier, KernelMatrixIsSymmetricWithUnitDiagonalAndPositiveSemidefinite) {
  DataShape shape;
  shape.objects_per_class = 3;
  const Dataset d = MakeData(shape, 11, 12);
  auto spec = ResolveKernelSpec({{12, 12}, {1.0, 2.0}, {}}, d.features);
  ASSERT_TRUE(spec);
  auto k = ChiSquaredKernelMatrix(*spec, d.features, d.features);
  ASSERT_TRUE(k) << k.error().message;
  ASSERT_EQ(k->rows(), static_cast<Eigen::Index>(d.features.size()));
  EXPECT_EQ((*k - k->transpose()).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_NEAR((k->diagonal().array() - 1.0).abs().maxCoeff(), 0.0, 1e-15);
  EXPECT_GT(k->minCoeff(), 0.0);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(*k);
  EXPECT_GT(eig.eigenvalues().minCoeff(), -1e-10);
  // Entries agree with the single-pair function.
  EXPECT_EQ((*k)(2, 7), *ChiSquaredKernel(*spec, d.features[2], d.features[7]));
}

// ---- Folds --------------------------------------------------------------------------------------

TEST_F(Classifier, GroupedFoldsNeverSplitAGroupAndHoldEveryClass) {
  DataShape shape;
  shape.classes = 4;
  shape.objects_per_class = 7;
  shape.views_per_object = 3;
  const Dataset d = MakeData(shape, 1, 2);
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    auto folds = AssignGroupedFolds(d.labels, d.groups, 5, seed);
    ASSERT_TRUE(folds) << folds.error().message;
    ASSERT_EQ(folds->size(), d.labels.size());
    std::map<int, std::set<int>> folds_of_group;
    std::map<int, std::set<int>> classes_in_fold;
    std::map<int, int> size_of_fold;
    for (std::size_t s = 0; s < d.labels.size(); ++s) {
      const int f = (*folds)[s];
      ASSERT_GE(f, 0);
      ASSERT_LT(f, 5);
      folds_of_group[d.groups[s]].insert(f);
      classes_in_fold[f].insert(d.labels[s]);
      ++size_of_fold[f];
    }
    for (const auto& [group, in] : folds_of_group) EXPECT_EQ(in.size(), 1u) << "group " << group;
    ASSERT_EQ(classes_in_fold.size(), 5u);
    for (const auto& [fold, classes] : classes_in_fold) EXPECT_EQ(classes.size(), 4u);
    // 7 groups of 3 views per class over 5 folds: 1 or 2 groups per class, 12..24 samples a fold.
    for (const auto& [fold, size] : size_of_fold) {
      EXPECT_GE(size, 12);
      EXPECT_LE(size, 24);
    }
  }
}

TEST_F(Classifier, GroupedFoldsAreDeterministicPerSeed) {
  const Dataset d = MakeData({}, 1, 2);
  auto a = AssignGroupedFolds(d.labels, d.groups, 3, 7);
  auto b = AssignGroupedFolds(d.labels, d.groups, 3, 7);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(*a, *b);
  bool any_differs = false;
  for (std::uint64_t seed = 8; seed < 12; ++seed) {
    any_differs = any_differs || *AssignGroupedFolds(d.labels, d.groups, 3, seed) != *a;
  }
  EXPECT_TRUE(any_differs);
}

TEST_F(Classifier, GroupedFoldsErrors) {
  const std::vector<int> labels = {0, 0, 1, 1};
  const std::vector<int> groups = {5, 6, 7, 8};
  EXPECT_TRUE(AssignGroupedFolds(labels, groups, 2, 1));
  EXPECT_EQ(AssignGroupedFolds(labels, groups, 3, 1).error().code, ErrorCode::kFailedPrecondition);
  EXPECT_EQ(AssignGroupedFolds(labels, groups, 1, 1).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(AssignGroupedFolds({}, {}, 2, 1).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(AssignGroupedFolds(labels, std::vector<int>{5, 6, 7}, 2, 1).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(AssignGroupedFolds(std::vector<int>{0, 0, 1, -1}, groups, 2, 1).error().code,
            ErrorCode::kInvalidArgument);
  // Group 6 holds classes 0 and 1.
  EXPECT_EQ(AssignGroupedFolds(std::vector<int>{0, 0, 1, 1, 1}, std::vector<int>{5, 6, 6, 7, 8}, 2, 1)
                .error()
                .code,
            ErrorCode::kInvalidArgument);
}

// ---- Training and prediction --------------------------------------------------------------------

int ArgMax(const std::vector<double>& p) {
  return static_cast<int>(std::max_element(p.begin(), p.end()) - p.begin());
}

TEST_F(Classifier, LearnsSeparableHistogramsAndGeneralisesToUnseenObjects) {
  const Dataset train = MakeData({}, 3, 4);
  DataShape test_shape;
  test_shape.objects_per_class = 4;
  test_shape.first_group = 1000;
  const Dataset test = MakeData(test_shape, 3, 5);  // same prototypes, new objects

  auto trained = TrainSvmWithReport(train.features, train.labels, train.groups);
  ASSERT_TRUE(trained) << trained.error().message;
  const SvmModel& model = trained->model;
  ASSERT_TRUE(ValidateSvmModel(model)) << ValidateSvmModel(model).error().message;
  EXPECT_EQ(model.num_classes, 3);
  EXPECT_EQ(model.labels, (std::vector<int>{0, 1, 2}));

  const SvmTrainingReport& report = trained->report;
  EXPECT_EQ(report.folds, 5);
  ASSERT_EQ(report.grid.size(), 25u);
  for (const auto& point : report.grid) {
    ASSERT_EQ(point.fold_accuracy.size(), 5u);
    double mean = 0.0;
    for (double a : point.fold_accuracy) mean += a / 5.0;
    EXPECT_NEAR(point.mean_accuracy, mean, 1e-12);
  }
  const GridPointScore& chosen = report.grid[report.chosen];
  for (const auto& point : report.grid) EXPECT_LE(point.mean_accuracy, chosen.mean_accuracy);
  EXPECT_GE(chosen.mean_accuracy, 0.9);
  ASSERT_EQ(report.base_gammas.size(), 1u);
  EXPECT_DOUBLE_EQ(model.kernel.gammas[0], report.base_gammas[0] * chosen.gamma_factor);

  int vote_correct = 0, prob_correct = 0, agree = 0;
  for (std::size_t s = 0; s < test.features.size(); ++s) {
    auto p = PredictProbabilities(model, test.features[s]);
    auto label = PredictLabel(model, test.features[s]);
    ASSERT_TRUE(p && label);
    ASSERT_EQ(p->size(), 3u);
    double sum = 0.0;
    for (double v : *p) {
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
      sum += v;
    }
    EXPECT_NEAR(sum, 1.0, 1e-9);
    vote_correct += *label == test.labels[s] ? 1 : 0;
    prob_correct += ArgMax(*p) == test.labels[s] ? 1 : 0;
    agree += ArgMax(*p) == *label ? 1 : 0;
  }
  const auto n = static_cast<double>(test.features.size());
  EXPECT_GE(vote_correct / n, 0.9);
  EXPECT_GE(prob_correct / n, 0.9);
  EXPECT_GE(agree / n, 0.9);
}

TEST_F(Classifier, SupportSimilarityIsHighForTrainedKindsAndLowForOthers) {
  const Dataset train = MakeData({}, 3, 4);
  DataShape test_shape;
  test_shape.objects_per_class = 4;
  test_shape.first_group = 1000;
  const Dataset known = MakeData(test_shape, 3, 5);      // same prototypes, new objects
  const Dataset unknown = MakeData(test_shape, 77, 6);   // prototypes the model never saw
  auto model = TrainSvm(train.features, train.labels, train.groups);
  ASSERT_TRUE(model) << model.error().message;
  // K(x, x) = 1: a support vector is its own nearest neighbour.
  EXPECT_DOUBLE_EQ(SupportSimilarity(*model, model->support_vectors.front(), 1).value(), 1.0);
  const auto mean = [&](const Dataset& d) {
    double sum = 0.0;
    for (const auto& f : d.features) sum += SupportSimilarity(*model, f).value();
    return sum / static_cast<double>(d.features.size());
  };
  const double known_mean = mean(known), unknown_mean = mean(unknown);
  EXPECT_GT(known_mean, unknown_mean + 0.1) << known_mean << " vs " << unknown_mean;
  // Excluding the support vector itself lowers its k = 1 similarity below 1.
  std::vector<std::uint8_t> excluded(model->support_vectors.size(), 0);
  excluded[0] = 1;
  EXPECT_LT(SupportSimilarity(*model, model->support_vectors.front(), 1, excluded).value(), 1.0);
  std::fill(excluded.begin(), excluded.end(), 1);
  EXPECT_EQ(SupportSimilarity(*model, known.features[0], 3, excluded).error().code, ErrorCode::kFailedPrecondition);
  EXPECT_EQ(SupportSimilarity(*model, known.features[0], 0).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(SupportSimilarity(*model, known.features[0], 3, std::vector<std::uint8_t>(2)).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_FALSE(SupportSimilarity(*model, std::vector<float>(3, 0.1f)));  // wrong dimension
}

TEST_F(Classifier, TwoBlockKernelTrains) {
  DataShape shape;
  shape.dims = 24;
  const Dataset train = MakeData(shape, 21, 22);
  SvmTrainParams params;
  params.kernel = {{16, 8}, {2.0, 1.0}, {}};
  params.c_grid = {1.0, 10.0};
  params.gamma_factor_grid = {0.5, 1.0};
  auto trained = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(trained) << trained.error().message;
  EXPECT_EQ(trained->model.kernel.block_sizes, (std::vector<int>{16, 8}));
  EXPECT_NEAR(trained->model.kernel.weights[0], 2.0 / 3.0, 1e-15);
  EXPECT_EQ(trained->report.grid.size(), 4u);
  EXPECT_EQ(trained->report.base_gammas.size(), 2u);
  EXPECT_GE(trained->report.grid[trained->report.chosen].mean_accuracy, 0.9);
  EXPECT_TRUE(ValidateSvmModel(trained->model));
}

TEST_F(Classifier, WeightGridLetsCrossValidationDiscountANoiseBlock) {
  // Block 1 carries the classes; block 2 is the same noise for every class.
  DataShape shape;
  shape.dims = 16;
  shape.concentration = 1;  // noisy views: the informative block alone is not perfect
  shape.instance_spread = 0.8;
  Dataset train = MakeData(shape, 31, 32);
  std::mt19937_64 rng(33);
  for (auto& f : train.features) {
    for (int i = 0; i < 16; ++i) f.push_back(static_cast<float>(GammaInt(rng, 1)) / 16.0f);
  }
  SvmTrainParams params;
  params.kernel.block_sizes = {16, 16};
  params.c_grid = {1.0, 10.0};
  params.gamma_factor_grid = {1.0};
  params.weight_grid = {{1.0, 1.0}, {4.0, 1.0}, {1.0, 4.0}};
  auto trained = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(trained) << trained.error().message;
  ASSERT_EQ(trained->report.grid.size(), 6u);
  const GridPointScore& best = trained->report.grid[trained->report.chosen];
  for (const GridPointScore& g : trained->report.grid) {
    std::cout << "weights " << g.weights[0] << "/" << g.weights[1] << " C " << g.c << ": " << g.mean_accuracy << "\n";
  }
  EXPECT_NEAR(best.weights[0], 0.8, 1e-12) << "CV should favour the informative block";
  EXPECT_EQ(trained->model.kernel.weights, best.weights);
  EXPECT_GE(best.mean_accuracy, trained->report.grid[4].mean_accuracy);  // {1, 4}, C = 1

  params.weight_grid = {{1.0}};
  auto wrong = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_FALSE(wrong);
  EXPECT_NE(wrong.error().message.find("weight_grid"), std::string::npos) << wrong.error().message;
  params.weight_grid = {{0.0, 0.0}};
  EXPECT_FALSE(TrainSvmWithReport(train.features, train.labels, train.groups, params));
}

// The SvmModel layout documented in classifier.h reproduces libsvm's decision values.
TEST_F(Classifier, DecisionValuesFollowTheDocumentedModelLayout) {
  DataShape shape;
  shape.classes = 4;
  const Dataset train = MakeData(shape, 31, 32);
  SvmTrainParams params;
  params.c_grid = {10.0};
  params.gamma_factor_grid = {1.0};
  auto model = TrainSvm(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(model) << model.error().message;
  const int k = model->num_classes;
  std::vector<std::size_t> start(static_cast<std::size_t>(k) + 1, 0);
  for (int c = 0; c < k; ++c) {
    start[static_cast<std::size_t>(c) + 1] =
        start[static_cast<std::size_t>(c)] + static_cast<std::size_t>(model->num_support_vectors[static_cast<std::size_t>(c)]);
  }
  const auto& x = train.features[3];
  std::vector<double> kv;
  for (const auto& sv : model->support_vectors) kv.push_back(*ChiSquaredKernel(model->kernel, x, sv));
  std::vector<double> expected;
  for (int i = 0; i < k; ++i) {
    for (int j = i + 1; j < k; ++j) {
      double sum = 0.0;
      for (std::size_t s = start[static_cast<std::size_t>(i)]; s < start[static_cast<std::size_t>(i) + 1]; ++s) {
        sum += model->coefficients[static_cast<std::size_t>(j - 1)][s] * kv[s];
      }
      for (std::size_t s = start[static_cast<std::size_t>(j)]; s < start[static_cast<std::size_t>(j) + 1]; ++s) {
        sum += model->coefficients[static_cast<std::size_t>(i)][s] * kv[s];
      }
      expected.push_back(sum - model->rho[expected.size()]);
    }
  }
  auto got = PredictDecisionValues(*model, x);
  ASSERT_TRUE(got);
  ASSERT_EQ(got->size(), expected.size());
  for (std::size_t p = 0; p < expected.size(); ++p) EXPECT_NEAR((*got)[p], expected[p], 1e-12);
}

// With two classes libsvm's probability is the pair's clipped Platt sigmoid.
TEST_F(Classifier, TwoClassProbabilityIsThePlattSigmoid) {
  DataShape shape;
  shape.classes = 2;
  shape.concentration = 3;  // overlapping classes, so probabilities are not all 0 or 1
  const Dataset train = MakeData(shape, 41, 42);
  auto model = TrainSvm(train.features, train.labels, train.groups);
  ASSERT_TRUE(model) << model.error().message;
  EXPECT_LT(model->prob_a[0], 0.0);  // larger decision value, more likely the first class
  const Dataset test = MakeData(shape, 41, 43);
  for (std::size_t s = 0; s < 20; ++s) {
    const double f = (*PredictDecisionValues(*model, test.features[s]))[0];
    const double platt = 1.0 / (1.0 + std::exp(model->prob_a[0] * f + model->prob_b[0]));
    const double expected = std::clamp(platt, 1e-7, 1.0 - 1e-7);
    const auto p = *PredictProbabilities(*model, test.features[s]);
    EXPECT_NEAR(p[0], expected, 1e-6);
    EXPECT_NEAR(p[0] + p[1], 1.0, 1e-12);
  }
}

// A trainer's held-out decision values become probabilities by the same arithmetic as a query's:
// libsvm's coupling, which it keeps private, reproduced outside it.
TEST_F(Classifier, ProbabilitiesFromDecisionValuesAreLibsvmsOwn) {
  for (int classes : {2, 3, 5}) {
    DataShape shape;
    shape.classes = classes;
    shape.concentration = 3;  // overlapping classes, so that the coupling has work to do
    const Dataset train = MakeData(shape, 51, 52);
    auto model = TrainSvm(train.features, train.labels, train.groups);
    ASSERT_TRUE(model) << model.error().message;
    const Dataset test = MakeData(shape, 51, 53);
    double spread = 0.0;  // how far from uniform the probabilities are, so the check means something
    for (std::size_t s = 0; s < test.features.size(); ++s) {
      const auto f = PredictDecisionValues(*model, test.features[s]);
      const auto want = PredictProbabilities(*model, test.features[s]);
      ASSERT_TRUE(f && want);
      const auto got = ProbabilitiesFromDecisions(*model, *f);
      ASSERT_TRUE(got) << got.error().message;
      ASSERT_EQ(got->size(), want->size());
      for (std::size_t c = 0; c < want->size(); ++c) {
        EXPECT_NEAR((*got)[c], (*want)[c], 1e-12) << classes << " classes, sample " << s << ", class " << c;
        spread = std::max(spread, std::abs((*want)[c] - 1.0 / classes));
      }
    }
    EXPECT_GT(spread, 0.2) << classes << " classes";
  }
}

// The report's held-out decision values are the ones the sigmoids were fitted on, in the
// samples' input order (training sorts them by label), each from a model that did not see it.
TEST_F(Classifier, HeldOutDecisionValuesAreWhatThePlattSigmoidsWereFittedOn) {
  DataShape shape;
  shape.classes = 3;
  shape.concentration = 3;
  Dataset train = MakeData(shape, 71, 72);
  std::reverse(train.features.begin(), train.features.end());  // labels descending: sorting reorders
  std::reverse(train.labels.begin(), train.labels.end());
  std::reverse(train.groups.begin(), train.groups.end());
  auto trained = TrainSvmWithReport(train.features, train.labels, train.groups);
  ASSERT_TRUE(trained) << trained.error().message;
  const SvmModel& model = trained->model;
  const std::size_t n = train.features.size();
  ASSERT_EQ(trained->held_out_decisions.size(), n * 3);
  std::size_t pair = 0, differ = 0;
  for (int i = 0; i < 3; ++i) {
    for (int j = i + 1; j < 3; ++j, ++pair) {
      std::vector<double> f;
      std::vector<char> positive;
      for (std::size_t s = 0; s < n; ++s) {
        if (train.labels[s] != i && train.labels[s] != j) continue;
        f.push_back(trained->held_out_decisions[s * 3 + pair]);
        positive.push_back(train.labels[s] == i ? 1 : 0);
      }
      const PlattSigmoid sigmoid = FitPlattSigmoid(f, positive);  // summed in another order: to rounding
      EXPECT_NEAR(sigmoid.a, model.prob_a[pair], 1e-9);
      EXPECT_NEAR(sigmoid.b, model.prob_b[pair], 1e-9);
    }
  }
  for (std::size_t s = 0; s < n; ++s) {
    const auto full = *PredictDecisionValues(model, train.features[s]);
    differ += std::abs(full[0] - trained->held_out_decisions[s * 3]) > 1e-6 ? 1 : 0;
  }
  EXPECT_GT(differ, n / 2);  // held out, not the final model's values on its own training samples
}

TEST_F(Classifier, ProbabilitiesFromDecisionValuesCheckTheirInput) {
  DataShape shape;
  shape.classes = 3;
  const Dataset train = MakeData(shape, 61, 62);
  auto model = TrainSvm(train.features, train.labels, train.groups);
  ASSERT_TRUE(model) << model.error().message;
  EXPECT_EQ(ProbabilitiesFromDecisions(*model, std::vector<double>{0.5, 0.1}).error().code,
            ErrorCode::kInvalidArgument);  // 3 pairs
  EXPECT_EQ(ProbabilitiesFromDecisions(*model, std::vector<double>{0.5, std::nan(""), 0.1}).error().code,
            ErrorCode::kInvalidArgument);
  EXPECT_TRUE(ProbabilitiesFromDecisions(*model, std::vector<double>{0.5, -0.2, 0.1}));
}

bool SameModel(const SvmModel& a, const SvmModel& b) {
  return a.num_classes == b.num_classes && a.labels == b.labels &&
         a.kernel.block_sizes == b.kernel.block_sizes && a.kernel.weights == b.kernel.weights &&
         a.kernel.gammas == b.kernel.gammas && a.support_vectors == b.support_vectors &&
         a.num_support_vectors == b.num_support_vectors && a.coefficients == b.coefficients &&
         a.rho == b.rho && a.prob_a == b.prob_a && a.prob_b == b.prob_b;
}

TEST_F(Classifier, SameSeedGivesTheSameModelWhateverTheThreadCount) {
  const Dataset train = MakeData({}, 51, 52);
  SvmTrainParams params;
  params.seed = 9;
  auto a = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  auto b = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  params.threads = 3;
  auto c = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(a && b && c);
  EXPECT_TRUE(SameModel(a->model, b->model));
  EXPECT_TRUE(SameModel(a->model, c->model));
  EXPECT_EQ(a->report.fold_of_sample, c->report.fold_of_sample);
  EXPECT_EQ(a->report.chosen, c->report.chosen);
  for (std::size_t i = 0; i < a->report.grid.size(); ++i) {
    EXPECT_EQ(a->report.grid[i].fold_accuracy, c->report.grid[i].fold_accuracy);
  }
}

// libsvm's own probability training calls rand(); ours must not touch process state.
TEST_F(Classifier, TrainingLeavesRandStateAlone) {
  const Dataset train = MakeData({}, 61, 62);
  std::srand(1234);
  const int expected = std::rand();
  std::srand(1234);
  ASSERT_TRUE(TrainSvm(train.features, train.labels, train.groups));
  EXPECT_EQ(std::rand(), expected);
}

TEST_F(Classifier, FoldsAreReducedToTheFewestGroupsOfAClass) {
  DataShape shape;
  shape.objects_per_class = 3;
  const Dataset train = MakeData(shape, 71, 72);
  SvmTrainParams params;
  params.folds = 5;
  params.c_grid = {10.0};
  params.gamma_factor_grid = {1.0};
  auto trained = TrainSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(trained) << trained.error().message;
  EXPECT_EQ(trained->report.folds, 3);
  EXPECT_EQ(trained->report.grid[0].fold_accuracy.size(), 3u);
}

TEST_F(Classifier, TrainingErrors) {
  DataShape shape;
  shape.objects_per_class = 2;
  shape.views_per_object = 2;
  const Dataset d = MakeData(shape, 81, 82);
  const auto code = [](const Dataset& x, const SvmTrainParams& p = {}) {
    auto r = TrainSvm(x.features, x.labels, x.groups, p);
    return r ? std::optional<ErrorCode>() : std::optional<ErrorCode>(r.error().code);
  };
  EXPECT_EQ(code(d), std::nullopt);

  EXPECT_EQ(code(Dataset{}), ErrorCode::kInvalidArgument);
  Dataset x = d;
  x.labels.pop_back();
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  x.groups.push_back(1);
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  x.features[3].pop_back();
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  x.features[2][1] = -0.1f;
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  x.features[2][1] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  for (auto& f : x.features) f.clear();
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  x.labels[0] = -1;
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  for (int& l : x.labels) l = l == 2 ? 3 : l;  // class 2 empty
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);
  x = d;
  x.labels[1] = (x.labels[0] + 1) % 3;  // samples 0 and 1 share a group but not a class
  EXPECT_EQ(code(x), ErrorCode::kInvalidArgument);

  x = d;
  for (int& l : x.labels) l = 0;
  EXPECT_EQ(code(x), ErrorCode::kFailedPrecondition);  // one class
  x = d;
  for (std::size_t s = 0; s < x.groups.size(); ++s) {
    if (x.labels[s] == 1) x.groups[s] = 500;  // class 1: one object only
  }
  EXPECT_EQ(code(x), ErrorCode::kFailedPrecondition);
  x = d;
  for (auto& f : x.features) std::fill(f.begin(), f.end(), 0.5f);
  EXPECT_EQ(code(x), ErrorCode::kFailedPrecondition);  // all samples equal: no gamma

  SvmTrainParams few;
  few.max_samples = d.features.size() - 1;
  EXPECT_EQ(code(d, few), ErrorCode::kResourceExhausted);

  const auto with = [](auto edit) {
    SvmTrainParams p;
    edit(p);
    return p;
  };
  const std::vector<SvmTrainParams> bad = {
      with([](SvmTrainParams& p) { p.c_grid.clear(); }),
      with([](SvmTrainParams& p) { p.gamma_factor_grid.clear(); }),
      with([](SvmTrainParams& p) { p.c_grid = {1.0, 0.0}; }),
      with([](SvmTrainParams& p) { p.c_grid = {std::numeric_limits<double>::infinity()}; }),
      with([](SvmTrainParams& p) { p.gamma_factor_grid = {-1.0}; }),
      with([](SvmTrainParams& p) { p.gamma_factor_grid = {std::numeric_limits<double>::quiet_NaN()}; }),
      with([](SvmTrainParams& p) { p.folds = 1; }),
      with([](SvmTrainParams& p) { p.tolerance = 0.0; }),
      with([](SvmTrainParams& p) { p.cache_mb = -1.0; }),
      with([](SvmTrainParams& p) { p.threads = 0; }),
      with([](SvmTrainParams& p) { p.kernel.block_sizes = {10}; }),
      with([](SvmTrainParams& p) { p.kernel.weights = {1.0, 1.0}; }),
      with([](SvmTrainParams& p) { p.kernel.gammas = {0.0}; }),
  };
  for (const auto& p : bad) EXPECT_EQ(code(d, p), ErrorCode::kInvalidArgument);
}

TEST_F(Classifier, ModelValidationAndQueryChecks) {
  DataShape shape;
  shape.objects_per_class = 3;
  const Dataset d = MakeData(shape, 91, 92);
  SvmTrainParams params;
  params.c_grid = {10.0};
  params.gamma_factor_grid = {1.0};
  auto trained = TrainSvm(d.features, d.labels, d.groups, params);
  ASSERT_TRUE(trained);
  const SvmModel good = *trained;
  ASSERT_TRUE(ValidateSvmModel(good));

  const auto broken = [&](auto edit) {
    SvmModel m = good;
    edit(m);
    return m;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<SvmModel> bad = {
      broken([](SvmModel& m) { m.num_classes = 4; }),
      broken([](SvmModel& m) { m.labels = {0, 0, 2}; }),
      broken([](SvmModel& m) { m.labels = {0, 1, 3}; }),
      broken([](SvmModel& m) { m.support_vectors.clear(); }),
      broken([](SvmModel& m) { m.support_vectors[1].pop_back(); }),
      broken([](SvmModel& m) { m.support_vectors[1][0] = -1.0f; }),
      broken([](SvmModel& m) { m.num_support_vectors[0] += 1; }),
      broken([](SvmModel& m) { m.coefficients.pop_back(); }),
      broken([](SvmModel& m) { m.coefficients[0].pop_back(); }),
      broken([=](SvmModel& m) { m.coefficients[1][0] = nan; }),
      broken([](SvmModel& m) { m.rho.pop_back(); }),
      broken([=](SvmModel& m) { m.rho[0] = nan; }),
      broken([](SvmModel& m) { m.prob_a.push_back(1.0); }),
      broken([=](SvmModel& m) { m.prob_b[2] = nan; }),
      broken([](SvmModel& m) { m.kernel.gammas.clear(); }),
      broken([](SvmModel& m) { m.kernel.weights = {2.0}; }),
      broken([](SvmModel& m) { m.kernel.block_sizes = {5}; }),
  };
  for (const auto& m : bad) EXPECT_EQ(ValidateSvmModel(m).error().code, ErrorCode::kInvalidArgument);

  std::vector<float> query = d.features[0];
  EXPECT_TRUE(PredictProbabilities(good, query));
  query.pop_back();
  EXPECT_EQ(PredictProbabilities(good, query).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PredictLabel(good, query).error().code, ErrorCode::kInvalidArgument);
  EXPECT_EQ(PredictDecisionValues(good, query).error().code, ErrorCode::kInvalidArgument);
  query = d.features[0];
  query[2] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(PredictProbabilities(good, query).error().code, ErrorCode::kInvalidArgument);
  // Shape errors are caught at prediction too, not only by ValidateSvmModel.
  EXPECT_EQ(PredictProbabilities(bad[6], d.features[0]).error().code, ErrorCode::kInvalidArgument);
}

// ---- Timings ------------------------------------------------------------------------------------

TEST_F(Classifier, TrainsWithCvAndPredictsWithALargeModel) {
  DataShape shape;  // 200 samples x 300 dims: 4 classes x 10 objects x 5 views
  shape.classes = 4;
  shape.objects_per_class = 10;
  shape.views_per_object = 5;
  shape.dims = 300;
  shape.concentration = 2;
  const Dataset d = MakeData(shape, 101, 102);
  ASSERT_EQ(d.features.size(), 200u);
  // CPU time (single-threaded here), so that other jobs on a loaded machine do not inflate it.
  const std::clock_t t0 = std::clock();
  auto trained = TrainSvmWithReport(d.features, d.labels, d.groups);
  const std::clock_t t1 = std::clock();
  ASSERT_TRUE(trained) << trained.error().message;
  const double train_ms = 1e3 * static_cast<double>(t1 - t0) / CLOCKS_PER_SEC;

  // Prediction against a model of 500 support vectors of 300 dims (a synthetic but valid model:
  // the cost does not depend on the coefficients).
  SvmModel big = trained->model;
  std::mt19937_64 rng(5);
  big.support_vectors.clear();
  for (int i = 0; i < 500; ++i) big.support_vectors.push_back(d.features[static_cast<std::size_t>(i) % 200]);
  big.num_support_vectors = {125, 125, 125, 125};
  for (auto& row : big.coefficients) {
    row.resize(500);
    for (double& c : row) c = Uniform(rng) - 0.5;
  }
  ASSERT_TRUE(ValidateSvmModel(big));
  constexpr int kQueries = 400;
  const std::clock_t t2 = std::clock();
  double checksum = 0.0;
  for (int q = 0; q < kQueries; ++q) {
    checksum += (*PredictProbabilities(big, d.features[static_cast<std::size_t>(q) % 200]))[0];
  }
  const std::clock_t t3 = std::clock();
  const double predict_us = 1e6 * static_cast<double>(t3 - t2) / CLOCKS_PER_SEC / kQueries;
  EXPECT_GT(checksum, 0.0);
  std::printf("[ timing ] TrainSvm, 200 x 300, 5 folds x 25 grid points: %.0f ms CPU (%zu SVs, CV %.3f)\n",
              train_ms, trained->model.support_vectors.size(),
              trained->report.grid[trained->report.chosen].mean_accuracy);
  std::printf("[ timing ] PredictProbabilities, 500 SVs x 300 dims: %.1f us CPU per sample\n", predict_us);
  RecordProperty("train_ms", std::to_string(train_ms));
  RecordProperty("predict_us", std::to_string(predict_us));
  // No time limit is asserted: speed belongs in benchmarks, and this machine is shared.
}

}  // namespace
}  // namespace gsh
