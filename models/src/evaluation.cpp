#include "gsh/evaluation.h"

#include "gsh/classify.h"

#include "parallel.h"
#include "training_internal.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

#include "gsh/io.h"
#include "gsh/names.h"
#include "gsh/figures.h"
#include "gsh/text.h"

namespace gsh {
namespace {

using models_detail::ParallelFor;
using models_detail::ResolveThreads;

struct Sample {
  std::string suffix;  // "" or "#view<v>"
  Result<Cloud> cloud = MakeError(ErrorCode::kInternal, "unset");
};

std::vector<Sample> MakeEvalSamples(const DatasetItem& item, std::size_t index, const EvalOptions& options) {
  std::vector<Sample> samples;
  if (!models_detail::RendersViews(item, options.views)) {
    samples.push_back({"", LoadCloud(item.path)});
    return samples;
  }
  const std::vector<Viewpoint> all = RingViewpoints(options.view_elevations);
  std::vector<int> viewpoints = options.viewpoints;
  if (viewpoints.empty()) {
    for (int v = 0; v < static_cast<int>(all.size()); ++v) viewpoints.push_back(v);
  }
  // As the trainer's shared sampling: the complete cloud and the views are one dense sampling.
  const std::uint64_t seed = options.seed + 2 * static_cast<std::uint64_t>(index);
  const models_detail::DenseObject object =
      models_detail::DenseObjectCloud(item, seed, options.num_points, options.view_params);
  if (options.views != ViewMode::kPartial) samples.push_back({"", object.cloud});
  if (options.views == ViewMode::kComplete) return samples;
  for (int v : viewpoints) {
    const ViewParams view_params = models_detail::NoiseSeeded(object.view_params, seed, samples.size());
    samples.push_back({"#view" + std::to_string(v), models_detail::RenderObjectView(
                                                          object, all[static_cast<std::size_t>(v)], view_params,
                                                          options.mesh_visibility)});
  }
  return samples;
}

Prediction Classify(const ModelBundle& bundle, const Cloud& cloud, Prediction p) {
  Result<Classification> c = ClassifyCloud(bundle, cloud);
  if (!c) {
    p.error = c.error().message;
    return p;
  }
  p.predicted_label = c->ranking.front();
  p.score = c->probabilities[static_cast<std::size_t>(p.predicted_label)];
  if (c->ood_score) p.ood_score = *c->ood_score;
  p.unknown = c->unknown;
  return p;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

// ---- Splits -------------------------------------------------------------------------------------

Result<InstanceSplit> SplitByInstance(const std::vector<DatasetItem>& items, std::uint64_t seed) {
  std::map<int, int> label_of_group;
  std::map<int, std::vector<int>> groups_of_label;  // in first-seen order
  for (const DatasetItem& item : items) {
    if (item.label < 0) return MakeError(ErrorCode::kInvalidArgument, "negative label on " + item.path.string());
    auto [it, inserted] = label_of_group.try_emplace(item.group, item.label);
    if (!inserted && it->second != item.label) {
      return MakeError(ErrorCode::kInvalidArgument, "object group " + std::to_string(item.group) + " has two labels");
    }
    if (inserted) groups_of_label[item.label].push_back(item.group);
  }
  std::map<int, bool> in_train;
  for (auto& [label, groups] : groups_of_label) {
    // One generator per class, so that one class's size does not change another's split.
    std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(label));
    std::sort(groups.begin(), groups.end());
    std::shuffle(groups.begin(), groups.end(), rng);
    for (std::size_t i = 0; i < groups.size(); ++i) in_train[groups[i]] = i < groups.size() / 2;
  }
  InstanceSplit split;
  for (const DatasetItem& item : items) (in_train[item.group] ? split.train : split.test).push_back(item);
  return split;
}

// ---- Evaluating a bundle ------------------------------------------------------------------------

Result<std::vector<Prediction>> EvaluateBundle(const ModelBundle& bundle, const std::vector<DatasetItem>& items,
                                               const EvalOptions& options, const ProgressFn& progress) {
  if (options.num_points == 0) return MakeError(ErrorCode::kInvalidArgument, "num_points must be positive");
  if (options.threads < 0) return MakeError(ErrorCode::kInvalidArgument, "threads must be >= 0");
  if (Status s = models_detail::ValidateViewpoints(options.viewpoints, options.view_elevations); !s) {
    return std::unexpected(s.error());
  }
  for (const DatasetItem& item : items) {
    if (item.label < 0 || static_cast<std::size_t>(item.label) >= bundle.classes.size()) {
      return MakeError(ErrorCode::kInvalidArgument, "label " + std::to_string(item.label) + " of " +
                                                        item.path.string() + " outside the model's classes");
    }
  }
  std::vector<DatasetItem> resolved = items;
  if (options.views != ViewMode::kComplete) ResolvePointFiles(resolved, options.point_files, options.threads);
  std::vector<std::vector<Prediction>> per_item(items.size());
  ParallelFor(items.size(), ResolveThreads(options.threads), "evaluate", progress, [&](std::size_t i) {
    for (Sample& sample : MakeEvalSamples(resolved[i], i, options)) {
      Prediction p;
      p.path = items[i].path.string() + sample.suffix;
      p.item = i;
      p.true_label = items[i].label;
      if (!sample.cloud) {
        p.error = sample.cloud.error().message;
        per_item[i].push_back(std::move(p));
      } else {
        per_item[i].push_back(Classify(bundle, *sample.cloud, std::move(p)));
      }
    }
  });
  std::vector<Prediction> out;
  for (auto& predictions : per_item) {
    for (Prediction& p : predictions) out.push_back(std::move(p));
  }
  return out;
}

Result<Descriptor> DescribeExample(const ModelBundle& bundle, const DatasetItem& item, std::size_t index,
                                   DescriptorKind kind, const EvalOptions& options) {
  if (Status s = models_detail::ValidateViewpoints(options.viewpoints, options.view_elevations); !s) {
    return std::unexpected(s.error());
  }
  std::vector<DatasetItem> resolved{item};
  if (options.views != ViewMode::kComplete) ResolvePointFiles(resolved, options.point_files, 1);
  std::vector<Sample> samples = MakeEvalSamples(resolved.front(), index, options);
  if (samples.empty()) return MakeError(ErrorCode::kInvalidArgument, "no sample of " + item.path.string());
  if (!samples.front().cloud) return std::unexpected(samples.front().cloud.error());
  return ComputeDescriptor(*samples.front().cloud, kind, bundle.codebook ? &*bundle.codebook : nullptr,
                           bundle.pipeline);
}

ClassMapping MapToModelClasses(const std::vector<DatasetItem>& items, const std::vector<std::string>& data_classes,
                               const std::vector<std::string>& model_classes) {
  ClassMapping mapping;
  std::vector<int> to_model(data_classes.size(), -1);
  for (std::size_t c = 0; c < data_classes.size(); ++c) {
    const auto it = std::find(model_classes.begin(), model_classes.end(), data_classes[c]);
    if (it != model_classes.end()) {
      to_model[c] = static_cast<int>(it - model_classes.begin());
    }
  }
  std::vector<bool> reported(data_classes.size(), false);
  for (const DatasetItem& item : items) {
    const auto c = static_cast<std::size_t>(item.label);
    if (item.label >= 0 && c < to_model.size() && to_model[c] >= 0) {
      DatasetItem mapped = item;
      mapped.label = to_model[c];
      mapping.items.push_back(std::move(mapped));
      continue;
    }
    ++mapping.unknown_items;
    DatasetItem unknown = item;
    unknown.label = 0;
    mapping.unknown.push_back(std::move(unknown));
    mapping.unknown_names.push_back(c < data_classes.size() ? data_classes[c] : std::string());
    if (c < reported.size() && !reported[c]) {
      reported[c] = true;
      mapping.unknown_classes.push_back(data_classes[c]);
    }
  }
  return mapping;
}

// ---- Reports ------------------------------------------------------------------------------------

int ConfusionMatrix::Total() const {
  int total = 0;
  for (const auto& row : counts) {
    for (int n : row) total += n;
  }
  return total;
}

int ConfusionMatrix::Correct() const {
  int correct = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) correct += counts[i][i];
  return correct;
}

double ConfusionMatrix::Accuracy() const {
  const int total = Total();
  return total == 0 ? 0.0 : static_cast<double>(Correct()) / total;
}

std::vector<double> ConfusionMatrix::Recall() const {
  std::vector<double> recall;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    int row = 0;
    for (int n : counts[i]) row += n;
    recall.push_back(row == 0 ? 0.0 : static_cast<double>(counts[i][i]) / row);
  }
  return recall;
}

Result<ConfusionMatrix> BuildConfusionMatrix(const std::vector<std::string>& classes,
                                             const std::vector<Prediction>& predictions) {
  ConfusionMatrix matrix{.classes = classes,
                         .counts = std::vector<std::vector<int>>(classes.size(), std::vector<int>(classes.size(), 0))};
  const auto k = static_cast<int>(classes.size());
  for (const Prediction& p : predictions) {
    if (p.true_label < 0 || p.true_label >= k || p.predicted_label < -1 || p.predicted_label >= k) {
      return MakeError(ErrorCode::kInvalidArgument, "prediction for " + p.path + " has a label outside the classes");
    }
    if (p.predicted_label < 0) {
      ++matrix.failed;
      continue;
    }
    ++matrix.counts[static_cast<std::size_t>(p.true_label)][static_cast<std::size_t>(p.predicted_label)];
  }
  return matrix;
}

std::string ConfusionMatrixTable(const ConfusionMatrix& matrix) {
  std::size_t width = 10;
  for (const std::string& name : matrix.classes) width = std::max(width, name.size() + 1);
  std::size_t cell = 6;
  for (const std::string& name : matrix.classes) cell = std::max(cell, std::min<std::size_t>(name.size(), 12) + 1);
  auto pad = [](std::string s, std::size_t w, bool right) {
    if (s.size() >= w) return s;
    return right ? std::string(w - s.size(), ' ') + s : s + std::string(w - s.size(), ' ');
  };
  std::string out = pad("true\\pred", width, false);
  for (const std::string& name : matrix.classes) out += pad(name.substr(0, 12), cell, true);
  out += "  recall\n";
  const std::vector<double> recall = matrix.Recall();
  for (std::size_t i = 0; i < matrix.classes.size(); ++i) {
    out += pad(matrix.classes[i], width, false);
    for (int n : matrix.counts[i]) out += pad(std::to_string(n), cell, true);
    out += "  " + FormatNumber("%.3f", recall[i]) + "\n";
  }
  return out;
}

std::string PredictionsCsv(const std::vector<Prediction>& predictions, const std::vector<std::string>& classes,
                           std::span<const std::string> true_names) {
  auto name = [&](int label) {
    return label >= 0 && static_cast<std::size_t>(label) < classes.size() ? classes[static_cast<std::size_t>(label)]
                                                                           : std::string();
  };
  std::string out = "path,true_label,predicted_label,score,ood_score,unknown\n";
  for (std::size_t i = 0; i < predictions.size(); ++i) {
    const Prediction& p = predictions[i];
    const bool ok = p.predicted_label >= 0;
    const std::string truth = i < true_names.size() ? true_names[i] : name(p.true_label);
    out += CsvField(p.path) + "," + CsvField(truth) + "," + CsvField(name(p.predicted_label)) + "," +
           (ok ? FormatNumber("%.6f", p.score) : std::string()) + "," +
           (ok && p.ood_score >= 0.0 ? FormatNumber("%.6f", p.ood_score) : std::string()) + "," +
           (ok ? (p.unknown ? "1" : "0") : "") + "\n";
  }
  return out;
}

double UnknownDetectionAuc(const std::vector<Prediction>& known, const std::vector<Prediction>& unknown) {
  const auto scores = [](const std::vector<Prediction>& predictions) {
    std::vector<double> out;
    for (const Prediction& p : predictions) {
      if (p.predicted_label >= 0 && p.ood_score >= 0.0) out.push_back(p.ood_score);
    }
    std::sort(out.begin(), out.end());
    return out;
  };
  const std::vector<double> k = scores(known), u = scores(unknown);
  if (k.empty() || u.empty()) return std::numeric_limits<double>::quiet_NaN();
  double wins = 0.0;  // over the unknown samples: known ones below, plus half the ties
  for (double x : u) {
    const auto below = std::lower_bound(k.begin(), k.end(), x) - k.begin();
    const auto ties = std::upper_bound(k.begin(), k.end(), x) - k.begin() - below;
    wins += static_cast<double>(below) + 0.5 * static_cast<double>(ties);
  }
  return wins / (static_cast<double>(k.size()) * static_cast<double>(u.size()));
}

std::string SummaryJson(const ConfusionMatrix& matrix, const std::vector<std::pair<std::string, std::string>>& extra) {
  std::string out = "{\n";
  out += "  \"accuracy\": " + FormatNumber("%.6f", matrix.Accuracy()) + ",\n";
  out += "  \"correct\": " + std::to_string(matrix.Correct()) + ",\n";
  out += "  \"samples\": " + std::to_string(matrix.Total()) + ",\n";
  out += "  \"failed\": " + std::to_string(matrix.failed) + ",\n";
  out += "  \"per_class_recall\": {";
  const std::vector<double> recall = matrix.Recall();
  for (std::size_t i = 0; i < recall.size(); ++i) {
    out += (i ? ", " : "") + JsonString(matrix.classes[i]) + ": " + FormatNumber("%.6f", recall[i]);
  }
  out += "},\n  \"confusion_matrix\": {\n    \"classes\": [";
  for (std::size_t i = 0; i < matrix.classes.size(); ++i) out += (i ? ", " : "") + JsonString(matrix.classes[i]);
  out += "],\n    \"counts\": [";
  for (std::size_t i = 0; i < matrix.counts.size(); ++i) {
    out += i ? ",\n      [" : "\n      [";
    for (std::size_t j = 0; j < matrix.counts[i].size(); ++j) {
      out += (j ? ", " : "") + std::to_string(matrix.counts[i][j]);
    }
    out += "]";
  }
  out += "]\n  }";
  for (const auto& [key, value] : extra) out += ",\n  " + JsonString(key) + ": " + value;
  return out + "\n}\n";
}

std::string ConfusionMatrixSvg(const ConfusionMatrix& matrix, std::string_view title) {
  const int k = static_cast<int>(matrix.classes.size());
  std::size_t longest = 4;
  for (const std::string& name : matrix.classes) longest = std::max(longest, name.size());
  const int cell = 44, label = 12 + 7 * static_cast<int>(std::min<std::size_t>(longest, 30)), top_title = 40;
  const int left = label, top = top_title + label, width = left + k * cell + 20, height = top + k * cell + 40;
  std::string out = SvgHeader(width, height);
  std::string heading = title.empty() ? "Confusion matrix" : std::string(title);
  heading += " (accuracy " + FormatNumber("%.3f", matrix.Accuracy()) + ", " + std::to_string(matrix.Total()) + " samples)";
  out += "<text x=\"10\" y=\"20\" font-size=\"14\" font-weight=\"bold\">" + XmlEscape(heading) + "</text>\n";
  out += "<text x=\"" + std::to_string(left) + "\" y=\"" + std::to_string(top_title) + "\">predicted</text>\n";
  out += "<text x=\"10\" y=\"" + std::to_string(top - 6) + "\">true</text>\n";
  for (int i = 0; i < k; ++i) {
    const std::string name = XmlEscape(matrix.classes[static_cast<std::size_t>(i)].substr(0, 30));
    const int centre = i * cell + cell / 2;
    out += "<text x=\"" + std::to_string(left - 6) + "\" y=\"" + std::to_string(top + centre + 4) +
           "\" text-anchor=\"end\">" + name + "</text>\n";
    const int x = left + centre + 4, y = top - 6;
    out += "<text x=\"" + std::to_string(x) + "\" y=\"" + std::to_string(y) + "\" transform=\"rotate(-90 " +
           std::to_string(x) + " " + std::to_string(y) + ")\">" + name + "</text>\n";
  }
  for (int i = 0; i < k; ++i) {
    const auto& row = matrix.counts[static_cast<std::size_t>(i)];
    int sum = 0;
    for (int n : row) sum += n;
    for (int j = 0; j < k; ++j) {
      const int n = row[static_cast<std::size_t>(j)];
      const double f = sum == 0 ? 0.0 : static_cast<double>(n) / sum;
      const std::string colour = Shade(f);
      const int x = left + j * cell, y = top + i * cell;
      out += "<rect x=\"" + std::to_string(x) + "\" y=\"" + std::to_string(y) + "\" width=\"" +
             std::to_string(cell) + "\" height=\"" + std::to_string(cell) + "\" fill=\"" + colour +
             "\" stroke=\"#cccccc\"/>\n";
      out += "<text x=\"" + std::to_string(x + cell / 2) + "\" y=\"" + std::to_string(y + cell / 2 + 4) +
             "\" text-anchor=\"middle\" fill=\"" + (f > 0.5 ? "white" : "black") + "\">" + std::to_string(n) +
             "</text>\n";
    }
  }
  return out + "</svg>\n";
}

// ---- The paper's protocols ----------------------------------------------------------------------

namespace {
constexpr NameTable<Protocol, 4> kProtocolNames{{
    {Protocol::kA, "a"}, {Protocol::kB, "b"}, {Protocol::kC, "c"}, {Protocol::kD, "d"}}};
}  // namespace

std::string_view ProtocolName(Protocol protocol) { return NameIn(kProtocolNames, protocol); }
Result<Protocol> ParseProtocol(std::string_view name) { return ParseIn(kProtocolNames, name, "protocol"); }

ProtocolViews ViewsOf(Protocol protocol) {
  ProtocolViews views;
  switch (protocol) {
    case Protocol::kA: break;
    case Protocol::kB:
      views.train_viewpoints = {0, 1, 2, 3};  // elevation 30 (PaperViewpoints' order)
      views.test_viewpoints = {4, 5, 6, 7};   // elevation 60
      break;
    case Protocol::kC: views.train_views = ViewMode::kComplete; break;
    case Protocol::kD: views.train_views = ViewMode::kBoth; break;
  }
  return views;
}

std::string_view ProtocolDescription(Protocol protocol) {
  switch (protocol) {
    case Protocol::kA: return "train and test on partial views";
    case Protocol::kB: return "train on the 4 elevation-30 views, test on the 4 elevation-60 views";
    case Protocol::kC: return "train on complete clouds, test on partial views";
    case Protocol::kD: return "train on complete clouds and their views (as gsh-train does), test on partial views";
  }
  return "";
}

std::string DescriptorSetName(const DescriptorSet& set) { return DescriptorKindNames(set, '+'); }

Result<std::vector<DescriptorSet>> ParseDescriptorSets(std::string_view list) {
  std::vector<DescriptorSet> sets;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = std::min(list.find(',', start), list.size());
    std::string entry(list.substr(start, comma - start));
    std::replace(entry.begin(), entry.end(), '+', ',');
    Result<std::vector<DescriptorKind>> set = ParseDescriptorList(entry);
    if (!set) return std::unexpected(set.error());
    if (std::find(sets.begin(), sets.end(), *set) != sets.end()) {
      return MakeError(ErrorCode::kInvalidArgument, "descriptor set '" + DescriptorSetName(*set) + "' repeated");
    }
    sets.push_back(std::move(*set));
    start = comma + 1;
  }
  return sets;
}

std::vector<ProtocolRow> SummariseRuns(const std::vector<DescriptorSet>& descriptors,
                                       const std::vector<ProtocolRun>& runs) {
  std::vector<ProtocolRow> rows;
  for (const DescriptorSet& kind : descriptors) {
    ProtocolRow row{.descriptor = kind};
    for (const ProtocolRun& run : runs) {
      if (run.descriptor != kind || !run.error.empty()) continue;
      row.mean += run.accuracy;
      ++row.runs;
    }
    if (row.runs > 0) row.mean /= row.runs;
    for (const ProtocolRun& run : runs) {
      if (run.descriptor != kind || !run.error.empty()) continue;
      row.stddev += (run.accuracy - row.mean) * (run.accuracy - row.mean);
    }
    if (row.runs > 0) row.stddev = std::sqrt(row.stddev / row.runs);
    rows.push_back(row);
  }
  return rows;
}

namespace {

// An object's samples, prepared once for every descriptor of a protocol run: slot 0 the complete
// cloud, slot 1 + v partial view v (meshes only; a point file has slot 0, used as it is).
struct PreparedObject {
  std::vector<std::optional<PreparedCloud>> slots;
};

std::vector<std::size_t> SlotsFor(ViewMode mode, const std::vector<int>& viewpoints, const PreparedObject& object) {
  if (object.slots.size() <= 1) return {0};
  std::vector<std::size_t> out;
  if (mode != ViewMode::kPartial) out.push_back(0);
  if (mode == ViewMode::kComplete) return out;
  if (viewpoints.empty()) {
    for (std::size_t v = 1; v < object.slots.size(); ++v) out.push_back(v);
  } else {
    for (int v : viewpoints) out.push_back(1 + static_cast<std::size_t>(v));
  }
  return out;
}

struct SampleRef {
  const PreparedCloud* prepared = nullptr;  // null: the sample failed to prepare
  int label = 0;
  int group = 0;
};

std::vector<SampleRef> SamplesOf(const std::vector<DatasetItem>& items, const std::vector<std::size_t>& index_of,
                                 const std::vector<PreparedObject>& objects, ViewMode mode,
                                 const std::vector<int>& viewpoints) {
  std::vector<SampleRef> out;
  for (std::size_t k = 0; k < items.size(); ++k) {
    const PreparedObject& object = objects[index_of[k]];
    for (std::size_t slot : SlotsFor(mode, viewpoints, object)) {
      const auto& prepared = object.slots[slot];
      out.push_back({prepared ? &*prepared : nullptr, items[k].label, items[k].group});
    }
  }
  return out;
}

// Feature vectors of each sample, the set's descriptors concatenated (nullopt where preparation
// or description failed).
std::vector<std::optional<std::vector<float>>> Describe(const std::vector<SampleRef>& samples, const DescriptorSet& set,
                                                        const Codebook* codebook, const PipelineParams& params,
                                                        int threads) {
  std::vector<std::optional<std::vector<float>>> out(samples.size());
  models_detail::ParallelFor(samples.size(), threads, "describe", {}, [&](std::size_t i) {
    if (samples[i].prepared == nullptr) return;
    Result<std::vector<float>> values = FeatureVector(*samples[i].prepared, set, codebook, params);
    if (values) out[i] = std::move(*values);
  });
  return out;
}

// The feature vectors of the samples that could be described, with their labels and groups.
struct Labelled {
  std::vector<std::vector<float>> features;
  std::vector<int> labels, groups;
};

Labelled DescribeLabelled(const std::vector<SampleRef>& samples, const DescriptorSet& set, const Codebook* codebook,
                          const PipelineParams& params, int threads) {
  auto values = Describe(samples, set, codebook, params, threads);
  Labelled out;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (!values[i]) continue;
    out.features.push_back(std::move(*values[i]));
    out.labels.push_back(samples[i].label);
    out.groups.push_back(samples[i].group);
  }
  return out;
}

// Trains on one side of a split and tests on the other, from prepared samples.
// codebook_train: the samples the codebook is pooled from (the training samples, or with
// codebook_from_views every sample of the training objects).
// train_views: the views of the training objects when the kernel weights are to be chosen on
// them (select_weights_on_views in a protocol that trains on complete clouds); else empty.
// The codebook of one run, pooled from codebook_train's local features (nullopt for descriptors
// that need none).
Result<std::optional<Codebook>> RunCodebook(const DescriptorSet& kind, const std::vector<SampleRef>& codebook_train,
                                            const TrainOptions& train_options, int threads) {
  if (!std::any_of(kind.begin(), kind.end(), NeedsCodebook)) return std::optional<Codebook>();
  const std::size_t cap = models_detail::CodebookRowsPerSample(codebook_train.size(), train_options);
  std::vector<DescriptorMatrix> pooled;
  for (const SampleRef& s : codebook_train) {
    if (s.prepared != nullptr) pooled.push_back(models_detail::StrideRows(s.prepared->local_features, cap));
  }
  Result<Codebook> trained = models_detail::TrainCodebookOnRows(pooled, train_options, threads);
  if (!trained) return std::unexpected(trained.error());
  return std::optional<Codebook>(std::move(*trained));
}

// The test samples classified by `model`: accuracy over those that could be described.
void ScoreRun(const SvmModel& model, const std::vector<SampleRef>& test, const DescriptorSet& kind,
              const Codebook* codebook, const ProtocolOptions& options, int threads, ProtocolRun& run) {
  auto test_values = Describe(test, kind, codebook, options.train.pipeline, threads);
  std::size_t correct = 0;
  for (std::size_t i = 0; i < test.size(); ++i) {
    Result<int> label = test_values[i] ? PredictLabel(model, *test_values[i])
                                       : Result<int>(MakeError(ErrorCode::kInternal, "failed"));
    if (!label) {
      ++run.failed;
      continue;
    }
    ++run.samples;
    correct += *label == test[i].label;
  }
  run.accuracy = run.samples == 0 ? 0.0 : static_cast<double>(correct) / static_cast<double>(run.samples);
}

ProtocolRun RunOnce(const DescriptorSet& kind, int repeat, std::uint64_t seed, const std::vector<SampleRef>& train,
                    const std::vector<SampleRef>& codebook_train, const std::vector<SampleRef>& train_views,
                    const std::vector<SampleRef>& test, const ProtocolOptions& options, int threads) {
  ProtocolRun run;
  run.descriptor = kind;
  run.repeat = repeat;
  TrainOptions train_options = options.train;
  train_options.descriptors = kind;
  train_options.seed = seed;
  Result<std::optional<Codebook>> codebook = RunCodebook(kind, codebook_train, train_options, threads);
  if (!codebook) {
    run.error = codebook.error().message;
    return run;
  }
  const Codebook* codebook_ptr = *codebook ? &**codebook : nullptr;
  const Labelled training = DescribeLabelled(train, kind, codebook_ptr, options.train.pipeline, threads);
  const std::vector<std::vector<float>>& features = training.features;
  const std::vector<int>& labels = training.labels;
  const std::vector<int>& groups = training.groups;
  if (features.empty()) {
    run.error = "every training sample failed";
    return run;
  }
  if (!train_views.empty() && kind.size() > 1) {
    const Labelled views = DescribeLabelled(train_views, kind, codebook_ptr, options.train.pipeline, threads);
    Result<std::vector<double>> weights = models_detail::SelectWeightsOnViews(
        features, labels, groups, views.features, views.labels, views.groups, train_options, codebook_ptr, threads);
    if (!weights) {
      run.error = weights.error().message;
      return run;
    }
    train_options.svm.weight_grid = {*weights};
  }
  Result<TrainedSvm> svm = models_detail::TrainClassifier(features, labels, groups, train_options, codebook_ptr, threads);
  if (!svm) {
    run.error = svm.error().message;
    return run;
  }
  ScoreRun(svm->model, test, kind, codebook_ptr, options, threads, run);
  return run;
}


// Indices into PaperViewpoints() (a protocol's fixed views, (b)'s) as indices into
// RingViewpoints(elevations); kInvalidArgument naming the protocol when one is not in that set.
Result<std::vector<int>> PaperIndicesIn(const std::vector<int>& paper, const std::vector<float>& elevations,
                                        Protocol protocol) {
  const std::vector<Viewpoint> ring = RingViewpoints(elevations);
  const std::vector<Viewpoint> wanted = PaperViewpoints();
  std::vector<int> out;
  for (int v : paper) {
    const Viewpoint& w = wanted[static_cast<std::size_t>(v)];
    const int at = IndexOfViewpoint(ring, w);
    if (at < 0) {
      return MakeError(ErrorCode::kInvalidArgument, "protocol (" + std::string(ProtocolName(protocol)) +
                                                        ") needs views at elevation " +
                                                        FormatNumber("%g", w.elevation_deg) + " degrees");
    }
    out.push_back(at);
  }
  return out;
}

// Protocols, repeats, descriptors and viewpoints given, and every class with at least 4 objects.
Status CheckProtocolInputs(const Dataset& dataset, std::span<const Protocol> protocols, const ProtocolOptions& options) {
  if (protocols.empty()) return MakeError(ErrorCode::kInvalidArgument, "no protocol selected");
  if (options.repeats < 1) return MakeError(ErrorCode::kInvalidArgument, "repeats must be >= 1");
  if (options.descriptors.empty()) return MakeError(ErrorCode::kInvalidArgument, "no descriptor selected");
  for (const DescriptorSet& set : options.descriptors) {
    if (set.empty()) return MakeError(ErrorCode::kInvalidArgument, "an empty descriptor set");
  }
  if (Status s = ValidatePipelineParams(options.train.pipeline); !s) return s;
  if (Status s = models_detail::ValidateViewpoints(options.train.viewpoints, options.train.view_elevations); !s) return s;
  if (Status s = models_detail::ValidateViewpoints(options.eval.viewpoints, options.eval.view_elevations); !s) return s;
  for (Protocol protocol : protocols) {  // (b)'s fixed views among the elevations, before any work
    const ProtocolViews views = ViewsOf(protocol);
    if (auto found = PaperIndicesIn(views.train_viewpoints, options.train.view_elevations, protocol); !found) {
      return std::unexpected(found.error());
    }
    if (auto found = PaperIndicesIn(views.test_viewpoints, options.eval.view_elevations, protocol); !found) {
      return std::unexpected(found.error());
    }
  }
  std::vector<int> objects_per_class(dataset.classes.size(), 0);
  for (const DatasetItem& item : dataset.train) {
    if (item.label < 0 || static_cast<std::size_t>(item.label) >= objects_per_class.size()) {
      return MakeError(ErrorCode::kInvalidArgument, "item " + item.path.string() + " has a label outside the classes");
    }
    ++objects_per_class[static_cast<std::size_t>(item.label)];
  }
  for (std::size_t c = 0; c < objects_per_class.size(); ++c) {
    if (objects_per_class[c] < 4) {
      return MakeError(ErrorCode::kFailedPrecondition, "class '" + dataset.classes[c] + "' has " +
                                                           std::to_string(objects_per_class[c]) +
                                                           " objects; a 50:50 split needs at least 4");
    }
  }
  return {};
}

// Every sample of every object once: complete cloud and all views, the PCL stages of every
// descriptor done here, so the repeats and descriptors only redo codebook-dependent work. Test
// views with another depth noise than the training views (--view-noise's training views against
// --test-view-noise's test views) are a second sampling; clean test views from other elevations
// take the training views of the cameras both sets hold and render only the others
// (ShareCleanViews).
struct ProtocolSamples {
  std::vector<DatasetItem> items;  // point files of whole objects resolved (they give views)
  std::size_t point_files = 0;
  std::size_t whole_point_files = 0;
  std::vector<PreparedObject> prepared;
  std::vector<PreparedObject> prepared_apart;  // the test sampling, when it differs
  const std::vector<PreparedObject>& test() const { return prepared_apart.empty() ? prepared : prepared_apart; }
};

// The test sampling of clean views from other elevations than the training ones: a view from a
// camera both sets hold is the same cloud in both (no noise, the same object seed), so it is
// taken from `prepared` (training slots: the complete cloud, then RingViewpoints(sampling's
// elevations)), and only the test cameras the training set lacks are rendered and prepared.
template <typename PrepareAll>
std::vector<PreparedObject> ShareCleanViews(const std::vector<PreparedObject>& prepared, const TrainOptions& sampling,
                                            TrainOptions test_sampling, const PrepareAll& prepare_all) {
  const std::vector<Viewpoint> train_ring = RingViewpoints(sampling.view_elevations);
  const std::vector<Viewpoint> test_ring = RingViewpoints(test_sampling.view_elevations);
  std::vector<int> in_training(test_ring.size());  // index in train_ring, or -1
  std::vector<int> fresh;                          // test cameras to render
  for (std::size_t t = 0; t < test_ring.size(); ++t) {
    in_training[t] = IndexOfViewpoint(train_ring, test_ring[t]);
    if (in_training[t] < 0) fresh.push_back(static_cast<int>(t));
  }
  std::vector<PreparedObject> rendered;
  if (!fresh.empty()) {
    test_sampling.views = ViewMode::kPartial;
    test_sampling.viewpoints = fresh;
    rendered = prepare_all(test_sampling);
  }
  std::vector<PreparedObject> out(prepared.size());
  for (std::size_t i = 0; i < prepared.size(); ++i) {
    const std::vector<std::optional<PreparedCloud>>& own = prepared[i].slots;
    if (own.size() <= 1) {  // a point file used as it is: one sample, whatever the views
      out[i].slots = own;
      continue;
    }
    std::vector<std::optional<PreparedCloud>>& slots = out[i].slots;
    slots.push_back(own.front());
    std::size_t next = 0;
    for (std::size_t t = 0; t < test_ring.size(); ++t) {
      const int shared = in_training[t];
      slots.push_back(shared >= 0 ? own[1 + static_cast<std::size_t>(shared)] : rendered[i].slots[next++]);
    }
  }
  return out;
}

ProtocolSamples PrepareProtocolSamples(const Dataset& dataset, const ProtocolOptions& options, int threads,
                                       const ProtocolProgressFn& progress) {
  std::vector<DescriptorKind> all_kinds;
  for (const DescriptorSet& set : options.descriptors) {
    for (DescriptorKind kind : set) {
      if (std::find(all_kinds.begin(), all_kinds.end(), kind) == all_kinds.end()) all_kinds.push_back(kind);
    }
  }
  TrainOptions sampling = options.train;
  sampling.views = ViewMode::kBoth;
  sampling.viewpoints = {};
  sampling.seed = options.seed;
  ProtocolSamples out;
  out.items = dataset.train;
  const FeatureCache cache =
      options.train.cache_dir.empty() ? FeatureCache() : FeatureCache(options.train.cache_dir);
  out.whole_point_files = ResolvePointFiles(out.items, options.train.point_files, threads, cache);
  out.point_files = static_cast<std::size_t>(
      std::count_if(out.items.begin(), out.items.end(), [](const DatasetItem& item) { return !item.is_mesh; }));
  auto forward_prepare = [&](const TrainingProgress& p) {
    if (progress) progress({-1, options.descriptors.front(), p});
  };
  const auto prepare_all = [&](const TrainOptions& how) {
    std::vector<PreparedObject> prepared(out.items.size());
    models_detail::ParallelFor(out.items.size(), threads, "prepare samples", forward_prepare, [&](std::size_t i) {
      for (models_detail::Slot& slot : models_detail::MakeSamples(out.items[i], i, how)) {
        std::optional<PreparedCloud>& one = prepared[i].slots.emplace_back();
        if (!slot.cloud) continue;
        Result<PreparedCloud> p = PrepareCloud(*slot.cloud, all_kinds, options.train.pipeline);
        if (p) one = std::move(*p);
      }
    });
    return prepared;
  };
  out.prepared = prepare_all(sampling);
  TrainOptions test_sampling = sampling;
  test_sampling.view_noise = 0.0f;  // the test views' noise and holes are fixed, not drawn
  test_sampling.view_holes = 0.0f;
  test_sampling.view_occlusion = 0.0f;
  test_sampling.view_params.holes = options.eval.view_params.holes;
  test_sampling.view_params.support_plane = options.eval.view_params.support_plane;
  test_sampling.view_params.support_plane_removal = options.eval.view_params.support_plane_removal;
  test_sampling.view_params.occlusion = options.eval.view_params.occlusion;
  test_sampling.view_params.depth_noise = options.eval.view_params.depth_noise;
  test_sampling.view_params.flying_pixels = options.eval.view_params.flying_pixels;
  test_sampling.view_params.distance_factor = options.eval.view_params.distance_factor;
  test_sampling.view_elevations = options.eval.view_elevations;
  test_sampling.mesh_visibility = options.eval.mesh_visibility;
  const bool same_views = test_sampling.mesh_visibility == sampling.mesh_visibility &&
                          test_sampling.view_params.distance_factor == sampling.view_params.distance_factor;
  const bool whole = sampling.view_holes == 0.0f && sampling.view_params.holes == 0.0f &&
                     test_sampling.view_params.holes == 0.0f && sampling.view_params.support_plane == 0.0f &&
                     test_sampling.view_params.support_plane == 0.0f &&
                     sampling.view_params.support_plane_removal == 0.0f &&
                     test_sampling.view_params.support_plane_removal == 0.0f &&
                     sampling.view_params.occlusion == 0.0f && test_sampling.view_params.occlusion == 0.0f &&
                     sampling.view_occlusion == 0.0f;
  if (same_views && whole && sampling.view_noise == 0.0f &&
      test_sampling.view_params.depth_noise == sampling.view_params.depth_noise &&
      test_sampling.view_params.flying_pixels == sampling.view_params.flying_pixels &&
      test_sampling.view_elevations == sampling.view_elevations) {
    return out;  // the test views are training slots
  }
  const bool clean = same_views && whole && sampling.view_noise == 0.0f &&
                     sampling.view_params.depth_noise == 0.0f && test_sampling.view_params.depth_noise == 0.0f &&
                     test_sampling.view_params.flying_pixels == 0.0f;
  out.prepared_apart = clean ? ShareCleanViews(out.prepared, sampling, test_sampling, prepare_all)
                             : prepare_all(test_sampling);
  return out;
}

// One protocol's repeats: a split per repeat, every descriptor set trained and tested on it.
Result<ProtocolReport> RunOneProtocol(Protocol protocol, const ProtocolSamples& samples, const ProtocolOptions& options,
                                      int threads, const ProtocolProgressFn& progress) {
  std::map<int, std::size_t> index_of_group;
  for (std::size_t i = 0; i < samples.items.size(); ++i) index_of_group[samples.items[i].group] = i;
  auto indices = [&](const std::vector<DatasetItem>& side) {
    std::vector<std::size_t> out;
    for (const DatasetItem& item : side) out.push_back(index_of_group.at(item.group));
    return out;
  };
  const ProtocolViews views = ViewsOf(protocol);
  const Result<std::vector<int>> train_viewpoints =
      views.train_viewpoints.empty() ? options.train.viewpoints
                                     : PaperIndicesIn(views.train_viewpoints, options.train.view_elevations, protocol);
  if (!train_viewpoints) return std::unexpected(train_viewpoints.error());
  const Result<std::vector<int>> test_viewpoints =
      views.test_viewpoints.empty() ? options.eval.viewpoints
                                    : PaperIndicesIn(views.test_viewpoints, options.eval.view_elevations, protocol);
  if (!test_viewpoints) return std::unexpected(test_viewpoints.error());
  ProtocolReport report;
  report.protocol = protocol;
  report.repeats = options.repeats;
  report.seed = options.seed;
  report.point_files = samples.point_files;
  report.whole_point_files = samples.whole_point_files;
  report.train_view_elevations = options.train.view_elevations;
  report.test_view_elevations = options.eval.view_elevations;
  for (int r = 0; r < options.repeats; ++r) {
    const std::uint64_t seed = options.seed + static_cast<std::uint64_t>(r);
    Result<InstanceSplit> split = SplitByInstance(samples.items, seed);
    if (!split) return std::unexpected(split.error());
    const std::vector<std::size_t> train_at = indices(split->train);
    const std::vector<SampleRef> train = SamplesOf(split->train, train_at, samples.prepared, views.train_views, *train_viewpoints);
    const std::vector<SampleRef> test =
        SamplesOf(split->test, indices(split->test), samples.test(), views.test_views, *test_viewpoints);
    const std::vector<SampleRef> train_views =
        options.train.select_weights_on_views && views.train_views == ViewMode::kComplete
            ? SamplesOf(split->train, train_at, samples.prepared, ViewMode::kPartial, {})
            : std::vector<SampleRef>{};
    const std::vector<SampleRef> codebook_train =
        options.train.codebook_from_views ? SamplesOf(split->train, train_at, samples.prepared, ViewMode::kBoth, {})
                                          : train;
    for (const DescriptorSet& set : options.descriptors) {
      if (progress) progress({r, set, {"train and test", 0, 1}});
      report.runs.push_back(RunOnce(set, r, seed, train, codebook_train, train_views, test, options, threads));
      if (progress) progress({r, set, {"train and test", 1, 1}});
    }
  }
  report.rows = SummariseRuns(options.descriptors, report.runs);
  return report;
}

}  // namespace

Result<std::vector<ProtocolReport>> RunProtocols(const Dataset& dataset, std::span<const Protocol> protocols,
                                                 const ProtocolOptions& options, const ProtocolProgressFn& progress) {
  if (Status s = CheckProtocolInputs(dataset, protocols, options); !s) return std::unexpected(s.error());
  const int threads = models_detail::ResolveThreads(options.train.threads);
  const ProtocolSamples samples = PrepareProtocolSamples(dataset, options, threads, progress);
  std::vector<ProtocolReport> reports;
  for (Protocol protocol : protocols) {
    Result<ProtocolReport> report = RunOneProtocol(protocol, samples, options, threads, progress);
    if (!report) return std::unexpected(report.error());
    reports.push_back(std::move(*report));
  }
  return reports;
}

Result<ProtocolReport> RunProtocol(const Dataset& dataset, const ProtocolOptions& options,
                                   const ProtocolProgressFn& progress) {
  const Protocol one[] = {options.protocol};
  Result<std::vector<ProtocolReport>> reports = RunProtocols(dataset, one, options, progress);
  if (!reports) return std::unexpected(reports.error());
  return std::move(reports->front());
}

std::string ProtocolJson(const ProtocolReport& report, std::string_view data_dir) {
  std::string out = "{\n  \"protocol\": " + JsonString(ProtocolName(report.protocol)) + ",\n";
  out += "  \"description\": " + JsonString(ProtocolDescription(report.protocol)) + ",\n";
  out += "  \"data\": " + JsonString(data_dir) + ",\n";
  out += "  \"view_elevations\": {\"train\": [" + ViewElevationsText(report.train_view_elevations) + "], \"test\": [" +
         ViewElevationsText(report.test_view_elevations) + "]},\n";
  out += "  \"repeats\": " + std::to_string(report.repeats) + ",\n";
  out += "  \"seed\": " + std::to_string(report.seed) + ",\n  \"results\": [";
  for (std::size_t i = 0; i < report.rows.size(); ++i) {
    const ProtocolRow& row = report.rows[i];
    out += (i ? ",\n    " : "\n    ");
    out += "{\"descriptor\": " + JsonString(DescriptorSetName(row.descriptor)) + ", \"mean_accuracy\": " +
           FormatNumber("%.6f", row.mean) + ", \"std_accuracy\": " + FormatNumber("%.6f", row.stddev) +
           ", \"runs\": " + std::to_string(row.runs) + "}";
  }
  out += "\n  ],\n  \"runs\": [";
  for (std::size_t i = 0; i < report.runs.size(); ++i) {
    const ProtocolRun& run = report.runs[i];
    out += (i ? ",\n    " : "\n    ");
    out += "{\"descriptor\": " + JsonString(DescriptorSetName(run.descriptor)) + ", \"repeat\": " +
           std::to_string(run.repeat) + ", \"accuracy\": " + FormatNumber("%.6f", run.accuracy) + ", \"samples\": " +
           std::to_string(run.samples) + ", \"failed\": " + std::to_string(run.failed);
    if (!run.error.empty()) out += ", \"error\": " + JsonString(run.error);
    out += "}";
  }
  return out + "\n  ]\n}\n";
}

std::string ProtocolMarkdown(const ProtocolReport& report, std::string_view data_dir) {
  std::string out = "### Protocol (" + std::string(ProtocolName(report.protocol)) + "): " +
                    std::string(ProtocolDescription(report.protocol)) + "\n\n";
  if (!data_dir.empty()) out += "Data: `" + std::string(data_dir) + "`; ";
  out += "50:50 splits by object instance, " + std::to_string(report.repeats) + " repeats (seed " +
         std::to_string(report.seed) + "); views from elevations " + ViewElevationsText(report.train_view_elevations) +
         " (training) and " + ViewElevationsText(report.test_view_elevations) + " (test).\n\n";
  out += "| descriptor | accuracy (mean ± std) | runs |\n|---|---|---|\n";
  for (const ProtocolRow& row : report.rows) {
    out += "| " + DescriptorSetName(row.descriptor) + " | " + FormatNumber("%.3f", row.mean) + " ± " +
           FormatNumber("%.3f", row.stddev) + " | " + std::to_string(row.runs) + " |\n";
  }
  return out;
}

}  // namespace gsh
