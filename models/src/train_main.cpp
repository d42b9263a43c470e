// gsh-train: trains a model bundle from a labelled data directory (one folder per class).

#include <chrono>
#include <cstdlib>
#include <cstdio>
#include <iostream>
#include <string>
#include <thread>

#include <CLI/CLI.hpp>
#include <pcl/console/print.h>

#include "gsh/bundle.h"
#include "gsh/dataset.h"
#include "gsh/training.h"
#include "pipeline_flags.h"
#include "progress_line.h"

namespace {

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

// $XDG_CACHE_HOME/gsh, else $HOME/.cache/gsh, else none.
std::string DefaultCacheDir() {
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg != nullptr && *xdg != '\0') return std::string(xdg) + "/gsh";
  if (const char* home = std::getenv("HOME"); home != nullptr && *home != '\0') return std::string(home) + "/.cache/gsh";
  return "";
}

// gsh-train --shard: 0 when the stage asked for is done, 3 when the descriptors wait for other
// shards' local features, 1 on an error.
int RunShard(const gsh::Dataset& dataset, const gsh::TrainOptions& options, const std::string& shard_text,
             const std::string& stage_name, gsh::ProgressLine& progress) {
  const gsh::Result<gsh::Shard> shard = gsh::ParseShard(shard_text);
  if (!shard) return Fail("--shard: " + shard.error().message);
  gsh::ShardStage stage;
  if (stage_name == "local-features") {
    stage = gsh::ShardStage::kLocalFeatures;
  } else if (stage_name == "descriptors") {
    stage = gsh::ShardStage::kDescriptors;
  } else {
    return Fail("--shard-stage '" + stage_name + "': one of local-features, descriptors");
  }
  if (options.cache_dir.empty()) return Fail("--shard writes to the feature cache: give --cache DIR, not --no-cache");
  const auto start = std::chrono::steady_clock::now();
  gsh::CacheStats cache;
  const auto report = gsh::ExtractShard(dataset, options, *shard, stage, std::ref(progress), &cache);
  if (!report) return Fail(report.error().message);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("shard      %zu/%zu: %zu of %zu objects", shard->index, shard->count, report->objects,
              report->total_objects);
  if (report->whole_point_files > 0) std::printf(" (%zu point files of whole objects)", report->whole_point_files);
  std::printf("\n");
  if (report->needs_codebook) {
    std::printf("local      %zu of %zu objects' local features in the cache\n", report->local_ready,
                report->total_objects);
  }
  int code = 0;
  if (report->reached == gsh::ShardStage::kDescriptors) {
    std::printf("samples    %zu described (skipped %zu)\n", report->samples, report->skipped);
    std::printf("next       when every shard is done: the same command without --shard and with --out\n");
  } else if (stage == gsh::ShardStage::kLocalFeatures) {
    std::printf("next       when every shard is done: the shards again with --shard-stage descriptors\n");
  } else {
    std::printf("waiting    the codebook needs every object's local features: run this shard again when "
                "the other shards have written theirs\n");
    code = 3;
  }
  std::printf("cache      %s: %zu hits, %zu misses\n", options.cache_dir.string().c_str(), cache.hits, cache.misses);
  std::printf("done       in %.1f s\n", seconds);
  return code;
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
  app.add_option("--out", out_path, "model bundle to write (.gshm); not with --shard");
  app.add_option("--descriptor", descriptors, "gsh|bow|vfh|esf|gfpfh, or a comma list (combined kernel)")
      ->capture_default_str();
  app.add_option("--types", types, "number of surface types n_C")->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--bins", bins, "GSH distance bins B")->capture_default_str()->check(CLI::Range(1, 10000));
  app.add_option("--views", views, "samples per mesh: complete|partial|both")->capture_default_str();
  app.add_option("--points", options.num_points,
                 "surface samples of a complete cloud (with the shared sampling: at least 8000, the views' sampling)")->capture_default_str();
  app.add_option("--seed", options.seed, "random seed")->capture_default_str();
  app.add_option("--threads", options.threads, "worker threads (0 = all cores)")->capture_default_str();
  std::string cache_dir = DefaultCacheDir();
  bool no_cache = false;
  app.add_option("--cache", cache_dir, "per-sample feature cache directory (reruns read, not recompute)")
      ->envname("GSH_CACHE_DIR")
      ->capture_default_str();
  app.add_flag("--no-cache", no_cache, "neither read nor write the cache");
  app.add_flag("--with-codebook", options.always_codebook,
               "train the surface-type codebook even if --descriptor does not need it (the server can then "
               "compute gsh/bow/gfpfh descriptors on request)");
  app.add_option("--unknown-threshold", options.unknown_threshold,
                 "OOD score above which an answer is 'unknown' (the bundle's default; requests may override)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  std::string shard_text, shard_stage = "descriptors";
  app.add_option("--shard", shard_text,
                 "i/n: compute the features of objects i, i+n, i+2n, ... into the cache and write no model "
                 "(n processes, then the same command without --shard fits from the cache)")
      ->envname("GSH_SHARD");
  app.add_option("--shard-stage", shard_stage,
                 "with --shard: local-features (for the codebook) or descriptors (as far as possible; exit 3 "
                 "when other shards' local features are still missing)")
      ->capture_default_str();
  gsh::PipelineFlags pipeline_flags;
  // A model is made for depth cameras: its training views noisy up to 2% of the object's extent
  // (README "Sensor noise": no loss on clean views, and robust at 1-2%). The protocols of
  // gsh-eval keep the paper's clean views unless asked.
  pipeline_flags.view_noise = 0.02f;
  gsh::AddPipelineFlags(app, pipeline_flags);
  CLI11_PARSE(app, argc, argv);
  if (shard_text.empty() == out_path.empty()) return Fail("give exactly one of --out and --shard");
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH"); epoch != nullptr && *epoch != '\0') {
    char* end = nullptr;
    const long long seconds = std::strtoll(epoch, &end, 10);
    if (*end != '\0' || seconds < 0) return Fail("SOURCE_DATE_EPOCH must be seconds since 1970");
    options.created_time = seconds;
  }
  if (!no_cache) options.cache_dir = cache_dir;
  if (auto ok = gsh::ApplyPipelineFlags(pipeline_flags, options); !ok) return Fail(ok.error().message);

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
  gsh::ProgressLine progress;
  gsh::CacheStats cache;
  if (!shard_text.empty()) return RunShard(*dataset, options, shard_text, shard_stage, progress);
  auto bundle = gsh::TrainModel(*dataset, options, std::ref(progress), &cache);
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
  if (auto points = s.notes.find("point_files"); points != s.notes.end()) {
    std::printf("points     %s\n", points->second.c_str());
  }
  if (auto reason = s.notes.find("first_skip_reason"); reason != s.notes.end()) {
    std::printf("first skip %s\n", reason->second.c_str());
  }
  std::printf("CV         %.3f +- %.3f over %d folds (grouped by object)\n", s.cv_accuracy, s.cv_accuracy_std,
              s.cv_folds);
  std::printf("chosen     C = %g, gamma factor = %g\n", s.chosen_c, s.chosen_gamma_factor);
  if (auto svm = s.notes.find("svm"); svm != s.notes.end()) std::printf("svm        %s\n", svm->second.c_str());
  if (!options.cache_dir.empty()) {
    std::printf("cache      %s: %zu hits, %zu misses\n", options.cache_dir.c_str(), cache.hits, cache.misses);
  }
  std::printf("wrote      %s (%.1f s)\n", out_path.c_str(), seconds);
  return 0;
}
