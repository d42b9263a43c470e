#pragma once
// Evaluating model bundles (issue 4): a bundle on labelled files, and the paper's protocols
// (Sec. V.B) on instance-disjoint 50:50 splits. Pure functions; reports are returned as text
// (CSV, JSON, SVG, Markdown) for the caller to print or write.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "gsh/bundle.h"
#include "gsh/dataset.h"
#include "gsh/error.h"
#include "gsh/training.h"

namespace gsh {

// ---- Splits -------------------------------------------------------------------------------------

struct InstanceSplit {
  std::vector<DatasetItem> train;
  std::vector<DatasetItem> test;
};

// Per class, the object instances (groups) shuffled by `seed` and split in half: floor(n/2) to
// train, the rest to test (all files of one group on one side). Deterministic for a seed; the
// items keep their labels and groups, in their input order within each side.
// kInvalidArgument on a negative label or a group with two labels.
Result<InstanceSplit> SplitByInstance(const std::vector<DatasetItem>& items, std::uint64_t seed);

// ---- Evaluating a bundle ------------------------------------------------------------------------

struct EvalOptions {
  ViewMode views = ViewMode::kComplete;  // kComplete: one surface sampling; kPartial: views
  // The views' cameras, as TrainOptions::view_elevations; `viewpoints` indexes that set ({} = all).
  std::vector<float> view_elevations{kPaperViewElevations.begin(), kPaperViewElevations.end()};
  std::vector<int> viewpoints;           // partial views: indices into RingViewpoints(view_elevations)
  std::size_t num_points = 2048;         // a complete cloud: at least kDenseViewSamples, shared with the views
  ViewParams view_params = SensorFrameViews();  // partial views, as in TrainOptions
  bool mesh_visibility = false;          // a mesh's views by MeshVisibility, as in TrainOptions
  std::uint64_t seed = 1000003;          // surface sampling; differs from TrainOptions' default
  // Point files: views of whole objects rendered as for meshes (only when `views` asks for them)
  PointFileMode point_files = PointFileMode::kAuto;
  int threads = 0;                       // 0 = std::thread::hardware_concurrency()
};

struct Prediction {
  std::string path;             // the file, with "#view<v>" for partial view v
  std::size_t item = 0;         // index of the file among the items evaluated
  int true_label = 0;           // index into the bundle's classes
  int predicted_label = -1;     // -1: the sample failed (see error)
  double score = 0.0;           // probability of predicted_label
  double ood_score = -1.0;      // -1: the bundle has no OOD calibration
  bool unknown = false;         // flagged as of no class the model knows
  std::string error = {};       // why it failed
};

// Classifies every item (labels index the bundle's classes): a point file as it is, a mesh (or a
// point file of a whole object, options.point_files) as one complete cloud or as each selected
// partial view (kBoth gives both). A failing sample is a
// Prediction with predicted_label -1, not an error. Output in item order, views in order.
// kInvalidArgument on bad options or an item label outside the bundle's classes.
Result<std::vector<Prediction>> EvaluateBundle(const ModelBundle& bundle, const std::vector<DatasetItem>& items,
                                               const EvalOptions& options = {}, const ProgressFn& progress = {});

// The descriptor of an item's first evaluation sample (as EvaluateBundle makes it: the complete
// cloud, or the first selected view), under the bundle's parameters; for report pictures.
Result<Descriptor> DescribeExample(const ModelBundle& bundle, const DatasetItem& item, std::size_t index,
                                   DescriptorKind kind, const EvalOptions& options = {});

struct ClassMapping {
  std::vector<DatasetItem> items;                    // labels re-indexed to the model's classes
  std::vector<std::string> unknown_classes;          // data folders the model does not know
  std::size_t unknown_items = 0;                     // their files, left out of `items`...
  std::vector<DatasetItem> unknown;                  // ...and here, label 0, for the OOD report
  std::vector<std::string> unknown_names;            // each of those files' data class
};

// Maps items labelled by data_classes onto model_classes by name.
ClassMapping MapToModelClasses(const std::vector<DatasetItem>& items, const std::vector<std::string>& data_classes,
                               const std::vector<std::string>& model_classes);

// ---- Reports ------------------------------------------------------------------------------------

struct ConfusionMatrix {
  std::vector<std::string> classes;
  std::vector<std::vector<int>> counts;  // [true][predicted]
  std::size_t failed = 0;                // predictions with predicted_label -1 (not in counts)

  int Total() const;     // samples in counts
  int Correct() const;   // the diagonal
  double Accuracy() const;             // Correct / Total; 0 when empty
  std::vector<double> Recall() const;  // per true class; 0 for a class without samples
};

// Failed predictions are counted apart. kInvalidArgument on a label outside classes.
Result<ConfusionMatrix> BuildConfusionMatrix(const std::vector<std::string>& classes,
                                             const std::vector<Prediction>& predictions);

// A fixed-width text table: rows true classes, columns predicted, with recall per row.
std::string ConfusionMatrixTable(const ConfusionMatrix& matrix);
// "path,true_label,predicted_label,score,ood_score,unknown" then one row per prediction (names,
// CSV-quoted when needed; a failed sample has an empty predicted_label). `true_names`, when given
// (one per prediction), names the true classes instead: those of files the model does not know.
std::string PredictionsCsv(const std::vector<Prediction>& predictions, const std::vector<std::string>& classes,
                           std::span<const std::string> true_names = {});
// How well the OOD score tells files of classes the model does not know from those of classes it
// knows: the area under the ROC curve, i.e. the probability that an unknown-class sample scores
// above a known-class one (ties count half). 0.5 is chance, 1 perfect. Failed samples and samples
// without a score are left out; NaN when either side has none.
double UnknownDetectionAuc(const std::vector<Prediction>& known, const std::vector<Prediction>& unknown);
// {"accuracy", "correct", "samples", "failed", "per_class_recall", "confusion_matrix":
// {"classes", "counts"}}, plus `extra` fields given as already-encoded JSON values.
std::string SummaryJson(const ConfusionMatrix& matrix,
                        const std::vector<std::pair<std::string, std::string>>& extra = {});
// A heat map (cell shade = row-normalised count), class names on both axes, counts in cells.
std::string ConfusionMatrixSvg(const ConfusionMatrix& matrix, std::string_view title = "");

// ---- The paper's protocols (Sec. V.B) -----------------------------------------------------------

// The paper's (a), (b), (c), and (d): train on each object's complete cloud and its views, test
// on the views of other objects, which is how gsh-train's default (--views both) makes a model
// from complete meshes for a depth camera.
enum class Protocol { kA, kB, kC, kD };

// "a", "b", "c", "d"; the inverse; kInvalidArgument on any other name.
std::string_view ProtocolName(Protocol protocol);
Result<Protocol> ParseProtocol(std::string_view name);

struct ProtocolViews {
  ViewMode train_views = ViewMode::kPartial;
  std::vector<int> train_viewpoints;  // indices into PaperViewpoints(); {} = all the options' views
  ViewMode test_views = ViewMode::kPartial;
  std::vector<int> test_viewpoints;   // indices into PaperViewpoints(); {} = all the options' views
};

// (a) partial views for both; (b) train on the 4 elevation-30 views, test on the 4 elevation-60
// ones; (c) train on complete clouds, test on partial views.
ProtocolViews ViewsOf(Protocol protocol);
// One line saying so, for reports.
std::string_view ProtocolDescription(Protocol protocol);

// Descriptors concatenated into one feature vector, named "gsh+esf".
using DescriptorSet = std::vector<DescriptorKind>;
std::string DescriptorSetName(const DescriptorSet& set);
// "gsh,esf,gsh+esf" -> {{gsh}, {esf}, {gsh, esf}}; kInvalidArgument on an unknown name, a kind
// repeated within a set, a set repeated, or an empty entry.
Result<std::vector<DescriptorSet>> ParseDescriptorSets(std::string_view list);

struct ProtocolOptions {
  Protocol protocol = Protocol::kA;
  // Each set evaluated on its own; a set of several kinds is one model on their concatenation
  // (one chi^2 kernel block per kind), as gsh-train --descriptors gsh,esf trains.
  std::vector<DescriptorSet> descriptors = {{DescriptorKind::kGsh}};
  int repeats = 3;          // splits, seeds seed, seed + 1, ...
  std::uint64_t seed = 1;   // splits; training and sampling seeds derive from it
  // Per run: descriptors, views and seed are set, viewpoints too where the protocol fixes them
  // (b), found among train.view_elevations / eval.view_elevations; otherwise train.viewpoints /
  // eval.viewpoints ({} = all) apply. Sampling, pipeline, codebook, SVM and threads come from
  // `train`; of `eval` only the view elevations, the viewpoints and the test views' depth noise
  // (eval.view_params.depth_noise, fixed; train.view_noise draws the training views') are used.
  TrainOptions train;
  EvalOptions eval;
};

struct ProtocolRun {
  DescriptorSet descriptor = {DescriptorKind::kGsh};
  int repeat = 0;
  double accuracy = 0.0;  // over the test samples that did not fail
  std::size_t samples = 0;
  std::size_t failed = 0;
  std::string error;      // training failed: accuracy not counted
};

struct ProtocolRow {
  DescriptorSet descriptor = {DescriptorKind::kGsh};
  double mean = 0.0;
  double stddev = 0.0;  // population standard deviation over the repeats that trained
  int runs = 0;         // repeats that trained
};

struct ProtocolReport {
  Protocol protocol = Protocol::kA;
  int repeats = 0;
  std::uint64_t seed = 0;
  std::vector<ProtocolRun> runs;
  std::vector<ProtocolRow> rows;  // one per descriptor, in the options' order
  // The data set's point files, and how many of them --point-files took for whole objects
  // (views rendered as for meshes); the others count as their own complete cloud and view.
  std::size_t point_files = 0;
  std::size_t whole_point_files = 0;
  // The cameras' elevations (degrees) of the training and of the test views (TrainOptions /
  // EvalOptions::view_elevations), which the reports state.
  std::vector<float> train_view_elevations;
  std::vector<float> test_view_elevations;
};

// Progress of the shared preparation (repeat -1, step "prepare samples") and of each
// (repeat, descriptor) run (steps "describe", forwarded from the parallel loops).
struct ProtocolProgress {
  int repeat = 0;
  DescriptorSet descriptor = {DescriptorKind::kGsh};
  TrainingProgress step;
};
using ProtocolProgressFn = std::function<void(const ProtocolProgress&)>;

// First, every object's samples (its complete cloud and all its partial views, sampled with
// options.seed as TrainModel would) are prepared once for all descriptors (PrepareCloud: the
// PCL stages), and kept in memory (~0.4 MB per sample with GSH). Then for each repeat r:
// SplitByInstance(dataset.train, seed + r); for each descriptor, a codebook (if needed) on the
// train half's samples, the chi^2 SVM as TrainModel trains it, and the test half's samples
// classified, each side with the protocol's views. A run whose training fails is recorded with
// its error; a test sample that fails counts in `failed`. Fails on bad options or a class with
// fewer than four objects (each half needs two for grouped cross-validation).
Result<ProtocolReport> RunProtocol(const Dataset& dataset, const ProtocolOptions& options,
                                   const ProtocolProgressFn& progress = {});
// Several protocols on one preparation (options.protocol is ignored), reports in their order.
Result<std::vector<ProtocolReport>> RunProtocols(const Dataset& dataset, std::span<const Protocol> protocols,
                                                 const ProtocolOptions& options,
                                                 const ProtocolProgressFn& progress = {});

// Mean and standard deviation from the runs.
std::vector<ProtocolRow> SummariseRuns(const std::vector<DescriptorSet>& descriptors,
                                       const std::vector<ProtocolRun>& runs);

std::string ProtocolJson(const ProtocolReport& report, std::string_view data_dir = "");
// | descriptor | accuracy (mean ± std) | runs |, with a heading naming the protocol.
std::string ProtocolMarkdown(const ProtocolReport& report, std::string_view data_dir = "");

}  // namespace gsh
