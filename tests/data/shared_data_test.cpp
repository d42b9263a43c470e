// Loads every file of ../shared/data and checks point counts and finiteness.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <vector>

#include <pcl/common/io.h>
#include <pcl/common/point_tests.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <gtest/gtest.h>

#include "data/data_dir.h"
#include "gsh/io.h"
#include "gsh/pipeline.h"
#include "gsh/preprocess.h"
#include "gsh/sampling.h"
#include "gsh/views.h"
#include "support/synthetic_codebook.h"
#include "support/synthetic_shapes.h"

namespace gsh {
namespace {

using testing::SharedDataDir;

std::vector<std::filesystem::path> FilesUnder(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file() && IsSupportedFile(entry.path())) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

void ExpectFiniteWithNormals(const Cloud& cloud, const std::filesystem::path& path) {
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    ASSERT_TRUE(cloud.points[i].allFinite()) << path << " point " << i;
  }
  if (cloud.HasNormals()) {
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      ASSERT_TRUE(cloud.normals[i].allFinite()) << path << " normal " << i;
    }
  }
}

TEST(SharedData, EveryPsbMeshLoadsAndSamples) {
  const auto dir = SharedDataDir() / "psb-dev";
  GSH_REQUIRE_DATA_DIR(dir);
  const auto files = FilesUnder(dir);
  ASSERT_EQ(files.size(), 236u) << "psb-dev should hold 236 meshes";
  LoadParams params;
  params.sampling.num_points = 2000;
  std::map<std::string, int> per_class;
  for (const auto& file : files) {
    auto mesh = LoadMesh(file);
    ASSERT_TRUE(mesh) << mesh.error().message;
    EXPECT_GE(mesh->triangles.size(), 4u) << file;
    auto cloud = LoadCloud(file, params);
    ASSERT_TRUE(cloud) << cloud.error().message;
    ASSERT_EQ(cloud->size(), 2000u) << file;
    ASSERT_TRUE(cloud->HasNormals()) << file;
    ExpectFiniteWithNormals(*cloud, file);
    ++per_class[file.parent_path().filename().string()];
  }
  EXPECT_EQ(per_class.size(), 12u);
  for (const auto& [name, count] : per_class) {
    EXPECT_GE(count, 18) << name;
    EXPECT_LE(count, 20) << name;
  }
}

// PCL's own typed reader is the reference for how many finite points each capture holds.
TEST(SharedData, EveryRealCaptureLoadsWithItsFinitePoints) {
  const auto dir = SharedDataDir() / "real-captures";
  GSH_REQUIRE_DATA_DIR(dir);
  const auto files = FilesUnder(dir);
  ASSERT_GE(files.size(), 8u);
  for (const auto& path : files) {
    pcl::PCLPointCloud2 blob;
    ASSERT_EQ(pcl::io::loadPCDFile(path.string(), blob), 0) << path;
    pcl::PointCloud<pcl::PointXYZ> reference;
    pcl::fromPCLPointCloud2(blob, reference);
    const auto finite = static_cast<std::size_t>(std::count_if(
        reference.begin(), reference.end(), [](const pcl::PointXYZ& p) { return pcl::isFinite(p); }));
    const bool has_normals = pcl::getFieldIndex(blob, "normal_x") >= 0;

    auto cloud = LoadCloud(path);
    ASSERT_TRUE(cloud) << cloud.error().message;
    ExpectFiniteWithNormals(*cloud, path);
    EXPECT_EQ(cloud->size(), finite) << path;
    EXPECT_GT(cloud->size(), 100u) << path;
    EXPECT_EQ(cloud->HasNormals(), has_normals) << path;
    // Same points in the same order as PCL's reader gives them.
    std::size_t k = 0;
    for (const auto& p : reference) {
      if (!pcl::isFinite(p)) continue;
      ASSERT_EQ(cloud->points[k], p.getVector3fMap()) << path << " point " << k;
      ++k;
    }
  }
}

// What the server does with a real capture: every descriptor under the default parameters.
TEST(SharedData, EveryRealCaptureGivesEveryDescriptor) {
  const auto dir = SharedDataDir() / "real-captures";
  GSH_REQUIRE_DATA_DIR(dir);
  auto codebook = test::TrainSyntheticCodebook({test::MakeSphere(1500), test::MakeBoxSurface(1500),
                                                test::MakeCylinder(1500), test::MakeTorus(1500)});
  ASSERT_TRUE(codebook) << codebook.error().message;
  for (const auto& path : FilesUnder(dir)) {
    auto cloud = LoadCloud(path);
    ASSERT_TRUE(cloud) << cloud.error().message;
    for (DescriptorKind kind : {DescriptorKind::kGsh, DescriptorKind::kBow, DescriptorKind::kVfh,
                                DescriptorKind::kEsf, DescriptorKind::kGfpfh}) {
      auto d = ComputeDescriptor(*cloud, kind, &*codebook);
      ASSERT_TRUE(d) << path.filename() << " " << DescriptorKindName(kind) << ": " << d.error().message;
      for (float v : d->values) ASSERT_TRUE(std::isfinite(v)) << path.filename() << " " << DescriptorKindName(kind);
    }
  }
}

// The sparse-outlier stage at its default ratio takes flying pixels, not surface: the segmented
// objects and scans among the real captures (uneven density, depth noise) and complete psb-dev
// samplings keep nearly every point (every sixth mesh, to keep the suite short; the fractions are
// printed). Whole scenes, which the service does not expect, lose their sparsest background.
TEST(SharedData, TheOutlierStageKeepsRealCapturesAndMeshSamplingsNearlyWhole) {
  const auto captures = SharedDataDir() / "real-captures";
  const auto meshes = SharedDataDir() / "psb-dev";
  GSH_REQUIRE_DATA_DIR(captures);
  GSH_REQUIRE_DATA_DIR(meshes);
  const OutlierParams params;
  const auto kept_fraction = [&](const Cloud& cloud) {
    auto kept = RemoveSparseOutliers(cloud, params);
    EXPECT_TRUE(kept) << kept.error().message;
    return static_cast<double>(kept ? kept->size() : 0) /
           static_cast<double>(std::min(cloud.size(), params.max_points));
  };
  for (const auto& path : FilesUnder(captures)) {
    auto cloud = LoadCloud(path);
    ASSERT_TRUE(cloud) << cloud.error().message;
    const double kept = kept_fraction(*cloud);
    std::printf("%s: %.4f of %zu points kept\n", path.filename().c_str(), kept, cloud->size());
    const std::string name = path.filename().string();
    const bool scene = name.starts_with("milk_cartoon") || name.starts_with("table_scene") || name == "colored_cloud.pcd";
    EXPECT_GE(kept, scene ? 0.9 : 0.995) << path;
  }
  std::vector<double> fractions, view_fractions;
  const auto files = FilesUnder(meshes);
  for (std::size_t i = 0; i < files.size(); i += 6) {
    auto mesh = LoadMesh(files[i]);
    ASSERT_TRUE(mesh) << mesh.error().message;
    auto cloud = SampleSurface(*mesh, {.num_points = 8000, .seed = 1});
    ASSERT_TRUE(cloud) << cloud.error().message;
    fractions.push_back(kept_fraction(*cloud));
    EXPECT_GE(fractions.back(), 0.995) << files[i];
    auto views = RenderPaperViews(*cloud, SensorFrameViews());
    ASSERT_TRUE(views) << views.error().message;
    for (const Cloud& view : *views) view_fractions.push_back(kept_fraction(view));
  }
  std::sort(view_fractions.begin(), view_fractions.end());
  std::printf("their paper views: %zu, kept fraction min %.4f p10 %.4f median %.4f mean %.4f\n", view_fractions.size(),
              view_fractions.front(), view_fractions[view_fractions.size() / 10], view_fractions[view_fractions.size() / 2],
              std::accumulate(view_fractions.begin(), view_fractions.end(), 0.0) / static_cast<double>(view_fractions.size()));
  std::sort(fractions.begin(), fractions.end());
  std::printf("psb-dev samplings: %zu meshes, kept fraction min %.4f median %.4f\n", fractions.size(), fractions.front(),
              fractions[fractions.size() / 2]);
}

}  // namespace
}  // namespace gsh

namespace gsh {
namespace {

double Quantile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  return values[static_cast<std::size_t>(q * static_cast<double>(values.size() - 1) + 0.5)];
}

// The trainer's --point-files auto: complete samplings of psb-dev objects are whole objects and
// their paper views are not (every sixth mesh, to keep the suite short), and no real capture
// (sensor frames and scans of one side) is taken for a whole object.
TEST(SharedData, LooksCompleteTellsPsbObjectsFromTheirViews) {
  const auto dir = SharedDataDir() / "psb-dev";
  GSH_REQUIRE_DATA_DIR(dir);
  const auto files = FilesUnder(dir);
  std::vector<double> whole, views;
  std::size_t whole_missed = 0, views_missed = 0;
  for (std::size_t f = 0; f < files.size(); f += 6) {
    auto mesh = LoadMesh(files[f]);
    ASSERT_TRUE(mesh) << mesh.error().message;
    auto dense = SampleSurface(*mesh, {.num_points = kDenseViewSamples, .seed = f});
    ASSERT_TRUE(dense) << dense.error().message;
    auto fraction = MaxVisibleFraction(*dense);
    ASSERT_TRUE(fraction) << files[f] << ": " << fraction.error().message;
    whole.push_back(*fraction);
    whole_missed += *fraction > CompletenessParams{}.max_visible_fraction;
    if (*fraction > CompletenessParams{}.max_visible_fraction) std::printf("  whole %s %.3f\n", files[f].c_str(), *fraction);
    auto rendered = RenderPaperViews(*dense, SensorFrameViews());
    ASSERT_TRUE(rendered) << rendered.error().message;
    for (const Cloud& view : *rendered) {
      // Centred, so that the test finds the view's camera among its directions, not at the origin.
      auto view_fraction = MaxVisibleFraction(Centre(view));
      ASSERT_TRUE(view_fraction) << files[f] << ": " << view_fraction.error().message;
      views.push_back(*view_fraction);
      views_missed += *view_fraction <= CompletenessParams{}.max_visible_fraction;
    }
  }
  std::printf("whole objects %zu: largest visible fraction min %.3f, median %.3f, 95%% %.3f, max %.3f; %zu taken for views\n",
              whole.size(), Quantile(whole, 0.0), Quantile(whole, 0.5), Quantile(whole, 0.95), Quantile(whole, 1.0),
              whole_missed);
  std::printf("views %zu: min %.3f, 5%% %.3f, median %.3f, max %.3f; %zu taken for whole objects\n", views.size(),
              Quantile(views, 0.0), Quantile(views, 0.05), Quantile(views, 0.5), Quantile(views, 1.0), views_missed);
  // The whole objects taken for views are the nearly flat or open ones (glasses, a spoon, a round
  // table, a chair: 6 of 79 when measured), whose views hardly differ from them.
  EXPECT_LE(whole_missed, whole.size() / 8);
  EXPECT_LE(views_missed, views.size() / 30);

  // Sensor frames and one-sided scans; car6.pcd (provenance unknown) is printed only.
  const auto captures = SharedDataDir() / "real-captures";
  GSH_REQUIRE_DATA_DIR(captures);
  const std::set<std::string> one_sided{"bun0.pcd", "cturtle.pcd", "milk.pcd", "milk_color.pcd",
                                        "milk_cartoon_all_small_clorox.pcd", "table_scene_mug_stereo_textured.pcd"};
  for (const auto& path : FilesUnder(captures)) {
    auto cloud = LoadCloud(path);
    ASSERT_TRUE(cloud) << cloud.error().message;
    auto fraction = MaxVisibleFraction(*cloud);
    ASSERT_TRUE(fraction) << path << ": " << fraction.error().message;
    std::printf("%s: %zu points, largest visible fraction %.3f\n", path.filename().c_str(), cloud->size(), *fraction);
    if (one_sided.count(path.filename().string())) {
      EXPECT_GT(*fraction, CompletenessParams{}.max_visible_fraction) << path;
    }
  }
}

// HPR against the mesh's own visibility (MeshVisibility) on every sixth psb-dev mesh, 8 paper
// views each at kDenseViewSamples: how many of the points a depth camera would see HPR keeps, and
// how many it keeps that the camera would not.
TEST(SharedData, HprAgainstTheMeshsOwnVisibility) {
  const auto dir = SharedDataDir() / "psb-dev";
  GSH_REQUIRE_DATA_DIR(dir);
  const auto files = FilesUnder(dir);
  std::size_t exact = 0, both = 0, hpr_only = 0, views = 0;
  std::vector<double> view_agreement;
  for (std::size_t f = 0; f < files.size(); f += 6) {
    auto mesh = LoadMesh(files[f]);
    ASSERT_TRUE(mesh) << mesh.error().message;
    auto dense = SampleSurface(*mesh, {.num_points = kDenseViewSamples, .seed = f});
    ASSERT_TRUE(dense) << dense.error().message;
    for (const Viewpoint& viewpoint : PaperViewpoints()) {
      auto camera = CameraPosition(*dense, viewpoint);
      ASSERT_TRUE(camera);
      auto truth = MeshVisibility(*mesh, *dense, *camera);
      ASSERT_TRUE(truth) << files[f] << ": " << truth.error().message;
      auto hpr = HiddenPointRemoval(*dense, *camera);
      ASSERT_TRUE(hpr) << files[f] << ": " << hpr.error().message;
      std::vector<int> common;
      std::set_intersection(truth->begin(), truth->end(), hpr->begin(), hpr->end(), std::back_inserter(common));
      exact += truth->size();
      both += common.size();
      hpr_only += hpr->size() - common.size();
      ++views;
      // Intersection over union of the two visible sets.
      view_agreement.push_back(static_cast<double>(common.size()) /
                               static_cast<double>(truth->size() + hpr->size() - common.size()));
      // A camera sees a good part of every object, and never all of it.
      EXPECT_GT(truth->size(), dense->size() / 20) << files[f];
      EXPECT_LT(truth->size(), dense->size() * 9 / 10) << files[f];
    }
  }
  const double missed = 1.0 - static_cast<double>(both) / static_cast<double>(exact);
  const double extra = static_cast<double>(hpr_only) / static_cast<double>(exact);
  std::printf("%zu views: the mesh shows %.1f%% of the samples; HPR misses %.1f%% of those and adds %.1f%% more; "
              "per-view intersection over union min %.3f, median %.3f\n",
              views, 100.0 * static_cast<double>(exact) / static_cast<double>(views * kDenseViewSamples), 100.0 * missed,
              100.0 * extra, Quantile(view_agreement, 0.0), Quantile(view_agreement, 0.5));
  // HPR approximates the camera (HprParams: about a fifth of the points wrong at this density).
  EXPECT_LT(missed, 0.3);
  EXPECT_LT(extra, 0.3);
}

}  // namespace
}  // namespace gsh

