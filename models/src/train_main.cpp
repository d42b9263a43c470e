// gsh-train: trains a model bundle from a labelled data directory (one folder per class).

#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <pcl/console/print.h>

#include "gsh/bundle.h"
#include "gsh/dataset.h"
#include "gsh/training.h"

namespace {

// "\r<step> done/total  rate obj/s  ETA" on stderr, the line rewritten in place.
class ProgressLine {
 public:
  void operator()(const gsh::TrainingProgress& p) {
    const auto now = std::chrono::steady_clock::now();
    if (p.step != step_) {
      step_ = std::string(p.step);
      start_ = now;
      first_done_ = p.done;  // the rate counts objects finished after the first report
    }
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double rate = elapsed > 0.0 ? static_cast<double>(p.done - first_done_) / elapsed : 0.0;
    const double eta = rate > 0.0 ? static_cast<double>(p.total - p.done) / rate : 0.0;
    std::fprintf(stderr, "\r%-15s %zu/%zu objects  %.2f obj/s  ETA %.0f s   ", step_.c_str(), p.done, p.total,
                 rate, eta);
    if (p.done == p.total) std::fprintf(stderr, "(%.1f s)\n", elapsed);
    std::fflush(stderr);
  }

 private:
  std::string step_;
  std::chrono::steady_clock::time_point start_;
  std::size_t first_done_ = 0;
};

std::string CommandLine(int argc, char** argv) {
  std::string out;
  for (int i = 0; i < argc; ++i) {
    if (i > 0) out += ' ';
    out += argv[i];
  }
  return out;
}

int Fail(const std::string& message) {
  std::cerr << "gsh-train: " << message << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);  // GP3 warns per sparse point
  gsh::SilenceLibsvmOutput();
  CLI::App app{"Train a GSH model bundle from DIR (one sub-folder per class)."};
  std::string data_dir, out_path, descriptors = "gsh", views = "both";
  gsh::TrainOptions options;
  int types = options.codebook.num_types, bins = options.pipeline.gsh.num_bins;
  app.add_option("--data", data_dir, "data directory, one folder per class")->required();
  app.add_option("--out", out_path, "model bundle to write (.gshm)")->required();
  app.add_option("--descriptor", descriptors, "gsh|bow|vfh|esf|gfpfh, or a comma list (combined kernel)")
      ->capture_default_str();
  app.add_option("--types", types, "number of surface types n_C")->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--bins", bins, "GSH distance bins B")->capture_default_str()->check(CLI::Range(1, 10000));
  app.add_option("--views", views, "samples per mesh: complete|partial|both")->capture_default_str();
  app.add_option("--points", options.num_points, "surface samples of a complete cloud")->capture_default_str();
  app.add_option("--seed", options.seed, "random seed")->capture_default_str();
  app.add_option("--threads", options.threads, "worker threads (0 = all cores)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  auto kinds = gsh::ParseDescriptorList(descriptors);
  if (!kinds) return Fail(kinds.error().message);
  auto mode = gsh::ParseViewMode(views);
  if (!mode) return Fail(mode.error().message);
  options.descriptors = *kinds;
  options.views = *mode;
  options.codebook.num_types = types;
  options.pipeline.gsh.num_bins = bins;
  options.command_line = CommandLine(argc, argv);

  auto dataset = gsh::ScanDataset(data_dir);
  if (!dataset) return Fail(dataset.error().message);
  std::cerr << "gsh-train: " << dataset->classes.size() << " classes, " << dataset->train.size()
            << " training objects" << (dataset->modelnet_layout ? " (train/ folders)" : "") << "\n";

  const auto start = std::chrono::steady_clock::now();
  ProgressLine progress;
  auto bundle = gsh::TrainModel(*dataset, options, std::ref(progress));
  if (!bundle) return Fail(bundle.error().message);
  if (auto written = gsh::WriteBundle(*bundle, out_path); !written) return Fail(written.error().message);

  const gsh::TrainingSummary& s = bundle->summary;
  int samples = 0;
  for (const auto& [name, n] : s.samples_per_class) samples += n;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("model      %s\n", bundle->model_id.c_str());
  std::printf("samples    %d (skipped %s)\n", samples, s.notes.at("skipped_samples").c_str());
  for (const auto& [name, n] : s.samples_per_class) {
    std::printf("  %-20s %d objects, %d samples\n", name.c_str(), s.objects_per_class.at(name), n);
  }
  if (auto reason = s.notes.find("first_skip_reason"); reason != s.notes.end()) {
    std::printf("first skip %s\n", reason->second.c_str());
  }
  std::printf("CV         %.3f +- %.3f over %d folds (grouped by object)\n", s.cv_accuracy, s.cv_accuracy_std,
              s.cv_folds);
  std::printf("chosen     C = %g, gamma factor = %g\n", s.chosen_c, s.chosen_gamma_factor);
  std::printf("wrote      %s (%.1f s)\n", out_path.c_str(), seconds);
  return 0;
}
