// gsh-train and gsh-eval as users run them: the real binaries on a small synthetic data set,
// checked through their exit codes and the files they write.

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>

#include <sys/wait.h>

#include <gtest/gtest.h>

#include "gsh/bundle.h"
#include "models/synthetic_dataset.h"

namespace gsh {
namespace {

namespace fs = std::filesystem;
using namespace gsh::test;

struct CommandRun {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

CommandRun Execute(const std::string& command) {
  CommandRun run;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  while (std::fgets(buffer, sizeof buffer, pipe) != nullptr) run.output += buffer;
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

std::string Read(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The number after "key": in a flat JSON text, or -1.
double JsonNumber(const std::string& json, const std::string& key) {
  const std::size_t at = json.find("\"" + key + "\":");
  return at == std::string::npos ? -1.0 : std::stod(json.substr(at + key.size() + 3));
}

class CliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    WriteDataset(dir_->path() / "train", 4, 51);
    WriteDataset(dir_->path() / "test", 3, 52);  // other objects
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path Path(const std::string& name) { return dir_->path() / name; }
  static TempDir* dir_;
};

TempDir* CliTest::dir_ = nullptr;

TEST_F(CliTest, TrainThenEvaluateHeldOutObjects) {
  const fs::path model = Path("model.gshm"), report = Path("report");
  const CommandRun train = Execute(std::string(GSH_TRAIN_BINARY) + " --data " + Path("train").string() + " --out " +
                            model.string() + " --descriptor gsh,esf --views complete --points 600 --types 4" +
                            " --bins 6 --threads 2 --cache " + Path("cache").string());
  ASSERT_EQ(train.exit_code, 0) << train.output;
  EXPECT_NE(train.output.find("CV "), std::string::npos) << train.output;
  EXPECT_EQ(train.output.find("Not enough neighbors"), std::string::npos) << "PCL's console noise is not silenced";
  Result<ModelBundle> bundle = ReadBundle(model);
  ASSERT_TRUE(bundle) << bundle.error().message;
  EXPECT_NE(bundle->summary.command_line.find("--descriptor gsh,esf"), std::string::npos);
  EXPECT_EQ(bundle->descriptors.size(), 2u);

  const CommandRun eval = Execute(std::string(GSH_EVAL_BINARY) + " --model " + model.string() + " --data " +
                           Path("test").string() + " --out " + report.string());
  ASSERT_EQ(eval.exit_code, 0) << eval.output;
  const std::string csv = Read(report / "predictions.csv");
  EXPECT_EQ(csv.rfind("path,true_label,predicted_label,score,ood_score,unknown\n", 0), 0u) << csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 9);  // header + 3 classes x 3 objects
  const std::string json = Read(report / "summary.json");
  const double accuracy = JsonNumber(json, "accuracy");
  EXPECT_GT(accuracy, 0.6) << json;  // chance is 1/3
  EXPECT_NE(json.find("\"per_class_recall\""), std::string::npos);
  EXPECT_NE(json.find("\"confusion_matrix\""), std::string::npos);
  EXPECT_NE(Read(report / "confusion_matrix.svg").find("</svg>"), std::string::npos);
  std::size_t gsh_images = 0;
  for (const auto& e : fs::directory_iterator(report / "gsh")) gsh_images += e.path().extension() == ".svg";
  EXPECT_EQ(gsh_images, 3u) << "one GSH matrix image per class";

  // Files of a class the model does not know (here spheres under another name) are scored apart,
  // each of their views named by its own class.
  fs::create_directories(Path("mixed"));
  fs::create_directory_symlink(Path("test") / "box", Path("mixed") / "box");
  fs::create_directory_symlink(Path("test") / "sphere", Path("mixed") / "torus");
  const CommandRun mixed = Execute(std::string(GSH_EVAL_BINARY) + " --model " + model.string() + " --data " +
                            Path("mixed").string() + " --views partial --out " + Path("mixed-report").string());
  ASSERT_EQ(mixed.exit_code, 0) << mixed.output;
  EXPECT_NE(mixed.output.find("ood        ROC area, unknown against known classes "), std::string::npos)
      << mixed.output;
  const std::string known = Read(Path("mixed-report") / "predictions.csv");
  EXPECT_EQ(std::count(known.begin(), known.end(), '\n'), 1 + 3 * 8) << known;
  const std::string others = Read(Path("mixed-report") / "unknown_predictions.csv");
  EXPECT_EQ(others.rfind("path,true_label,predicted_label,score,ood_score,unknown\n", 0), 0u) << others;
  EXPECT_EQ(std::count(others.begin(), others.end(), '\n'), 1 + 3 * 8) << others;
  std::size_t torus_rows = 0;
  for (std::size_t at = others.find(",torus,"); at != std::string::npos; at = others.find(",torus,", at + 1)) ++torus_rows;
  EXPECT_EQ(torus_rows, 3u * 8u) << others;

  // Views from other cameras: 4 per elevation (one here, negative, given with '='); a bad list refused
  // with the reason.
  const CommandRun level = Execute(std::string(GSH_EVAL_BINARY) + " --model " + model.string() + " --data " +
                                   Path("test").string() + " --views partial --test-view-elevations=-30 --out " +
                                   Path("level-report").string());
  ASSERT_EQ(level.exit_code, 0) << level.output;
  const std::string level_csv = Read(Path("level-report") / "predictions.csv");
  EXPECT_EQ(std::count(level_csv.begin(), level_csv.end(), '\n'), 1 + 9 * 4) << level_csv;  // not the paper's 8
  const CommandRun twice = Execute(std::string(GSH_EVAL_BINARY) + " --model " + model.string() + " --data " +
                                   Path("test").string() + " --views partial --test-view-elevations 0,0");
  EXPECT_NE(twice.exit_code, 0);
  EXPECT_NE(twice.output.find("view elevation 0 given twice"), std::string::npos) << twice.output;

  // Views from nearer cameras, views with holes and views with the table under the object: the same
  // count of views, each with other points, so other scores than the paper's views get; a camera
  // inside the object's bounding sphere, and holes or table of more than half a view, refused by name.
  const auto partial = [&](const std::string& flags, const std::string& out) {
    return Execute(std::string(GSH_EVAL_BINARY) + " --model " + model.string() + " --data " + Path("test").string() +
                   " --views partial " + flags + (out.empty() ? "" : " --out " + Path(out).string()));
  };
  const CommandRun whole = partial("", "whole-report");
  ASSERT_EQ(whole.exit_code, 0) << whole.output;
  const std::string whole_csv = Read(Path("whole-report") / "predictions.csv");
  using Flag = std::pair<std::string, std::string>;
  for (const auto& [flag, refused] : {Flag{"--test-view-distance 2", "1"}, Flag{"--test-view-holes 0.3", "0.6"},
                                      Flag{"--test-support-plane 0.3", "0.6"},
                                      Flag{"--test-support-plane-removal 0.05", "0.3"},
                                      Flag{"--test-occlusion 0.3", "0.8"}}) {
    const std::string name = flag.substr(0, flag.find(' '));
    const CommandRun run = partial(flag, "report" + name);
    ASSERT_EQ(run.exit_code, 0) << run.output;
    const std::string seen = Read(Path("report" + name) / "predictions.csv");
    EXPECT_EQ(std::count(seen.begin(), seen.end(), '\n'), 1 + 9 * 8) << seen;
    EXPECT_NE(seen, whole_csv) << name << " left the views as they were";
    const CommandRun bad = partial(name + " " + refused, "");
    EXPECT_NE(bad.exit_code, 0) << name;
    EXPECT_NE(bad.output.find(name), std::string::npos) << bad.output;
  }

  // The same command again reads the codebook and every sample's descriptor from the cache.
  const CommandRun again = Execute(std::string(GSH_TRAIN_BINARY) + " --data " + Path("train").string() + " --out " +
                            Path("again.gshm").string() + " --descriptor gsh,esf --views complete --points 600" +
                            " --types 4 --bins 6 --threads 2 --cache " + Path("cache").string());
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_NE(again.output.find("13 hits, 0 misses"), std::string::npos) << again.output;
}

// Sharded training as the Kubernetes Jobs run it (docker/k8s/training): two shard processes at
// once on one cache, twice (local features, then descriptors), then the fit. The bundle equals,
// byte for byte, the one a single process writes (same command line, SOURCE_DATE_EPOCH fixed).
TEST_F(CliTest, TwoShardProcessesThenTheFitGiveTheOneProcessBundle) {
  for (const char* d : {"single", "sharded"}) fs::create_directories(Path(d));
  const std::string train = "SOURCE_DATE_EPOCH=1700000000 " + std::string(GSH_TRAIN_BINARY) + " --data " +
                            Path("train").string() +
                            " --descriptor gsh,esf --views both --points 600 --types 4 --bins 6 --threads 1";
  const std::string single_cache = "GSH_CACHE_DIR=" + Path("single_cache").string() + " ";
  const std::string shard_cache = "GSH_CACHE_DIR=" + Path("shard_cache").string() + " ";
  const CommandRun single = Execute("cd " + Path("single").string() + " && " + single_cache + train + " --out model.gshm");
  ASSERT_EQ(single.exit_code, 0) << single.output;
  Result<ModelBundle> made = ReadBundle(Path("single") / "model.gshm");
  ASSERT_TRUE(made) << made.error().message;
  // gsh-train's views have holes by default (README "Holes"), as a depth camera's.
  EXPECT_EQ(made->summary.notes["view_holes"], "up to 0.3") << "gsh-train's default --view-holes";

  for (const char* stage : {"local-features", "descriptors"}) {
    const std::string shard = shard_cache + train + " --shard-stage " + stage + " --shard ";
    const CommandRun both = Execute(shard + "0/2 > " + Path("shard0.txt").string() + " 2>&1 & a=$!; " + shard +
                                    "1/2 > " + Path("shard1.txt").string() + " 2>&1 & b=$!; " +
                                    "wait $a; ra=$?; wait $b; rb=$?; echo exit $ra $rb");
    EXPECT_NE(both.output.find("exit 0 0"), std::string::npos)
        << stage << ": " << both.output << Read(Path("shard0.txt")) << Read(Path("shard1.txt"));
  }
  EXPECT_NE(Read(Path("shard0.txt")).find("shard      0/2: 6 of 12 objects"), std::string::npos) << Read(Path("shard0.txt"));
  EXPECT_NE(Read(Path("shard1.txt")).find("samples    78 described"), std::string::npos) << Read(Path("shard1.txt"));

  const CommandRun fit = Execute("cd " + Path("sharded").string() + " && " + shard_cache + train + " --out model.gshm");
  ASSERT_EQ(fit.exit_code, 0) << fit.output;
  EXPECT_NE(fit.output.find(" 0 misses"), std::string::npos) << fit.output;
  EXPECT_EQ(Read(Path("sharded") / "model.gshm"), Read(Path("single") / "model.gshm"));

  const CommandRun both_flags = Execute(shard_cache + train + " --shard 0/2 --out x.gshm");
  EXPECT_NE(both_flags.exit_code, 0);
  EXPECT_NE(both_flags.output.find("exactly one of --out and --shard"), std::string::npos) << both_flags.output;
  const CommandRun bad = Execute(shard_cache + train + " --shard 2/2");
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_NE(bad.output.find("expected i/n"), std::string::npos) << bad.output;
}

TEST_F(CliTest, ProtocolRunWritesItsTable) {
  const fs::path out = Path("protocol");
  const CommandRun run = Execute(std::string(GSH_EVAL_BINARY) + " --data " + Path("train").string() +
                          " --protocol a,c --descriptors esf,bow+esf --repeats 1 --threads 2 --out " + out.string());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string table = Read(out / "results.md");
  EXPECT_NE(table.find("| descriptor | (a) | (c) |"), std::string::npos) << table;
  EXPECT_NE(table.find("| bow+esf |"), std::string::npos) << table;
  EXPECT_TRUE(fs::exists(out / "protocol_a.json"));
  EXPECT_TRUE(fs::exists(out / "protocol_c.md"));
}

TEST_F(CliTest, BadArgumentsFailWithAMessage) {
  const CommandRun missing = Execute(std::string(GSH_TRAIN_BINARY) + " --data " + Path("nowhere").string() + " --out " +
                              Path("x.gshm").string());
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.output.find("nowhere"), std::string::npos) << missing.output;
  const CommandRun kind = Execute(std::string(GSH_TRAIN_BINARY) + " --data " + Path("train").string() + " --out " +
                           Path("x.gshm").string() + " --descriptor sift");
  EXPECT_NE(kind.exit_code, 0);
  EXPECT_NE(kind.output.find("unknown descriptor 'sift'"), std::string::npos) << kind.output;
  { std::ofstream(Path("broken.gshm")) << "GSHMODEL but not really"; }
  const CommandRun model = Execute(std::string(GSH_EVAL_BINARY) + " --model " + Path("broken.gshm").string() + " --data " +
                            Path("test").string());
  EXPECT_NE(model.exit_code, 0);
  EXPECT_NE(model.output.find("broken.gshm"), std::string::npos) << model.output;
  const CommandRun both = Execute(std::string(GSH_EVAL_BINARY) + " --data " + Path("test").string());
  EXPECT_NE(both.exit_code, 0);
  EXPECT_NE(both.output.find("exactly one of --model and --protocol"), std::string::npos) << both.output;
}

}  // namespace
}  // namespace gsh
