// gsh-client against the real gsh-server binary on models/default.gshm, over loopback: every
// subcommand, its table and JSON output, and its exit status and `error: CODE: message` lines.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "data/data_dir.h"
#include "e2e/e2e_env.h"
#include "gsh/client/cloud_files.h"

namespace gsh::e2e {
namespace {

namespace fs = std::filesystem;

fs::path RealCaptures() { return testing::SharedDataDir() / "real-captures"; }
fs::path PsbDev() { return testing::SharedDataDir() / "psb-dev"; }

std::vector<std::string> FilesIn(const fs::path& dir, const std::string& extension) {
  std::vector<std::string> files;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() == extension) files.push_back(entry.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

// The first mesh of each class, for `count` classes spread over the alphabetical list.
std::vector<std::string> SomeMeshes(std::size_t count) {
  std::vector<fs::path> classes;
  for (const auto& entry : fs::directory_iterator(PsbDev())) {
    if (entry.is_directory()) classes.push_back(entry.path());
  }
  std::sort(classes.begin(), classes.end());
  std::vector<std::string> meshes;
  const std::size_t step = std::max<std::size_t>(1, classes.size() / count);
  for (std::size_t i = 0; i < classes.size() && meshes.size() < count; i += step) {
    std::vector<std::string> files = FilesIn(classes[i], ".obj");
    if (!files.empty()) meshes.push_back(files.front());
  }
  return meshes;
}

// A text cloud: points on the surface of a unit sphere (golden-angle spiral, deterministic).
void WriteSphereXyz(const fs::path& path, int points) {
  std::ofstream out(path);
  for (int i = 0; i < points; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / points;
    const double r = std::sqrt(1.0 - z * z);
    const double phi = 2.399963229728653 * i;
    out << r * std::cos(phi) << " " << r * std::sin(phi) << " " << z << "\n";
  }
}

// Runs `script` with /usr/bin/python3 on `text` saved to a file (sys.argv[1]); the script asserts.
ProcessResult PythonCheck(const std::string& script, const std::string& text, const std::vector<std::string>& args = {}) {
  TempDir dir;
  std::ofstream(dir / "input") << text;
  std::vector<std::string> argv = {GSH_PYTHON, "-c", script, (dir / "input").string()};
  argv.insert(argv.end(), args.begin(), args.end());
  return RunProcess(argv);
}

// The output line that starts with `file`.
std::string RowOf(const std::string& output, const std::string& file) {
  std::istringstream lines(output);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind(file, 0) == 0) return line;
  }
  return "";
}

// The row's label is one of the model's classes, or "unknown" (the OOD flag) with the nearest
// class first in the top-k column: label, score, ood, ms, then "Class score, ...".
bool NamesAClass(const std::string& row, const std::string& file, const std::vector<std::string>& classes) {
  std::istringstream words(row.substr(std::min(row.size(), file.size())));
  std::string label, score, ood, ms, nearest;
  words >> label >> score >> ood >> ms >> nearest;
  const auto known = [&](const std::string& name) { return std::find(classes.begin(), classes.end(), name) != classes.end(); };
  return known(label) || (label == "unknown" && known(nearest));
}

class ClientE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<ServerProcess>(kServerBinary, kDefaultModel, ServerFlags());
    classes_ = ModelClasses(server_->address());
  }
  void TearDown() override {
    if (server_ && !terminated_) {
      const std::string log = server_->Log();
      EXPECT_EQ(server_->Terminate(), 0) << "gsh-server log:\n" << log;
    }
  }
  virtual std::vector<std::string> ServerFlags() const { return {"--workers", "2", "--queue", "64"}; }
  ProcessResult Client(std::vector<std::string> args) { return RunClient(server_->address(), std::move(args)); }

  std::unique_ptr<ServerProcess> server_;
  std::vector<std::string> classes_;
  bool terminated_ = false;
  TempDir temp_;
};

TEST_F(ClientE2eTest, ClassifiesEveryRealCapture) {
  GSH_REQUIRE_DATA_DIR(RealCaptures());
  const std::vector<std::string> files = FilesIn(RealCaptures(), ".pcd");
  ASSERT_GE(files.size(), 5u);
  std::vector<std::string> args = {"classify"};
  args.insert(args.end(), files.begin(), files.end());
  const ProcessResult r = Client(args);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_EQ(r.err.find("error:"), std::string::npos) << r.err;
  for (const std::string& file : files) {
    const std::string row = RowOf(r.out, file);
    ASSERT_FALSE(row.empty()) << "no row for " << file << " in\n" << r.out;
    EXPECT_TRUE(NamesAClass(row, file, classes_)) << row;
  }
}

TEST_F(ClientE2eTest, ClassifiesMeshesOfSeveralClasses) {
  GSH_REQUIRE_DATA_DIR(PsbDev());
  const std::vector<std::string> meshes = SomeMeshes(4);
  ASSERT_EQ(meshes.size(), 4u);
  std::vector<std::string> args = {"classify", "--top-k", "0"};
  args.insert(args.end(), meshes.begin(), meshes.end());
  const ProcessResult r = Client(args);
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  for (const std::string& mesh : meshes) {
    const std::string row = RowOf(r.out, mesh);
    EXPECT_TRUE(NamesAClass(row, mesh, classes_)) << row;
    // --top-k 0: every class listed, each once.
    for (const std::string& c : classes_) EXPECT_NE(row.find(" " + c + " "), std::string::npos) << c << " in " << row;
  }
}

TEST_F(ClientE2eTest, ClassifyJsonIsOneDocumentWithOneObjectPerFile) {
  GSH_REQUIRE_DATA_DIR(RealCaptures());
  const std::string scan = (RealCaptures() / "milk.pcd").string();
  const fs::path sphere = temp_ / "sphere.xyz";
  WriteSphereXyz(sphere, 1500);
  const ProcessResult r = Client({"--json", "classify", "--top-k", "2", scan, sphere.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  std::string classes_arg;
  for (const std::string& c : classes_) classes_arg += c + "\n";
  const ProcessResult check = PythonCheck(R"(
import json, sys
doc = json.load(open(sys.argv[1]))
classes = sys.argv[2].split("\n")
assert isinstance(doc, list) and len(doc) == 2, doc
for item, points in zip(doc, (None, 1500)):
    assert item["ok"] is True, item
    assert len(item["labels"]) == 2, item["labels"]
    assert item["labels"][0]["label"] in classes, item["labels"]
    assert item["labels"][0]["score"] >= item["labels"][1]["score"]
    assert 0.0 < item["labels"][0]["score"] <= 1.0
    assert item["model_id"], item
    assert item["client_tag"] == item["file"], item
    assert int(item["diagnostics"]["points_received"]) == item["points_sent"], item
    assert int(item["diagnostics"]["points_used"]) > 0, item
    assert item["diagnostics"]["stages"], item
    assert item["round_trip_ms"] > 0
    if points is not None:
        assert item["points_sent"] == points, item
)",
                                          r.out, {classes_arg});
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << r.out;
}

// classify --fuse: the files' rows as without it (top-k 2), then one row from the views that were
// classified; in JSON both, the fused answer ranking at most top-k classes of the model's.
TEST_F(ClientE2eTest, FuseCombinesTheViewsThatWereClassified) {
  const fs::path a = temp_ / "sphere_a.xyz";
  WriteSphereXyz(a, 1200);
  const fs::path b = temp_ / "sphere_b.xyz";
  WriteSphereXyz(b, 900);
  const ProcessResult r = Client({"classify", "--fuse", "--top-k", "2", a.string(), b.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const std::string fused = RowOf(r.out, "fused (2 of 2 views)");
  ASSERT_FALSE(fused.empty()) << r.out;
  EXPECT_TRUE(NamesAClass(fused, "fused (2 of 2 views)", classes_)) << fused;
  for (const fs::path& f : {a, b}) {
    const std::string row = RowOf(r.out, f.string());
    EXPECT_TRUE(NamesAClass(row, f.string(), classes_)) << row;
    EXPECT_EQ(std::count(row.begin(), row.end(), ','), 1) << "two labels in the top-k column: " << row;
  }

  const std::string missing = (temp_ / "missing.xyz").string();
  const ProcessResult partial = Client({"classify", "--fuse", a.string(), missing});
  EXPECT_NE(partial.exit_code, 0);
  EXPECT_NE(partial.err.find("error: NOT_FOUND: "), std::string::npos) << partial.err;
  EXPECT_FALSE(RowOf(partial.out, "fused (1 of 2 views)").empty()) << partial.out;

  const ProcessResult json = Client({"--json", "classify", "--fuse", "--top-k", "2", a.string(), b.string()});
  ASSERT_EQ(json.exit_code, 0) << json.out << json.err;
  std::string classes_arg;
  for (const std::string& c : classes_) classes_arg += c + "\n";
  const ProcessResult check = PythonCheck(R"(
import json, sys
doc = json.load(open(sys.argv[1]))
classes = sys.argv[2].split("\n")
assert len(doc["views"]) == 2 and all(v["ok"] for v in doc["views"]), doc
assert all(len(v["labels"]) == 2 for v in doc["views"]), doc
f = doc["fused"]
assert f["views"] == 2, f
assert len(f["labels"]) == 2 and f["labels"][0]["label"] in classes, f
assert f["labels"][0]["score"] >= f["labels"][1]["score"] > 0, f
assert f["model_id"] == doc["views"][0]["model_id"], f
assert 0.0 <= f["ood_score"] <= 1.0 and isinstance(f["unknown"], bool), f
)",
                                          json.out, {classes_arg});
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << json.out;
}

TEST_F(ClientE2eTest, FailingFilesExitNonZeroWithTheCodeAndTheOthersStillRun) {
  const fs::path good = temp_ / "sphere.xyz";
  WriteSphereXyz(good, 1000);
  const fs::path two = temp_ / "two_points.xyz";
  std::ofstream(two) << "0 0 0\n1 1 1\n";
  const std::string missing = (temp_ / "missing.xyz").string();
  const ProcessResult r = Client({"classify", missing, good.string(), two.string()});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: NOT_FOUND: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("missing.xyz"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("error: INVALID_ARGUMENT: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("two_points.xyz"), std::string::npos) << r.err;
  EXPECT_TRUE(NamesAClass(RowOf(r.out, good.string()), good.string(), classes_)) << r.out;
  EXPECT_NE(RowOf(r.out, two.string()).find("INVALID_ARGUMENT"), std::string::npos) << r.out;

  const ProcessResult json = Client({"--json", "classify", two.string()});
  EXPECT_NE(json.exit_code, 0);
  const ProcessResult check = PythonCheck(R"(
import json, sys
doc = json.load(open(sys.argv[1]))
assert len(doc) == 1 and doc[0]["ok"] is False, doc
assert doc[0]["error"]["code"] == "INVALID_ARGUMENT", doc
assert doc[0]["error"]["message"], doc
)",
                                          json.out);
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << json.out;
}

TEST_F(ClientE2eTest, InfoShowsTheModelAsTableAndJson) {
  const ProcessResult table = Client({"info"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  for (const std::string& c : classes_) EXPECT_NE(table.out.find(c), std::string::npos) << c;
  for (const char* field : {"model_id", "max_points", "queue_capacity", "parameters", "training"}) {
    EXPECT_NE(table.out.find(field), std::string::npos) << field << " in\n" << table.out;
  }
  const ProcessResult json = Client({"--json", "info"});
  ASSERT_EQ(json.exit_code, 0) << json.err;
  std::string classes_arg;
  for (const std::string& c : classes_) {
    if (!classes_arg.empty()) classes_arg += '\n';
    classes_arg += c;
  }
  const ProcessResult check = PythonCheck(R"(
import json, sys
doc = json.load(open(sys.argv[1]))
assert doc["classes"] == sys.argv[2].split("\n"), doc["classes"]
assert doc["model_id"]
assert int(doc["limits"]["max_points"]) > 0 and doc["limits"]["workers"] == 2, doc["limits"]
assert doc["limits"]["queue_capacity"] == 64, doc["limits"]
assert doc["parameters"], doc
)",
                                          json.out, {classes_arg});
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << json.out;
}

TEST_F(ClientE2eTest, HealthIsServingUntilSigterm) {
  ProcessResult r = Client({"health"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "SERVING\n");
  r = Client({"health", "--service", "gsh.v1.Classifier"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "SERVING\n");
  r = Client({"--json", "health"});
  EXPECT_EQ(r.out, "{\"service\":\"\",\"status\":\"SERVING\"}\n");
  r = Client({"health", "--service", "no.such.Service"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: NOT_FOUND"), std::string::npos) << r.err;
  // GSH_ADDRESS stands in for --address.
  r = RunProcess({kClientBinary, "health"}, {"GSH_ADDRESS=" + server_->address()});
  EXPECT_EQ(r.exit_code, 0) << r.err;

  terminated_ = true;
  EXPECT_EQ(server_->Terminate(), 0) << server_->Log();
  r = Client({"--timeout", "10", "health"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: UNAVAILABLE: "), std::string::npos) << r.err;
}

TEST_F(ClientE2eTest, DescribeWritesValuesCsvAndSvg) {
  const fs::path sphere = temp_ / "sphere.xyz";
  WriteSphereXyz(sphere, 1500);
  const fs::path csv = temp_ / "descriptor.csv";
  const fs::path svg = temp_ / "descriptor.svg";
  // No --kind: the model's own descriptor.
  auto info = client::GetModelInfo(*MakeStub(server_->address()), 60.0);
  ASSERT_TRUE(info) << client::FormatError(info.error());
  const std::string own_kind = client::KindName(info->descriptor_kind());
  ProcessResult r = Client({"describe", sphere.string(), "--out", csv.string(), "--image", svg.string()});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("kind " + own_kind + ": ", 0), 0u) << r.out;
  if (own_kind == "gsh") {  // the paper's n_C (n_C + 1) / 2 surface-type pairs x distance bins
    const int types = std::stoi(info->parameters().at("num_types"));
    const std::string shape = std::to_string(types * (types + 1) / 2) + " x " + info->parameters().at("num_bins");
    EXPECT_NE(r.out.find(shape), std::string::npos) << r.out;
  }
  const ProcessResult check = PythonCheck(R"(
import sys, xml.etree.ElementTree as ET
rows = [line.split(",") for line in open(sys.argv[2]).read().splitlines()]
summary = sys.argv[4].split()
n_rows, n_cols = int(summary[2]), int(summary[4])
assert len(rows) == n_rows and all(len(r) == n_cols for r in rows), (len(rows), summary)
values = [float(v) for r in rows for v in r]
assert all(v >= 0 for v in values) and sum(values) > 0
root = ET.parse(sys.argv[3]).getroot()
assert root.tag.endswith("svg"), root.tag
assert len(list(root.iter())) > n_rows, "too few SVG elements"
)",
                                          "", {csv.string(), svg.string(), r.out});
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << r.out;

  // ESF: one row; values on stdout without --out.
  r = Client({"describe", sphere.string(), "--kind", "esf"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("kind esf: 1 x 640 values", 0), 0u) << r.out.substr(0, 200);
  r = Client({"--json", "describe", sphere.string(), "--kind", "esf"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("\"kind\":\"DESCRIPTOR_KIND_ESF\""), std::string::npos) << r.out.substr(0, 200);

  r = Client({"describe", sphere.string(), "--kind", "sift"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: INVALID_ARGUMENT: "), std::string::npos) << r.err;
}

TEST_F(ClientE2eTest, EightConcurrentClientsTimesFiftyRequestsAllSucceed) {
  const fs::path sphere = temp_ / "sphere.xyz";
  WriteSphereXyz(sphere, 600);
  const ProcessResult r =
      Client({"--json", "bench", sphere.string(), "--concurrency", "8", "--requests", "400", "--top-k", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  const ProcessResult check = PythonCheck(R"(
import json, sys
doc = json.load(open(sys.argv[1]))
assert doc["concurrency"] == 8 and doc["calls"] == 400, doc
assert doc["ok"] == 400 and doc["failed"] == 0 and doc["errors"] == {}, doc
lat = doc["latency_ms"]
assert lat["count"] == 400 and 0 < lat["p50"] <= lat["p90"] <= lat["p99"] <= lat["max"], lat
assert doc["throughput_rps"] > 0
)",
                                          r.out);
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << r.out;
}

// A server whose limits are small, so the client has to reduce a real scan to fit.
class SmallLimitsE2eTest : public ClientE2eTest {
 protected:
  std::vector<std::string> ServerFlags() const override { return {"--workers", "1", "--max-points", "50000"}; }
};

TEST_F(SmallLimitsE2eTest, OversizedScanIsReducedWithAWarning) {
  GSH_REQUIRE_DATA_DIR(RealCaptures());
  const std::string scan = (RealCaptures() / "cturtle.pcd").string();  // 167198 points
  const ProcessResult r = Client({"--json", "classify", scan});
  ASSERT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.err.find("warning: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("50000"), std::string::npos) << r.err;
  const ProcessResult check = PythonCheck(R"(
import json, sys
doc = json.load(open(sys.argv[1]))
assert doc[0]["ok"] and 0 < doc[0]["points_sent"] <= 50000 and doc[0]["warnings"], doc[0]
)",
                                          r.out);
  EXPECT_EQ(check.exit_code, 0) << check.err << "\n" << r.out.substr(0, 400);
}

TEST(ClientE2eNoServer, UnreachableServerIsUnavailable) {
  const std::string address = "127.0.0.1:" + std::to_string(FreePort());
  ProcessResult r = RunClient(address, {"--timeout", "10", "info"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: UNAVAILABLE: "), std::string::npos) << r.err;
  r = RunClient(address, {"--timeout", "10", "health"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: UNAVAILABLE: "), std::string::npos) << r.err;
}

TEST(ClientE2eNoServer, BadConnectionOptionsAreInvalidArgument) {
  ProcessResult r = RunProcess({kClientBinary, "--timeout", "0", "info"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: INVALID_ARGUMENT: "), std::string::npos) << r.err;
  r = RunProcess({kClientBinary, "--tls-cert", "/nonexistent/cert.pem", "info"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: INVALID_ARGUMENT: "), std::string::npos) << r.err;  // no --tls-key
  r = RunProcess({kClientBinary, "--tls-ca", "/nonexistent/ca.pem", "info"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: NOT_FOUND: "), std::string::npos) << r.err;
}

}  // namespace
}  // namespace gsh::e2e
