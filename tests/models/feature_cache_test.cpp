#include "gsh/feature_cache.h"

#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "gsh/bundle.h"
#include "gsh/dataset.h"
#include "gsh/training.h"
#include "models/synthetic_dataset.h"

namespace gsh {
namespace {

namespace fs = std::filesystem;
using namespace gsh::test;

DescriptorMatrix Sample() {
  DescriptorMatrix m(3, 4);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = 0.5f * static_cast<float>(i);
  return m;
}

std::vector<fs::path> Entries(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out.push_back(e.path());
  }
  return out;
}

TEST(CacheKeyTest, EveryPartAndItsBoundaryCounts) {
  EXPECT_EQ(CacheKey().Add("ab").Add("c").Hex(), CacheKey().Add("ab").Add("c").Hex());
  EXPECT_NE(CacheKey().Add("ab").Add("c").Hex(), CacheKey().Add("a").Add("bc").Hex());
  EXPECT_NE(CacheKey().Add(1.0).Hex(), CacheKey().Add(std::uint64_t{1}).Hex());
  EXPECT_EQ(CacheKey().Hex().size(), 32u);
}

TEST(FeatureCacheTest, RoundTripAndDisabled) {
  TempDir dir;
  const FeatureCache cache(dir.path() / "cache");
  const std::string key = CacheKey().Add("x").Hex();
  EXPECT_FALSE(cache.Get(key));
  cache.Put(key, Sample());
  auto back = cache.Get(key);
  ASSERT_TRUE(back);
  EXPECT_EQ(*back, Sample());
  EXPECT_EQ(cache.hits(), 1u);
  EXPECT_EQ(cache.misses(), 1u);
  const FeatureCache off;
  off.Put(key, Sample());
  EXPECT_FALSE(off.Get(key));
}

TEST(FeatureCacheTest, TruncatedOrCorruptEntriesAreMisses) {
  TempDir dir;
  const FeatureCache cache(dir.path());
  const std::string key = CacheKey().Add("y").Hex();
  cache.Put(key, Sample());
  const std::vector<fs::path> files = Entries(dir.path());
  ASSERT_EQ(files.size(), 1u);
  const auto size = fs::file_size(files[0]);
  {
    std::fstream f(files[0], std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size - 3));
    f.put('\x7f');
  }
  EXPECT_FALSE(cache.Get(key));  // a flipped byte in the values
  fs::resize_file(files[0], size / 2);
  EXPECT_FALSE(cache.Get(key));  // truncated
  cache.Put(key, Sample());      // rewritten in place
  EXPECT_TRUE(cache.Get(key));
}

// Shards write to one directory at once: writers of one key and of many keys, readers beside
// them. A reader sees a miss or one whole value, never a torn one; afterwards every key holds
// one of the values written to it and no temporary file is left.
TEST(FeatureCacheTest, ConcurrentWritersAndReadersSeeWholeEntries) {
  TempDir dir;
  const FeatureCache cache(dir.path());
  constexpr int kWriters = 6, kRounds = 40, kKeys = 5;
  const auto value = [](int writer, int key) {
    DescriptorMatrix m(64, 33);  // 8 KB: several write() calls each
    m.setConstant(static_cast<float>(writer * 100 + key));
    return m;
  };
  std::atomic<int> torn{0}, seen{0};
  {
    std::vector<std::jthread> threads;
    for (int w = 0; w < kWriters; ++w) {
      threads.emplace_back([&, w] {
        for (int r = 0; r < kRounds; ++r) {
          for (int k = 0; k < kKeys; ++k) cache.Put("shared" + std::to_string(k), value(w, k));
          cache.Put("own" + std::to_string(w) + "_" + std::to_string(r), value(w, r));
        }
      });
      threads.emplace_back([&] {
        for (int r = 0; r < kRounds * kKeys; ++r) {
          const std::optional<DescriptorMatrix> m = cache.Get("shared" + std::to_string(r % kKeys));
          if (!m) continue;
          ++seen;
          const float first = (*m)(0, 0);
          if (m->rows() != 64 || m->cols() != 33 || (m->array() != first).any()) ++torn;
        }
      });
    }
  }
  EXPECT_EQ(torn.load(), 0);
  EXPECT_GT(seen.load(), 0);
  for (int k = 0; k < kKeys; ++k) {
    const std::optional<DescriptorMatrix> m = cache.Get("shared" + std::to_string(k));
    ASSERT_TRUE(m);
    const int writer = static_cast<int>((*m)(0, 0)) / 100;
    ASSERT_GE(writer, 0);
    ASSERT_LT(writer, kWriters);
    EXPECT_EQ(*m, value(writer, k));
  }
  for (int w = 0; w < kWriters; ++w) {
    for (int r = 0; r < kRounds; ++r) {
      const std::string key = "own" + std::to_string(w) + "_" + std::to_string(r);
      EXPECT_TRUE(cache.Contains(key)) << key;
      EXPECT_EQ(cache.Get(key), value(w, r)) << key;
    }
  }
  for (const fs::path& entry : Entries(dir.path())) EXPECT_EQ(entry.extension(), ".bin") << entry;
  EXPECT_FALSE(cache.Contains("never written"));
  EXPECT_FALSE(FeatureCache().Contains("shared0"));
}

// ESF on two views of each mesh, a one-point SVM grid, the cache in dir.
TrainOptions CachedViewOptions(const fs::path& dir) {
  TrainOptions options;
  options.descriptors = {DescriptorKind::kEsf};
  options.views = ViewMode::kPartial;
  options.viewpoints = {0, 4};
  options.num_points = 600;
  options.svm.c_grid = {1.0};
  options.svm.gamma_factor_grid = {1.0};
  options.svm.folds = 2;
  options.threads = 2;
  options.cache_dir = dir;
  return options;
}

// A view setting that makes other samples: a cache filled by a training before `change` must not
// serve the one after it (no hits, another model), and serves that one entirely the next time. The
// note `note` (when given) names the setting before and after.
struct ViewSettingCase {
  unsigned seed;
  std::function<void(TrainOptions&)> change;
  std::string note, before, after;  // after: a prefix of the note's value
};

void ExpectViewSettingIsPartOfTheKey(const ViewSettingCase& c) {
  SilenceLibsvmOutput();
  TempDir data, cache_dir;
  WriteDataset(data.path(), 3, c.seed);
  Result<Dataset> dataset = ScanDataset(data.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = CachedViewOptions(cache_dir.path());
  CacheStats first_stats, changed_stats, again_stats;
  Result<ModelBundle> first = TrainModel(*dataset, options, {}, &first_stats);
  ASSERT_TRUE(first) << first.error().message;
  if (!c.note.empty()) {
    EXPECT_EQ(first->summary.notes.at(c.note), c.before);
  }
  c.change(options);
  Result<ModelBundle> changed = TrainModel(*dataset, options, {}, &changed_stats);
  ASSERT_TRUE(changed) << changed.error().message;
  if (!c.note.empty()) {
    EXPECT_EQ(changed->summary.notes.at(c.note).rfind(c.after, 0), 0u);
  }
  EXPECT_EQ(changed_stats.hits, 0u);
  EXPECT_NE(changed->svm.support_vectors, first->svm.support_vectors);
  Result<ModelBundle> again = TrainModel(*dataset, options, {}, &again_stats);
  ASSERT_TRUE(again) << again.error().message;
  EXPECT_EQ(again_stats.misses, 0u);
  EXPECT_EQ(again->svm.support_vectors, changed->svm.support_vectors);
}

// Noisy views (TrainOptions::view_noise) are other samples than clean ones.
TEST(FeatureCacheTest, TheViewsDepthNoiseIsPartOfTheKey) {
  ExpectViewSettingIsPartOfTheKey({43, [](TrainOptions& o) { o.view_noise = 0.02f; }, "", "", ""});
}

// Views from other elevations (TrainOptions::view_elevations) are other samples: view 0 of
// {0, 30} is not view 0 of the paper's {30, 60}.
TEST(FeatureCacheTest, TheViewElevationsArePartOfTheKey) {
  ExpectViewSettingIsPartOfTheKey(
      {47, [](TrainOptions& o) { o.view_elevations = {0.0f, 30.0f}; }, "view_elevations", "30,60", "0,30"});
}

// Views from nearer cameras (ViewParams::distance_factor) are other samples: a camera at 2 bounding
// radii sees less of the object than one at 5.
TEST(FeatureCacheTest, TheViewDistanceIsPartOfTheKey) {
  ExpectViewSettingIsPartOfTheKey({59, [](TrainOptions& o) { o.view_params.distance_factor = 2.0f; },
                                   "view_distance", "5 bounding radii", "2 bounding radii"});
}

// Views with holes (TrainOptions::view_holes) are other samples than whole ones.
TEST(FeatureCacheTest, TheViewsHolesArePartOfTheKey) {
  ExpectViewSettingIsPartOfTheKey({61, [](TrainOptions& o) { o.view_holes = 0.3f; }, "", "", ""});
}

// Views with table points under the object (ViewParams::support_plane, gsh-eval's
// --test-support-plane) are other samples than views without.
TEST(FeatureCacheTest, TheViewsSupportPlaneIsPartOfTheKey) {
  ExpectViewSettingIsPartOfTheKey({67, [](TrainOptions& o) { o.view_params.support_plane = 0.1f; }, "", "", ""});
}

// Views by the mesh's depth buffer (TrainOptions::mesh_visibility) are other samples than HPR's.
TEST(FeatureCacheTest, TheViewsVisibilityIsPartOfTheKey) {
  ExpectViewSettingIsPartOfTheKey({53, [](TrainOptions& o) { o.mesh_visibility = true; }, "view_visibility", "hpr",
                                   "mesh"});
}

// Complete clouds of 600 points and a small SVM grid, with the cache in dir.
TrainOptions QuickCachedOptions(const fs::path& dir) {
  TrainOptions options;
  options.views = ViewMode::kComplete;
  options.num_points = 600;
  options.svm.c_grid = {1.0, 10.0};
  options.svm.gamma_factor_grid = {1.0};
  options.svm.folds = 2;
  options.threads = 2;
  options.cache_dir = dir;
  return options;
}

TEST(FeatureCacheTest, RetrainingReadsEverySampleAndGivesTheSameModel) {
  SilenceLibsvmOutput();
  TempDir data, cache_dir;
  WriteDataset(data.path(), 3, 41);
  Result<Dataset> dataset = ScanDataset(data.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = QuickCachedOptions(cache_dir.path());
  options.descriptors = {DescriptorKind::kGsh, DescriptorKind::kEsf};
  options.codebook.num_types = 4;
  options.pipeline.gsh.num_bins = 5;

  CacheStats first, second;
  Result<ModelBundle> cold = TrainModel(*dataset, options, {}, &first);
  ASSERT_TRUE(cold) << cold.error().message;
  EXPECT_EQ(first.hits, 0u);
  EXPECT_EQ(first.misses, 2u * 9u + 1u);  // 9 objects: codebook rows, then descriptors; the codebook
  Result<ModelBundle> warm = TrainModel(*dataset, options, {}, &second);
  ASSERT_TRUE(warm) << warm.error().message;
  EXPECT_EQ(second.hits, 1u + 9u);  // the codebook (its rows not read again), then descriptors
  EXPECT_EQ(second.misses, 0u);
  EXPECT_EQ(warm->codebook->centres, cold->codebook->centres);
  EXPECT_EQ(warm->svm.support_vectors, cold->svm.support_vectors);
  EXPECT_EQ(warm->svm.coefficients, cold->svm.coefficients);

  // Another parameter is another key: nothing read.
  CacheStats third;
  options.pipeline.gsh.num_bins = 6;
  ASSERT_TRUE(TrainModel(*dataset, options, {}, &third));
  EXPECT_EQ(third.hits, 0u);

  // A changed file is recomputed (size and modification time are in the key).
  const fs::path file = dataset->train.front().path;
  { std::ofstream(file, std::ios::app) << "\n# touched\n"; }
  CacheStats fourth;
  options.pipeline.gsh.num_bins = 5;
  ASSERT_TRUE(TrainModel(*dataset, options, {}, &fourth));
  EXPECT_EQ(fourth.misses, 3u);  // its codebook rows, so the codebook, and its descriptors
}

// A sample the pipeline rejects is cached as its reason: the rerun computes nothing and skips it
// for the same reason, so the bundle is the same byte for byte.
TEST(FeatureCacheTest, RejectedSamplesAreCachedWithTheirReason) {
  SilenceLibsvmOutput();
  TempDir data, cache_dir;
  WriteDataset(data.path(), 3, 41);
  {
    std::ofstream flat(data.path() / "box" / "flat.xyz");  // one point five times: no surface
    for (int i = 0; i < 5; ++i) flat << "1 2 3\n";
  }
  Result<Dataset> dataset = ScanDataset(data.path());
  ASSERT_TRUE(dataset) << dataset.error().message;
  TrainOptions options = QuickCachedOptions(cache_dir.path());
  options.descriptors = {DescriptorKind::kEsf};
  options.created_time = 1700000000;

  CacheStats first, second;
  Result<ModelBundle> cold = TrainModel(*dataset, options, {}, &first);
  ASSERT_TRUE(cold) << cold.error().message;
  EXPECT_EQ(first.misses, 10u);
  EXPECT_EQ(cold->summary.notes.at("skipped_samples"), "1");
  const auto reason = cold->summary.notes.find("first_skip_reason");
  ASSERT_NE(reason, cold->summary.notes.end());
  EXPECT_NE(reason->second.find("flat.xyz: "), std::string::npos) << reason->second;

  Result<ModelBundle> warm = TrainModel(*dataset, options, {}, &second);
  ASSERT_TRUE(warm) << warm.error().message;
  EXPECT_EQ(second.hits, 10u);
  EXPECT_EQ(second.misses, 0u) << "the rejected sample was computed again";
  EXPECT_EQ(warm->summary.notes.at("first_skip_reason"), reason->second);
  EXPECT_EQ(EncodeBundle(*warm), EncodeBundle(*cold));
}

}  // namespace
}  // namespace gsh
