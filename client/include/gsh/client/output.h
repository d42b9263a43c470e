#pragma once
// What the commands print: fixed-width tables for people, JSON (one document per command) for
// scripts. Pure functions from results to text.

#include <string>
#include <vector>

#include <google/protobuf/message.h>

#include "gsh/client/bench.h"
#include "gsh/client/calls.h"
#include "gsh/client/connection.h"
#include "gsh/v1/gsh.pb.h"

namespace gsh::client {

struct ClassifyOutcome {
  std::string file;
  std::size_t points_sent = 0;
  std::vector<std::string> warnings;
  CallResult<TimedClassification> result;
};

// The proto3 JSON mapping with the .proto field names and default values printed, so scripts see
// every field (note the mapping writes 64-bit integers as strings).
std::string MessageJson(const google::protobuf::Message& message);

// Table header and one row per file: file, label, score, top-k ("label score, ..."), round-trip ms;
// a failed file shows its status code in place of the label.
std::string ClassifyHeader(std::size_t file_width);
std::string ClassifyRow(const ClassifyOutcome& outcome, std::size_t file_width);
// A JSON array, one object per file: {"file", "ok", "points_sent", "round_trip_ms", "warnings",
// then either the response's fields (labels, model_id, diagnostics, client_tag) or "error":
// {"code", "message"}}.
std::string ClassifyJson(const std::vector<ClassifyOutcome>& outcomes);
// classify --fuse: {"views": ClassifyJson's array, "fused": {"views": how many were combined, then
// the fused answer's fields (labels, ood_score, unknown, model_id)}}.
std::string FusedClassifyJson(const std::vector<ClassifyOutcome>& outcomes, const v1::ClassifyCloudResponse& fused,
                              std::size_t views);

std::string ModelInfoTable(const v1::GetModelInfoResponse& info);

// "kind gsh: 28 x 10 (model ...)", then the rows, values separated by `separator`.
std::string DescriptorSummary(const v1::ComputeDescriptorResponse& descriptor);
std::string DescriptorValues(const v1::ComputeDescriptorResponse& descriptor, char separator);

std::string BenchText(const BenchReport& report);
std::string BenchJson(const BenchReport& report);

}  // namespace gsh::client
