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
#include "gsh/names.h"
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
  constexpr gsh::NameTable<gsh::ShardStage, 2> kStages{
      {{gsh::ShardStage::kLocalFeatures, "local-features"}, {gsh::ShardStage::kDescriptors, "descriptors"}}};
  const gsh::Result<gsh::ShardStage> parsed = gsh::ParseIn(kStages, stage_name, "--shard-stage");
  if (!parsed) return Fail(parsed.error().message);
  const gsh::ShardStage stage = *parsed;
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

// What the flags write into before they become TrainOptions.
struct Args {
  std::string data_dir, out_path, descriptors = "gsh", views = "both";
  std::string cache_dir = DefaultCacheDir();
  bool no_cache = false;
  std::string shard_text, shard_stage = "descriptors";
  gsh::PipelineFlags pipeline_flags;
};

void AddFlags(CLI::App& app, Args& a, gsh::TrainOptions& options) {
  app.add_option("--data", a.data_dir, "data directory, one folder per class")->required();
  app.add_option("--out", a.out_path, "model bundle to write (.gshm); not with --shard");
  app.add_option("--descriptor", a.descriptors, "gsh|bow|vfh|esf|gfpfh, or a comma list (combined kernel)")
      ->capture_default_str();
  app.add_option("--views", a.views, "samples per mesh: complete|partial|both")->capture_default_str();
  app.add_option("--points", options.num_points,
                 "surface samples of a complete cloud (with the shared sampling: at least 8000, the views' sampling)")->capture_default_str();
  app.add_option("--seed", options.seed, "random seed")->capture_default_str();
  app.add_option("--threads", options.threads, "worker threads (0 = all cores)")->capture_default_str();
  app.add_option("--cache", a.cache_dir, "per-sample feature cache directory (reruns read, not recompute)")
      ->envname("GSH_CACHE_DIR")
      ->capture_default_str();
  app.add_flag("--no-cache", a.no_cache, "neither read nor write the cache");
  app.add_flag("--with-codebook", options.always_codebook,
               "train the surface-type codebook even if --descriptor does not need it (the server can then "
               "compute gsh/bow/gfpfh descriptors on request)");
  app.add_option("--unknown-threshold", options.unknown_threshold,
                 "OOD score above which an answer is 'unknown' (the bundle's default; requests may override)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--shard", a.shard_text,
                 "i/n: compute the features of objects i, i+n, i+2n, ... into the cache and write no model "
                 "(n processes, then the same command without --shard fits from the cache)")
      ->envname("GSH_SHARD");
  app.add_option("--shard-stage", a.shard_stage,
                 "with --shard: local-features (for the codebook) or descriptors (as far as possible; exit 3 "
                 "when other shards' local features are still missing)")
      ->capture_default_str();
  // A model is made for depth cameras: its training views noisy up to 2% of the object's extent
  // (README "Sensor noise": no loss on clean views, and robust at 1-2%). The protocols of
  // gsh-eval keep the paper's clean views unless asked.
  a.pipeline_flags.view_noise = 0.02f;
  // And for cameras at any height: the paper's views from 30 and 60 degrees above the object and
  // 4 more level with it (README "Viewpoints": views from level or below, which the paper's never
  // show, +6 points; the paper's own views unchanged). The protocols keep the paper's 30,60.
  a.pipeline_flags.view_elevations = {0.0f, 30.0f, 60.0f};
  // And a mesh's views are what a depth camera sees of it (its own depth buffer), not HPR's
  // approximation from the samples (README "Viewpoints": HPR misses 19% of the visible points).
  // The protocols keep the paper's HPR.
  a.pipeline_flags.visibility = "mesh";
  // And with holes: up to 30% of each view cut out in balls, as a depth camera loses dark, shiny
  // or transparent patches (README "Holes": views with 20% holes +2.4 / +3.0 points on two sets of
  // splits, whole views level). The protocols keep whole views.
  a.pipeline_flags.view_holes = 0.3f;
  gsh::AddPipelineFlags(app, a.pipeline_flags);
}

// The parsed flags into the options; the message of the first bad one otherwise.
gsh::Status ResolveOptions(const Args& a, gsh::TrainOptions& options) {
  if (a.shard_text.empty() == a.out_path.empty()) {
    return gsh::MakeError(gsh::ErrorCode::kInvalidArgument, "give exactly one of --out and --shard");
  }
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH"); epoch != nullptr && *epoch != '\0') {
    char* end = nullptr;
    const long long seconds = std::strtoll(epoch, &end, 10);
    if (*end != '\0' || seconds < 0) {
      return gsh::MakeError(gsh::ErrorCode::kInvalidArgument, "SOURCE_DATE_EPOCH must be seconds since 1970");
    }
    options.created_time = seconds;
  }
  if (!a.no_cache) options.cache_dir = a.cache_dir;
  if (auto ok = gsh::ApplyPipelineFlags(a.pipeline_flags, options); !ok) return ok;
  auto kinds = gsh::ParseDescriptorList(a.descriptors);
  if (!kinds) return std::unexpected(kinds.error());
  auto mode = gsh::ParseViewMode(a.views);
  if (!mode) return std::unexpected(mode.error());
  options.descriptors = *kinds;
  options.views = *mode;
  return {};
}

void PrintSummary(const gsh::ModelBundle& bundle, const gsh::TrainOptions& options, const gsh::CacheStats& cache,
                  const std::string& out_path, double seconds) {
  const gsh::TrainingSummary& s = bundle.summary;
  int samples = 0;
  for (const auto& [name, n] : s.samples_per_class) samples += n;
  std::printf("model      %s\n", bundle.model_id.c_str());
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
}

}  // namespace

int main(int argc, char** argv) {
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);  // GP3 warns per sparse point
  gsh::SilenceLibsvmOutput();
  CLI::App app{"Train a GSH model bundle from DIR (one sub-folder per class)."};
  gsh::TrainOptions options;
  Args args;
  AddFlags(app, args, options);
  CLI11_PARSE(app, argc, argv);
  if (auto ok = ResolveOptions(args, options); !ok) return Fail(ok.error().message);
  options.command_line = CommandLine(argc, argv);

  auto dataset = gsh::ScanDataset(args.data_dir);
  if (!dataset) return Fail(dataset.error().message);
  std::cerr << "gsh-train: " << dataset->classes.size() << " classes, " << dataset->train.size()
            << " training objects" << (dataset->modelnet_layout ? " (train/ folders)" : "") << "\n";

  const auto start = std::chrono::steady_clock::now();
  gsh::ProgressLine progress;
  gsh::CacheStats cache;
  if (!args.shard_text.empty()) return RunShard(*dataset, options, args.shard_text, args.shard_stage, progress);
  auto bundle = gsh::TrainModel(*dataset, options, std::ref(progress), &cache);
  if (!bundle) return Fail(bundle.error().message);
  if (auto written = gsh::WriteBundle(*bundle, args.out_path); !written) return Fail(written.error().message);
  PrintSummary(*bundle, options, cache, args.out_path,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  return 0;
}
