#include "gsh/training.h"

#include "parallel.h"
#include "training_internal.h"

#include <algorithm>
#include <random>
#include <atomic>
#include <cmath>
#include <ctime>
#include <map>
#include <mutex>
#include <set>
#include <span>
#include <optional>
#include <thread>
#include <unordered_map>
#include <limits>

#include "gsh/classify.h"
#include "gsh/feature_cache.h"
#include "gsh/io.h"
#include "gsh/names.h"
#include "gsh/preprocess.h"
#include "gsh/text.h"

namespace gsh {
namespace {

using models_detail::ParallelFor;
using models_detail::ResolveThreads;
using models_detail::Slot;
using models_detail::SlotsPerObject;
using models_detail::MakeSamples;
using models_detail::CodebookRowsPerSample;
using models_detail::StrideRows;
using models_detail::TrainCodebookOnRows;
using models_detail::TrainClassifier;

struct ObjectResult {
  std::vector<std::optional<std::vector<float>>> features;  // one per slot; empty = skipped
  std::string first_error;                                  // why the first skipped slot failed
};

// The partial views in use: options.viewpoints, or all of RingViewpoints(options.view_elevations).
std::vector<Viewpoint> SelectedViewpoints(const TrainOptions& options) {
  const std::vector<Viewpoint> all = RingViewpoints(options.view_elevations);
  if (options.viewpoints.empty()) return all;
  std::vector<Viewpoint> chosen;
  for (int v : options.viewpoints) chosen.push_back(all[static_cast<std::size_t>(v)]);
  return chosen;
}

// `seconds` since the epoch (< 0: now) in UTC, strftime's format.
std::string UtcTime(std::int64_t seconds, const char* format) {
  const std::time_t now = seconds >= 0 ? static_cast<std::time_t>(seconds) : std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, format, &tm);
  return buffer;
}

// The file as the cache knows it: its path, size and modification time.
void AddFileIdentity(CacheKey& key, const std::filesystem::path& path) {
  std::error_code ec;
  const std::filesystem::path canonical = std::filesystem::weakly_canonical(path, ec);
  key.Add((ec ? path : canonical).string());
  key.Add(static_cast<std::uint64_t>(std::filesystem::file_size(path, ec)));
  key.Add(static_cast<std::uint64_t>(std::filesystem::last_write_time(path, ec).time_since_epoch().count()));
}

// Everything that determines an object's samples: the file (path, size, modification time), the
// sampling (views, viewpoints, points, view parameters, seed) and every pipeline parameter.
CacheKey ObjectKey(const DatasetItem& item, std::size_t index, const TrainOptions& options) {
  CacheKey key;
  key.Add("gsh-sample/2");
  key.Add(static_cast<std::uint64_t>(options.shared_sampling));
  AddFileIdentity(key, item.path);
  key.Add(static_cast<std::uint64_t>(item.is_mesh)).Add(ViewModeName(options.views));
  if (item.complete_points) key.Add("complete points");  // (mesh keys as before)
  key.Add(static_cast<std::uint64_t>(options.viewpoints.size()));
  for (int v : options.viewpoints) key.Add(static_cast<std::uint64_t>(v));
  if (!std::ranges::equal(options.view_elevations, kPaperViewElevations)) {  // (the paper's keys as before)
    key.Add("view elevations").Add(static_cast<std::uint64_t>(options.view_elevations.size()));
    for (float e : options.view_elevations) key.Add(e);
  }
  key.Add(static_cast<std::uint64_t>(options.num_points)).Add(static_cast<std::uint64_t>(kDenseViewSamples));
  const ViewParams& view = options.view_params;
  key.Add(view.distance_factor).Add(view.up.x()).Add(view.up.y()).Add(view.up.z()).Add(view.hpr.radius_exponent);
  key.Add(static_cast<std::uint64_t>(view.sensor_frame));
  if ((view.depth_noise > 0.0f || options.view_noise > 0.0f) && models_detail::RendersViews(item, options.views)) {
    key.Add("depth noise").Add(view.depth_noise).Add(options.view_noise);  // (noiseless keys as before)
  }
  if ((view.holes > 0.0f || options.view_holes > 0.0f) && models_detail::RendersViews(item, options.views)) {
    // (keys without them as before; /2: CutHoles passes over a ball that would take most of a view)
    key.Add("holes/2").Add(view.holes).Add(options.view_holes);
  }
  if (view.support_plane > 0.0f && models_detail::RendersViews(item, options.views)) {
    key.Add("support plane").Add(view.support_plane);  // (keys without it as before)
  }
  if (view.support_plane_removal > 0.0f && models_detail::RendersViews(item, options.views)) {
    key.Add("support plane removed").Add(view.support_plane_removal);  // (keys without it as before)
  }
  if ((view.occlusion > 0.0f || options.view_occlusion > 0.0f) && models_detail::RendersViews(item, options.views)) {
    key.Add("occlusion").Add(view.occlusion).Add(options.view_occlusion);  // (keys without it as before)
  }
  if (view.flying_pixels > 0.0f && models_detail::RendersViews(item, options.views)) {
    key.Add("flying pixels").Add(view.flying_pixels);  // (keys without them as before)
  }
  if (options.mesh_visibility && item.is_mesh && options.views != ViewMode::kComplete) {
    key.Add("mesh visibility");  // (HPR keys as before)
  }
  key.Add(options.seed + 2 * static_cast<std::uint64_t>(index));
  key.Add(PipelineFingerprint(options.pipeline));
  return key;
}

std::string CodebookFingerprint(const Codebook* codebook) {
  if (codebook == nullptr) return "none";
  CacheKey key;
  key.Add(std::string_view(reinterpret_cast<const char*>(codebook->centres.data()),
                           static_cast<std::size_t>(codebook->centres.size()) * sizeof(float)));
  key.Add(static_cast<double>(codebook->offset));
  return key.Hex();
}

// Looks up every slot of an object; misses are nullopt. All-miss when the cache is off.
std::vector<std::optional<DescriptorMatrix>> Lookup(const FeatureCache& cache, const std::vector<std::string>& keys) {
  std::vector<std::optional<DescriptorMatrix>> out(keys.size());
  for (std::size_t j = 0; j < keys.size() && cache.enabled(); ++j) out[j] = cache.Get(keys[j]);
  return out;
}

bool AllFound(const std::vector<std::optional<DescriptorMatrix>>& found) {
  return std::all_of(found.begin(), found.end(), [](const auto& m) { return m.has_value(); });
}

// What the codebook is trained on: the options its samples are drawn with (all views with
// codebook_from_views) and the rows kept per sample, which depends on the whole set.
struct CodebookPlan {
  TrainOptions options;
  std::size_t cap = 0;
};

CodebookPlan PlanCodebook(const std::vector<DatasetItem>& items, const TrainOptions& train_options) {
  CodebookPlan plan{train_options, 0};
  if (plan.options.codebook_from_views) {
    plan.options.views = ViewMode::kBoth;
    plan.options.viewpoints = {};
  }
  std::size_t total_slots = 0;
  for (const DatasetItem& item : items) total_slots += SlotsPerObject(item, plan.options);
  plan.cap = CodebookRowsPerSample(total_slots, plan.options);
  return plan;
}

std::vector<std::string> LocalFeatureKeys(const DatasetItem& item, std::size_t index, const CodebookPlan& plan) {
  std::vector<std::string> keys;
  const CacheKey base = ObjectKey(item, index, plan.options);
  for (std::size_t j = 0; j < SlotsPerObject(item, plan.options); ++j)
    keys.push_back(CacheKey(base).Add(j).Add("rows").Add(plan.cap).Hex());
  return keys;
}

// An object's local-feature rows for the codebook, one matrix per sample (0 x 0 for a sample
// whose pipeline failed: cached like the others, so that a shard can tell the object is done).
std::vector<DescriptorMatrix> LocalFeatureRows(const DatasetItem& item, std::size_t index, const CodebookPlan& plan,
                                               const FeatureCache& cache) {
  const std::vector<std::string> keys = LocalFeatureKeys(item, index, plan);
  std::vector<std::optional<DescriptorMatrix>> found = Lookup(cache, keys);
  std::vector<DescriptorMatrix> rows;
  if (cache.enabled() && AllFound(found)) {
    for (auto& m : found) rows.push_back(std::move(*m));
    return rows;
  }
  std::vector<Slot> samples = MakeSamples(item, index, plan.options);
  for (std::size_t j = 0; j < samples.size(); ++j) {
    if (found[j]) {
      rows.push_back(std::move(*found[j]));
      continue;
    }
    Result<LocalFeatures> local = samples[j].cloud ? ComputeLocalFeatures(*samples[j].cloud, plan.options.pipeline)
                                                   : Result<LocalFeatures>(std::unexpected(samples[j].cloud.error()));
    rows.push_back(local ? StrideRows(local->descriptors, plan.cap) : DescriptorMatrix());
    cache.Put(keys[j], rows.back());
  }
  return rows;
}

std::string CodebookKeyOf(const std::vector<DatasetItem>& items, const CodebookPlan& plan) {
  CacheKey key;
  key.Add("gsh-codebook/1");
  for (std::size_t i = 0; i < items.size(); ++i) {
    for (const std::string& rows : LocalFeatureKeys(items[i], i, plan)) key.Add(rows);
  }
  const CodebookParams& c = plan.options.codebook;
  key.Add(static_cast<std::uint64_t>(c.num_types)).Add(static_cast<double>(c.offset));
  key.Add(static_cast<std::uint64_t>(c.update)).Add(static_cast<std::uint64_t>(c.median_iterations));
  key.Add(static_cast<std::uint64_t>(c.max_iterations)).Add(c.tolerance);
  key.Add(static_cast<std::uint64_t>(c.max_samples)).Add(plan.options.seed);
  return key.Hex();
}

}  // namespace

std::string models_detail::CodebookCacheKey(const std::vector<DatasetItem>& items, const TrainOptions& train_options) {
  return CodebookKeyOf(items, PlanCodebook(items, train_options));
}

namespace {

// A codebook the cache holds under key, when it is a valid one.
std::optional<Codebook> CachedCodebook(const FeatureCache& cache, const std::string& key, float offset) {
  if (!cache.enabled()) return std::nullopt;
  std::optional<DescriptorMatrix> centres = cache.Get(key);
  if (!centres) return std::nullopt;
  Codebook codebook{std::move(*centres), offset};
  if (!ValidateCodebook(codebook)) return std::nullopt;
  return codebook;
}

// The codebook of every object's pooled local-feature rows. k-means is deterministic for given
// rows, parameters and seed, whatever the thread count, so the result is cached too: a retrained
// model, every shard after the first and the fit after the shards read it instead of training
// it again.
Result<Codebook> TrainPooledCodebook(const Dataset& dataset, const TrainOptions& train_options, int threads,
                                     const ProgressFn& progress, const FeatureCache& cache) {
  const std::vector<DatasetItem>& items = dataset.train;
  const CodebookPlan plan = PlanCodebook(items, train_options);
  const std::string key = CodebookKeyOf(items, plan);
  if (std::optional<Codebook> cached = CachedCodebook(cache, key, train_options.codebook.offset)) return *cached;
  std::vector<std::vector<DescriptorMatrix>> per_object(items.size());
  ParallelFor(items.size(), threads, "local features", progress,
              [&](std::size_t i) { per_object[i] = LocalFeatureRows(items[i], i, plan, cache); });
  std::vector<DescriptorMatrix> pooled;
  for (auto& object : per_object) {
    for (DescriptorMatrix& m : object) {
      if (m.rows() > 0) pooled.push_back(std::move(m));
    }
  }
  Result<Codebook> codebook = TrainCodebookOnRows(pooled, plan.options, threads, progress);
  if (codebook) cache.Put(key, codebook->centres);
  return codebook;
}

// A sample whose pipeline failed is cached too, as its error message: one row whose first value
// is NaN (a descriptor is finite), then the message's bytes, so that a rerun neither computes it
// again nor loses why it was skipped (the bundle's first_skip_reason).
DescriptorMatrix FailureEntry(const std::string& message) {
  DescriptorMatrix m(1, static_cast<Eigen::Index>(message.size() + 1));
  m(0, 0) = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < message.size(); ++i)
    m(0, static_cast<Eigen::Index>(i + 1)) = static_cast<float>(static_cast<unsigned char>(message[i]));
  return m;
}

std::optional<std::string> FailureOf(const DescriptorMatrix& m) {
  if (m.size() == 0 || !std::isnan(m.data()[0])) return std::nullopt;
  std::string message;
  for (Eigen::Index i = 1; i < m.size(); ++i) message.push_back(static_cast<char>(static_cast<int>(m.data()[i])));
  return message;
}

// One slot's outcome into result: its features, or a skip with its reason.
void AddSlot(ObjectResult& result, const DatasetItem& item, Result<std::vector<float>> features) {
  if (!features) {
    if (result.first_error.empty()) result.first_error = item.path.string() + ": " + features.error().message;
    result.features.emplace_back();
    return;
  }
  result.features.emplace_back(std::move(*features));
}

Result<std::vector<float>> FromEntry(const DescriptorMatrix& m) {
  if (std::optional<std::string> failure = FailureOf(m)) return MakeError(ErrorCode::kFailedPrecondition, *failure);
  return std::vector<float>(m.data(), m.data() + m.size());
}

ObjectResult DescribeObject(const DatasetItem& item, std::size_t index, const TrainOptions& options,
                            const Codebook* codebook, const FeatureCache& cache) {
  ObjectResult result;
  const std::size_t slots = SlotsPerObject(item, options);
  std::vector<std::string> keys;
  CacheKey base = ObjectKey(item, index, options);
  base.Add("descriptors").Add(CodebookFingerprint(codebook));
  for (DescriptorKind kind : options.descriptors) base.Add(DescriptorKindName(kind));
  for (std::size_t j = 0; j < slots; ++j) keys.push_back(CacheKey(base).Add(j).Hex());
  std::vector<std::optional<DescriptorMatrix>> found = Lookup(cache, keys);
  if (cache.enabled() && AllFound(found)) {
    for (const auto& m : found) AddSlot(result, item, FromEntry(*m));
    return result;
  }
  std::vector<Slot> samples = MakeSamples(item, index, options);
  for (std::size_t j = 0; j < samples.size(); ++j) {
    if (found[j]) {
      AddSlot(result, item, FromEntry(*found[j]));
      continue;
    }
    const Slot& slot = samples[j];
    Result<PreparedCloud> prepared = slot.cloud ? PrepareCloud(*slot.cloud, options.descriptors, options.pipeline)
                                                : Result<PreparedCloud>(std::unexpected(slot.cloud.error()));
    Result<std::vector<float>> features =
        prepared ? FeatureVector(*prepared, options.descriptors, codebook, options.pipeline)
                 : Result<std::vector<float>>(std::unexpected(prepared.error()));
    cache.Put(keys[j], features ? DescriptorMatrix(Eigen::Map<const DescriptorMatrix>(
                                      features->data(), 1, static_cast<Eigen::Index>(features->size())))
                                : FailureEntry(features.error().message));
    AddSlot(result, item, std::move(features));
  }
  return result;
}

Status ValidateOptions(const Dataset& dataset, const TrainOptions& options) {
  if (options.descriptors.empty()) return MakeError(ErrorCode::kInvalidArgument, "no descriptor selected");
  if (options.num_points == 0) return MakeError(ErrorCode::kInvalidArgument, "num_points must be positive");
  if (options.threads < 0) return MakeError(ErrorCode::kInvalidArgument, "threads must be >= 0");
  if (!(options.unknown_threshold > 0.0 && options.unknown_threshold <= 1.0)) {
    return MakeError(ErrorCode::kInvalidArgument, "unknown_threshold must be in (0, 1]");
  }
  if (Status s = models_detail::ValidateViewpoints(options.viewpoints, options.view_elevations); !s) return s;
  if (dataset.classes.size() < 2) return MakeError(ErrorCode::kInvalidArgument, "training needs at least two classes");
  if (dataset.train.empty()) return MakeError(ErrorCode::kInvalidArgument, "no training files");
  if (!(options.view_occlusion >= 0.0f && options.view_occlusion <= 0.7f)) {
    return MakeError(ErrorCode::kInvalidArgument, "view_occlusion must be in [0, 0.7] (a fraction of a view's points)");
  }
  if (!(options.view_holes >= 0.0f && options.view_holes <= 0.5f)) {
    return MakeError(ErrorCode::kInvalidArgument, "view_holes must be in [0, 0.5] (a fraction of a view's points)");
  }
  if (!(options.view_noise >= 0.0f && options.view_noise <= 0.2f)) {
    return MakeError(ErrorCode::kInvalidArgument, "view_noise must be in [0, 0.2] (a fraction of the object's extent)");
  }
  return ValidatePipelineParams(options.pipeline);
}

}  // namespace

namespace models_detail {

Status ValidateViewpoints(std::span<const int> viewpoints, std::span<const float> elevations) {
  if (Status s = ValidateViewElevations(elevations); !s) return s;
  const auto count = static_cast<int>(4 * elevations.size());
  for (int v : viewpoints) {
    if (v < 0 || v >= count) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "viewpoint index " + std::to_string(v) + " outside 0.." + std::to_string(count - 1));
    }
  }
  return {};
}

bool RendersViews(const DatasetItem& item, ViewMode views) {
  return item.is_mesh || (item.complete_points && views != ViewMode::kComplete);
}

DenseObject DenseObjectCloud(const DatasetItem& item, std::uint64_t seed, std::size_t num_points,
                             const ViewParams& view_params) {
  DenseObject out{MakeError(ErrorCode::kInternal, "unset"), view_params, std::nullopt};
  if (item.is_mesh) {
    Result<Mesh> mesh = LoadMesh(item.path);
    out.cloud = mesh ? SampleSurface(*mesh, {.num_points = std::max(num_points, kDenseViewSamples), .seed = seed})
                     : Result<Cloud>(std::unexpected(mesh.error()));
    if (mesh) out.mesh = std::move(*mesh);
    return out;
  }
  Result<Cloud> points = LoadCloud(item.path);
  if (!points) {
    out.cloud = std::unexpected(points.error());
    return out;
  }
  out.cloud = RandomSubset(*points, kDenseViewSamples, seed);
  out.view_params.hpr.radius_exponent = HprRadiusExponentFor(out.cloud->size());
  return out;
}

Result<Cloud> RenderObjectView(const DenseObject& object, const Viewpoint& viewpoint, const ViewParams& params,
                               bool mesh_visibility) {
  if (!object.cloud) return std::unexpected(object.cloud.error());
  if (mesh_visibility && object.mesh) return RenderPartialView(*object.cloud, *object.mesh, viewpoint, params);
  return RenderPartialView(*object.cloud, viewpoint, params);
}

bool SlotIsView(const DatasetItem& item, const TrainOptions& options, std::size_t slot) {
  if (!RendersViews(item, options.views)) return !item.is_mesh && !item.complete_points;
  return options.views == ViewMode::kPartial || (options.views == ViewMode::kBoth && slot > 0);
}

std::size_t SlotsPerObject(const DatasetItem& item, const TrainOptions& options) {
  if (!RendersViews(item, options.views)) return 1;
  const std::size_t views = options.viewpoints.empty() ? 4 * options.view_elevations.size() : options.viewpoints.size();
  switch (options.views) {
    case ViewMode::kComplete: return 1;
    case ViewMode::kPartial: return views;
    case ViewMode::kBoth: return views + 1;
  }
  return 1;
}

ViewParams NoiseSeeded(ViewParams params, std::uint64_t object_seed, std::size_t slot, float max_noise,
                       float max_holes, float max_occlusion) {
  params.noise_seed = object_seed * 64 + static_cast<std::uint64_t>(slot) + 1;
  if (max_noise > 0.0f) {
    std::mt19937_64 rng(params.noise_seed ^ 0x9e3779b97f4a7c15ULL);
    params.depth_noise = std::uniform_real_distribution<float>(0.0f, max_noise)(rng);
  }
  if (max_holes > 0.0f) {  // a generator of its own, so that the noise drawn stays as without holes
    std::mt19937_64 rng(params.noise_seed ^ 0xbb67ae8584caa73bULL);
    params.holes = std::uniform_real_distribution<float>(0.0f, max_holes)(rng);
  }
  if (max_occlusion > 0.0f) {  // and one more, so that noise and holes stay as without occlusion
    std::mt19937_64 rng(params.noise_seed ^ 0xa54ff53a5f1d36f1ULL);
    params.occlusion = std::uniform_real_distribution<float>(0.0f, max_occlusion)(rng);
  }
  return params;
}

// The object's samples, regenerated identically on every call (seeds derive from its index).
std::vector<Slot> MakeSamples(const DatasetItem& item, std::size_t index, const TrainOptions& options) {
  const std::size_t count = SlotsPerObject(item, options);
  std::vector<Slot> slots(count);
  if (!RendersViews(item, options.views)) {
    slots[0].cloud = LoadCloud(item.path);
    return slots;
  }
  const std::uint64_t seed = options.seed + 2 * static_cast<std::uint64_t>(index);
  std::size_t next = 0;
  if (options.shared_sampling || !item.is_mesh) {
    const DenseObject object = DenseObjectCloud(item, seed, options.num_points, options.view_params);
    if (options.views != ViewMode::kPartial) slots[next++].cloud = object.cloud;
    if (options.views == ViewMode::kComplete) return slots;
    for (const Viewpoint& viewpoint : SelectedViewpoints(options)) {
      const ViewParams view_params =
          NoiseSeeded(object.view_params, seed, next, options.view_noise, options.view_holes, options.view_occlusion);
      slots[next++].cloud = RenderObjectView(object, viewpoint, view_params, options.mesh_visibility);
    }
    return slots;
  }
  Result<Mesh> mesh = LoadMesh(item.path);
  if (!mesh) {
    for (Slot& slot : slots) slot.cloud = std::unexpected(mesh.error());
    return slots;
  }
  if (options.views != ViewMode::kPartial) {
    slots[next++].cloud = SampleSurface(*mesh, {.num_points = options.num_points, .seed = seed});
  }
  if (options.views == ViewMode::kComplete) return slots;
  const DenseObject dense{SampleSurface(*mesh, {.num_points = kDenseViewSamples, .seed = seed + 1}),
                          options.view_params, std::move(*mesh)};
  for (const Viewpoint& viewpoint : SelectedViewpoints(options)) {
    const ViewParams view_params =
        NoiseSeeded(options.view_params, seed, next, options.view_noise, options.view_holes, options.view_occlusion);
    slots[next++].cloud = RenderObjectView(dense, viewpoint, view_params, options.mesh_visibility);
  }
  return slots;
}

std::size_t CodebookRowsPerSample(std::size_t total_samples, const TrainOptions& options) {
  const std::size_t max = options.codebook.max_samples;
  if (max == 0 || total_samples == 0) return 0;
  return 2 * ((max + total_samples - 1) / total_samples);
}

// Evenly strided rows, at most cap (0 = all).
DescriptorMatrix StrideRows(const DescriptorMatrix& m, std::size_t cap) {
  const auto rows = static_cast<std::size_t>(m.rows());
  if (cap == 0 || rows <= cap) return m;
  DescriptorMatrix out(static_cast<Eigen::Index>(cap), m.cols());
  for (std::size_t i = 0; i < cap; ++i) {
    out.row(static_cast<Eigen::Index>(i)) = m.row(static_cast<Eigen::Index>(i * rows / cap));
  }
  return out;
}

Result<Codebook> TrainCodebookOnRows(std::span<const DescriptorMatrix> pooled, const TrainOptions& options, int threads,
                                     const ProgressFn& progress) {
  Eigen::Index rows = 0, cols = 0;
  for (const DescriptorMatrix& m : pooled) {
    rows += m.rows();
    cols = m.cols();
  }
  if (rows == 0) return MakeError(ErrorCode::kFailedPrecondition, "no sample yielded local features for the codebook");
  DescriptorMatrix all(rows, cols);
  Eigen::Index at = 0;
  for (const DescriptorMatrix& m : pooled) {
    all.middleRows(at, m.rows()) = m;
    at += m.rows();
  }
  CodebookParams params = options.codebook;
  params.seed = options.seed;
  params.threads = threads;
  params.progress = progress;
  Result<Codebook> codebook = TrainCodebook(all, params);
  if (!codebook) return MakeError(codebook.error().code, "codebook: " + codebook.error().message);
  return codebook;
}

Result<TrainedSvm> TrainClassifier(std::span<const std::vector<float>> features, std::span<const int> labels,
                                   std::span<const int> groups, const TrainOptions& options,
                                   const Codebook* codebook, int threads, const ProgressFn& progress) {
  SvmTrainParams params = options.svm;
  params.seed = options.seed;
  params.threads = threads;
  params.progress = progress;
  if (params.kernel.block_sizes.empty()) {
    for (DescriptorKind kind : options.descriptors) {
      Result<int> length = DescriptorLength(kind, options.pipeline, codebook);
      if (!length) return std::unexpected(length.error());
      params.kernel.block_sizes.push_back(*length);
    }
  }
  if (params.weight_grid.empty()) params.weight_grid = DefaultWeightGrid(params.kernel.block_sizes.size());
  const bool linear = options.svm_path == SvmPath::kLinear ||
                      (options.svm_path == SvmPath::kAuto && features.size() > params.max_samples);
  Result<TrainedSvm> svm = linear ? TrainLinearSvmWithReport(features, labels, groups, params, options.linear)
                                  : TrainSvmWithReport(features, labels, groups, params);
  if (!svm) return MakeError(svm.error().code, "SVM: " + svm.error().message);
  return svm;
}

std::vector<std::vector<double>> DefaultWeightGrid(std::size_t blocks) {
  // Uniform, and each descriptor dominant (4:1 against the others together): the choice decides
  // how much each one counts, so a weak descriptor cannot drag a strong one down.
  std::vector<std::vector<double>> grid;
  if (blocks < 2) return grid;
  grid.push_back(std::vector<double>(blocks, 1.0));
  for (std::size_t b = 0; b < blocks; ++b) {
    std::vector<double> w(blocks, 0.2 / static_cast<double>(blocks - 1));
    w[b] = 0.8;
    grid.push_back(std::move(w));
  }
  return grid;
}

Result<std::vector<double>> SelectWeightsOnViews(std::span<const std::vector<float>> features,
                                                 std::span<const int> labels, std::span<const int> groups,
                                                 std::span<const std::vector<float>> views,
                                                 std::span<const int> view_labels, std::span<const int> view_groups,
                                                 const TrainOptions& options, const Codebook* codebook, int threads) {
  std::vector<std::vector<double>> grid =
      options.svm.weight_grid.empty() ? DefaultWeightGrid(options.descriptors.size()) : options.svm.weight_grid;
  if (grid.size() < 2) return grid.empty() ? std::vector<double>{} : grid.front();
  if (views.empty()) return MakeError(ErrorCode::kFailedPrecondition, "no views to choose the kernel weights on");
  // As many folds as the class with the fewest objects allows (at most options.svm.folds).
  std::map<int, std::set<int>> groups_of_class;
  for (std::size_t i = 0; i < labels.size(); ++i) groups_of_class[labels[i]].insert(groups[i]);
  int num_folds = options.svm.folds;
  for (const auto& [label, members] : groups_of_class) num_folds = std::min(num_folds, static_cast<int>(members.size()));
  if (num_folds < 2) return MakeError(ErrorCode::kFailedPrecondition, "choosing weights on views needs 2 objects a class");
  Result<std::vector<int>> folds = AssignGroupedFolds(labels, groups, num_folds, options.seed);
  if (!folds) return std::unexpected(folds.error());
  std::map<int, int> fold_of_group;
  for (std::size_t i = 0; i < groups.size(); ++i) fold_of_group[groups[i]] = (*folds)[i];
  double best_accuracy = -1.0;
  std::size_t best = 0;
  for (std::size_t w = 0; w < grid.size(); ++w) {
    TrainOptions fixed = options;
    fixed.svm.weight_grid = {grid[w]};
    std::size_t correct = 0, total = 0;
    for (int f = 0; f < num_folds; ++f) {
      std::vector<std::vector<float>> fold_features;
      std::vector<int> fold_labels, fold_groups;
      for (std::size_t i = 0; i < features.size(); ++i) {
        if ((*folds)[i] == f) continue;
        fold_features.push_back(features[i]);
        fold_labels.push_back(labels[i]);
        fold_groups.push_back(groups[i]);
      }
      Result<TrainedSvm> svm = TrainClassifier(fold_features, fold_labels, fold_groups, fixed, codebook, threads);
      if (!svm) return std::unexpected(svm.error());
      for (std::size_t v = 0; v < views.size(); ++v) {
        const auto it = fold_of_group.find(view_groups[v]);
        if (it == fold_of_group.end() || it->second != f) continue;
        Result<int> label = PredictLabel(svm->model, views[v]);
        ++total;
        correct += label && *label == view_labels[v] ? 1 : 0;
      }
    }
    const double accuracy = total == 0 ? 0.0 : static_cast<double>(correct) / static_cast<double>(total);
    if (accuracy > best_accuracy) {
      best_accuracy = accuracy;
      best = w;
    }
  }
  return grid[best];
}

}  // namespace models_detail

namespace {

constexpr NameTable<ViewMode, 3> kViewModeNames{{
    {ViewMode::kComplete, "complete"}, {ViewMode::kPartial, "partial"}, {ViewMode::kBoth, "both"}}};
constexpr NameTable<SvmPath, 3> kSvmPathNames{{
    {SvmPath::kAuto, "auto"}, {SvmPath::kExact, "exact"}, {SvmPath::kLinear, "linear"}}};
constexpr NameTable<PointFileMode, 3> kPointFileModeNames{{
    {PointFileMode::kAsIs, "as-is"}, {PointFileMode::kComplete, "complete"}, {PointFileMode::kAuto, "auto"}}};

}  // namespace

std::string_view ViewModeName(ViewMode mode) { return NameIn(kViewModeNames, mode); }
Result<ViewMode> ParseViewMode(std::string_view name) { return ParseIn(kViewModeNames, name, "views"); }

std::string_view SvmPathName(SvmPath path) { return NameIn(kSvmPathNames, path); }
Result<SvmPath> ParseSvmPath(std::string_view name) { return ParseIn(kSvmPathNames, name, "SVM path"); }

std::string_view PointFileModeName(PointFileMode mode) { return NameIn(kPointFileModeNames, mode); }
Result<PointFileMode> ParsePointFileMode(std::string_view name) {
  return ParseIn(kPointFileModeNames, name, "point-file mode");
}

namespace {

// ResolvePointFiles over items[which[...]] only; returns how many of those were set.
std::size_t ResolvePointFilesAt(std::vector<DatasetItem>& items, std::span<const std::size_t> which,
                                PointFileMode mode, int threads, const FeatureCache& cache) {
  std::vector<char> complete(which.size(), 0);
  ParallelFor(which.size(), ResolveThreads(threads), "point files", {}, [&](std::size_t w) {
    const std::size_t i = which[w];
    if (items[i].is_mesh || mode == PointFileMode::kAsIs) return;
    if (mode == PointFileMode::kComplete) {
      complete[w] = 1;
      return;
    }
    const CompletenessParams params;
    CacheKey key;
    key.Add("gsh-looks-complete/1");
    AddFileIdentity(key, items[i].path);
    key.Add(static_cast<std::uint64_t>(params.max_points)).Add(static_cast<std::uint64_t>(params.directions));
    key.Add(params.max_visible_fraction).Add(params.seed);
    const std::string hex = key.Hex();
    if (std::optional<DescriptorMatrix> found = cache.Get(hex); found && found->size() == 1) {
      complete[w] = (*found)(0, 0) > 0.5f ? 1 : 0;
      return;
    }
    const Result<Cloud> cloud = LoadCloud(items[i].path);
    if (!cloud) return;
    const Result<bool> whole = LooksComplete(*cloud, params);
    if (!whole) return;  // not cached: it fails again, and later as a sample
    complete[w] = *whole ? 1 : 0;
    cache.Put(hex, DescriptorMatrix::Constant(1, 1, *whole ? 1.0f : 0.0f));
  });
  std::size_t count = 0;
  for (std::size_t w = 0; w < which.size(); ++w) {
    items[which[w]].complete_points = complete[w] != 0;
    count += complete[w];
  }
  return count;
}

std::vector<std::size_t> AllIndices(std::size_t n) {
  std::vector<std::size_t> all(n);
  for (std::size_t i = 0; i < n; ++i) all[i] = i;
  return all;
}

}  // namespace

std::size_t ResolvePointFiles(std::vector<DatasetItem>& items, PointFileMode mode, int threads,
                              const FeatureCache& cache) {
  return ResolvePointFilesAt(items, AllIndices(items.size()), mode, threads, cache);
}

Result<std::vector<DescriptorKind>> ParseDescriptorList(std::string_view list) {
  std::vector<DescriptorKind> kinds;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = std::min(list.find(',', start), list.size());
    Result<DescriptorKind> kind = ParseDescriptorKind(list.substr(start, comma - start));
    if (!kind) {
      return MakeError(ErrorCode::kInvalidArgument, "unknown descriptor '" +
                       std::string(list.substr(start, comma - start)) + "' (gsh, bow, vfh, esf, gfpfh)");
    }
    if (std::find(kinds.begin(), kinds.end(), *kind) != kinds.end()) {
      return MakeError(ErrorCode::kInvalidArgument, "descriptor '" + std::string(DescriptorKindName(*kind)) + "' repeated");
    }
    kinds.push_back(*kind);
    start = comma + 1;
  }
  return kinds;
}

namespace {

// Point files of whole objects give views too, when any stage asks for views.
bool WantsViews(const TrainOptions& options) {
  return options.views != ViewMode::kComplete || options.codebook_from_views || options.select_weights_on_views;
}

bool WantsCodebook(const TrainOptions& options) {
  return options.always_codebook ||
         std::any_of(options.descriptors.begin(), options.descriptors.end(), NeedsCodebook);
}

// select_weights_on_views: the views of the training objects the kernel weights are chosen on
// (nullopt when the option does not apply).
std::optional<TrainOptions> WeightViewOptions(const TrainOptions& options) {
  if (!options.select_weights_on_views || options.views != ViewMode::kComplete || options.descriptors.size() < 2)
    return std::nullopt;
  TrainOptions view_options = options;
  view_options.views = ViewMode::kPartial;
  return view_options;
}

}  // namespace

Result<Shard> ParseShard(std::string_view text) {
  const auto fail = [&] {
    return MakeError(ErrorCode::kInvalidArgument,
                     "shard '" + std::string(text) + "': expected i/n with 0 <= i < n <= 100000 (e.g. 0/4)");
  };
  const std::size_t slash = text.find('/');
  if (slash == std::string_view::npos || slash == 0 || slash + 1 >= text.size() || text.size() > 13) return fail();
  const auto number = [](std::string_view digits) -> std::optional<std::size_t> {
    std::size_t value = 0;
    for (char c : digits) {
      if (c < '0' || c > '9') return std::nullopt;
      value = value * 10 + static_cast<std::size_t>(c - '0');
    }
    return value;
  };
  const std::optional<std::size_t> index = number(text.substr(0, slash)), count = number(text.substr(slash + 1));
  if (!index || !count || *count < 1 || *count > 100000 || *index >= *count) return fail();
  return Shard{*index, *count};
}

namespace {

// A shard's local features (its own objects') into the cache, then, once every object's are
// there, the codebook pooled from the cache (every shard trains the same one). nullopt when the
// run stops before the codebook.
Result<std::optional<Codebook>> ShardCodebook(const Dataset& resolved, const TrainOptions& options,
                                              std::span<const std::size_t> own, ShardStage stop, int threads,
                                              const ProgressFn& progress, const FeatureCache& cache,
                                              ShardReport& report) {
  const std::vector<DatasetItem>& items = resolved.train;
  const CodebookPlan plan = PlanCodebook(items, options);
  ParallelFor(own.size(), threads, "local features (shard)", progress,
              [&](std::size_t w) { LocalFeatureRows(items[own[w]], own[w], plan, cache); });
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::vector<std::string> keys = LocalFeatureKeys(items[i], i, plan);
    report.local_ready +=
        std::all_of(keys.begin(), keys.end(), [&](const std::string& key) { return cache.Contains(key); }) ? 1 : 0;
  }
  if (stop == ShardStage::kLocalFeatures || report.local_ready < items.size()) return std::optional<Codebook>();
  Result<Codebook> trained = TrainPooledCodebook(resolved, options, threads, {}, cache);
  if (!trained) return std::unexpected(trained.error());
  return std::optional<Codebook>(std::move(*trained));
}

}  // namespace

Result<ShardReport> ExtractShard(const Dataset& dataset, const TrainOptions& options, Shard shard, ShardStage stop,
                                 const ProgressFn& progress, CacheStats* cache_stats) {
  if (Status s = ValidateOptions(dataset, options); !s) return std::unexpected(s.error());
  if (options.cache_dir.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, "a shard writes its features to the feature cache: give a cache directory");
  }
  if (shard.count < 1 || shard.index >= shard.count) {
    return MakeError(ErrorCode::kInvalidArgument, "shard " + std::to_string(shard.index) + " of " +
                                                      std::to_string(shard.count) + " does not exist");
  }
  const FeatureCache cache(options.cache_dir);
  const int threads = ResolveThreads(options.threads);
  Dataset resolved = dataset;
  std::vector<DatasetItem>& items = resolved.train;
  std::vector<std::size_t> own;
  for (std::size_t i = shard.index; i < items.size(); i += shard.count) own.push_back(i);
  ShardReport report;
  report.objects = own.size();
  report.total_objects = items.size();
  report.needs_codebook = WantsCodebook(options);
  const auto finish = [&]() -> Result<ShardReport> {
    if (cache_stats != nullptr) *cache_stats = {cache.hits(), cache.misses()};
    return report;
  };
  if (WantsViews(options)) {
    report.whole_point_files = ResolvePointFilesAt(items, own, options.point_files, threads, cache);
    // The codebook's rows per sample count every object's samples: the other shards' point files
    // too (read from the cache when their shard has tested them).
    if (report.needs_codebook) ResolvePointFiles(items, options.point_files, threads, cache);
  }

  std::optional<Codebook> codebook;
  if (report.needs_codebook) {
    Result<std::optional<Codebook>> made = ShardCodebook(resolved, options, own, stop, threads, progress, cache, report);
    if (!made) return std::unexpected(made.error());
    if (!*made) return finish();
    codebook = std::move(**made);
  } else if (stop == ShardStage::kLocalFeatures) {
    return finish();
  }
  const Codebook* codebook_ptr = codebook ? &*codebook : nullptr;
  const std::optional<TrainOptions> view_options = WeightViewOptions(options);
  std::vector<std::size_t> counts(own.size(), 0), failures(own.size(), 0);
  ParallelFor(own.size(), threads, "descriptors (shard)", progress, [&](std::size_t w) {
    const std::size_t i = own[w];
    std::vector<ObjectResult> results = {DescribeObject(items[i], i, options, codebook_ptr, cache)};
    if (view_options && models_detail::RendersViews(items[i], ViewMode::kPartial))
      results.push_back(DescribeObject(items[i], i, *view_options, codebook_ptr, cache));
    for (const ObjectResult& result : results) {
      for (const std::optional<std::vector<float>>& f : result.features) ++(f ? counts[w] : failures[w]);
    }
  });
  for (std::size_t w = 0; w < own.size(); ++w) {
    report.samples += counts[w];
    report.skipped += failures[w];
  }
  report.reached = ShardStage::kDescriptors;
  return finish();
}

namespace {

// The samples every object gave, in object order, with the summary's per-class counts; a failed
// sample is counted, the first failure kept for the message.
struct CollectedSamples {
  std::vector<std::vector<float>> features;
  std::vector<int> labels, groups;
  std::vector<std::uint8_t> is_view;  // SlotIsView of each sample
  std::size_t skipped = 0;
  std::string first_error;
};

CollectedSamples CollectSamples(const Dataset& dataset, const std::vector<DatasetItem>& items,
                                const TrainOptions& options, std::vector<ObjectResult>& objects,
                                TrainingSummary& summary) {
  CollectedSamples out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string& name = dataset.classes[static_cast<std::size_t>(items[i].label)];
    ++summary.objects_per_class[name];
    summary.samples_per_class.try_emplace(name, 0);
    for (std::size_t slot = 0; slot < objects[i].features.size(); ++slot) {
      std::optional<std::vector<float>>& f = objects[i].features[slot];
      if (!f) {
        ++out.skipped;
        continue;
      }
      out.features.push_back(std::move(*f));
      out.labels.push_back(items[i].label);
      out.groups.push_back(items[i].group);
      out.is_view.push_back(models_detail::SlotIsView(items[i], options, slot) ? 1 : 0);
      ++summary.samples_per_class[name];
    }
    if (out.first_error.empty()) out.first_error = objects[i].first_error;
  }
  return out;
}

// The samples the OOD calibration scores: the views when there are any, else all (empty span).
std::span<const std::uint8_t> CalibrationSamples(const CollectedSamples& samples) {
  const bool any_view = std::find(samples.is_view.begin(), samples.is_view.end(), 1) != samples.is_view.end();
  return any_view ? std::span<const std::uint8_t>(samples.is_view) : std::span<const std::uint8_t>();
}

// --select-weights-on-views: the training objects' views described, and the block weights that
// models of the complete clouds score best on them.
Result<std::vector<double>> WeightsOnViews(const std::vector<DatasetItem>& items, const CollectedSamples& samples,
                                           const TrainOptions& options, const TrainOptions& view_options,
                                           const Codebook* codebook, int threads, const ProgressFn& progress,
                                           const FeatureCache& cache) {
  std::vector<ObjectResult> view_objects(items.size());
  ParallelFor(items.size(), threads, "views for the kernel weights", progress, [&](std::size_t i) {
    if (models_detail::RendersViews(items[i], ViewMode::kPartial)) {
      view_objects[i] = DescribeObject(items[i], i, view_options, codebook, cache);
    }
  });
  std::vector<std::vector<float>> views;
  std::vector<int> view_labels, view_groups;
  for (std::size_t i = 0; i < items.size(); ++i) {
    for (std::optional<std::vector<float>>& f : view_objects[i].features) {
      if (!f) continue;
      views.push_back(std::move(*f));
      view_labels.push_back(items[i].label);
      view_groups.push_back(items[i].group);
    }
  }
  return models_detail::SelectWeightsOnViews(samples.features, samples.labels, samples.groups, views, view_labels,
                                              view_groups, options, codebook, threads);
}

// The summary's notes on how the model was made.
void AddNotes(const TrainOptions& options, const std::vector<DatasetItem>& items, bool wants_views,
              std::size_t complete_points, const CollectedSamples& samples, const GridPointScore& best,
              ModelBundle& bundle) {
  std::map<std::string, std::string>& notes = bundle.summary.notes;
  notes["skipped_samples"] = std::to_string(samples.skipped);
  notes["ood_calibration"] =
      CalibrationSamples(samples).empty()
          ? "every sample (no views among them)"
          : std::to_string(std::count(samples.is_view.begin(), samples.is_view.end(), 1)) + " views";
  const auto point_files = static_cast<std::size_t>(
      std::count_if(items.begin(), items.end(), [](const DatasetItem& item) { return !item.is_mesh; }));
  if (point_files > 0 && !wants_views) {
    // No stage asked for views: every point file is one sample, whatever --point-files says.
    notes["point_files"] = std::to_string(point_files) + ": used as they are (no views asked for)";
  } else if (point_files > 0) {
    notes["point_files"] = std::to_string(point_files) + " (--point-files " +
                           std::string(PointFileModeName(options.point_files)) + "): " +
                           std::to_string(complete_points) + " whole objects, views rendered; " +
                           std::to_string(point_files - complete_points) + " used as they are";
  }
  std::string weights;
  for (double w : best.weights) weights += (weights.empty() ? "" : ",") + std::to_string(w);
  notes["kernel_weights"] = weights;
  notes["svm"] = bundle.svm.decision == SvmDecision::kOneVsRest
                     ? "linear: Nystrom on " + std::to_string(bundle.svm.support_vectors.size()) +
                           " landmarks, one-vs-rest"
                     : "exact: libsvm on the whole kernel matrix, one-vs-one, " +
                           std::to_string(bundle.svm.support_vectors.size()) + " support vectors";
  if (!samples.first_error.empty()) notes["first_skip_reason"] = samples.first_error;
  notes["num_points"] = std::to_string(options.num_points);
  notes["seed"] = std::to_string(options.seed);
  if (!options.viewpoints.empty()) {
    std::string list;
    for (int v : options.viewpoints) list += (list.empty() ? "" : ",") + std::to_string(v);
    notes["viewpoints"] = list;
  }
  notes["view_elevations"] = ViewElevationsText(options.view_elevations);
  notes["view_distance"] = FormatNumber("%g", options.view_params.distance_factor) + " bounding radii";
  if (options.view_holes > 0.0f) notes["view_holes"] = "up to " + FormatNumber("%g", options.view_holes);
  if (options.view_occlusion > 0.0f) notes["view_occlusion"] = "up to " + FormatNumber("%g", options.view_occlusion);
  notes["view_visibility"] = options.mesh_visibility ? "mesh (depth buffer of a mesh's triangles; HPR for point files)"
                                                     : "hpr";
}

// The bundle's identity and the summary's fields from the options and the chosen grid point.
void DescribeBundle(const Dataset& dataset, const TrainOptions& options, const SvmTrainingReport& report,
                    ModelBundle& bundle) {
  const GridPointScore& best = report.grid[report.chosen];
  double variance = 0.0;
  for (double a : best.fold_accuracy) variance += (a - best.mean_accuracy) * (a - best.mean_accuracy);
  if (!best.fold_accuracy.empty()) variance /= static_cast<double>(best.fold_accuracy.size());
  bundle.model_id =
      "gsh-" + DescriptorKindNames(options.descriptors, '+') + "-" + UtcTime(options.created_time, "%Y%m%dT%H%M%SZ");
  bundle.descriptors = options.descriptors;
  bundle.pipeline = options.pipeline;
  bundle.classes = dataset.classes;
  TrainingSummary& summary = bundle.summary;
  summary.command_line = options.command_line;
  summary.created_utc = UtcTime(options.created_time, "%Y-%m-%dT%H:%M:%SZ");
  summary.data_dir = dataset.root.string();
  summary.views = std::string(ViewModeName(options.views));
  summary.cv_accuracy = best.mean_accuracy;
  summary.cv_accuracy_std = std::sqrt(variance);
  summary.cv_folds = report.folds;
  summary.chosen_c = best.c;
  summary.chosen_gamma_factor = best.gamma_factor;
#ifdef GSH_VERSION
  summary.gsh_version = GSH_VERSION;
#endif
}

}  // namespace

Result<ModelBundle> TrainModel(const Dataset& dataset, const TrainOptions& options, const ProgressFn& progress,
                               CacheStats* cache_stats) {
  if (Status s = ValidateOptions(dataset, options); !s) return std::unexpected(s.error());
  const FeatureCache cache = options.cache_dir.empty() ? FeatureCache() : FeatureCache(options.cache_dir);
  const int threads = ResolveThreads(options.threads);
  Dataset resolved = dataset;
  const bool wants_views = WantsViews(options);
  const std::size_t complete_points =
      wants_views ? ResolvePointFiles(resolved.train, options.point_files, threads, cache) : 0;
  const std::vector<DatasetItem>& items = resolved.train;

  std::optional<Codebook> codebook;
  if (WantsCodebook(options)) {
    Result<Codebook> trained = TrainPooledCodebook(resolved, options, threads, progress, cache);
    if (!trained) return std::unexpected(trained.error());
    codebook = std::move(*trained);
  }
  const Codebook* codebook_ptr = codebook ? &*codebook : nullptr;

  std::vector<ObjectResult> objects(items.size());
  ParallelFor(items.size(), threads, "descriptors", progress,
              [&](std::size_t i) { objects[i] = DescribeObject(items[i], i, options, codebook_ptr, cache); });
  if (cache_stats != nullptr) *cache_stats = {cache.hits(), cache.misses()};

  ModelBundle bundle;
  CollectedSamples samples = CollectSamples(dataset, items, options, objects, bundle.summary);
  if (samples.features.empty()) {
    return MakeError(ErrorCode::kFailedPrecondition, "every sample failed; first: " + samples.first_error);
  }
  TrainOptions svm_options = options;
  if (const std::optional<TrainOptions> view_options = WeightViewOptions(options)) {
    Result<std::vector<double>> weights =
        WeightsOnViews(items, samples, options, *view_options, codebook_ptr, threads, progress, cache);
    if (!weights) return std::unexpected(weights.error());
    svm_options.svm.weight_grid = {*weights};
  }
  Result<TrainedSvm> svm =
      TrainClassifier(samples.features, samples.labels, samples.groups, svm_options, codebook_ptr, threads, progress);
  if (!svm) return std::unexpected(svm.error());
  // Queries are views: with views among the samples, the calibration scores those alone, so that
  // a query is ranked among samples like it.
  const std::span<const std::uint8_t> scored = CalibrationSamples(samples);
  Result<OodCalibration> ood =
      CalibrateOod(svm->model, samples.features, samples.groups, scored, svm->held_out_decisions, threads, progress);
  if (!ood) return std::unexpected(ood.error());
  ood->threshold = options.unknown_threshold;
  bundle.ood = std::move(*ood);
  DescribeBundle(dataset, options, svm->report, bundle);
  bundle.codebook = std::move(codebook);
  bundle.svm = std::move(svm->model);
  AddNotes(options, items, wants_views, complete_points, samples, svm->report.grid[svm->report.chosen], bundle);
  if (Status s = ValidateBundle(bundle); !s) return std::unexpected(s.error());
  return bundle;
}

Result<OodCalibration> CalibrateOod(const SvmModel& svm, std::span<const std::vector<float>> features,
                                    std::span<const int> groups, std::span<const std::uint8_t> scored,
                                    std::span<const double> held_out_decisions, int threads,
                                    const ProgressFn& progress) {
  if (groups.size() != features.size() || (!scored.empty() && scored.size() != features.size())) {
    return MakeError(ErrorCode::kInvalidArgument, "OOD calibration: one group id and scored flag per sample expected");
  }
  const std::size_t per_sample = features.empty() ? 0 : held_out_decisions.size() / features.size();
  if (!held_out_decisions.empty() && (per_sample == 0 || per_sample * features.size() != held_out_decisions.size())) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "OOD calibration: the held-out decision values are not a whole number per sample");
  }
  const auto bytes = [](const std::vector<float>& v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float));
  };
  std::unordered_map<std::string, int> group_of;
  for (std::size_t i = 0; i < features.size(); ++i) group_of.emplace(bytes(features[i]), groups[i]);
  std::vector<int> sv_group(svm.support_vectors.size(), -1);
  for (std::size_t j = 0; j < sv_group.size(); ++j) {
    if (auto it = group_of.find(bytes(svm.support_vectors[j])); it != group_of.end()) sv_group[j] = it->second;
  }
  OodCalibration calibration;
  constexpr float kNan = std::numeric_limits<float>::quiet_NaN();
  std::vector<float> similarity(features.size(), kNan);
  std::vector<float> confidence(features.size(), held_out_decisions.empty() ? 0.0f : kNan);
  const ProgressFn samples = [&](const TrainingProgress& p) {
    if (progress) progress({p.step, p.done, p.total, "samples"});
  };
  ParallelFor(features.size(), threads, "calibration", samples, [&](std::size_t i) {
    if (!scored.empty() && scored[i] == 0) return;
    std::vector<std::uint8_t> excluded(sv_group.size());
    for (std::size_t j = 0; j < sv_group.size(); ++j) excluded[j] = sv_group[j] == groups[i] ? 1 : 0;
    Result<double> s = SupportSimilarity(svm, features[i], calibration.k, excluded);
    if (s) similarity[i] = static_cast<float>(*s);
    if (held_out_decisions.empty()) return;
    const Result<std::vector<double>> p =
        ProbabilitiesFromDecisions(svm, held_out_decisions.subspan(i * per_sample, per_sample));
    if (p) confidence[i] = static_cast<float>(*std::max_element(p->begin(), p->end()));
  });
  std::vector<std::pair<float, float>> kept;  // (similarity, confidence) of every sample scored
  for (std::size_t i = 0; i < features.size(); ++i) {
    if (std::isfinite(similarity[i]) && std::isfinite(confidence[i])) kept.emplace_back(similarity[i], confidence[i]);
  }
  if (kept.empty()) return MakeError(ErrorCode::kFailedPrecondition, "OOD calibration: no held-out similarity");
  for (const auto& [s, c] : kept) calibration.held_out.push_back(s);
  std::sort(calibration.held_out.begin(), calibration.held_out.end());
  if (held_out_decisions.empty()) return calibration;
  for (const auto& [s, c] : kept) calibration.held_out_confidence.push_back(c);
  std::sort(calibration.held_out_confidence.begin(), calibration.held_out_confidence.end());
  // Each sample ranked among all of them by the same function as a query, so that a query like
  // them scores about uniformly.
  for (const auto& [s, c] : kept) {
    calibration.held_out_atypicality.push_back(static_cast<float>(OodAtypicality(calibration, s, c)));
  }
  std::sort(calibration.held_out_atypicality.begin(), calibration.held_out_atypicality.end());
  return calibration;
}

}  // namespace gsh
