#pragma once
// Training a model bundle from a labelled data set (issue 4): samples per object (a complete
// cloud and/or its partial views (view_elevations) of each mesh and of each point file of a whole object;
// other point files as they are), local features -> codebook, descriptors, then the chi^2 SVM
// with folds grouped by object instance.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "gsh/bundle.h"
#include "gsh/codebook_training.h"
#include "gsh/dataset.h"
#include "gsh/error.h"
#include "gsh/feature_cache.h"
#include "gsh/linear_svm.h"
#include "gsh/progress.h"
#include "gsh/svm_training.h"
#include "gsh/views.h"

namespace gsh {

enum class ViewMode { kComplete, kPartial, kBoth };

// "complete", "partial", "both".
std::string_view ViewModeName(ViewMode mode);
// The inverse of ViewModeName; kInvalidArgument on any other name.
Result<ViewMode> ParseViewMode(std::string_view name);
// Point files (no faces) in a data set: kAsIs, each is one sample whatever `views` says (a set
// of sensor views); kComplete, each is a whole object and gives the samples a mesh gives (its
// complete cloud and/or its views, by `views`), from a random subset of kDenseViewSamples of its
// points, with HPR's gamma for that density; kAuto, LooksComplete (gsh/views.h) decides per file.
enum class PointFileMode { kAsIs, kComplete, kAuto };
// "as-is", "complete", "auto".
std::string_view PointFileModeName(PointFileMode mode);
Result<PointFileMode> ParsePointFileMode(std::string_view name);

// Sets complete_points on the point files of items that `mode` makes whole objects (kAuto: loads
// each and runs LooksComplete, ~80 ms a file, its verdict kept in `cache`; a file that fails to
// load or to test stays as it is, and fails later as a sample). Returns how many were set.
// Meshes are left alone.
std::size_t ResolvePointFiles(std::vector<DatasetItem>& items, PointFileMode mode, int threads,
                              const FeatureCache& cache = FeatureCache());

// How the SVM is trained: kExact, libsvm on the whole chi^2 kernel matrix (memory O(n^2),
// refused above SvmTrainParams::max_samples); kLinear, Nystrom landmarks and linear machines
// (gsh/linear_svm.h, memory O(n x landmarks)); kAuto, exact up to max_samples samples, linear above.
enum class SvmPath { kAuto, kExact, kLinear };
// "auto", "exact", "linear"; kInvalidArgument on any other name.
std::string_view SvmPathName(SvmPath path);
Result<SvmPath> ParseSvmPath(std::string_view name);

// "gsh,esf" -> {kGsh, kEsf}; kInvalidArgument on an unknown, repeated or missing name.
Result<std::vector<DescriptorKind>> ParseDescriptorList(std::string_view list);

struct TrainOptions {
  std::vector<DescriptorKind> descriptors = {DescriptorKind::kGsh};  // concatenated, in order
  ViewMode views = ViewMode::kBoth;  // samples drawn from each mesh (and complete point file)
  // Whether a point file is a whole object, whose views are rendered too (only when `views` asks
  // for views): a model trained on complete objects alone knows views poorly (protocols (c)
  // against (d) in the README).
  PointFileMode point_files = PointFileMode::kAuto;
  std::size_t num_points = 2048;     // surface samples of a complete cloud
  // Partial views (of a kDenseViewSamples-point sampling), in the camera's frame as a sensor gives
  // them (VFH's viewpoint is the camera). Complete clouds keep the mesh's frame.
  ViewParams view_params = SensorFrameViews();
  // Training views as a depth camera of unknown noise gives them: each view's depth noise
  // (ViewParams::depth_noise, a fraction of the object's extent) drawn uniformly in [0, this],
  // seeded per view, so that clean and noisy views are both trained on; 0 = clean views only.
  float view_noise = 0.0f;
  // Training views with holes where a depth camera returns nothing (ViewParams::holes): each
  // view's hole fraction drawn uniformly in [0, this], seeded per view; 0 = whole views only.
  float view_holes = 0.0f;
  // Training views with another object in front (ViewParams::occlusion): each view's occluded
  // fraction drawn uniformly in [0, this], seeded per view; 0 = unoccluded views only.
  float view_occlusion = 0.0f;
  // A mesh's views as a depth camera sees the mesh (MeshVisibility: a depth buffer of its
  // triangles) instead of by HPR on its sampled points, which misses about a fifth of the visible
  // points and keeps some hidden ones (README, "Viewpoints"). Point files always use HPR.
  bool mesh_visibility = false;
  // The views' cameras: 4 azimuths at each of these elevations (RingViewpoints); the paper's
  // 30 and 60 by default. `viewpoints` indexes that set; {} = all of it.
  std::vector<float> view_elevations{kPaperViewElevations.begin(), kPaperViewElevations.end()};
  std::vector<int> viewpoints;       // partial views: indices into RingViewpoints(view_elevations)
  // true: a mesh's complete cloud and its views come from one sampling of kDenseViewSamples
  // points (at least num_points), the views subsets of it, as in the paper (Sec. V.A: "a subset
  // of points of the complete model that are visible"); with the object-extent scale the
  // pipeline then brings both to the same density. false: the complete cloud is a num_points
  // sampling of its own and the views come from another (the models made before).
  bool shared_sampling = true;
  // The codebook is trained on the complete cloud and all views of every training mesh,
  // whatever `views` selects for the SVM, so that rims and half neighbourhoods of a view have
  // surface types of their own even in a model trained on complete clouds.
  bool codebook_from_views = false;
  // A combination trained without views (views = kComplete): choose its kernel weights by how
  // well models trained on the other folds' complete clouds classify the views of each fold's
  // objects (rendered from the training meshes), not by cross-validation on complete clouds.
  bool select_weights_on_views = false;
  // The bundle's OOD threshold (gsh/classify.h): answers scoring above it are `unknown`. 0.95
  // flags about 5% of objects like the training ones.
  double unknown_threshold = 0.95;
  PipelineParams pipeline;           // B is pipeline.gsh.num_bins
  CodebookParams codebook;           // n_C is codebook.num_types; seed and threads set from below
  // Train the codebook even when no classifier descriptor needs one, so that a server on the
  // bundle can still compute GSH, BOW and GFPFH descriptors on request.
  bool always_codebook = false;
  SvmTrainParams svm;                // grids and folds; seed, threads and block sizes set from below
  SvmPath svm_path = SvmPath::kAuto;  // exact kernel up to svm.max_samples samples, linear above
  LinearSvmParams linear;             // the linear path's landmarks and solver
  std::uint64_t seed = 1;            // sampling, codebook and folds
  int threads = 0;                   // worker threads; 0 = std::thread::hardware_concurrency()
  std::string command_line;          // recorded in the summary
  // Per-sample local-feature rows and descriptors are read from / written to this directory
  // (gsh/feature_cache.h); "" = no cache. The model is the same with or without it.
  std::filesystem::path cache_dir;
  // Seconds since the epoch for the bundle's created_utc and model id (gsh-train: from
  // SOURCE_DATE_EPOCH, so that two trainings of the same data give the same bytes); < 0 = now.
  std::int64_t created_time = -1;
};

struct CacheStats {
  std::size_t hits = 0;
  std::size_t misses = 0;
};

// "local features", "descriptors" (objects), "codebook" (k-means iterations), "kernel distances"
// (rows), "SVM search" (fits), "calibration" (samples); called from the worker threads but never
// concurrently.
using TrainingProgress = StageProgress;
using ProgressFn = StageProgressFn;

// One of `count` parts of a data set's training objects: object i belongs to shard i % count
// (so every shard gets a share of each class and of each kind of file).
struct Shard {
  std::size_t index = 0;
  std::size_t count = 1;
};
// "i/n" with 0 <= i < n <= 100000 (Kubernetes' JOB_COMPLETION_INDEX counts from 0);
// kInvalidArgument otherwise.
Result<Shard> ParseShard(std::string_view text);

// How far a shard's extraction got (ExtractShard).
enum class ShardStage {
  kLocalFeatures,  // point files tested and the codebook's local-feature rows computed
  kDescriptors,    // and the samples' descriptors: everything the fit reads
};

struct ShardReport {
  std::size_t objects = 0;              // this shard's training objects
  std::size_t whole_point_files = 0;    // of them, point files taken for whole objects
  bool needs_codebook = false;          // whether a descriptor (or --with-codebook) needs one
  std::size_t local_ready = 0;          // objects of the whole set whose local features are cached
  std::size_t total_objects = 0;        // objects of the whole set
  ShardStage reached = ShardStage::kLocalFeatures;
  std::size_t samples = 0;              // descriptors computed or found (reached kDescriptors)
  std::size_t skipped = 0;              // samples whose pipeline failed
};

// Computes into the feature cache (options.cache_dir, required) what TrainModel(dataset,
// options) would compute for the objects of `shard`, up to `stop` (kDescriptors: as far as it
// can). The codebook needs the local features of every object: the descriptors of a
// codebook-using model are computed only once every shard's local features are in the cache
// (report.local_ready == total_objects; each shard then trains the same codebook from them),
// so such a set takes two rounds of shards before the fit. TrainModel with the same options then
// reads every sample from the cache and gives the model a single process gives, byte for byte.
// Shards may run at once on one cache directory (entries are written atomically); point files'
// tests start with the shard's own and take the others' from the cache when present.
Result<ShardReport> ExtractShard(const Dataset& dataset, const TrainOptions& options, Shard shard,
                                 ShardStage stop = ShardStage::kDescriptors, const ProgressFn& progress = {},
                                 CacheStats* cache_stats = nullptr);

// The OOD calibration of a trained SVM: the SupportSimilarity of the training samples flagged in
// `scored` (empty: all of them) against the support vectors of other objects (a support vector
// is matched to its sample by value, among all `features`), so the scores are those of objects
// the model has not seen, as a query's will be. With `held_out_decisions` (TrainedSvm's; empty:
// similarity alone) also each sample's confidence, the top class probability those held-out
// decision values give, and each sample's OodAtypicality among them all.
Result<OodCalibration> CalibrateOod(const SvmModel& svm, std::span<const std::vector<float>> features,
                                    std::span<const int> groups, std::span<const std::uint8_t> scored,
                                    std::span<const double> held_out_decisions, int threads,
                                    const ProgressFn& progress = {});

// Trains on dataset.train. A sample whose pipeline fails (a degenerate view, an unreadable file)
// is skipped and counted in summary.notes["skipped_samples"]; the run fails only on bad options,
// no usable sample, or when the codebook or the SVM cannot be trained (e.g. a class left with
// fewer than two objects). The result is the same whatever the thread count.
Result<ModelBundle> TrainModel(const Dataset& dataset, const TrainOptions& options,
                               const ProgressFn& progress = {}, CacheStats* cache_stats = nullptr);

}  // namespace gsh
