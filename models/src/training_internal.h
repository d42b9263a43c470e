#pragma once
// Private to gsh_training: the pieces of training that the trainer and the protocol runner share,
// so both make samples, codebooks and SVMs the same way.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <optional>
#include <vector>

#include "gsh/bundle.h"
#include "gsh/classifier.h"
#include "gsh/codebook.h"
#include "gsh/training.h"

namespace gsh::models_detail {

// One sample slot of an object: the complete cloud, or partial view v of the selected ones.
struct Slot {
  Result<Cloud> cloud = MakeError(ErrorCode::kInternal, "unset");
};

// A mesh, or a point file of a whole object when views are asked for.
bool RendersViews(const DatasetItem& item, ViewMode views);

// The one cloud an object's complete sample and views come from, and the view parameters for it:
// a mesh sampled to max(num_points, kDenseViewSamples) points (view_params as given), or a
// complete point file's random subset of kDenseViewSamples points (HPR's gamma for its density).
struct DenseObject {
  Result<Cloud> cloud;
  ViewParams view_params;
  std::optional<Mesh> mesh;  // a mesh's, kept for MeshVisibility
};
// One view of the dense object: by MeshVisibility when asked and the object is a mesh, by HPR
// otherwise.
Result<Cloud> RenderObjectView(const DenseObject& object, const Viewpoint& viewpoint, const ViewParams& params,
                               bool mesh_visibility);
DenseObject DenseObjectCloud(const DatasetItem& item, std::uint64_t seed, std::size_t num_points,
                             const ViewParams& view_params);

// Slots per object under options.views / options.viewpoints (1 for a point file used as it is).
std::size_t SlotsPerObject(const DatasetItem& item, const TrainOptions& options);

// The object's samples, regenerated identically on every call (seeds derive from options.seed
// and its index): the complete cloud first (unless kPartial), then the selected views in order.
std::vector<Slot> MakeSamples(const DatasetItem& item, std::size_t index, const TrainOptions& options);
// A view's own ViewParams::noise_seed, from its object's seed and its slot among the object's
// samples, and with max_noise > 0 its depth noise drawn from that seed, uniformly in [0, max_noise]
// (TrainOptions::view_noise); with max_holes > 0 its holes likewise (TrainOptions::view_holes),
// and with max_occlusion > 0 its occlusion (TrainOptions::view_occlusion).
ViewParams NoiseSeeded(ViewParams params, std::uint64_t object_seed, std::size_t slot, float max_noise = 0.0f,
                       float max_holes = 0.0f, float max_occlusion = 0.0f);

// Rows per sample to keep for the codebook: twice the even share of codebook.max_samples, so that
// TrainCodebook's own draw still has a choice (0 = all).
std::size_t CodebookRowsPerSample(std::size_t total_samples, const TrainOptions& options);

// The feature cache's key of the codebook TrainModel and the shards train on items: every
// sample's local-feature rows key, in order, the k-means parameters and the seed.
std::string CodebookCacheKey(const std::vector<DatasetItem>& items, const TrainOptions& options);

// Evenly strided rows, at most cap (0 = all).
DescriptorMatrix StrideRows(const DescriptorMatrix& m, std::size_t cap);
// Stacks the pooled rows and trains the codebook with the options' parameters and seed.
Result<Codebook> TrainCodebookOnRows(std::span<const DescriptorMatrix> pooled, const TrainOptions& options, int threads,
                                     const ProgressFn& progress = {});

// The chi^2 SVM on the features (one kernel block per descriptor), folds grouped by object.
Result<TrainedSvm> TrainClassifier(std::span<const std::vector<float>> features, std::span<const int> labels,
                                   std::span<const int> groups, const TrainOptions& options,
                                   const Codebook* codebook, int threads,
                                   const ProgressFn& progress = {});

// The kernel weight vectors a combination's cross-validation tries: uniform, then each block
// dominant 4:1 against the others together ({} for a single block).
std::vector<std::vector<double>> DefaultWeightGrid(std::size_t blocks);

// For a combination whose SVM sees no views (complete clouds only): the weight vector (from
// options.svm.weight_grid, or DefaultWeightGrid) whose models, each trained on the samples of all
// grouped folds but one, classify the views of that fold's objects best (ties: the earlier).
// Cross-validation on the training samples alone would pick weights that suit complete clouds.
// views: feature vectors of the training objects' views, with their labels and groups.
Result<std::vector<double>> SelectWeightsOnViews(std::span<const std::vector<float>> features,
                                                 std::span<const int> labels, std::span<const int> groups,
                                                 std::span<const std::vector<float>> views,
                                                 std::span<const int> view_labels, std::span<const int> view_groups,
                                                 const TrainOptions& options, const Codebook* codebook, int threads);

// Whether an object's sample `slot` is a partial view (rendered, or a point file used as it is
// that was not taken for a whole object): what a depth camera sends the server.
bool SlotIsView(const DatasetItem& item, const TrainOptions& options, std::size_t slot);

// The elevations valid (ValidateViewElevations) and every index inside their RingViewpoints:
// the trainer's and the evaluator's one check of TrainOptions / EvalOptions::viewpoints.
Status ValidateViewpoints(std::span<const int> viewpoints, std::span<const float> elevations);

}  // namespace gsh::models_detail
