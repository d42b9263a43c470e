// gsh-eval: evaluates a model bundle on a labelled data directory, or runs the paper's
// protocols (Sec. V.B) on instance-disjoint splits of one.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <pcl/console/print.h>

#include "gsh/bundle.h"
#include "gsh/dataset.h"
#include "gsh/evaluation.h"
#include "gsh/figures.h"
#include "gsh/text.h"
#include "gsh/training.h"
#include "pipeline_flags.h"
#include "progress_line.h"

namespace {

namespace fs = std::filesystem;

int Fail(const std::string& message) {
  std::cerr << "gsh-eval: " << message << "\n";
  return 1;
}

bool WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) std::cerr << "gsh-eval: cannot write " << path << "\n";
  return static_cast<bool>(out);
}

struct Args {
  std::string model, data, views = "complete", out, protocol, descriptors = "gsh";
  int threads = 0, repeats = 3;
  std::uint64_t seed = 1;
  gsh::PipelineFlags pipeline;
  float test_view_noise = 0.0f;  // the views tested: EvalOptions::view_params.depth_noise
  float test_flying_pixels = 0.0f;  // the views tested: EvalOptions::view_params.flying_pixels
  float test_view_distance = gsh::ViewParams{}.distance_factor;  // EvalOptions::view_params.distance_factor
  float test_view_holes = 0.0f;  // the views tested: EvalOptions::view_params.holes
  float test_support_plane = 0.0f;  // the views tested: EvalOptions::view_params.support_plane
  float test_support_plane_removal = 0.0f;  // EvalOptions::view_params.support_plane_removal
  float test_occlusion = 0.0f;  // EvalOptions::view_params.occlusion
  std::vector<float> test_view_elevations = gsh::EvalOptions{}.view_elevations;  // EvalOptions::view_elevations
  std::string test_visibility;   // EvalOptions::mesh_visibility: hpr | mesh, "" = as --visibility
};

int WriteGshImages(const gsh::ModelBundle& bundle, const std::vector<gsh::DatasetItem>& items,
                   const gsh::EvalOptions& options, const fs::path& dir);

// How often the `unknown` flag is raised on the classes the model knows (false alarms) and,
// when the data has classes it does not know (`others`, their predictions), on those
// (detections), with the score's ROC area between the two.
void PrintOodReport(const gsh::ModelBundle& bundle, const std::vector<gsh::Prediction>& known,
                    const std::vector<gsh::Prediction>& others) {
  if (!bundle.ood) {
    std::printf("ood        the model has no OOD calibration\n");
    return;
  }
  const auto flagged = [](const std::vector<gsh::Prediction>& p, std::size_t& total) {
    std::size_t n = 0;
    total = 0;
    for (const gsh::Prediction& x : p) {
      if (x.predicted_label < 0) continue;
      ++total;
      n += x.unknown ? 1 : 0;
    }
    return n;
  };
  std::size_t total = 0;
  const std::size_t known_flagged = flagged(known, total);
  std::printf("ood        threshold %.3f: known classes flagged unknown %zu/%zu (%.3f)\n", bundle.ood->threshold,
              known_flagged, total, total ? static_cast<double>(known_flagged) / static_cast<double>(total) : 0.0);
  if (others.empty()) return;
  const std::size_t unknown_flagged = flagged(others, total);
  std::printf("ood        unknown classes flagged unknown %zu/%zu (%.3f)\n", unknown_flagged, total,
              total ? static_cast<double>(unknown_flagged) / static_cast<double>(total) : 0.0);
  std::printf("ood        ROC area, unknown against known classes %.3f\n", gsh::UnknownDetectionAuc(known, others));
}

// The data class of each prediction of a file the model does not know (one per sample).
std::vector<std::string> UnknownTrueNames(const std::vector<gsh::Prediction>& others, const gsh::ClassMapping& mapping) {
  std::vector<std::string> names;
  for (const gsh::Prediction& p : others) names.push_back(mapping.unknown_names.at(p.item));
  return names;
}

// --out of a bundle's evaluation: predictions.csv, summary.json, confusion_matrix.svg, gsh/.
// --test-visibility, or --visibility's choice (`train`) when it is not given.
gsh::Status TestVisibility(const Args& args, bool train, bool& out) {
  out = train;
  if (args.test_visibility.empty()) return {};
  return gsh::PickWord<bool>("--test-visibility", args.test_visibility, {{"hpr", false}, {"mesh", true}}, out);
}

int WriteEvaluation(const Args& args, const gsh::ModelBundle& bundle, const gsh::ClassMapping& mapping,
                    const std::vector<gsh::Prediction>& predictions, const std::vector<gsh::Prediction>& others,
                    const gsh::ConfusionMatrix& matrix, const gsh::EvalOptions& options) {
  std::error_code ec;
  fs::create_directories(args.out, ec);
  if (ec) return Fail("cannot create " + args.out + ": " + ec.message());
  const fs::path out = args.out;
  std::string unknown = "[";
  for (std::size_t i = 0; i < mapping.unknown_classes.size(); ++i) {
    unknown += (i ? ", " : "") + gsh::JsonString(mapping.unknown_classes[i]);
  }
  unknown += "]";
  const std::string json = gsh::SummaryJson(matrix, {{"model", gsh::JsonString(bundle.model_id)},
                                                     {"data", gsh::JsonString(args.data)},
                                                     {"views", gsh::JsonString(args.views)},
                                                     {"unknown_class_files", std::to_string(mapping.unknown_items)},
                                                     {"unknown_classes", unknown}});
  const bool ok = WriteText(out / "predictions.csv", gsh::PredictionsCsv(predictions, bundle.classes)) &&
                  WriteText(out / "summary.json", json) &&
                  WriteText(out / "confusion_matrix.svg", gsh::ConfusionMatrixSvg(matrix, bundle.model_id)) &&
                  (others.empty() || WriteText(out / "unknown_predictions.csv",
                                               gsh::PredictionsCsv(others, bundle.classes, UnknownTrueNames(others, mapping))));
  if (!ok) return 1;
  std::printf("\nwrote      %s/{predictions.csv,summary.json,confusion_matrix.svg%s}\n", args.out.c_str(),
              others.empty() ? "" : ",unknown_predictions.csv");
  return WriteGshImages(bundle, mapping.items, options, out / "gsh");
}

int EvaluateModel(const Args& args) {
  auto mode = gsh::ParseViewMode(args.views);
  if (!mode) return Fail(mode.error().message);
  if (*mode == gsh::ViewMode::kBoth) return Fail("--views must be complete or partial");
  auto bundle = gsh::ReadBundle(args.model);
  if (!bundle) return Fail(bundle.error().message);
  auto dataset = gsh::ScanDataset(args.data);
  if (!dataset) return Fail(dataset.error().message);
  const std::vector<gsh::DatasetItem>& files = dataset->modelnet_layout ? dataset->test : dataset->train;
  gsh::ClassMapping mapping = gsh::MapToModelClasses(files, dataset->classes, bundle->classes);
  std::cerr << "gsh-eval: model " << bundle->model_id << ", " << mapping.items.size() << " files"
            << (dataset->modelnet_layout ? " (test/ folders)" : "") << "\n";
  if (mapping.unknown_items > 0) {
    std::cerr << "gsh-eval: " << mapping.unknown_items << " files of classes the model does not know, left out:";
    for (const std::string& name : mapping.unknown_classes) std::cerr << " " << name;
    std::cerr << "\n";
  }
  if (mapping.items.empty()) return Fail("no file of a class the model knows");

  const auto start = std::chrono::steady_clock::now();
  gsh::EvalOptions options;
  options.views = *mode;
  options.threads = args.threads;
  gsh::TrainOptions flag_options;  // only --point-files applies to a bundle's evaluation
  if (auto ok = gsh::ApplyPipelineFlags(args.pipeline, flag_options); !ok) return Fail(ok.error().message);
  options.point_files = flag_options.point_files;
  options.view_params.depth_noise = args.test_view_noise;
  options.view_params.flying_pixels = args.test_flying_pixels;
  options.view_params.distance_factor = args.test_view_distance;
  options.view_params.holes = args.test_view_holes;
  options.view_params.support_plane = args.test_support_plane;
  options.view_params.support_plane_removal = args.test_support_plane_removal;
  options.view_params.occlusion = args.test_occlusion;
  options.view_elevations = args.test_view_elevations;
  if (auto ok = TestVisibility(args, flag_options.mesh_visibility, options.mesh_visibility); !ok) {
    return Fail(ok.error().message);
  }
  gsh::ProgressLine progress;
  auto predictions = gsh::EvaluateBundle(*bundle, mapping.items, options,
                                         [&](const gsh::TrainingProgress& p) { progress(p); });
  if (!predictions) return Fail(predictions.error().message);
  auto matrix = gsh::BuildConfusionMatrix(bundle->classes, *predictions);
  if (!matrix) return Fail(matrix.error().message);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  std::printf("accuracy   %.4f (%d/%d samples, %zu failed, %.1f s)\n", matrix->Accuracy(), matrix->Correct(),
              matrix->Total(), matrix->failed, seconds);
  if (mapping.unknown_items > 0) std::printf("unknown    %zu files of unknown classes\n", mapping.unknown_items);
  std::vector<gsh::Prediction> others;  // the files of classes the model does not know
  if (!mapping.unknown.empty()) {
    auto unknown = gsh::EvaluateBundle(*bundle, mapping.unknown, options);
    if (!unknown) return Fail(unknown.error().message);
    others = std::move(*unknown);
  }
  PrintOodReport(*bundle, *predictions, others);
  std::printf("\n%s", gsh::ConfusionMatrixTable(*matrix).c_str());
  for (const gsh::Prediction& p : *predictions) {
    if (p.predicted_label < 0) {
      std::printf("\nfirst failure: %s: %s\n", p.path.c_str(), p.error.c_str());
      break;
    }
  }
  if (args.out.empty()) return 0;
  return WriteEvaluation(args, *bundle, mapping, *predictions, others, *matrix, options);
}

// One GSH matrix picture (paper Fig. 3) per class: its first file's, when the model has a codebook.
int WriteGshImages(const gsh::ModelBundle& bundle, const std::vector<gsh::DatasetItem>& items,
                   const gsh::EvalOptions& options, const fs::path& dir) {
  if (!bundle.codebook) return 0;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Fail("cannot create " + dir.string() + ": " + ec.message());
  std::vector<bool> done(bundle.classes.size(), false);
  std::size_t written = 0;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const auto label = static_cast<std::size_t>(items[i].label);
    if (done[label]) continue;
    done[label] = true;
    auto d = gsh::DescribeExample(bundle, items[i], i, gsh::DescriptorKind::kGsh, options);
    if (!d) {
      std::cerr << "gsh-eval: no GSH picture for " << items[i].path << ": " << d.error().message << "\n";
      continue;
    }
    const std::string name = bundle.classes[label] + "_" + items[i].path.stem().string();
    const std::string title = bundle.classes[label] + ": " + items[i].path.filename().string();
    if (!WriteText(dir / (name + ".svg"), gsh::GshMatrixSvg(d->rows, d->cols, d->values, title))) return 1;
    ++written;
  }
  std::printf("wrote      %s/ (%zu GSH matrix pictures, one per class)\n", dir.c_str(), written);
  return 0;
}

// "a,b,c" -> the protocols, in order, without repeats.
gsh::Result<std::vector<gsh::Protocol>> ParseProtocols(const std::string& list) {
  std::vector<gsh::Protocol> out;
  std::size_t start = 0;
  while (start <= list.size()) {
    const std::size_t comma = std::min(list.find(',', start), list.size());
    auto protocol = gsh::ParseProtocol(list.substr(start, comma - start));
    if (!protocol) return std::unexpected(protocol.error());
    if (std::find(out.begin(), out.end(), *protocol) != out.end()) {
      return gsh::MakeError(gsh::ErrorCode::kInvalidArgument, "protocol '" + list.substr(start, comma - start) + "' repeated");
    }
    out.push_back(*protocol);
    start = comma + 1;
  }
  return out;
}

// One Markdown table: a row per descriptor, a column per protocol, "mean ± std".
std::string CombinedMarkdown(const std::vector<gsh::ProtocolReport>& reports, const Args& args) {
  std::string out = "| descriptor |";
  std::string rule = "|---|";
  for (const gsh::ProtocolReport& r : reports) {
    out += " (" + std::string(gsh::ProtocolName(r.protocol)) + ") |";
    rule += "---|";
  }
  out += "\n" + rule + "\n";
  for (std::size_t d = 0; d < reports.front().rows.size(); ++d) {
    out += "| " + gsh::DescriptorSetName(reports.front().rows[d].descriptor) + " |";
    for (const gsh::ProtocolReport& r : reports) {
      char cell[64];
      std::snprintf(cell, sizeof cell, " %.3f ± %.3f |", r.rows[d].mean, r.rows[d].stddev);
      out += cell;
    }
    out += "\n";
  }
  out += "\n";
  for (const gsh::ProtocolReport& r : reports) {
    out += "(" + std::string(gsh::ProtocolName(r.protocol)) + ") " + std::string(gsh::ProtocolDescription(r.protocol)) + ". ";
  }
  out += "\n\nData " + args.data + "; " + std::to_string(args.repeats) + " instance-disjoint 50:50 splits per protocol, seeds " +
         std::to_string(args.seed) + ".." + std::to_string(args.seed + static_cast<std::uint64_t>(args.repeats) - 1) +
         "; accuracy over test views, mean ± population std over splits.\n";
  return out;
}

void PrintProtocolReports(const std::vector<gsh::ProtocolReport>& reports, const Args& args) {
  if (!reports.empty() && reports.front().point_files > 0) {
    const gsh::ProtocolReport& first = reports.front();
    std::printf("point files %zu (--point-files %s): %zu whole objects, views rendered; %zu used as they are\n",
                first.point_files, args.pipeline.point_files.c_str(), first.whole_point_files,
                first.point_files - first.whole_point_files);
  }
  for (const gsh::ProtocolReport& report : reports) {
    std::printf("protocol (%s): %s, %d repeats\n", std::string(gsh::ProtocolName(report.protocol)).c_str(),
                std::string(gsh::ProtocolDescription(report.protocol)).c_str(), args.repeats);
    std::printf("%-10s %10s %8s %5s\n", "descriptor", "accuracy", "std", "runs");
    for (const gsh::ProtocolRow& row : report.rows) {
      std::printf("%-10s %10.4f %8.4f %5d\n", gsh::DescriptorSetName(row.descriptor).c_str(), row.mean,
                  row.stddev, row.runs);
    }
    for (const gsh::ProtocolRun& run : report.runs) {
      if (!run.error.empty()) {
        std::printf("failed: %s split %d: %s\n", gsh::DescriptorSetName(run.descriptor).c_str(),
                    run.repeat + 1, run.error.c_str());
      }
    }
    std::printf("\n");
  }
}

int WriteProtocolReports(const std::vector<gsh::ProtocolReport>& reports, const Args& args) {
  std::error_code ec;
  fs::create_directories(args.out, ec);
  if (ec) return Fail("cannot create " + args.out + ": " + ec.message());
  const fs::path out = args.out;
  for (const gsh::ProtocolReport& report : reports) {
    const std::string stem = "protocol_" + std::string(gsh::ProtocolName(report.protocol));
    if (!WriteText(out / (stem + ".json"), gsh::ProtocolJson(report, args.data)) ||
        !WriteText(out / (stem + ".md"), gsh::ProtocolMarkdown(report, args.data))) {
      return 1;
    }
  }
  if (!WriteText(out / "results.md", CombinedMarkdown(reports, args))) return 1;
  std::printf("wrote      %s/{results.md,protocol_*.json,protocol_*.md}\n", args.out.c_str());
  return 0;
}

int RunProtocols(const Args& args) {
  auto protocols = ParseProtocols(args.protocol);
  if (!protocols) return Fail(protocols.error().message);
  auto kinds = gsh::ParseDescriptorSets(args.descriptors);
  if (!kinds) return Fail(kinds.error().message);
  auto dataset = gsh::ScanDataset(args.data);
  if (!dataset) return Fail(dataset.error().message);
  std::cerr << "gsh-eval: protocols " << args.protocol << " on " << dataset->classes.size() << " classes, "
            << dataset->train.size() << " objects\n";

  gsh::ProtocolOptions options;
  options.descriptors = *kinds;
  options.repeats = args.repeats;
  options.seed = args.seed;
  options.train.threads = args.threads;
  options.eval.threads = args.threads;
  if (auto ok = gsh::ApplyPipelineFlags(args.pipeline, options.train); !ok) return Fail(ok.error().message);
  options.eval.view_params.depth_noise = args.test_view_noise;
  options.eval.view_params.flying_pixels = args.test_flying_pixels;
  options.eval.view_params.distance_factor = args.test_view_distance;
  options.eval.view_params.holes = args.test_view_holes;
  options.eval.view_params.support_plane = args.test_support_plane;
  options.eval.view_params.support_plane_removal = args.test_support_plane_removal;
  options.eval.view_params.occlusion = args.test_occlusion;
  options.eval.view_elevations = args.test_view_elevations;
  if (auto ok = TestVisibility(args, options.train.mesh_visibility, options.eval.mesh_visibility); !ok) {
    return Fail(ok.error().message);
  }
  const auto start = std::chrono::steady_clock::now();
  gsh::ProgressLine progress;
  auto reports = gsh::RunProtocols(*dataset, *protocols, options, [&](const gsh::ProtocolProgress& p) { progress(p); });
  if (!reports) return Fail(reports.error().message);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  PrintProtocolReports(*reports, args);
  std::printf("total %.1f s\n", seconds);
  if (args.out.empty()) return 0;
  return WriteProtocolReports(*reports, args);
}

// What the views tested are made like (with --model --views partial, and the protocols' test views).
void AddTestViewOptions(CLI::App& app, Args& args) {
  app.add_option("--test-view-noise", args.test_view_noise,
                 "the views tested as a depth camera gives them: each point moved along its camera ray by a "
                 "Gaussian of this standard deviation, a fraction of the object's extent (with --protocol: the "
                 "test views; --view-noise sets the training views')")
      ->check(CLI::Range(0.0f, 0.2f))
      ->capture_default_str();
  app.add_option("--test-flying-pixels", args.test_flying_pixels,
                 "the views tested with flying pixels at their silhouette: this fraction of their point count "
                 "added as copies of their most grazing points, each pushed back along its camera ray by up to "
                 "0.3 object extents")
      ->check(CLI::Range(0.0f, 0.5f))
      ->capture_default_str();
  app.add_option("--test-view-holes", args.test_view_holes,
                 "the views tested with holes where a depth camera returns nothing: balls of 0.1 object extents "
                 "cut out until this fraction of each view's points is gone (with --protocol: the test views; "
                 "--view-holes sets the training views')")
      ->check(CLI::Range(0.0f, 0.5f))
      ->capture_default_str();
  app.add_option("--test-support-plane", args.test_support_plane,
                 "the views tested with what a segmentation leaves of the table under the object: this fraction "
                 "of each view's point count added as points of the plane under its lowest point, within 0.15 "
                 "object extents of its base and in sight of the camera (test views only)")
      ->check(CLI::Range(0.0f, 0.5f))
      ->capture_default_str();
  app.add_option("--test-support-plane-removal", args.test_support_plane_removal,
                 "the views tested with the table's plane removed as a client that knows it would (Cloud."
                 "support_plane): the points within this many object extents of it and beyond it, last "
                 "(test views only; 0 = not)")
      ->check(CLI::Range(0.0f, 0.2f))
      ->capture_default_str();
  app.add_option("--test-occlusion", args.test_occlusion,
                 "the views tested with another object in front: the points behind a straight edge across the "
                 "image, at a random angle, this fraction of each view, dropped (test views only)")
      ->check(CLI::Range(0.0f, 0.7f))
      ->capture_default_str();
  app.add_option("--test-view-distance", args.test_view_distance,
                 "the views tested from cameras this many bounding radii from the object's centre (a nearer "
                 "camera sees less of it; with --protocol: the test views; --view-distance sets the training "
                 "views')")
      ->check(CLI::Range(1.25f, 100.0f))
      ->capture_default_str();
  app.add_option("--test-visibility", args.test_visibility,
                 "the views tested: hpr or mesh, as --visibility (default: --visibility's)");
  gsh::AddViewElevationsOption(app, "--test-view-elevations", args.test_view_elevations,
                               "the views tested (with --model --views partial, and the protocols' test views): "
                               "4 cameras at each of these elevations, as --view-elevations");
}

}  // namespace

int main(int argc, char** argv) {
  gsh::SilenceLibsvmOutput();
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);  // GP3 warns per sparse point
  CLI::App app{"Evaluate a GSH model bundle on DIR, or run the paper's protocols (a, b, c) and (d) on splits of DIR."};
  Args args;
  app.add_option("--model", args.model, "model bundle (.gshm) to evaluate");
  app.add_option("--data", args.data, "data directory, one folder per class")->required();
  app.add_option("--views", args.views, "with --model: complete|partial (4 views per --test-view-elevations, 8 by default)")->capture_default_str();
  app.add_option("--protocol", args.protocol, "a|b|c|d or a list (a,b,c,d): train and test on 50:50 instance splits of DIR");
  app.add_option("--descriptors", args.descriptors, "with --protocol: comma list, each evaluated alone; a+b = one model on both (e.g. gsh,esf,gsh+esf)")
      ->capture_default_str();
  app.add_option("--repeats", args.repeats, "with --protocol: splits, each with its own seed")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  app.add_option("--seed", args.seed, "with --protocol: seed of the first split")->capture_default_str();
  app.add_option("--out", args.out, "report directory to write");
  app.add_option("--threads", args.threads, "worker threads (0 = all cores)")->capture_default_str();
  gsh::AddPipelineFlags(app, args.pipeline);
  AddTestViewOptions(app, args);
  CLI11_PARSE(app, argc, argv);
  if (args.model.empty() == args.protocol.empty()) return Fail("give exactly one of --model and --protocol");
  return args.model.empty() ? RunProtocols(args) : EvaluateModel(args);
}
