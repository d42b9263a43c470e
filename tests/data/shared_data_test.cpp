// Loads every file of ../shared/data and checks point counts and finiteness.
#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include <pcl/common/io.h>
#include <pcl/common/point_tests.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <gtest/gtest.h>

#include "data/data_dir.h"
#include "gsh/io.h"
#include "gsh/pipeline.h"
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

}  // namespace
}  // namespace gsh
