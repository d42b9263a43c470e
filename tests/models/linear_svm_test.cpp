#include "gsh/linear_svm.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "support/expect_error.h"
#include "support/synthetic_histograms.h"

namespace gsh {
namespace {

using test::ExpectError;
using test_data::DataShape;
using test_data::HistogramSet;
using test_data::MakeData;

int ArgMax(const std::vector<double>& v) { return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin()); }

// Accuracy of PredictLabel on a set, and checks that the probabilities are a distribution whose
// arg max is the label.
double Accuracy(const SvmModel& model, const HistogramSet& set) {
  int correct = 0;
  for (std::size_t s = 0; s < set.features.size(); ++s) {
    auto label = PredictLabel(model, set.features[s]);
    auto p = PredictProbabilities(model, set.features[s]);
    EXPECT_TRUE(label && p);
    if (!label || !p) return 0.0;
    double sum = 0.0;
    for (double v : *p) {
      EXPECT_GE(v, 0.0);
      sum += v;
    }
    EXPECT_NEAR(sum, 1.0, 1e-9);
    correct += *label == set.labels[s] ? 1 : 0;
  }
  return static_cast<double>(correct) / static_cast<double>(set.features.size());
}

HistogramSet TestSet() {
  DataShape shape;
  shape.objects_per_class = 4;
  shape.first_group = 1000;
  return MakeData(shape, 3, 5);  // the training prototypes (seed 3), new objects
}

TEST(LinearSvm, LearnsSeparableHistogramsAndGeneralisesToUnseenObjects) {
  const HistogramSet train = MakeData({}, 3, 4);
  auto trained = TrainLinearSvmWithReport(train.features, train.labels, train.groups);
  ASSERT_TRUE(trained) << trained.error().message;
  const SvmModel& model = trained->model;
  ASSERT_TRUE(ValidateSvmModel(model)) << ValidateSvmModel(model).error().message;
  EXPECT_EQ(model.decision, SvmDecision::kOneVsRest);
  EXPECT_EQ(model.num_classes, 3);
  EXPECT_EQ(model.support_vectors.size(), train.features.size());  // fewer samples than landmarks
  EXPECT_EQ(model.coefficients.size(), 3u);
  EXPECT_EQ(model.rho.size(), 3u);
  const SvmTrainingReport& report = trained->report;
  EXPECT_EQ(report.folds, 5);
  ASSERT_EQ(report.grid.size(), 25u);
  const GridPointScore& chosen = report.grid[report.chosen];
  for (const auto& point : report.grid) EXPECT_LE(point.mean_accuracy, chosen.mean_accuracy);
  EXPECT_GE(chosen.mean_accuracy, 0.9);
  EXPECT_DOUBLE_EQ(model.kernel.gammas[0], report.base_gammas[0] * chosen.gamma_factor);
  EXPECT_GE(Accuracy(model, TestSet()), 0.9);
  auto decisions = PredictDecisionValues(model, train.features[0]);
  ASSERT_TRUE(decisions);
  EXPECT_EQ(decisions->size(), 3u);  // one per class, not per pair
  EXPECT_EQ(ArgMax(*decisions), *PredictLabel(model, train.features[0]));
}

// The exact path and the linear one on the same data: the same question answered as well.
TEST(LinearSvm, FewLandmarksAnswerAsWellAsTheExactKernel) {
  DataShape shape;
  shape.classes = 4;
  shape.objects_per_class = 8;
  shape.concentration = 4;  // noisier views: not every model gets everything right
  const HistogramSet train = MakeData(shape, 9, 10);
  shape.objects_per_class = 6;
  shape.first_group = 1000;
  const HistogramSet test = MakeData(shape, 9, 11);
  SilenceLibsvmOutput();
  auto exact = TrainSvm(train.features, train.labels, train.groups);
  ASSERT_TRUE(exact) << exact.error().message;
  LinearSvmParams linear;
  linear.landmarks = 40;  // of 160 samples
  auto approx = TrainLinearSvmWithReport(train.features, train.labels, train.groups, {}, linear);
  ASSERT_TRUE(approx) << approx.error().message;
  ASSERT_EQ(approx->model.support_vectors.size(), 40u);
  int previous = 0;
  for (std::size_t c = 0; c < 4; ++c) {
    EXPECT_GE(approx->model.num_support_vectors[c], 1);
    previous += approx->model.num_support_vectors[c];
  }
  EXPECT_EQ(previous, 40);
  const double exact_accuracy = Accuracy(*exact, test);
  const double linear_accuracy = Accuracy(approx->model, test);
  EXPECT_GE(linear_accuracy, 0.8);
  EXPECT_GE(linear_accuracy, exact_accuracy - 0.05) << "exact " << exact_accuracy;
}

TEST(LinearSvm, TheSearchOnASubsetOfObjectsStillChoosesWell) {
  const HistogramSet train = MakeData({}, 3, 4);  // 90 samples, 18 objects
  LinearSvmParams linear;
  linear.search_samples = 45;
  auto trained = TrainLinearSvmWithReport(train.features, train.labels, train.groups, {}, linear);
  ASSERT_TRUE(trained) << trained.error().message;
  EXPECT_EQ(trained->report.fold_of_sample.size(), train.features.size());
  EXPECT_GE(Accuracy(trained->model, TestSet()), 0.9);
}

TEST(LinearSvm, SameSeedGivesTheSameModelWhateverTheThreadCount) {
  const HistogramSet train = MakeData({}, 3, 4);
  LinearSvmParams linear;
  linear.landmarks = 30;
  SvmTrainParams one, two;
  one.threads = 1;
  two.threads = 2;
  auto a = TrainLinearSvmWithReport(train.features, train.labels, train.groups, one, linear);
  auto b = TrainLinearSvmWithReport(train.features, train.labels, train.groups, two, linear);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->model.support_vectors, b->model.support_vectors);
  EXPECT_EQ(a->model.coefficients, b->model.coefficients);
  EXPECT_EQ(a->model.rho, b->model.rho);
  EXPECT_EQ(a->model.prob_a, b->model.prob_a);
  SvmTrainParams other_seed;
  other_seed.seed = 2;
  auto c = TrainLinearSvmWithReport(train.features, train.labels, train.groups, other_seed, linear);
  ASSERT_TRUE(c);
  EXPECT_NE(c->model.support_vectors, a->model.support_vectors);  // other landmarks
}

TEST(LinearSvm, TheWeightGridDiscountsANoiseBlock) {
  // Block 1 carries the classes, noisily; block 2 is the same noise for every class.
  DataShape shape;
  shape.dims = 16;
  shape.concentration = 1;
  shape.instance_spread = 0.8;
  HistogramSet train = MakeData(shape, 31, 32);
  std::mt19937_64 rng(33);
  for (auto& f : train.features) {
    for (int i = 0; i < 16; ++i) f.push_back(static_cast<float>(test_data::GammaInt(rng, 1)) / 16.0f);
  }
  SvmTrainParams params;
  params.kernel.block_sizes = {16, 16};
  params.c_grid = {1.0, 10.0};
  params.gamma_factor_grid = {1.0};
  params.weight_grid = {{1.0, 1.0}, {4.0, 1.0}, {1.0, 4.0}};
  auto trained = TrainLinearSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(trained) << trained.error().message;
  ASSERT_EQ(trained->report.grid.size(), 6u);
  const GridPointScore& best = trained->report.grid[trained->report.chosen];
  EXPECT_NEAR(best.weights[0], 0.8, 1e-12) << "CV should favour the informative block";
  EXPECT_EQ(trained->model.kernel.weights, best.weights);
  EXPECT_GT(best.mean_accuracy, trained->report.grid[4].mean_accuracy);  // {1, 4}, C = 1
  params.weight_grid = {{1.0}};
  ExpectError(TrainLinearSvmWithReport(train.features, train.labels, train.groups, params), ErrorCode::kInvalidArgument,
              "one weight per block");
}

TEST(LinearSvm, ProbabilitiesFromDecisionValuesAreThePredictedOnes) {
  DataShape shape;
  shape.concentration = 3;
  const HistogramSet train = MakeData(shape, 3, 4);
  SvmTrainParams params;
  params.c_grid = {1.0};
  params.gamma_factor_grid = {1.0};
  auto trained = TrainLinearSvmWithReport(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(trained) << trained.error().message;
  const HistogramSet test = TestSet();
  for (std::size_t s = 0; s < test.features.size(); ++s) {
    const auto f = PredictDecisionValues(trained->model, test.features[s]);
    const auto want = PredictProbabilities(trained->model, test.features[s]);
    ASSERT_TRUE(f && want);
    ASSERT_EQ(f->size(), static_cast<std::size_t>(trained->model.num_classes));
    const auto got = ProbabilitiesFromDecisions(trained->model, *f);
    ASSERT_TRUE(got) << got.error().message;
    for (std::size_t c = 0; c < want->size(); ++c) EXPECT_DOUBLE_EQ((*got)[c], (*want)[c]);
  }
  // The held-out decision values, K per sample in input order, are what each class's sigmoid was
  // fitted on.
  const auto k = static_cast<std::size_t>(trained->model.num_classes);
  ASSERT_EQ(trained->held_out_decisions.size(), train.features.size() * k);
  for (std::size_t c = 0; c < k; ++c) {
    std::vector<double> f;
    std::vector<char> positive;
    for (std::size_t s = 0; s < train.features.size(); ++s) {
      f.push_back(trained->held_out_decisions[s * k + c]);
      positive.push_back(train.labels[s] == static_cast<int>(c) ? 1 : 0);
    }
    const PlattSigmoid sigmoid = FitPlattSigmoid(f, positive);
    EXPECT_EQ(sigmoid.a, trained->model.prob_a[c]);
    EXPECT_EQ(sigmoid.b, trained->model.prob_b[c]);
  }
}

TEST(LinearSvm, ModelValidationKnowsTheOneVsRestLayout) {
  const HistogramSet train = MakeData({}, 3, 4);
  auto trained = TrainLinearSvmWithReport(train.features, train.labels, train.groups);
  ASSERT_TRUE(trained);
  SvmModel m = trained->model;
  m.coefficients.pop_back();  // K-1 rows: a one-vs-one shape
  ExpectError(ValidateSvmModel(m), ErrorCode::kInvalidArgument, "K coefficient rows");
  m = trained->model;
  m.rho.resize(3 * 2 / 2 + 1);
  EXPECT_FALSE(ValidateSvmModel(m));
  m = trained->model;
  m.decision = static_cast<SvmDecision>(7);
  EXPECT_FALSE(ValidateSvmModel(m));
  m = trained->model;
  m.coefficients[1][0] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(ValidateSvmModel(m));
  ExpectError(PredictLabel(trained->model, std::vector<float>(5, 0.1f)), ErrorCode::kInvalidArgument, "entries");
}

TEST(LinearSvm, TrainingErrors) {
  const HistogramSet train = MakeData({}, 3, 4);
  LinearSvmParams bad;
  bad.landmarks = 0;
  ExpectError(TrainLinearSvmWithReport(train.features, train.labels, train.groups, {}, bad), ErrorCode::kInvalidArgument,
              "landmark");
  bad = {};
  bad.tolerance = 0.0;
  ExpectError(TrainLinearSvmWithReport(train.features, train.labels, train.groups, {}, bad), ErrorCode::kInvalidArgument);
  SvmTrainParams params;
  params.c_grid = {};
  ExpectError(TrainLinearSvmWithReport(train.features, train.labels, train.groups, params), ErrorCode::kInvalidArgument);
  std::vector<int> short_labels(train.labels.begin(), train.labels.end() - 1);
  ExpectError(TrainLinearSvmWithReport(train.features, short_labels, train.groups), ErrorCode::kInvalidArgument);
  std::vector<int> one_class(train.labels.size(), 0);
  ExpectError(TrainLinearSvmWithReport(train.features, one_class, train.groups), ErrorCode::kFailedPrecondition);
  ExpectError(TrainLinearSvmWithReport(train.features, train.labels, std::vector<int>(train.labels.begin(), train.labels.end())),
              ErrorCode::kFailedPrecondition);
  auto with_nan = train.features;
  with_nan[4][2] = std::numeric_limits<float>::quiet_NaN();
  ExpectError(TrainLinearSvmWithReport(with_nan, train.labels, train.groups), ErrorCode::kInvalidArgument);
  auto constant = train.features;
  for (auto& f : constant) std::fill(f.begin(), f.end(), 0.25f);
  ExpectError(TrainLinearSvmWithReport(constant, train.labels, train.groups), ErrorCode::kFailedPrecondition, "same values");
  ExpectError(TrainLinearSvmWithReport({}, {}, {}), ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace gsh
