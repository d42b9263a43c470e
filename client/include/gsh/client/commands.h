#pragma once
// The gsh-client subcommands, one function each: they make the calls, print to the given streams
// and return the process exit status (0 only when every call succeeded).

#include <ostream>
#include <string>
#include <vector>

#include "gsh/client/bench.h"
#include "gsh/client/cloud_files.h"
#include "gsh/client/connection.h"

namespace gsh::client {

struct Console {
  std::ostream& out;
  std::ostream& err;
  bool json = false;  // one JSON document on `out` instead of tables
};

struct ClassifyArgs {
  std::vector<std::string> files;
  int top_k = 3;  // 0 = every class
  double unknown_threshold = 0.0;  // 0 = the model's
  // The files are views of one object: one answer from all of them too (FuseViews), after theirs.
  bool fuse = false;
  PrepareOptions prepare;
};

struct DescribeArgs {
  std::string file;
  std::string kind;         // "" = the model's own descriptor (the first it was trained on)
  std::string out_path;    // .csv: comma-separated rows; anything else: space-separated
  std::string image_path;  // SVG heat map of the rows x cols matrix
  PrepareOptions prepare;
};

struct BenchArgs {
  std::string file;
  int top_k = 3;
  BenchOptions bench;
  bool allow_errors = false;  // exit 0 whatever the calls returned
  PrepareOptions prepare;
};

// Every file, even after one fails; non-zero when any failed.
int RunClassify(const ConnectionOptions& connection, const ClassifyArgs& args, const Console& console);
// The --fuse row's name in the table: "fused (F of N views)".
std::string FusedRowName(std::size_t fused, std::size_t files);
int RunDescribe(const ConnectionOptions& connection, const DescribeArgs& args, const Console& console);
int RunInfo(const ConnectionOptions& connection, const Console& console);
// 0 only when the service is SERVING.
int RunHealth(const ConnectionOptions& connection, const std::string& service, const Console& console);
// Non-zero when a call failed with anything but RESOURCE_EXHAUSTED (the server shedding load),
// or none succeeded, unless allow_errors.
int RunBenchCommand(const ConnectionOptions& connection, const BenchArgs& args, const Console& console);

}  // namespace gsh::client
