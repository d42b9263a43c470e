#include "gsh/evaluation.h"

#include "parallel.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include "gsh/io.h"

namespace gsh {
namespace {

using models_detail::ParallelFor;
using models_detail::ResolveThreads;

std::string Format(const char* format, double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, format, value);
  return buffer;
}

struct Sample {
  std::string suffix;  // "" or "#view<v>"
  Result<Cloud> cloud = MakeError(ErrorCode::kInternal, "unset");
};

std::vector<Sample> MakeEvalSamples(const DatasetItem& item, std::size_t index, const EvalOptions& options) {
  std::vector<Sample> samples;
  if (!item.is_mesh) {
    samples.push_back({"", LoadCloud(item.path)});
    return samples;
  }
  std::vector<int> viewpoints = options.viewpoints;
  if (viewpoints.empty()) {
    for (int v = 0; v < static_cast<int>(PaperViewpoints().size()); ++v) viewpoints.push_back(v);
  }
  Result<Mesh> mesh = LoadMesh(item.path);
  const std::uint64_t seed = options.seed + 2 * static_cast<std::uint64_t>(index);
  if (options.views != ViewMode::kPartial) {
    samples.push_back({"", mesh ? SampleSurface(*mesh, {.num_points = options.num_points, .seed = seed})
                                : Result<Cloud>(std::unexpected(mesh.error()))});
  }
  if (options.views == ViewMode::kComplete) return samples;
  Result<Cloud> dense = mesh ? SampleSurface(*mesh, {.num_points = kDenseViewSamples, .seed = seed + 1})
                             : Result<Cloud>(std::unexpected(mesh.error()));
  const std::vector<Viewpoint> all = PaperViewpoints();
  for (int v : viewpoints) {
    samples.push_back({"#view" + std::to_string(v),
                       dense ? RenderPartialView(*dense, all[static_cast<std::size_t>(v)], options.view_params)
                             : Result<Cloud>(std::unexpected(dense.error()))});
  }
  return samples;
}

Prediction Classify(const ModelBundle& bundle, const Cloud& cloud, Prediction p) {
  std::vector<float> features;
  const Codebook* codebook = bundle.codebook ? &*bundle.codebook : nullptr;
  for (DescriptorKind kind : bundle.descriptors) {
    Result<Descriptor> d = ComputeDescriptor(cloud, kind, codebook, bundle.pipeline);
    if (!d) {
      p.error = std::string(DescriptorKindName(kind)) + ": " + d.error().message;
      return p;
    }
    features.insert(features.end(), d->values.begin(), d->values.end());
  }
  Result<std::vector<double>> probabilities = PredictProbabilities(bundle.svm, features);
  if (!probabilities) {
    p.error = "SVM: " + probabilities.error().message;
    return p;
  }
  const auto best = std::max_element(probabilities->begin(), probabilities->end());
  p.predicted_label = static_cast<int>(best - probabilities->begin());
  p.score = *best;
  return p;
}

Status ValidateViewpoints(const std::vector<int>& viewpoints) {
  const auto count = static_cast<int>(PaperViewpoints().size());
  for (int v : viewpoints) {
    if (v < 0 || v >= count) {
      return MakeError(ErrorCode::kInvalidArgument, "viewpoint index " + std::to_string(v) + " outside 0.." +
                                                        std::to_string(count - 1));
    }
  }
  return {};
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

std::string XmlEscape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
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
  if (Status s = ValidateViewpoints(options.viewpoints); !s) return std::unexpected(s.error());
  for (const DatasetItem& item : items) {
    if (item.label < 0 || static_cast<std::size_t>(item.label) >= bundle.classes.size()) {
      return MakeError(ErrorCode::kInvalidArgument, "label " + std::to_string(item.label) + " of " +
                                                        item.path.string() + " outside the model's classes");
    }
  }
  std::vector<std::vector<Prediction>> per_item(items.size());
  ParallelFor(items.size(), ResolveThreads(options.threads), "evaluate", progress, [&](std::size_t i) {
    for (Sample& sample : MakeEvalSamples(items[i], i, options)) {
      Prediction p;
      p.path = items[i].path.string() + sample.suffix;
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
    out += "  " + Format("%.3f", recall[i]) + "\n";
  }
  return out;
}

std::string PredictionsCsv(const std::vector<Prediction>& predictions, const std::vector<std::string>& classes) {
  auto name = [&](int label) {
    return label >= 0 && static_cast<std::size_t>(label) < classes.size() ? classes[static_cast<std::size_t>(label)]
                                                                           : std::string();
  };
  std::string out = "path,true_label,predicted_label,score\n";
  for (const Prediction& p : predictions) {
    out += CsvField(p.path) + "," + CsvField(name(p.true_label)) + "," + CsvField(name(p.predicted_label)) + "," +
           (p.predicted_label >= 0 ? Format("%.6f", p.score) : std::string()) + "\n";
  }
  return out;
}

std::string JsonString(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buffer[8];
      std::snprintf(buffer, sizeof buffer, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
      out += buffer;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string SummaryJson(const ConfusionMatrix& matrix, const std::vector<std::pair<std::string, std::string>>& extra) {
  std::string out = "{\n";
  out += "  \"accuracy\": " + Format("%.6f", matrix.Accuracy()) + ",\n";
  out += "  \"correct\": " + std::to_string(matrix.Correct()) + ",\n";
  out += "  \"samples\": " + std::to_string(matrix.Total()) + ",\n";
  out += "  \"failed\": " + std::to_string(matrix.failed) + ",\n";
  out += "  \"per_class_recall\": {";
  const std::vector<double> recall = matrix.Recall();
  for (std::size_t i = 0; i < recall.size(); ++i) {
    out += (i ? ", " : "") + JsonString(matrix.classes[i]) + ": " + Format("%.6f", recall[i]);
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
  std::string out = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + std::to_string(width) + "\" height=\"" +
                    std::to_string(height) + "\" viewBox=\"0 0 " + std::to_string(width) + " " +
                    std::to_string(height) + "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  out += "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  std::string heading = title.empty() ? "Confusion matrix" : std::string(title);
  heading += " (accuracy " + Format("%.3f", matrix.Accuracy()) + ", " + std::to_string(matrix.Total()) + " samples)";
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
      // White to dark blue (#08306b); text turns white on dark cells.
      auto channel = [f](int to) { return static_cast<int>(std::lround(255.0 + f * (to - 255))); };
      char colour[16];
      std::snprintf(colour, sizeof colour, "#%02x%02x%02x", channel(0x08), channel(0x30), channel(0x6b));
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

std::string_view ProtocolName(Protocol protocol) {
  switch (protocol) {
    case Protocol::kA: return "a";
    case Protocol::kB: return "b";
    case Protocol::kC: return "c";
  }
  return "unknown";
}

Result<Protocol> ParseProtocol(std::string_view name) {
  for (Protocol p : {Protocol::kA, Protocol::kB, Protocol::kC}) {
    if (name == ProtocolName(p)) return p;
  }
  return MakeError(ErrorCode::kInvalidArgument, "unknown protocol '" + std::string(name) + "' (a, b or c)");
}

ProtocolViews ViewsOf(Protocol protocol) {
  ProtocolViews views;
  switch (protocol) {
    case Protocol::kA: break;
    case Protocol::kB:
      views.train_viewpoints = {0, 1, 2, 3};  // elevation 30 (PaperViewpoints' order)
      views.test_viewpoints = {4, 5, 6, 7};   // elevation 60
      break;
    case Protocol::kC: views.train_views = ViewMode::kComplete; break;
  }
  return views;
}

std::string_view ProtocolDescription(Protocol protocol) {
  switch (protocol) {
    case Protocol::kA: return "train and test on partial views (8 viewpoints)";
    case Protocol::kB: return "train on the 4 elevation-30 views, test on the 4 elevation-60 views";
    case Protocol::kC: return "train on complete clouds, test on partial views (8 viewpoints)";
  }
  return "";
}

std::vector<ProtocolRow> SummariseRuns(const std::vector<DescriptorKind>& descriptors,
                                       const std::vector<ProtocolRun>& runs) {
  std::vector<ProtocolRow> rows;
  for (DescriptorKind kind : descriptors) {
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

Result<ProtocolReport> RunProtocol(const Dataset& dataset, const ProtocolOptions& options,
                                   const ProtocolProgressFn& progress) {
  if (options.repeats < 1) return MakeError(ErrorCode::kInvalidArgument, "repeats must be >= 1");
  if (options.descriptors.empty()) return MakeError(ErrorCode::kInvalidArgument, "no descriptor selected");
  std::vector<int> objects(dataset.classes.size(), 0);
  for (const DatasetItem& item : dataset.train) {
    if (item.label >= 0 && static_cast<std::size_t>(item.label) < objects.size()) ++objects[static_cast<std::size_t>(item.label)];
  }
  for (std::size_t c = 0; c < objects.size(); ++c) {
    if (objects[c] < 4) {
      return MakeError(ErrorCode::kFailedPrecondition, "class '" + dataset.classes[c] + "' has " +
                                                           std::to_string(objects[c]) +
                                                           " objects; a 50:50 split needs at least 4");
    }
  }
  const ProtocolViews views = ViewsOf(options.protocol);
  ProtocolReport report;
  report.protocol = options.protocol;
  report.repeats = options.repeats;
  report.seed = options.seed;
  for (int r = 0; r < options.repeats; ++r) {
    const std::uint64_t seed = options.seed + static_cast<std::uint64_t>(r);
    Result<InstanceSplit> split = SplitByInstance(dataset.train, seed);
    if (!split) return std::unexpected(split.error());
    Dataset train = dataset;
    train.train = split->train;
    train.test.clear();
    for (DescriptorKind kind : options.descriptors) {
      ProtocolRun run;
      run.descriptor = kind;
      run.repeat = r;
      auto forward = [&](const TrainingProgress& p) {
        if (progress) progress({r, kind, p});
      };
      TrainOptions train_options = options.train;
      train_options.descriptors = {kind};
      train_options.views = views.train_views;
      if (!views.train_viewpoints.empty()) train_options.viewpoints = views.train_viewpoints;
      train_options.seed = seed;
      Result<ModelBundle> bundle = TrainModel(train, train_options, forward);
      if (!bundle) {
        run.error = bundle.error().message;
        report.runs.push_back(run);
        continue;
      }
      EvalOptions eval = options.eval;
      eval.views = views.test_views;
      if (!views.test_viewpoints.empty()) eval.viewpoints = views.test_viewpoints;
      eval.seed = seed * 7919 + 1000003;
      Result<std::vector<Prediction>> predictions = EvaluateBundle(*bundle, split->test, eval, forward);
      if (!predictions) return std::unexpected(predictions.error());
      Result<ConfusionMatrix> matrix = BuildConfusionMatrix(bundle->classes, *predictions);
      if (!matrix) return std::unexpected(matrix.error());
      run.accuracy = matrix->Accuracy();
      run.samples = static_cast<std::size_t>(matrix->Total());
      run.failed = matrix->failed;
      report.runs.push_back(run);
    }
  }
  report.rows = SummariseRuns(options.descriptors, report.runs);
  return report;
}

std::string ProtocolJson(const ProtocolReport& report, std::string_view data_dir) {
  std::string out = "{\n  \"protocol\": " + JsonString(ProtocolName(report.protocol)) + ",\n";
  out += "  \"description\": " + JsonString(ProtocolDescription(report.protocol)) + ",\n";
  out += "  \"data\": " + JsonString(data_dir) + ",\n";
  out += "  \"repeats\": " + std::to_string(report.repeats) + ",\n";
  out += "  \"seed\": " + std::to_string(report.seed) + ",\n  \"results\": [";
  for (std::size_t i = 0; i < report.rows.size(); ++i) {
    const ProtocolRow& row = report.rows[i];
    out += (i ? ",\n    " : "\n    ");
    out += "{\"descriptor\": " + JsonString(DescriptorKindName(row.descriptor)) + ", \"mean_accuracy\": " +
           Format("%.6f", row.mean) + ", \"std_accuracy\": " + Format("%.6f", row.stddev) +
           ", \"runs\": " + std::to_string(row.runs) + "}";
  }
  out += "\n  ],\n  \"runs\": [";
  for (std::size_t i = 0; i < report.runs.size(); ++i) {
    const ProtocolRun& run = report.runs[i];
    out += (i ? ",\n    " : "\n    ");
    out += "{\"descriptor\": " + JsonString(DescriptorKindName(run.descriptor)) + ", \"repeat\": " +
           std::to_string(run.repeat) + ", \"accuracy\": " + Format("%.6f", run.accuracy) + ", \"samples\": " +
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
         std::to_string(report.seed) + ").\n\n";
  out += "| descriptor | accuracy (mean ± std) | runs |\n|---|---|---|\n";
  for (const ProtocolRow& row : report.rows) {
    out += "| " + std::string(DescriptorKindName(row.descriptor)) + " | " + Format("%.3f", row.mean) + " ± " +
           Format("%.3f", row.stddev) + " | " + std::to_string(row.runs) + " |\n";
  }
  return out;
}

}  // namespace gsh
