#include "gsh/training.h"
#include "gsh/classify.h"
#include "pipeline_flags.h"
#include "training_internal.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <tuple>

#include <unistd.h>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "gsh/dataset.h"
#include "gsh/feature_cache.h"
#include "gsh/sampling.h"
#include "models/synthetic_dataset.h"

namespace gsh {
namespace {

namespace fs = std::filesystem;
using namespace gsh::test;

std::vector<float> Features(const ModelBundle& bundle, const Cloud& cloud) {
  std::vector<float> features;
  for (DescriptorKind kind : bundle.descriptors) {
    Result<Descriptor> d = ComputeDescriptor(cloud, kind, bundle.codebook ? &*bundle.codebook : nullptr, bundle.pipeline);
    EXPECT_TRUE(d) << d.error().message;
    if (d) features.insert(features.end(), d->values.begin(), d->values.end());
  }
  return features;
}

TEST(ScanDatasetTest, MissingDirectoryIsNotFound) {
  Result<Dataset> d = ScanDataset("/nonexistent/gsh/data");
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, ErrorCode::kNotFound);
}

TEST(ScanDatasetTest, NoClassFoldersIsAnError) {
  TempDir dir;
  std::ofstream(dir.path() / "stray.obj") << "v 0 0 0\n";
  Result<Dataset> d = ScanDataset(dir.path());
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(d.error().message.find("no class folders"), std::string::npos);
}

TEST(ScanDatasetTest, EmptyClassIsNamed) {
  TempDir dir;
  WriteDataset(dir.path(), 1, 1);
  fs::create_directories(dir.path() / "empty");
  std::ofstream(dir.path() / "empty" / "readme.md") << "not a cloud\n";
  Result<Dataset> d = ScanDataset(dir.path());
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(d.error().message.find("empty"), std::string::npos) << d.error().message;
}

TEST(ScanDatasetTest, SortedClassesSymlinksAndGroups) {
  TempDir dir, elsewhere;
  WriteDataset(dir.path(), 2, 2);
  WriteDataset(elsewhere.path(), 1, 3);
  fs::create_directory_symlink(elsewhere.path() / "box", dir.path() / "abox");
  Result<Dataset> d = ScanDataset(dir.path());
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_EQ(d->classes, (std::vector<std::string>{"abox", "box", "cylinder", "sphere"}));
  ASSERT_EQ(d->train.size(), 7u);
  EXPECT_FALSE(d->modelnet_layout);
  EXPECT_TRUE(d->test.empty());
  for (std::size_t i = 0; i < d->train.size(); ++i) {
    EXPECT_EQ(d->train[i].group, static_cast<int>(i));
    EXPECT_TRUE(d->train[i].is_mesh);
  }
  EXPECT_EQ(d->train[0].label, 0);
  EXPECT_EQ(d->train[1].label, 1);
  EXPECT_EQ(d->train[6].label, 3);
}

TEST(ScanDatasetTest, ModelNetLayoutUsesTrainAndKeepsTest) {
  TempDir dir;
  std::mt19937 rng(4);
  for (int c = 0; c < 2; ++c) {
    const fs::path base = dir.path() / kClasses[static_cast<std::size_t>(c)];
    fs::create_directories(base / "train");
    fs::create_directories(base / "test");
    for (int i = 0; i < 3; ++i) WriteObj(RandomShape(c, rng), base / "train" / (std::to_string(i) + "t.obj"));
    WriteObj(RandomShape(c, rng), base / "test" / "x.obj");
  }
  Result<Dataset> d = ScanDataset(dir.path());
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_TRUE(d->modelnet_layout);
  EXPECT_EQ(d->train.size(), 6u);
  ASSERT_EQ(d->test.size(), 2u);
  for (const DatasetItem& item : d->train) EXPECT_EQ(item.path.parent_path().filename(), "train");
  EXPECT_EQ(d->test[1].label, 1);
}

TEST(ParseTest, DescriptorListsAndViews) {
  auto kinds = ParseDescriptorList("gsh,esf");
  ASSERT_TRUE(kinds);
  EXPECT_EQ(*kinds, (std::vector<DescriptorKind>{DescriptorKind::kGsh, DescriptorKind::kEsf}));
  EXPECT_FALSE(ParseDescriptorList("gsh,,esf"));
  EXPECT_FALSE(ParseDescriptorList("gsh,gsh"));
  EXPECT_FALSE(ParseDescriptorList("sift"));
  EXPECT_EQ(ParseViewMode("partial").value(), ViewMode::kPartial);
  EXPECT_FALSE(ParseViewMode("some"));
  for (PointFileMode mode : {PointFileMode::kAsIs, PointFileMode::kComplete, PointFileMode::kAuto}) {
    EXPECT_EQ(ParsePointFileMode(PointFileModeName(mode)).value(), mode);
  }
  EXPECT_FALSE(ParsePointFileMode("whole"));
}

TEST(ResolvePointFilesTest, AutoTellsWholeObjectsFromViewsAndLeavesMeshesAlone) {
  TempDir dir;
  WritePointDataset(dir.path(), 2, 3, /*views=*/true);
  WriteObj(Box({1.0f, 0.7f, 0.5f}), dir.path() / "box" / "mesh.obj");
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  ASSERT_EQ(dataset->train.size(), 13u);
  std::vector<DatasetItem> items = dataset->train;
  EXPECT_EQ(ResolvePointFiles(items, PointFileMode::kAuto, 2), 6u);
  for (const DatasetItem& item : items) {
    const bool view = item.path.stem().string().ends_with("_view");
    EXPECT_EQ(item.complete_points, !item.is_mesh && !view) << item.path;
  }
  EXPECT_EQ(ResolvePointFiles(items, PointFileMode::kAsIs, 2), 0u);
  for (const DatasetItem& item : items) EXPECT_FALSE(item.complete_points) << item.path;
  EXPECT_EQ(ResolvePointFiles(items, PointFileMode::kComplete, 2), 12u);
  for (const DatasetItem& item : items) EXPECT_EQ(item.complete_points, !item.is_mesh) << item.path;
  // The verdicts are kept in the feature cache: a second run reads all 12 instead of testing.
  TempDir cache_dir;
  const FeatureCache cache(cache_dir.path());
  std::vector<DatasetItem> first = dataset->train, second = dataset->train;
  EXPECT_EQ(ResolvePointFiles(first, PointFileMode::kAuto, 2, cache), 6u);
  EXPECT_EQ(cache.hits(), 0u);
  EXPECT_EQ(ResolvePointFiles(second, PointFileMode::kAuto, 2, cache), 6u);
  EXPECT_EQ(cache.hits(), 12u);
  for (std::size_t i = 0; i < first.size(); ++i) EXPECT_EQ(first[i].complete_points, second[i].complete_points);
  // A file that cannot be read stays as it is (and fails later as a sample).
  std::vector<DatasetItem> missing{{dir.path() / "box" / "gone.xyz", 0, 0, false}};
  EXPECT_EQ(ResolvePointFiles(missing, PointFileMode::kAuto, 1), 0u);
}

TEST(MakeSamplesTest, ACompletePointFileGivesTheSamplesOfAMesh) {
  TempDir dir;
  WritePointDataset(dir.path(), 1, 4, /*views=*/false, /*points=*/9000);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  DatasetItem item = dataset->train.front();
  TrainOptions options = SmallOptions();
  options.views = ViewMode::kBoth;
  options.view_params.sensor_frame = false;
  EXPECT_EQ(models_detail::SlotsPerObject(item, options), 1u);  // not resolved: as it is
  EXPECT_TRUE(models_detail::SlotIsView(item, options, 0));       // a point file as it is: a view
  item.complete_points = true;
  ASSERT_EQ(models_detail::SlotsPerObject(item, options), 9u);
  EXPECT_FALSE(models_detail::SlotIsView(item, options, 0));  // the complete cloud, then its views
  for (std::size_t v = 1; v < 9; ++v) EXPECT_TRUE(models_detail::SlotIsView(item, options, v)) << v;
  options.views = ViewMode::kPartial;
  EXPECT_TRUE(models_detail::SlotIsView(item, options, 0));
  options.views = ViewMode::kBoth;
  const std::vector<models_detail::Slot> slots = models_detail::MakeSamples(item, 0, options);
  ASSERT_EQ(slots.size(), 9u);
  ASSERT_TRUE(slots[0].cloud) << slots[0].cloud.error().message;
  EXPECT_EQ(slots[0].cloud->size(), kDenseViewSamples);  // a random subset of the file's 9000
  std::set<std::tuple<float, float, float>> points;
  for (const auto& p : slots[0].cloud->points) points.emplace(p.x(), p.y(), p.z());
  for (std::size_t v = 1; v < slots.size(); ++v) {
    ASSERT_TRUE(slots[v].cloud) << slots[v].cloud.error().message;
    std::size_t found = 0;
    for (const auto& p : slots[v].cloud->points) found += points.count({p.x(), p.y(), p.z()});
    EXPECT_EQ(found, slots[v].cloud->size()) << "view " << v;
    EXPECT_LT(slots[v].cloud->size(), slots[0].cloud->size() * 3 / 4) << "view " << v;
  }
  options.views = ViewMode::kComplete;  // no views asked for: the file as it is
  EXPECT_EQ(models_detail::SlotsPerObject(item, options), 1u);
  EXPECT_FALSE(models_detail::SlotIsView(item, options, 0));  // taken for a whole object
  EXPECT_EQ(models_detail::MakeSamples(item, 0, options).front().cloud->size(), 9000u);
}

TEST(MakeSamplesTest, ViewsAreSubsetsOfTheCompleteSamplingAsInThePaper) {
  // Sec. V.A: a partial view is "a subset of points of the complete model that are visible".
  // With the shared sampling every view's points (translated back from the camera frame) are
  // points of the complete cloud; with the separate one (models made before) they are not.
  TempDir dir;
  WriteDataset(dir.path(), 1, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.views = ViewMode::kBoth;
  options.view_params.sensor_frame = false;  // the views stay in the mesh's frame
  for (const bool shared : {true, false}) {
    options.shared_sampling = shared;
    const std::vector<models_detail::Slot> slots = models_detail::MakeSamples(dataset->train.front(), 0, options);
    ASSERT_EQ(slots.size(), 9u);
    ASSERT_TRUE(slots[0].cloud) << slots[0].cloud.error().message;
    const Cloud& complete = *slots[0].cloud;
    EXPECT_EQ(complete.size(), shared ? kDenseViewSamples : options.num_points);
    std::set<std::tuple<float, float, float>> points;
    for (const auto& p : complete.points) points.emplace(p.x(), p.y(), p.z());
    for (std::size_t v = 1; v < slots.size(); ++v) {
      ASSERT_TRUE(slots[v].cloud) << slots[v].cloud.error().message;
      std::size_t found = 0;
      for (const auto& p : slots[v].cloud->points) found += points.count({p.x(), p.y(), p.z()});
      if (shared) {
        EXPECT_EQ(found, slots[v].cloud->size()) << "view " << v;
        EXPECT_LT(slots[v].cloud->size(), complete.size() * 3 / 4) << "view " << v;
      } else {
        EXPECT_EQ(found, 0u) << "view " << v;
      }
    }
  }
}

// --visibility mesh: a mesh's views are the samples its own depth buffer shows (MeshVisibility),
// still subsets of the one sampling, and the feature cache keeps them apart from HPR's.
TEST(MakeSamplesTest, MeshVisibilityViewsAreWhatTheMeshShows) {
  TempDir dir;
  WriteDataset(dir.path(), 1, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  const DatasetItem& item = dataset->train.front();
  TrainOptions options = SmallOptions();
  options.views = ViewMode::kBoth;
  options.mesh_visibility = true;
  const std::vector<models_detail::Slot> slots = models_detail::MakeSamples(item, 0, options);
  ASSERT_EQ(slots.size(), 9u);
  const models_detail::DenseObject object =
      models_detail::DenseObjectCloud(item, options.seed, options.num_points, options.view_params);
  ASSERT_TRUE(object.cloud && object.mesh);
  ASSERT_TRUE(slots[0].cloud);
  EXPECT_EQ(slots[0].cloud->points, object.cloud->points);
  TrainOptions hpr = options;
  hpr.mesh_visibility = false;
  const std::vector<models_detail::Slot> hpr_slots = models_detail::MakeSamples(item, 0, hpr);
  int differ = 0;
  for (std::size_t v = 1; v < slots.size(); ++v) {
    ASSERT_TRUE(slots[v].cloud) << slots[v].cloud.error().message;
    auto expected = RenderPartialView(*object.cloud, *object.mesh, PaperViewpoints()[v - 1],
                                      models_detail::NoiseSeeded(options.view_params, options.seed, v));
    ASSERT_TRUE(expected) << expected.error().message;
    EXPECT_EQ(slots[v].cloud->points, expected->points) << "view " << v;
    ASSERT_TRUE(hpr_slots[v].cloud);
    differ += slots[v].cloud->points != hpr_slots[v].cloud->points ? 1 : 0;
  }
  EXPECT_GT(differ, 0);
  // A point file has no mesh: HPR, whatever the option.
  const models_detail::DenseObject points{object.cloud, options.view_params, std::nullopt};
  auto by_hpr = models_detail::RenderObjectView(points, PaperViewpoints()[0], options.view_params, true);
  auto expected = RenderPartialView(*object.cloud, PaperViewpoints()[0], options.view_params);
  ASSERT_TRUE(by_hpr && expected);
  EXPECT_EQ(by_hpr->points, expected->points);
}

// --view-occlusion: each training view's occluded fraction drawn in [0, M] from its own seed, on a
// generator of its own (noise and holes as without it), so views lose points, and differently.
TEST(MakeSamplesTest, OccludedViewsDrawTheirFractionPerView) {
  std::vector<float> drawn;
  for (std::size_t slot = 1; slot <= 16; ++slot) {
    const ViewParams plain = models_detail::NoiseSeeded(SensorFrameViews(), 7, slot, 0.02f, 0.3f);
    const ViewParams occluded = models_detail::NoiseSeeded(SensorFrameViews(), 7, slot, 0.02f, 0.3f, 0.5f);
    EXPECT_EQ(plain.occlusion, 0.0f);
    EXPECT_EQ(occluded.depth_noise, plain.depth_noise) << "the noise drawn stays";
    EXPECT_EQ(occluded.holes, plain.holes) << "the holes drawn stay";
    EXPECT_GE(occluded.occlusion, 0.0f);
    EXPECT_LE(occluded.occlusion, 0.5f);
    drawn.push_back(occluded.occlusion);
  }
  std::ranges::sort(drawn);
  EXPECT_LT(drawn.front(), 0.15f);
  EXPECT_GT(drawn.back(), 0.35f) << "spread over the range";
  TempDir dir;
  WriteDataset(dir.path(), 1, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.views = ViewMode::kPartial;
  const std::vector<models_detail::Slot> whole = models_detail::MakeSamples(dataset->train.front(), 0, options);
  options.view_occlusion = 0.5f;
  const std::vector<models_detail::Slot> occluded = models_detail::MakeSamples(dataset->train.front(), 0, options);
  ASSERT_EQ(occluded.size(), whole.size());
  std::size_t smaller = 0;
  for (std::size_t v = 0; v < whole.size(); ++v) {
    ASSERT_TRUE(whole[v].cloud && occluded[v].cloud);
    EXPECT_LE(occluded[v].cloud->size(), whole[v].cloud->size());
    smaller += occluded[v].cloud->size() < whole[v].cloud->size() ? 1 : 0;
  }
  EXPECT_GT(smaller, whole.size() / 2);
  options.view_occlusion = 0.8f;
  Result<ModelBundle> refused = TrainModel(*dataset, options);
  ASSERT_FALSE(refused);
  EXPECT_NE(refused.error().message.find("view_occlusion"), std::string::npos) << refused.error().message;
}

TEST(SelectWeightsOnViewsTest, PicksTheBlockThatCarriesOverToViews) {
  // Two kernel blocks of 4 bins. Block 0 shows the class in complete clouds and views alike;
  // block 1 shows it in complete clouds only and is noise in views. Cross-validation on the
  // complete clouds cannot tell them apart; the views can.
  SilenceLibsvmOutput();
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> noise(0.0f, 0.3f);
  const auto block = [&](int hot) {
    std::vector<float> b(4);
    for (float& x : b) x = noise(rng);
    if (hot >= 0) b[static_cast<std::size_t>(hot)] += 1.0f;
    return b;
  };
  std::vector<std::vector<float>> features, views;
  std::vector<int> labels, groups, view_labels, view_groups;
  for (int object = 0; object < 18; ++object) {
    const int c = object % 3;
    std::vector<float> f = block(c), g = block(c);
    f.insert(f.end(), g.begin(), g.end());
    features.push_back(f);
    labels.push_back(c);
    groups.push_back(object);
    for (int v = 0; v < 3; ++v) {
      std::vector<float> a = block(c), b = block(static_cast<int>(rng() % 4));
      a.insert(a.end(), b.begin(), b.end());
      views.push_back(a);
      view_labels.push_back(c);
      view_groups.push_back(object);
    }
  }
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kBow, DescriptorKind::kBow};  // two blocks (lengths from the kernel)
  options.svm.kernel.block_sizes = {4, 4};
  Result<std::vector<double>> weights =
      models_detail::SelectWeightsOnViews(features, labels, groups, views, view_labels, view_groups, options, nullptr, 1);
  ASSERT_TRUE(weights) << weights.error().message;
  ASSERT_EQ(weights->size(), 2u);
  EXPECT_GT((*weights)[0], (*weights)[1]);
  EXPECT_FALSE(models_detail::SelectWeightsOnViews(features, labels, groups, {}, {}, {}, options, nullptr, 1));
}

TEST(SelectWeightsOnViewsTest, TheTrainerChoosesOneWeightVectorFromTheViews) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 13);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kBow, DescriptorKind::kEsf};
  options.select_weights_on_views = true;
  std::vector<std::string> steps;
  Result<ModelBundle> bundle = TrainModel(*dataset, options, [&](const TrainingProgress& p) {
    if (steps.empty() || steps.back() != p.step) steps.emplace_back(p.step);
  });
  ASSERT_TRUE(bundle) << bundle.error().message;
  EXPECT_NE(std::find(steps.begin(), steps.end(), "views for the kernel weights"), steps.end());
  // One of DefaultWeightGrid(2)'s vectors, normalised: 0.5/0.5, 0.8/0.2 or 0.2/0.8.
  const std::vector<double>& w = bundle->svm.kernel.weights;
  ASSERT_EQ(w.size(), 2u);
  EXPECT_TRUE(std::abs(w[0] - 0.5) < 1e-9 || std::abs(w[0] - 0.8) < 1e-9 || std::abs(w[0] - 0.2) < 1e-9) << w[0];
}

TEST(OodTest, ScoresAreRanksAmongHeldOutSamples) {
  // A bundle made before the combined score: the similarity's rank, the confidence unused.
  const OodCalibration calibration{3, {0.1f, 0.2f, 0.3f, 0.4f}, 0.95, {}, {}};
  EXPECT_EQ(OodScore(calibration, 0.5, 0.1), 0.0);   // more typical than every held-out sample
  EXPECT_EQ(OodScore(calibration, 0.25, 0.9), 0.5);  // two of four are more typical
  EXPECT_EQ(OodScore(calibration, 0.3, 0.5), 0.25);  // ties count as typical as this one
  EXPECT_EQ(OodScore(calibration, 0.0, 1.0), 1.0);   // less typical than all
  EXPECT_EQ(OodAtypicality(calibration, 0.25, 0.5), 0.0);
}

TEST(OodTest, TheCombinedScoreRanksTheSumOfBothRanks) {
  // Four held-out samples (similarity, confidence): (0.1, 0.9), (0.2, 0.6), (0.3, 0.7), (0.4, 0.8).
  OodCalibration c{3, {0.1f, 0.2f, 0.3f, 0.4f}, 0.95, {0.6f, 0.7f, 0.8f, 0.9f}, {}};
  // Their atypicalities: 3/4 + 0, 2/4 + 3/4, 1/4 + 2/4, 0 + 1/4.
  EXPECT_DOUBLE_EQ(OodAtypicality(c, 0.1, 0.9), 0.75);
  EXPECT_DOUBLE_EQ(OodAtypicality(c, 0.2, 0.6), 1.25);
  EXPECT_DOUBLE_EQ(OodAtypicality(c, 0.3, 0.7), 0.75);
  EXPECT_DOUBLE_EQ(OodAtypicality(c, 0.4, 0.8), 0.25);
  c.held_out_atypicality = {0.25f, 0.75f, 0.75f, 1.25f};
  EXPECT_EQ(OodScore(c, 0.5, 0.95), 0.0);  // more similar and more confident than all
  EXPECT_EQ(OodScore(c, 0.0, 0.5), 1.0);   // less of both than all: 2 > 1.25
  // As similar as the most similar sample but unsure (every sample more confident): 0 + 1 = 1,
  // above three of the four. The similarity alone would have called it typical (score 0).
  EXPECT_EQ(OodScore(c, 0.4, 0.5), 0.75);
  EXPECT_EQ(OodScore(OodCalibration{3, c.held_out, 0.95, {}, {}}, 0.4, 0.5), 0.0);
  EXPECT_EQ(OodScore(c, 0.3, 0.7), 0.25);  // a held-out sample's own values: ties count as typical
}

TEST(OodTest, TheCalibrationScoresTheFlaggedSamplesAgainstEveryOtherObject) {
  // 18 objects of 3 classes, each a clean sample and three noisier ones (as complete clouds and
  // their views): flagged, the noisy ones alone are scored, each the value it gets among all.
  SilenceLibsvmOutput();
  std::mt19937 rng(11);
  std::vector<std::vector<float>> features;
  std::vector<int> labels, groups;
  std::vector<std::uint8_t> noisy;
  for (int object = 0; object < 18; ++object) {
    for (int sample = 0; sample < 4; ++sample) {
      std::uniform_real_distribution<float> noise(0.0f, sample == 0 ? 0.1f : 0.6f);
      std::vector<float> f(4);
      for (float& x : f) x = noise(rng);
      f[static_cast<std::size_t>(object % 3)] += 1.0f;
      features.push_back(f);
      labels.push_back(object % 3);
      groups.push_back(object);
      noisy.push_back(sample == 0 ? 0 : 1);
    }
  }
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kBow};
  options.svm.kernel.block_sizes = {4};
  Result<TrainedSvm> svm = models_detail::TrainClassifier(features, labels, groups, options, nullptr, 1);
  ASSERT_TRUE(svm) << svm.error().message;
  Result<OodCalibration> all = CalibrateOod(svm->model, features, groups, {}, {}, 1);
  Result<OodCalibration> views = CalibrateOod(svm->model, features, groups, noisy, {}, 1);
  ASSERT_TRUE(all) << all.error().message;
  ASSERT_TRUE(views) << views.error().message;
  EXPECT_EQ(all->held_out.size(), features.size());
  ASSERT_EQ(views->held_out.size(), 18u * 3u);
  std::vector<float> rest;  // what all has beyond views: the clean samples' values
  std::set_difference(all->held_out.begin(), all->held_out.end(), views->held_out.begin(), views->held_out.end(),
                      std::back_inserter(rest));
  // Every scored value is one of the full calibration's, and what is left is the clean samples'.
  std::vector<std::uint8_t> clean(noisy.size());
  for (std::size_t i = 0; i < noisy.size(); ++i) clean[i] = noisy[i] == 0 ? 1 : 0;
  Result<OodCalibration> complete = CalibrateOod(svm->model, features, groups, clean, {}, 1);
  ASSERT_TRUE(complete) << complete.error().message;
  EXPECT_EQ(rest, complete->held_out);
  EXPECT_NE(views->held_out, std::vector<float>(all->held_out.begin(), all->held_out.begin() + 54));
  const std::vector<std::uint8_t> short_mask(features.size() - 1, 1);
  Result<OodCalibration> bad = CalibrateOod(svm->model, features, groups, short_mask, {}, 1);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::kInvalidArgument);
  EXPECT_TRUE(all->held_out_confidence.empty() && all->held_out_atypicality.empty());

  // With the held-out decision values, every scored sample also has its held-out confidence (the
  // top probability of its fold's model) and its atypicality among all of them.
  ASSERT_EQ(svm->held_out_decisions.size(), features.size() * 3);  // 3 pairs, or 3 one-vs-rest machines
  Result<OodCalibration> combined =
      CalibrateOod(svm->model, features, groups, noisy, svm->held_out_decisions, 1);
  ASSERT_TRUE(combined) << combined.error().message;
  EXPECT_EQ(combined->held_out, views->held_out);
  std::vector<float> confidence;
  for (std::size_t i = 0; i < features.size(); ++i) {
    if (noisy[i] == 0) continue;
    const auto p = ProbabilitiesFromDecisions(
        svm->model, std::span<const double>(svm->held_out_decisions).subspan(i * 3, 3));
    ASSERT_TRUE(p);
    confidence.push_back(static_cast<float>(*std::max_element(p->begin(), p->end())));
  }
  std::sort(confidence.begin(), confidence.end());
  EXPECT_EQ(combined->held_out_confidence, confidence);
  EXPECT_GT(confidence.back(), confidence.front());
  ASSERT_EQ(combined->held_out_atypicality.size(), combined->held_out.size());
  EXPECT_TRUE(std::is_sorted(combined->held_out_atypicality.begin(), combined->held_out_atypicality.end()));
  // The scored samples' own scores are about uniform: the median near 0.5.
  std::vector<double> scores;
  for (std::size_t i = 0; i < features.size(); ++i) {
    if (noisy[i] == 0) continue;
    std::vector<std::uint8_t> excluded(svm->model.support_vectors.size(), 0);
    for (std::size_t j = 0; j < excluded.size(); ++j) {
      for (std::size_t o = 0; o < features.size(); ++o) {
        if (groups[o] == groups[i] && features[o] == svm->model.support_vectors[j]) excluded[j] = 1;
      }
    }
    const Result<double> similarity = SupportSimilarity(svm->model, features[i], 3, excluded);
    ASSERT_TRUE(similarity);
    const auto p = ProbabilitiesFromDecisions(
        svm->model, std::span<const double>(svm->held_out_decisions).subspan(i * 3, 3));
    scores.push_back(OodScore(*combined, *similarity, *std::max_element(p->begin(), p->end())));
  }
  std::sort(scores.begin(), scores.end());
  EXPECT_NEAR(scores[scores.size() / 2], 0.5, 0.1);
  EXPECT_LT(scores.front(), 0.1);
  EXPECT_GT(scores.back(), 0.9);
  Result<OodCalibration> ragged = CalibrateOod(
      svm->model, features, groups, noisy, std::span<const double>(svm->held_out_decisions).first(10), 1);
  ASSERT_FALSE(ragged);
  EXPECT_EQ(ragged.error().code, ErrorCode::kInvalidArgument);
  const std::vector<int> short_groups(groups.begin(), groups.end() - 1);
  Result<OodCalibration> ungrouped = CalibrateOod(svm->model, features, short_groups, {}, {}, 1);
  ASSERT_FALSE(ungrouped);
  EXPECT_EQ(ungrouped.error().code, ErrorCode::kInvalidArgument);
}

TEST(OodTest, ObjectsOfAnUntrainedClassScoreHighAndUnknownFollowsTheThreshold) {
  // Train on boxes and cylinders only; spheres are of no trained class.
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 6, 21);
  fs::remove_all(dir.path() / "sphere");
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  ASSERT_TRUE(bundle->ood);
  std::mt19937 rng(4321);
  double known = 0.0, unknown = 0.0;
  for (int round = 0; round < 4; ++round) {
    for (int c : {0, 1, 2}) {
      // Sampled as the trainer samples a mesh, so only the shape differs from training.
      Result<Cloud> cloud = SampleSurface(RandomShape(c, rng), {.num_points = kDenseViewSamples,
                                                                 .seed = 5u + static_cast<unsigned>(round)});
      ASSERT_TRUE(cloud);
      Result<Classification> result = ClassifyCloud(*bundle, *cloud);
      ASSERT_TRUE(result) << result.error().message;
      ASSERT_TRUE(result->ood_score);
      EXPECT_GE(*result->ood_score, 0.0);
      EXPECT_LE(*result->ood_score, 1.0);
      (c == 2 ? unknown : known) += *result->ood_score / (c == 2 ? 4.0 : 8.0);
      // A threshold of 1 never flags; the unknown flag follows the score.
      Result<Classification> lenient = ClassifyCloud(*bundle, *cloud, {}, {.unknown_threshold = 1.0});
      ASSERT_TRUE(lenient);
      EXPECT_FALSE(lenient->unknown);
      EXPECT_EQ(result->unknown, *result->ood_score > 0.95);
      // The two ranks the score is made of: the score ranks their sum among the held-out samples'.
      ASSERT_TRUE(result->ood_similarity_rank && result->ood_confidence_rank);
      const std::vector<float>& atypicality = bundle->ood->held_out_atypicality;
      const auto sum = static_cast<float>(*result->ood_similarity_rank + *result->ood_confidence_rank);
      EXPECT_DOUBLE_EQ(*result->ood_score,
                       static_cast<double>(std::lower_bound(atypicality.begin(), atypicality.end(), sum) -
                                           atypicality.begin()) /
                           static_cast<double>(atypicality.size()));
    }
  }
  EXPECT_GT(unknown, known + 0.2) << "mean OOD score of spheres " << unknown << ", of boxes and cylinders " << known;
  Result<Cloud> cloud = SampleSurface(RandomShape(0, rng), {.num_points = 600, .seed = 1});
  ASSERT_TRUE(cloud);
  for (double bad : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    Result<Classification> refused = ClassifyCloud(*bundle, *cloud, {}, {.unknown_threshold = bad});
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code, ErrorCode::kInvalidArgument);
  }
  // The calibration ranks by similarity and confidence together; one made before ranked by
  // similarity alone, and still does.
  EXPECT_EQ(bundle->ood->held_out_confidence.size(), bundle->ood->held_out.size());
  EXPECT_EQ(bundle->ood->held_out_atypicality.size(), bundle->ood->held_out.size());
  ModelBundle similarity_only = *bundle;
  similarity_only.ood->held_out_confidence.clear();
  similarity_only.ood->held_out_atypicality.clear();
  Result<Classification> ranked = ClassifyCloud(similarity_only, *cloud);
  ASSERT_TRUE(ranked);
  const std::vector<float>& h = bundle->ood->held_out;
  Result<double> similarity = SupportSimilarity(bundle->svm, *FeatureVector(*PrepareCloud(*cloud, bundle->descriptors,
                                                                                          bundle->pipeline),
                                                                             bundle->descriptors, nullptr,
                                                                             bundle->pipeline),
                                                bundle->ood->k);
  ASSERT_TRUE(similarity);
  EXPECT_EQ(ranked->ood_similarity_rank, ranked->ood_score);
  EXPECT_FALSE(ranked->ood_confidence_rank);
  EXPECT_DOUBLE_EQ(*ranked->ood_score,
                   static_cast<double>(h.end() - std::upper_bound(h.begin(), h.end(), static_cast<float>(*similarity))) /
                       static_cast<double>(h.size()));
  // A bundle without calibration (made before) gives no score and never `unknown`.
  ModelBundle old = *bundle;
  old.ood.reset();
  Result<Classification> plain = ClassifyCloud(old, *cloud);
  ASSERT_TRUE(plain);
  EXPECT_FALSE(plain->ood_score);
  EXPECT_FALSE(plain->ood_similarity_rank || plain->ood_confidence_rank);
  EXPECT_FALSE(plain->unknown);
}

TEST(TrainModelTest, SyntheticShapesClassifyHeldOutObjects) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 4, 11);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;

  // Every step's last report, and whether any report went backwards or past its total.
  std::map<std::string, TrainingProgress> last;
  std::map<std::string, std::string> units;
  bool ordered = true;
  const auto start = std::chrono::steady_clock::now();
  Result<ModelBundle> bundle = TrainModel(*dataset, SmallOptions(), [&](const TrainingProgress& p) {
    const std::string step(p.step);
    if (last.count(step) != 0 && p.done < last[step].done) ordered = false;
    if (p.done > p.total) ordered = false;
    last[step] = p;
    units[step] = std::string(p.unit);
  });
  ASSERT_TRUE(bundle) << bundle.error().message;
  std::cout << "training took " << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()
            << " s, CV accuracy " << bundle->summary.cv_accuracy << "\n";
  // Local features and descriptors per object, the codebook per iteration (the last report says
  // all when it converges), the kernel per row, the SVM per fit, the OOD calibration per sample.
  const std::size_t n = dataset->train.size();  // one complete cloud each
  EXPECT_TRUE(ordered);
  const std::map<std::string, std::pair<std::string, std::size_t>> expected = {
      {"local features", {"objects", n}},
      {"descriptors", {"objects", n}},
      {"codebook", {"iterations", 100}},
      {"kernel distances", {"rows", n}},
      // 3 C x 3 gamma factors x 2 folds, then the chosen point's 2 folds and the final fit.
      {"SVM search", {"fits", 3 * 3 * 2 + 2 + 1}},
      {"calibration", {"samples", n}}};
  EXPECT_EQ(last.size(), expected.size());
  for (const auto& [step, want] : expected) {
    ASSERT_EQ(last.count(step), 1u) << step;
    EXPECT_EQ(units[step], want.first) << step;
    EXPECT_EQ(last[step].total, want.second) << step;
    EXPECT_EQ(last[step].done, last[step].total) << step;
  }
  ASSERT_TRUE(bundle->ood);
  EXPECT_EQ(bundle->ood->held_out.size(), dataset->train.size());
  EXPECT_TRUE(std::is_sorted(bundle->ood->held_out.begin(), bundle->ood->held_out.end()));
  EXPECT_EQ(bundle->ood->threshold, 0.95);
  EXPECT_TRUE(ValidateBundle(*bundle));
  EXPECT_EQ(bundle->classes, kClasses);
  ASSERT_TRUE(bundle->codebook);
  EXPECT_EQ(bundle->codebook->NumTypes(), 5);
  const TrainingSummary& s = bundle->summary;
  EXPECT_EQ(s.cv_folds, 2);
  EXPECT_GT(s.cv_accuracy, 0.0);
  EXPECT_GT(s.chosen_c, 0.0);
  EXPECT_EQ(s.views, "complete");
  EXPECT_EQ(s.objects_per_class.at("box"), 4);
  int samples = std::stoi(s.notes.at("skipped_samples"));
  for (const auto& [name, count] : s.samples_per_class) samples += count;
  EXPECT_EQ(samples, 12);  // one complete cloud per object, used or skipped
  EXPECT_EQ(bundle->model_id.rfind("gsh-gsh-", 0), 0u) << bundle->model_id;

  std::mt19937 rng(12345);
  int correct = 0, total = 0;
  for (int round = 0; round < 4; ++round) {
    for (int c = 0; c < 3; ++c) {
      Result<Cloud> cloud = SampleSurface(RandomShape(c, rng), {.num_points = 600, .seed = 77u + static_cast<unsigned>(total)});
      ASSERT_TRUE(cloud);
      Result<std::vector<double>> p = PredictProbabilities(bundle->svm, Features(*bundle, *cloud));
      ASSERT_TRUE(p) << p.error().message;
      const auto best = static_cast<int>(std::max_element(p->begin(), p->end()) - p->begin());
      correct += best == c ? 1 : 0;
      ++total;
    }
  }
  const double accuracy = static_cast<double>(correct) / total;
  std::cout << "held-out accuracy " << accuracy << " (" << correct << "/" << total << ")\n";
  EXPECT_GE(accuracy, 0.6);
}

TEST(TrainModelTest, PartialViewsWithoutCodebookAreDeterministicAcrossThreads) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 3, 21);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  options.views = ViewMode::kBoth;
  Result<ModelBundle> two = TrainModel(*dataset, options);
  ASSERT_TRUE(two) << two.error().message;
  EXPECT_FALSE(two->codebook);
  int samples = std::stoi(two->summary.notes.at("skipped_samples"));
  for (const auto& [name, n] : two->summary.samples_per_class) samples += n;
  EXPECT_EQ(samples, 9 * 9);  // 9 objects x (complete + 8 views), used or skipped
  // The OOD calibration scores the views alone: queries are views.
  ASSERT_TRUE(two->ood);
  const std::size_t views = 9 * 8 - static_cast<std::size_t>(std::stoi(two->summary.notes.at("skipped_samples")));
  EXPECT_EQ(two->ood->held_out.size(), views);
  EXPECT_EQ(two->summary.notes.at("ood_calibration"), std::to_string(views) + " views");
  options.threads = 1;
  Result<ModelBundle> one = TrainModel(*dataset, options);
  ASSERT_TRUE(one) << one.error().message;
  EXPECT_EQ(one->svm.support_vectors, two->svm.support_vectors);
  EXPECT_EQ(one->svm.coefficients, two->svm.coefficients);
}

// Above svm.max_samples, --svm auto trains the linear-memory path; the bundle says so, keeps its
// OOD calibration (over the landmarks) and classifies as the exact model does.
TEST(TrainModelTest, AutoTakesTheLinearPathAboveTheExactLimit) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 3, 21);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  options.views = ViewMode::kBoth;
  options.svm_path = SvmPath::kExact;
  Result<ModelBundle> exact = TrainModel(*dataset, options);
  ASSERT_TRUE(exact) << exact.error().message;
  EXPECT_EQ(exact->svm.decision, SvmDecision::kOneVsOne);
  EXPECT_EQ(exact->summary.notes.at("svm").rfind("exact", 0), 0u);
  options.svm_path = SvmPath::kAuto;
  options.svm.max_samples = 40;  // of 81 samples
  options.linear.landmarks = 30;
  Result<ModelBundle> linear = TrainModel(*dataset, options);
  ASSERT_TRUE(linear) << linear.error().message;
  EXPECT_EQ(linear->svm.decision, SvmDecision::kOneVsRest);
  EXPECT_EQ(linear->svm.support_vectors.size(), 30u);
  EXPECT_EQ(linear->summary.notes.at("svm").rfind("linear", 0), 0u) << linear->summary.notes.at("svm");
  ASSERT_TRUE(linear->ood);
  EXPECT_FALSE(linear->ood->held_out.empty());
  EXPECT_GE(linear->summary.cv_accuracy, exact->summary.cv_accuracy - 0.15);
  options.svm_path = SvmPath::kExact;  // the exact path refuses what it cannot hold
  EXPECT_FALSE(TrainModel(*dataset, options));
  EXPECT_EQ(*ParseSvmPath("linear"), SvmPath::kLinear);
  EXPECT_FALSE(ParseSvmPath("nystrom"));
}

TEST(TrainModelTest, AlwaysCodebookKeepsOneForAnEsfModel) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 2, 23);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  options.always_codebook = true;
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  ASSERT_TRUE(bundle->codebook);
  EXPECT_EQ(bundle->codebook->NumTypes(), 5);
  EXPECT_TRUE(ValidateBundle(*bundle));
  // The classifier still sees ESF only; GSH can be computed from the bundle.
  EXPECT_EQ(bundle->svm.Dimension(), static_cast<std::size_t>(kEsfSize));
  Result<Cloud> cloud = SampleSurface(Box({1.0f, 2.0f, 3.0f}), {.num_points = 600, .seed = 5});
  ASSERT_TRUE(cloud);
  EXPECT_TRUE(ComputeDescriptor(*cloud, DescriptorKind::kGsh, &*bundle->codebook, bundle->pipeline));
}

// The paper's alternative local descriptor: surface types of RSD's two curvature radii, recorded
// in the bundle so that a query is described the same way.
TEST(TrainModelTest, AnRsdModelKeepsItsLocalFeatureThroughTheBundle) {
  SilenceLibsvmOutput();
  TempDir dir;
  WriteDataset(dir.path(), 2, 29);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.pipeline.local_feature = LocalFeature::kRsd;
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  ASSERT_TRUE(bundle->codebook);
  EXPECT_EQ(bundle->codebook->Dimension(), kRsdColumns);
  Result<ModelBundle> decoded = DecodeBundle(EncodeBundle(*bundle));
  ASSERT_TRUE(decoded) << decoded.error().message;
  EXPECT_EQ(decoded->pipeline.local_feature, LocalFeature::kRsd);
  Result<Cloud> cloud = SampleSurface(Box({1.0f, 2.0f, 3.0f}), {.num_points = 600, .seed = 5});
  ASSERT_TRUE(cloud);
  Result<Classification> answer = ClassifyCloud(*decoded, *cloud);
  ASSERT_TRUE(answer) << answer.error().message;
  Result<Classification> before = ClassifyCloud(*bundle, *cloud);
  ASSERT_TRUE(before);
  EXPECT_EQ(answer->probabilities, before->probabilities);
  // An FPFH pipeline cannot use the RSD codebook: the bundle check refuses the pair.
  ModelBundle mixed = *bundle;
  mixed.pipeline.local_feature = LocalFeature::kFpfh;
  EXPECT_FALSE(ValidateBundle(mixed));
}

TEST(TrainModelTest, WholeObjectPointFilesTrainOnTheirViewsToo) {
  SilenceLibsvmOutput();
  TempDir dir;
  WritePointDataset(dir.path(), 3, 12, /*views=*/false);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  options.views = ViewMode::kBoth;
  options.viewpoints = {0, 5};
  Result<ModelBundle> bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  EXPECT_EQ(bundle->summary.notes.at("point_files"), "9 (--point-files auto): 9 whole objects, views rendered; 0 used as they are");
  for (const auto& [name, n] : bundle->summary.samples_per_class) EXPECT_EQ(n, 3 * 3) << name;

  options.point_files = PointFileMode::kAsIs;
  bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  EXPECT_EQ(bundle->summary.notes.at("point_files"), "9 (--point-files as-is): 0 whole objects, views rendered; 9 used as they are");
  for (const auto& [name, n] : bundle->summary.samples_per_class) EXPECT_EQ(n, 3) << name;

  // With no views asked for, no file is tested and the summary does not claim a count of 0.
  options.point_files = PointFileMode::kComplete;
  options.views = ViewMode::kComplete;
  bundle = TrainModel(*dataset, options);
  ASSERT_TRUE(bundle) << bundle.error().message;
  EXPECT_EQ(bundle->summary.notes.at("point_files"), "9: used as they are (no views asked for)");
  for (const auto& [name, n] : bundle->summary.samples_per_class) EXPECT_EQ(n, 3) << name;
}

TEST(ShardTest, ParsesIOfN) {
  Result<Shard> shard = ParseShard("3/8");
  ASSERT_TRUE(shard) << shard.error().message;
  EXPECT_EQ(shard->index, 3u);
  EXPECT_EQ(shard->count, 8u);
  ASSERT_TRUE(ParseShard("0/1"));
  for (const char* bad : {"", "1", "8/8", "9/8", "-1/4", "1/0", "a/4", "1/", "/4", "1/4/2", "0/100001",
                          "99999999999999999999/3"}) {
    Result<Shard> parsed = ParseShard(bad);
    ASSERT_FALSE(parsed) << bad;
    EXPECT_EQ(parsed.error().code, ErrorCode::kInvalidArgument) << bad;
  }
}

// The sharded flow on whole-object point files and a model that needs a codebook: shards write
// the features into one cache (the first shard's descriptors wait for the second's local
// features), then the fit reads every sample and gives the model a single process gives.
TEST(ShardTest, ShardsThenTheFitGiveTheOneProcessModel) {
  SilenceLibsvmOutput();
  TempDir dir, single_cache, shard_cache;
  WritePointDataset(dir.path(), 3, 14, /*views=*/false);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kGsh, DescriptorKind::kEsf};
  options.views = ViewMode::kBoth;
  options.viewpoints = {0, 5};
  options.created_time = 1700000000;
  options.cache_dir = single_cache.path();
  Result<ModelBundle> single = TrainModel(*dataset, options);
  ASSERT_TRUE(single) << single.error().message;
  EXPECT_EQ(single->summary.created_utc, "2023-11-14T22:13:20Z");

  options.cache_dir = shard_cache.path();
  Result<ShardReport> first = ExtractShard(*dataset, options, {0, 2});
  ASSERT_TRUE(first) << first.error().message;
  EXPECT_EQ(first->objects, 5u);  // objects 0, 2, 4, 6, 8 of 9
  EXPECT_EQ(first->total_objects, 9u);
  EXPECT_EQ(first->whole_point_files, 5u);
  EXPECT_TRUE(first->needs_codebook);
  EXPECT_EQ(first->local_ready, 5u);
  EXPECT_EQ(first->reached, ShardStage::kLocalFeatures);  // waits for shard 1's local features

  Result<ShardReport> second = ExtractShard(*dataset, options, {1, 2});
  ASSERT_TRUE(second) << second.error().message;
  EXPECT_EQ(second->objects, 4u);
  EXPECT_EQ(second->local_ready, 9u);
  EXPECT_EQ(second->reached, ShardStage::kDescriptors);
  EXPECT_EQ(second->samples + second->skipped, 4u * 3u);  // complete cloud + 2 views each

  CacheStats again;
  first = ExtractShard(*dataset, options, {0, 2}, ShardStage::kDescriptors, {}, &again);
  ASSERT_TRUE(first) << first.error().message;
  EXPECT_EQ(first->reached, ShardStage::kDescriptors);
  EXPECT_EQ(first->samples + first->skipped, 5u * 3u);

  CacheStats fit_stats;
  Result<ModelBundle> fit = TrainModel(*dataset, options, {}, &fit_stats);
  ASSERT_TRUE(fit) << fit.error().message;
  EXPECT_EQ(fit_stats.misses, 0u) << "the fit computed a sample the shards had not written";
  EXPECT_EQ(EncodeBundle(*fit), EncodeBundle(*single));
}

// k-means runs once per data set and parameters: the codebook goes into the feature cache under
// a key of every sample's rows, the k-means parameters and the seed, and a training that finds
// it there uses it as it is (here a doctored one, to tell reading from retraining).
TEST(ShardTest, TheCodebookIsTrainedOnceThenReadFromTheCache) {
  SilenceLibsvmOutput();
  TempDir dir, cache_dir;
  WritePointDataset(dir.path(), 3, 14, /*views=*/false);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kGsh};
  options.cache_dir = cache_dir.path();
  Result<ModelBundle> cold = TrainModel(*dataset, options);
  ASSERT_TRUE(cold && cold->codebook) << (cold ? "no codebook" : cold.error().message);

  const FeatureCache cache(cache_dir.path());
  const std::string key = models_detail::CodebookCacheKey(dataset->train, options);
  std::optional<DescriptorMatrix> stored = cache.Get(key);
  ASSERT_TRUE(stored) << "the trained codebook was not cached";
  EXPECT_EQ(*stored, cold->codebook->centres);

  DescriptorMatrix doctored = cold->codebook->centres;
  doctored.row(0).swap(doctored.row(1));
  cache.Put(key, doctored);
  Result<ModelBundle> warm = TrainModel(*dataset, options);
  ASSERT_TRUE(warm && warm->codebook) << (warm ? "no codebook" : warm.error().message);
  EXPECT_EQ(warm->codebook->centres, doctored);

  // Another seed or another n_C is another key; a corrupt entry is trained again.
  TrainOptions other = options;
  other.seed = options.seed + 1;
  EXPECT_NE(models_detail::CodebookCacheKey(dataset->train, other), key);
  other = options;
  other.codebook.num_types = options.codebook.num_types + 1;
  EXPECT_NE(models_detail::CodebookCacheKey(dataset->train, other), key);
  cache.Put(key, DescriptorMatrix::Constant(2, 2, std::numeric_limits<float>::quiet_NaN()));
  Result<ModelBundle> again = TrainModel(*dataset, options);
  ASSERT_TRUE(again && again->codebook) << (again ? "no codebook" : again.error().message);
  EXPECT_EQ(again->codebook->centres, cold->codebook->centres);
}

TEST(ShardTest, StopsWhereAskedAndNeedsACache) {
  TempDir dir, cache;
  WriteDataset(dir.path(), 2, 15);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = SmallOptions();
  options.descriptors = {DescriptorKind::kEsf};
  Result<ShardReport> report = ExtractShard(*dataset, options, {0, 3});
  ASSERT_FALSE(report);
  EXPECT_EQ(report.error().code, ErrorCode::kInvalidArgument);
  EXPECT_NE(report.error().message.find("cache"), std::string::npos) << report.error().message;

  options.cache_dir = cache.path();
  ASSERT_FALSE(ExtractShard(*dataset, options, {3, 3}));
  CacheStats stats;
  report = ExtractShard(*dataset, options, {0, 3}, ShardStage::kLocalFeatures, {}, &stats);
  ASSERT_TRUE(report) << report.error().message;
  EXPECT_FALSE(report->needs_codebook);  // ESF: nothing to do before the descriptors
  EXPECT_EQ(report->reached, ShardStage::kLocalFeatures);
  EXPECT_EQ(stats.misses + stats.hits, 0u);
  report = ExtractShard(*dataset, options, {0, 3});
  ASSERT_TRUE(report) << report.error().message;
  EXPECT_EQ(report->reached, ShardStage::kDescriptors);
  EXPECT_EQ(report->objects, 2u);  // objects 0 and 3 of 6
}

TEST(TrainModelTest, RejectsASingleClass) {
  TempDir dir;
  WriteDataset(dir.path(), 2, 5);
  Result<Dataset> dataset = ScanDataset(dir.path());
  ASSERT_TRUE(dataset);
  dataset->classes.resize(1);
  Result<ModelBundle> bundle = TrainModel(*dataset, SmallOptions());
  ASSERT_FALSE(bundle);
  EXPECT_EQ(bundle.error().code, ErrorCode::kInvalidArgument);
}

// gsh-train and gsh-eval share these flags: n_C and B among them, so a protocol run can ablate
// what a model is made with.
TEST(PipelineFlags, TypesBinsAndTheLocalFeatureReachTheOptions) {
  const auto parse = [](std::vector<std::string> args, TrainOptions& options) -> Status {
    CLI::App app;
    PipelineFlags flags;
    AddPipelineFlags(app, flags);
    std::reverse(args.begin(), args.end());  // CLI11 takes them last first
    try {
      app.parse(args);
    } catch (const CLI::ParseError& e) {
      return MakeError(ErrorCode::kInvalidArgument, e.what());
    }
    return ApplyPipelineFlags(flags, options);
  };
  TrainOptions defaults;
  ASSERT_TRUE(parse({}, defaults));
  EXPECT_EQ(defaults.codebook.num_types, CodebookParams{}.num_types);
  EXPECT_EQ(defaults.pipeline.gsh.num_bins, GshParams{}.num_bins);
  TrainOptions set;
  ASSERT_TRUE(parse({"--types", "10", "--bins", "20"}, set));
  EXPECT_EQ(set.codebook.num_types, 10);
  EXPECT_EQ(set.pipeline.gsh.num_bins, 20);
  EXPECT_EQ(defaults.pipeline.local_feature, LocalFeature::kFpfh);
  TrainOptions rsd;
  ASSERT_TRUE(parse({"--local-feature", "rsd"}, rsd));
  EXPECT_EQ(rsd.pipeline.local_feature, LocalFeature::kRsd);
  EXPECT_FALSE(defaults.mesh_visibility);
  TrainOptions mesh;
  ASSERT_TRUE(parse({"--visibility", "mesh"}, mesh));
  EXPECT_TRUE(mesh.mesh_visibility);
  EXPECT_EQ(defaults.view_occlusion, 0.0f);
  TrainOptions occluded;
  ASSERT_TRUE(parse({"--view-occlusion", "0.4"}, occluded));
  EXPECT_EQ(occluded.view_occlusion, 0.4f);
  TrainOptions bad;
  EXPECT_FALSE(parse({"--view-occlusion", "0.8"}, bad));
  EXPECT_FALSE(parse({"--visibility", "raycast"}, bad));
  EXPECT_EQ(defaults.pipeline.gsh.distance, GshDistance::kSurface);
  TrainOptions euclidean;
  ASSERT_TRUE(parse({"--gsh-distance", "euclidean"}, euclidean));
  EXPECT_EQ(euclidean.pipeline.gsh.distance, GshDistance::kEuclidean);
  const Status wrong = parse({"--gsh-distance", "geodesic"}, bad);
  ASSERT_FALSE(wrong);
  EXPECT_NE(wrong.error().message.find("--gsh-distance 'geodesic': one of surface, euclidean"), std::string::npos)
      << wrong.error().message;
  const Status unknown = parse({"--local-feature", "shot"}, bad);
  ASSERT_FALSE(unknown);
  EXPECT_NE(unknown.error().message.find("--local-feature 'shot': one of fpfh, rsd"), std::string::npos)
      << unknown.error().message;
  EXPECT_FALSE(parse({"--types", "0"}, bad));
  EXPECT_FALSE(parse({"--bins", "x"}, bad));
  EXPECT_EQ(defaults.pipeline.outliers.distance_ratio, 3.0f);
  TrainOptions no_outliers;
  ASSERT_TRUE(parse({"--outlier-ratio", "0"}, no_outliers));
  EXPECT_EQ(no_outliers.pipeline.outliers.distance_ratio, 0.0f);
  const Status ratio = parse({"--outlier-ratio", "1.2"}, bad);
  ASSERT_FALSE(ratio);
  EXPECT_NE(ratio.error().message.find("--outlier-ratio: outliers.distance_ratio 1.2 is not 0 (off) or in [1.5, 100]"),
            std::string::npos)
      << ratio.error().message;
}

}  // namespace
}  // namespace gsh
