#include "gsh/evaluation.h"
#include "gsh/text.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <random>
#include <set>

#include <unistd.h>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "gsh/dataset.h"
#include "gsh/sampling.h"
#include "models/synthetic_dataset.h"
#include "support/expect_error.h"

namespace gsh {
namespace {

namespace fs = std::filesystem;
using namespace gsh::test;

// n objects per class for `classes` classes, group = object index.
std::vector<DatasetItem> Items(int classes, int per_class) {
  std::vector<DatasetItem> items;
  int group = 0;
  for (int c = 0; c < classes; ++c) {
    for (int i = 0; i < per_class; ++i) {
      DatasetItem item;
      item.path = fs::path("c").concat(std::to_string(c)) / fs::path("o").concat(std::to_string(i));
      item.label = c;
      item.group = group++;
      items.push_back(item);
    }
  }
  return items;
}

std::set<int> Groups(const std::vector<DatasetItem>& items) {
  std::set<int> groups;
  for (const DatasetItem& item : items) groups.insert(item.group);
  return groups;
}

TEST(SplitByInstanceTest, HalvesEachClassWithoutSharingObjects) {
  std::vector<DatasetItem> items = Items(3, 6);
  // Two files (views) of the same object must stay together.
  for (int c = 0; c < 3; ++c) items.push_back({.path = "extra", .label = c, .group = 6 * c});
  Result<InstanceSplit> split = SplitByInstance(items, 7);
  ASSERT_TRUE(split) << split.error().message;
  EXPECT_EQ(split->train.size() + split->test.size(), items.size());
  const std::set<int> train = Groups(split->train), test = Groups(split->test);
  for (int g : train) EXPECT_EQ(test.count(g), 0u) << "object " << g << " on both sides";
  for (int c = 0; c < 3; ++c) {
    int train_objects = 0, test_objects = 0;
    for (int g : train) train_objects += g / 6 == c ? 1 : 0;
    for (int g : test) test_objects += g / 6 == c ? 1 : 0;
    EXPECT_EQ(train_objects, 3);
    EXPECT_EQ(test_objects, 3);
  }
}

TEST(SplitByInstanceTest, OddCountsGiveTheExtraObjectToTest) {
  Result<InstanceSplit> split = SplitByInstance(Items(2, 5), 1);
  ASSERT_TRUE(split);
  EXPECT_EQ(split->train.size(), 4u);
  EXPECT_EQ(split->test.size(), 6u);
}

TEST(SplitByInstanceTest, DeterministicAndSeedDependent) {
  const std::vector<DatasetItem> items = Items(3, 10);
  const std::set<int> a = Groups(SplitByInstance(items, 1)->train);
  EXPECT_EQ(a, Groups(SplitByInstance(items, 1)->train));
  EXPECT_NE(a, Groups(SplitByInstance(items, 2)->train));
  EXPECT_NE(a, Groups(SplitByInstance(items, 3)->train));
}

TEST(SplitByInstanceTest, RejectsAGroupWithTwoLabels) {
  std::vector<DatasetItem> items = Items(2, 2);
  items[1].group = items[2].group;
  Result<InstanceSplit> split = SplitByInstance(items, 1);
  ASSERT_FALSE(split);
  EXPECT_EQ(split.error().code, ErrorCode::kInvalidArgument);
}

std::vector<Prediction> HandPredictions() {
  // true 0: 0 0 1; true 1: 1 1 1 2; true 2: 2 0, one failed.
  const int pairs[][2] = {{0, 0}, {0, 0}, {0, 1}, {1, 1}, {1, 1}, {1, 1}, {1, 2}, {2, 2}, {2, 0}, {2, -1}};
  std::vector<Prediction> predictions;
  for (const auto& p : pairs) {
    Prediction prediction;
    prediction.path = "x";
    prediction.true_label = p[0];
    prediction.predicted_label = p[1];
    prediction.score = 0.5;
    predictions.push_back(prediction);
  }
  return predictions;
}

TEST(ConfusionMatrixTest, CountsAccuracyAndRecallByHand) {
  Result<ConfusionMatrix> m = BuildConfusionMatrix({"a", "b", "c"}, HandPredictions());
  ASSERT_TRUE(m) << m.error().message;
  EXPECT_EQ(m->counts, (std::vector<std::vector<int>>{{2, 1, 0}, {0, 3, 1}, {1, 0, 1}}));
  EXPECT_EQ(m->failed, 1u);
  EXPECT_EQ(m->Total(), 9);
  EXPECT_EQ(m->Correct(), 6);
  EXPECT_DOUBLE_EQ(m->Accuracy(), 6.0 / 9.0);
  const std::vector<double> recall = m->Recall();
  ASSERT_EQ(recall.size(), 3u);
  EXPECT_DOUBLE_EQ(recall[0], 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(recall[1], 0.75);
  EXPECT_DOUBLE_EQ(recall[2], 0.5);
}

TEST(ConfusionMatrixTest, RejectsLabelsOutsideTheClasses) {
  std::vector<Prediction> predictions = HandPredictions();
  predictions[0].predicted_label = 3;
  Result<ConfusionMatrix> m = BuildConfusionMatrix({"a", "b", "c"}, predictions);
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().code, ErrorCode::kInvalidArgument);
}

TEST(ReportsTest, UnknownDetectionAucIsTheChanceAnUnknownSampleScoresAboveAKnownOne) {
  const auto with_scores = [](std::vector<double> scores) {
    std::vector<Prediction> out;
    for (double s : scores) out.push_back({.path = "x", .predicted_label = 0, .ood_score = s});
    return out;
  };
  EXPECT_DOUBLE_EQ(UnknownDetectionAuc(with_scores({0.1, 0.2}), with_scores({0.8, 0.9})), 1.0);
  EXPECT_DOUBLE_EQ(UnknownDetectionAuc(with_scores({0.8, 0.9}), with_scores({0.1, 0.2})), 0.0);
  // 0.5 beats 0.1 and 0.3, ties 0.5, loses to 0.9: (2 + 0.5) / 4; 0.95 beats all four.
  EXPECT_DOUBLE_EQ(UnknownDetectionAuc(with_scores({0.9, 0.1, 0.5, 0.3}), with_scores({0.5, 0.95})), (2.5 + 4.0) / 8.0);
  // Failed samples and samples without a score are left out; nothing left: NaN.
  std::vector<Prediction> unknown = with_scores({0.7});
  unknown.push_back({.path = "failed", .predicted_label = -1, .ood_score = 0.0});
  unknown.push_back({.path = "no calibration", .predicted_label = 1, .ood_score = -1.0});
  EXPECT_DOUBLE_EQ(UnknownDetectionAuc(with_scores({0.6, 0.8}), unknown), 0.5);
  EXPECT_TRUE(std::isnan(UnknownDetectionAuc(with_scores({0.6}), {})));
  EXPECT_TRUE(std::isnan(UnknownDetectionAuc({}, with_scores({0.6}))));
}

TEST(ReportsTest, PredictionsOfUnknownClassesNameTheirOwnClass) {
  std::vector<Prediction> p = {{.path = "torus/a.obj", .true_label = 0, .predicted_label = 1, .score = 0.5,
                                .ood_score = 0.99, .unknown = true}};
  EXPECT_EQ(PredictionsCsv(p, {"box", "sphere"}, std::vector<std::string>{"torus"}),
            "path,true_label,predicted_label,score,ood_score,unknown\ntorus/a.obj,torus,sphere,0.500000,0.990000,1\n");
  EXPECT_NE(PredictionsCsv(p, {"box", "sphere"}).find(",box,sphere,"), std::string::npos);
}

TEST(ReportsTest, SummaryJsonCsvAndSvg) {
  const ConfusionMatrix m = BuildConfusionMatrix({"alpha", "beta<&>", "gamma"}, HandPredictions()).value();
  const std::string json = SummaryJson(m, {{"model", JsonString("m\"1")}});
  for (const char* key : {"\"accuracy\": 0.666667", "\"per_class_recall\"", "\"confusion_matrix\"",
                          "\"classes\"", "\"counts\"", "\"samples\": 9", "\"failed\": 1", "\"alpha\": 0.666667",
                          "[2, 1, 0]", "\"model\": \"m\\\"1\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key << " missing from\n" << json;
  }
  const std::string csv = PredictionsCsv(HandPredictions(), m.classes);
  EXPECT_EQ(csv.rfind("path,true_label,predicted_label,score,ood_score,unknown\n", 0), 0u);
  EXPECT_NE(csv.find("x,alpha,beta<&>,0.500000,,0\n"), std::string::npos) << csv;  // no OOD score
  EXPECT_NE(csv.find("x,gamma,,,,\n"), std::string::npos) << csv;  // the failed one
  const std::string svg = ConfusionMatrixSvg(m, "test");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_NE(svg.find("alpha"), std::string::npos);
  EXPECT_NE(svg.find("beta&lt;&amp;&gt;"), std::string::npos);
  EXPECT_NE(svg.find("gamma"), std::string::npos);
  EXPECT_EQ(svg.find("beta<"), std::string::npos);
  EXPECT_NE(svg.find(">3</text>"), std::string::npos);  // a count in its cell
  const std::string table = ConfusionMatrixTable(m);
  EXPECT_NE(table.find("recall"), std::string::npos);
}

TEST(ProtocolTest, ViewsNamesAndSummary) {
  EXPECT_EQ(ParseProtocol("b").value(), Protocol::kB);
  EXPECT_EQ(ParseProtocol("d").value(), Protocol::kD);
  EXPECT_EQ(ViewsOf(Protocol::kD).train_views, ViewMode::kBoth);  // gsh-train's default
  EXPECT_EQ(ViewsOf(Protocol::kD).test_views, ViewMode::kPartial);
  EXPECT_FALSE(ParseProtocol("e"));
  const ProtocolViews b = ViewsOf(Protocol::kB);
  const std::vector<Viewpoint> all = PaperViewpoints();
  for (int v : b.train_viewpoints) EXPECT_EQ(all[static_cast<std::size_t>(v)].elevation_deg, 30.0f);
  for (int v : b.test_viewpoints) EXPECT_EQ(all[static_cast<std::size_t>(v)].elevation_deg, 60.0f);
  EXPECT_EQ(b.train_viewpoints.size(), 4u);
  EXPECT_EQ(ViewsOf(Protocol::kC).train_views, ViewMode::kComplete);
  EXPECT_EQ(ViewsOf(Protocol::kC).test_views, ViewMode::kPartial);

  ProtocolReport report;
  report.repeats = 2;
  report.seed = 1;
  auto run = [](DescriptorKind kind, int repeat, double accuracy, std::string error) {
    ProtocolRun r;
    r.descriptor = {kind};
    r.repeat = repeat;
    r.accuracy = accuracy;
    r.error = std::move(error);
    return r;
  };
  report.runs = {run(DescriptorKind::kGsh, 0, 0.5, ""), run(DescriptorKind::kGsh, 1, 0.7, ""),
                 run(DescriptorKind::kEsf, 0, 0.9, ""), run(DescriptorKind::kEsf, 1, 0.0, "failed")};
  report.rows = SummariseRuns({{DescriptorKind::kGsh}, {DescriptorKind::kEsf}}, report.runs);
  ASSERT_EQ(report.rows.size(), 2u);
  EXPECT_NEAR(report.rows[0].mean, 0.6, 1e-12);
  EXPECT_NEAR(report.rows[0].stddev, 0.1, 1e-12);
  EXPECT_EQ(report.rows[1].runs, 1);
  EXPECT_NEAR(report.rows[1].mean, 0.9, 1e-12);
  const std::string md = ProtocolMarkdown(report);
  EXPECT_NE(md.find("| gsh | 0.600 ± 0.100 | 2 |"), std::string::npos) << md;
  const std::string json = ProtocolJson(report);
  EXPECT_NE(json.find("\"mean_accuracy\": 0.600000"), std::string::npos) << json;
  EXPECT_NE(json.find("\"error\": \"failed\""), std::string::npos) << json;
}

TEST(ProtocolTest, RejectsClassesTooSmallToSplit) {
  TempDir dir;
  WriteDataset(dir.path(), 3, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  Result<ProtocolReport> report = RunProtocol(*dataset, {});
  ASSERT_FALSE(report);
  EXPECT_EQ(report.error().code, ErrorCode::kFailedPrecondition);
}

TEST(TrainOptionsTest, ViewpointIndexOutOfRangeIsRejected) {
  TempDir dir;
  WriteDataset(dir.path(), 2, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  TrainOptions options = SmallOptions();
  options.views = ViewMode::kPartial;
  options.viewpoints = {0, 8};
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  ASSERT_FALSE(bundle);
  EXPECT_EQ(bundle.error().code, ErrorCode::kInvalidArgument);
}

TEST(TrainOptionsTest, ViewElevationsSetTheViewsAndAreValidated) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 2, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  options.views = ViewMode::kBoth;
  options.view_elevations = {0.0f};  // 4 views (and the complete cloud) per mesh
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  for (const auto& [name, n] : bundle->summary.samples_per_class) EXPECT_EQ(n, 2 * 5) << name;
  EXPECT_EQ(bundle->summary.notes.at("view_elevations"), "0");

  options.viewpoints = {4};  // outside the 4 views of one elevation
  test::ExpectError(TrainModel(*dataset, options), ErrorCode::kInvalidArgument, "outside 0..3");
  options.viewpoints = {};
  options.view_elevations = {30.0f, 95.0f};
  test::ExpectError(TrainModel(*dataset, options), ErrorCode::kInvalidArgument, "95 outside (-90, 90)");
  options.view_elevations = {};
  test::ExpectError(TrainModel(*dataset, options), ErrorCode::kInvalidArgument, "view elevations");

  EvalOptions eval;
  eval.views = ViewMode::kPartial;
  eval.view_elevations = {-30.0f, 0.0f};
  eval.viewpoints = {1, 7};
  eval.threads = 1;
  Result<std::vector<Prediction>> views = EvaluateBundle(*bundle, {dataset->train[0]}, eval);
  ASSERT_TRUE(views) << views.error().message;
  ASSERT_EQ(views->size(), 2u);
  EXPECT_NE((*views)[1].path.find("#view7"), std::string::npos);
  eval.viewpoints = {8};
  test::ExpectError(EvaluateBundle(*bundle, {dataset->train[0]}, eval), ErrorCode::kInvalidArgument, "outside 0..7");
}

TEST(EvaluateBundleTest, EndToEndOnSyntheticShapesBeatsChance) {
  SilenceLibsvmOutput();
  TempDir train_dir, test_dir;
  WriteDataset(train_dir.path(), 4, 11);
  WriteDataset(test_dir.path(), 4, 99);
  fs::create_directories(test_dir.path() / "torus");  // a class the model does not know
  std::mt19937 rng(5);
  WriteObj(RandomShape(0, rng), test_dir.path() / "torus" / "t.obj");
  Result<Dataset> train = ScanDataset(train_dir.path());
  Result<Dataset> test = ScanDataset(test_dir.path());
  ASSERT_TRUE(train && test);

  const auto start = std::chrono::steady_clock::now();
  Result<ModelBundle> bundle = TrainModel(*train, SmallOptions());
  ASSERT_TRUE(bundle) << bundle.error().message;
  const ClassMapping mapping = MapToModelClasses(test->train, test->classes, bundle->classes);
  EXPECT_EQ(mapping.items.size(), 12u);
  EXPECT_EQ(mapping.unknown_items, 1u);
  EXPECT_EQ(mapping.unknown_classes, std::vector<std::string>{"torus"});
  EXPECT_EQ(mapping.unknown_names, std::vector<std::string>{"torus"});

  std::size_t calls = 0;
  EvalOptions eval;
  eval.num_points = 600;
  eval.threads = 2;
  Result<std::vector<Prediction>> predictions =
      EvaluateBundle(*bundle, mapping.items, eval, [&](const TrainingProgress&) { ++calls; });
  ASSERT_TRUE(predictions) << predictions.error().message;
  EXPECT_EQ(calls, 12u);
  ASSERT_EQ(predictions->size(), 12u);
  for (std::size_t i = 0; i < predictions->size(); ++i) EXPECT_EQ((*predictions)[i].item, i);  // one sample a file
  Result<ConfusionMatrix> matrix = BuildConfusionMatrix(bundle->classes, *predictions);
  ASSERT_TRUE(matrix);
  std::cout << "train + evaluate took "
            << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << " s\n"
            << ConfusionMatrixTable(*matrix);
  EXPECT_EQ(matrix->failed, 0u);
  EXPECT_GE(matrix->Accuracy(), 0.6);  // chance is 1/3
  for (const Prediction& p : *predictions) {
    if (p.predicted_label >= 0) {
      EXPECT_GT(p.score, 0.0);
    }
  }

  // Partial views: eight predictions per mesh, named by view.
  std::vector<DatasetItem> one = {mapping.items[0]};
  EvalOptions partial;
  partial.views = ViewMode::kPartial;
  partial.viewpoints = {4, 5};
  partial.threads = 1;
  Result<std::vector<Prediction>> views = EvaluateBundle(*bundle, one, partial);
  ASSERT_TRUE(views) << views.error().message;
  ASSERT_EQ(views->size(), 2u);
  EXPECT_NE((*views)[0].path.find("#view4"), std::string::npos);
  EXPECT_NE((*views)[1].path.find("#view5"), std::string::npos);

  std::vector<DatasetItem> bad = {mapping.items[0]};
  bad[0].label = 3;
  Result<std::vector<Prediction>> rejected = EvaluateBundle(*bundle, bad);
  ASSERT_FALSE(rejected);
  EXPECT_EQ(rejected.error().code, ErrorCode::kInvalidArgument);
}

TEST(DescriptorSetsTest, ParseNamesAndRejects) {
  Result<std::vector<DescriptorSet>> sets = ParseDescriptorSets("gsh,esf,gsh+esf");
  ASSERT_TRUE(sets) << sets.error().message;
  ASSERT_EQ(sets->size(), 3u);
  EXPECT_EQ((*sets)[2], (DescriptorSet{DescriptorKind::kGsh, DescriptorKind::kEsf}));
  EXPECT_EQ(DescriptorSetName((*sets)[2]), "gsh+esf");
  for (const char* bad : {"", "gsh,,esf", "gsh+gsh", "esf,esf", "gsh+sift"}) {
    Result<std::vector<DescriptorSet>> rejected = ParseDescriptorSets(bad);
    ASSERT_FALSE(rejected) << bad;
    EXPECT_EQ(rejected.error().code, ErrorCode::kInvalidArgument) << bad;
  }
}

// The protocol tests' usual options: ESF alone (no codebook, so quick), one repeat, SmallOptions'
// training.
ProtocolOptions SmallEsfProtocol() {
  ProtocolOptions options;
  options.descriptors = {{DescriptorKind::kEsf}};
  options.repeats = 1;
  options.train = SmallOptions();
  return options;
}

TEST(RunProtocolTest, SeveralProtocolsAndACombinedSetShareOnePreparation) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 37);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  ProtocolOptions options;
  options.descriptors = {{DescriptorKind::kBow}, {DescriptorKind::kBow, DescriptorKind::kEsf}};
  options.repeats = 1;
  options.train = SmallOptions();
  options.train.viewpoints = {1, 5};
  options.eval.viewpoints = {0, 6};
  const Protocol protocols[] = {Protocol::kA, Protocol::kB, Protocol::kD};
  Result<std::vector<ProtocolReport>> reports = RunProtocols(*dataset, protocols, options);
  ASSERT_TRUE(reports) << reports.error().message;
  ASSERT_EQ(reports->size(), 3u);
  EXPECT_EQ((*reports)[0].protocol, Protocol::kA);
  EXPECT_EQ((*reports)[1].protocol, Protocol::kB);
  EXPECT_EQ((*reports)[2].protocol, Protocol::kD);
  for (const ProtocolReport& report : *reports) {
    ASSERT_EQ(report.runs.size(), 2u);
    for (const ProtocolRun& run : report.runs) EXPECT_TRUE(run.error.empty()) << run.error;
    EXPECT_EQ(DescriptorSetName(report.rows[1].descriptor), "bow+esf");
    EXPECT_NE(ProtocolMarkdown(report).find("| bow+esf |"), std::string::npos) << ProtocolMarkdown(report);
  }
  // (a) tests the given views (2 x 2 test objects x 3 classes); (b) its own 4 elevation-60 views.
  EXPECT_EQ((*reports)[0].runs[0].samples + (*reports)[0].runs[0].failed, 2u * 6u);
  EXPECT_EQ((*reports)[1].runs[0].samples + (*reports)[1].runs[0].failed, 4u * 6u);
  EXPECT_EQ((*reports)[2].runs[0].samples + (*reports)[2].runs[0].failed, 2u * 6u);  // (d) tests views only
}

// Training views from one set of elevations and test views from another: each side gets its own
// views, and (b), which is defined on the paper's elevations 30 and 60, finds them where they are
// or says which is missing.
TEST(RunProtocolTest, TrainingAndTestViewsFromOtherElevations) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 41);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  ProtocolOptions options = SmallEsfProtocol();
  options.train.view_elevations = {60.0f, 0.0f, 30.0f};
  options.train.viewpoints = {4, 9};  // (0, 0) and (30, 90)
  options.eval.view_elevations = {-30.0f};
  options.eval.viewpoints = {2};
  const Protocol ad[] = {Protocol::kA, Protocol::kD};
  Result<std::vector<ProtocolReport>> reports = RunProtocols(*dataset, ad, options);
  ASSERT_TRUE(reports) << reports.error().message;
  for (const ProtocolReport& report : *reports) {
    ASSERT_EQ(report.runs.size(), 1u);
    EXPECT_TRUE(report.runs[0].error.empty()) << report.runs[0].error;
    EXPECT_EQ(report.runs[0].samples + report.runs[0].failed, 1u * 6u);  // one view of each test object
    EXPECT_NE(ProtocolMarkdown(report).find("views from elevations 60,0,30 (training) and -30 (test)"),
              std::string::npos)
        << ProtocolMarkdown(report);
    EXPECT_NE(ProtocolJson(report).find("\"view_elevations\": {\"train\": [60,0,30], \"test\": [-30]}"),
              std::string::npos)
        << ProtocolJson(report);
  }

  const Protocol b[] = {Protocol::kB};
  test::ExpectError(RunProtocols(*dataset, b, options), ErrorCode::kInvalidArgument,
                    "protocol (b) needs views at elevation 60 degrees");
  options.eval.view_elevations = {60.0f, 30.0f};  // (b)'s elevation-60 views are the first four here
  options.eval.viewpoints = {};
  reports = RunProtocols(*dataset, b, options);
  ASSERT_TRUE(reports) << reports.error().message;
  EXPECT_TRUE((*reports)[0].runs[0].error.empty()) << (*reports)[0].runs[0].error;
  EXPECT_EQ((*reports)[0].runs[0].samples + (*reports)[0].runs[0].failed, 4u * 6u);

  options.eval.view_elevations = {0.0f, 0.0f};
  test::ExpectError(RunProtocols(*dataset, b, options), ErrorCode::kInvalidArgument, "0 given twice");
}

// Clean test views from a camera the training set also holds are the training views themselves,
// prepared once and taken over; only the other cameras' views are rendered for the test. Either
// way every test view is the one its camera gives: the correct answers over {0, 60} are those
// over {0} (none shared) and over {60} (all shared) together, and {60, 30} answers as {30, 60}
// (the training set's own elevations, whose views the test then reads directly).
TEST(RunProtocolTest, CleanTestViewsSharedWithTrainingAreTheSameViews) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 43);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  ProtocolOptions options = SmallEsfProtocol();
  options.train.view_elevations = {30.0f, 60.0f};
  const Protocol d[] = {Protocol::kD};
  const auto correct = [&](std::vector<float> test_elevations) -> std::pair<long, std::size_t> {
    options.eval.view_elevations = std::move(test_elevations);
    Result<std::vector<ProtocolReport>> reports = RunProtocols(*dataset, d, options);
    EXPECT_TRUE(reports) << reports.error().message;
    if (!reports) return {-1, 0};
    const ProtocolRun& run = (*reports)[0].runs[0];
    EXPECT_TRUE(run.error.empty()) << run.error;
    EXPECT_EQ(run.failed, 0u);
    return {std::lround(run.accuracy * static_cast<double>(run.samples)), run.samples};
  };
  const auto level = correct({0.0f});
  const auto high = correct({60.0f});
  const auto both = correct({0.0f, 60.0f});
  EXPECT_EQ(level.second, 4u * 6u);
  EXPECT_EQ(both.second, level.second + high.second);
  EXPECT_EQ(both.first, level.first + high.first);
  EXPECT_LT(level.first, static_cast<long>(level.second)) << "every level view right: the check would not see a mix-up";
  EXPECT_EQ(correct({60.0f, 30.0f}), correct({30.0f, 60.0f}));
}

// The test views' visibility (EvalOptions::mesh_visibility) is the test's own: protocol (c)
// trains on complete clouds alone, so the training views' visibility changes nothing there, and
// the test views follow the test's setting alone.
TEST(RunProtocolTest, TheTestViewsVisibilityIsSetApartFromTheTrainingViews) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 59);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  const auto run = [&](Protocol protocol, bool train_mesh, bool test_mesh) {
    ProtocolOptions options = SmallEsfProtocol();
    options.train.mesh_visibility = train_mesh;
    options.eval.mesh_visibility = test_mesh;
    const Protocol protocols[] = {protocol};
    Result<std::vector<ProtocolReport>> reports = RunProtocols(*dataset, protocols, options);
    EXPECT_TRUE(reports) << reports.error().message;
    return reports ? (*reports)[0].runs[0] : ProtocolRun{};
  };
  const auto same = [](const ProtocolRun& a, const ProtocolRun& b) {
    return a.accuracy == b.accuracy && a.samples == b.samples && a.failed == b.failed;
  };
  const ProtocolRun c_hpr = run(Protocol::kC, false, false);
  EXPECT_EQ(c_hpr.samples + c_hpr.failed, 6u * 8u);
  EXPECT_TRUE(same(run(Protocol::kC, true, false), c_hpr));
  EXPECT_TRUE(same(run(Protocol::kC, false, true), run(Protocol::kC, true, true)));
}

TEST(RunProtocolTest, ProtocolCWithEsfRunsEveryRepeat) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 31);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  ProtocolOptions options = SmallEsfProtocol();
  options.protocol = Protocol::kC;
  options.repeats = 2;
  options.seed = 3;
  options.eval.viewpoints = {0, 6};  // two of the eight views keep the test short
  options.eval.threads = 2;
  const auto start = std::chrono::steady_clock::now();
  Result<ProtocolReport> report = RunProtocol(*dataset, options);
  ASSERT_TRUE(report) << report.error().message;
  std::cout << "protocol (c) took " << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()
            << " s\n" << ProtocolMarkdown(*report);
  ASSERT_EQ(report->runs.size(), 2u);
  for (const ProtocolRun& run : report->runs) {
    EXPECT_TRUE(run.error.empty()) << run.error;
    EXPECT_EQ(run.samples + run.failed, 6u * 2u);  // 2 test objects x 3 classes x 2 views
  }
  ASSERT_EQ(report->rows.size(), 1u);
  EXPECT_EQ(report->rows[0].runs, 2);
  EXPECT_GT(report->rows[0].mean, 0.0);
}

// A collection of point files: whole objects give their views as meshes do, so protocol (c) tests
// views of them; a view in the collection counts as its own complete cloud and view.
TEST(RunProtocolTest, ProtocolCOnPointFilesTestsTheViewsOfWholeObjects) {
  SilenceLibsvmOutput();
  TempDir dir;
  WritePointDataset(dir.path(), 4, 32, /*views=*/false);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  ProtocolOptions options = SmallEsfProtocol();
  options.protocol = Protocol::kC;
  options.eval.viewpoints = {0, 6};
  for (const PointFileMode mode : {PointFileMode::kAuto, PointFileMode::kAsIs}) {
    options.train.point_files = mode;
    Result<ProtocolReport> report = RunProtocol(*dataset, options);
    ASSERT_TRUE(report) << report.error().message;
    EXPECT_EQ(report->point_files, 12u);
    const bool whole = mode == PointFileMode::kAuto;
    EXPECT_EQ(report->whole_point_files, whole ? 12u : 0u);
    ASSERT_EQ(report->runs.size(), 1u);
    EXPECT_TRUE(report->runs[0].error.empty()) << report->runs[0].error;
    // 2 test objects x 3 classes, 2 views each, or each file once.
    EXPECT_EQ(report->runs[0].samples + report->runs[0].failed, whole ? 12u : 6u);
  }
}

}  // namespace
}  // namespace gsh
