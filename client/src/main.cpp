// gsh-client: classify clouds, compute descriptors, inspect the model, probe health and load-test
// a gsh-server (gsh.v1.Classifier). Every failed call prints `error: CODE_NAME: message` on
// stderr and makes the exit status non-zero.

#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "gsh/client/commands.h"

namespace {

using gsh::client::BenchArgs;
using gsh::client::ClassifyArgs;
using gsh::client::ConnectionOptions;
using gsh::client::DescribeArgs;
using gsh::client::PrepareOptions;

void AddConnectionOptions(CLI::App& app, ConnectionOptions& c, bool& json) {
  // The last --address / --timeout wins, so wrappers (a HEALTHCHECK line, scripts) can append.
  app.add_option("--address", c.address, "server HOST:PORT")
      ->envname("GSH_ADDRESS")
      ->capture_default_str()
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_option("--timeout", c.timeout_seconds, "deadline of each call, seconds")
      ->capture_default_str()
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  app.add_flag("--json", json, "print one JSON document instead of tables");
  app.add_option("--tls-ca", c.tls_ca, "PEM roots: connect with TLS and verify the server against them");
  app.add_option("--tls-cert", c.tls_cert, "PEM client certificate, for mutual TLS (with --tls-key)");
  app.add_option("--tls-key", c.tls_key, "PEM private key of --tls-cert");
  app.add_option("--tls-server-name", c.tls_server_name, "name to expect in the server certificate");
}

void AddPrepareOptions(CLI::App& command, PrepareOptions& p) {
  command.add_option("--mesh-points", p.mesh_points, "surface samples taken from a mesh file")->capture_default_str();
  command.add_option("--seed", p.seed, "seed of mesh sampling and of the reduction of oversized clouds")
      ->capture_default_str();
  command.add_option("--viewpoint", p.viewpoint, "X Y Z: the sensor's position in the file's frame (VFH; default the origin)")
      ->expected(3);
  command.add_option("--support-plane", p.support_plane,
                     "A B C D DISTANCE: the plane the object stands on (a x + b y + c z + d = 0 in the file's frame), "
                     "as a segmentation found it; the server drops the points within DISTANCE of it and beyond it")
      ->expected(5);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("gsh-client: talks to a gsh-server (gsh.v1.Classifier)");
  app.require_subcommand(1);
  app.fallthrough();  // global options may also follow the subcommand: `gsh-client health --timeout 3`
  ConnectionOptions connection;
  bool json = false;
  AddConnectionOptions(app, connection, json);

  ClassifyArgs classify;
  CLI::App* classify_cmd = app.add_subcommand("classify", "classify point-cloud or mesh files");
  classify_cmd->add_option("files", classify.files, "PCD PLY OBJ OFF STL XYZ XYZN files")->required();
  classify_cmd->add_option("--top-k", classify.top_k, "labels per file, best first (0 = all)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  classify_cmd->add_option("--unknown-threshold", classify.unknown_threshold,
                           "OOD score above which an answer is 'unknown' (0 = the model's)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  classify_cmd->add_flag("--fuse", classify.fuse,
                          "the files are views of one object: also one answer from all of them (the product of "
                          "their probabilities; OOD: the mean of their scores)");
  AddPrepareOptions(*classify_cmd, classify.prepare);

  DescribeArgs describe;
  CLI::App* describe_cmd = app.add_subcommand("describe", "compute a descriptor of one file");
  describe_cmd->add_option("file", describe.file, "point-cloud or mesh file")->required();
  describe_cmd->add_option("--kind", describe.kind, "gsh, bow, vfh, esf or gfpfh (default: the model's own)");
  describe_cmd->add_option("--out", describe.out_path, "write the values there (.csv comma-separated, else spaces)");
  describe_cmd->add_option("--image", describe.image_path, "write an SVG heat map of the matrix");
  AddPrepareOptions(*describe_cmd, describe.prepare);

  app.add_subcommand("info", "show the loaded model and the server's limits");

  std::string service;
  CLI::App* health_cmd = app.add_subcommand("health", "grpc.health.v1 check: exit 0 only when SERVING");
  health_cmd->add_option("--service", service, "service name (\"\" = the whole server)");

  BenchArgs bench;
  CLI::App* bench_cmd = app.add_subcommand("bench", "load-test ClassifyCloud with one file");
  bench_cmd->add_option("file", bench.file, "point-cloud or mesh file")->required();
  bench_cmd->add_option("--concurrency", bench.bench.concurrency, "concurrent callers")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  bench_cmd->add_option("--requests", bench.bench.requests, "total calls (0 = until --duration)")->capture_default_str();
  bench_cmd->add_option("--duration", bench.bench.duration_seconds, "stop after this many seconds (0 = no limit)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  bench_cmd->add_option("--top-k", bench.top_k, "labels per call")->capture_default_str()->check(CLI::NonNegativeNumber);
  bench_cmd->add_flag("--allow-errors", bench.allow_errors, "exit 0 even when calls failed");
  AddPrepareOptions(*bench_cmd, bench.prepare);

  CLI11_PARSE(app, argc, argv);

  const gsh::client::Console console{std::cout, std::cerr, json};
  if (*classify_cmd) return gsh::client::RunClassify(connection, classify, console);
  if (*describe_cmd) return gsh::client::RunDescribe(connection, describe, console);
  if (*health_cmd) return gsh::client::RunHealth(connection, service, console);
  if (*bench_cmd) return gsh::client::RunBenchCommand(connection, bench, console);
  return gsh::client::RunInfo(connection, console);
}
