#include "gsh/client/output.h"

#include <algorithm>
#include <cstdio>
#include <utility>

#include <google/protobuf/util/json_util.h>

#include "gsh/client/cloud_files.h"
#include "gsh/rpc.h"
#include "gsh/text.h"

namespace gsh::client {
namespace {

std::string Pad(std::string text, std::size_t width) {
  if (text.size() < width) text.append(width - text.size(), ' ');
  return text;
}

std::string TopK(const v1::ClassifyCloudResponse& response) {
  std::string out;
  for (const v1::LabelScore& l : response.labels()) {
    if (!out.empty()) out += ", ";
    out += l.label() + " " + FormatFixed(l.score(), 3);
  }
  return out;
}

std::string JsonStrings(const std::vector<std::string>& values) {
  std::string out = "[";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out += ',';
    out += JsonString(values[i]);
  }
  return out + "]";
}

// {"a":1} + fields "x":2 -> {"x":2,"a":1}: the response's own JSON keeps its field names.
std::string PrependFields(const std::string& fields, const std::string& object_json) {
  const std::string body = object_json.size() > 2 ? object_json.substr(1) : "}";
  return "{" + fields + (body == "}" ? "" : ",") + body;
}

std::string ErrorJson(const grpc::Status& status) {
  return "{\"code\":" + JsonString(rpc::GrpcCodeName(status.error_code())) +
         ",\"message\":" + JsonString(status.error_message()) + "}";
}

using Fields = std::vector<std::pair<std::string, std::string>>;

// Proto maps iterate in no fixed order; sorted keys make the output diffable.
template <typename Map>
Fields Sorted(const Map& map) {
  Fields fields(map.begin(), map.end());
  std::sort(fields.begin(), fields.end());
  return fields;
}

std::string Lines(const Fields& values, std::string_view indent) {
  std::size_t width = 0;
  for (const auto& [key, value] : values) width = std::max(width, key.size());
  std::string out;
  for (const auto& [key, value] : values) out += std::string(indent) + Pad(key, width + 2) + value + "\n";
  return out;
}

}  // namespace

std::string MessageJson(const google::protobuf::Message& message) {
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;
  std::string out;
  // Serialising a well-formed message cannot fail; an empty object is the defensive answer.
  if (!google::protobuf::util::MessageToJsonString(message, &out, options).ok()) return "{}";
  return out;
}

std::string ClassifyHeader(std::size_t file_width) {
  return Pad("file", file_width) + "  " + Pad("label", 20) + "  score   ood     " + Pad("ms", 9) + "  top-k\n";
}

std::string ClassifyRow(const ClassifyOutcome& o, std::size_t file_width) {
  std::string row = Pad(o.file, file_width) + "  ";
  if (!o.result) {
    const grpc::Status& s = o.result.error();
    return row + Pad(std::string(rpc::GrpcCodeName(s.error_code())), 20) + "  -       -       " + Pad("-", 9) + "  " +
           s.error_message() + "\n";
  }
  const v1::ClassifyCloudResponse& r = o.result->response;
  // An unknown object is named so; the nearest classes stay in the top-k column.
  const std::string label = r.unknown() ? "unknown" : r.labels().empty() ? "-" : r.labels(0).label();
  const std::string score = r.labels().empty() ? "-" : FormatFixed(r.labels(0).score(), 3);
  const std::string ood = r.has_ood_score() ? FormatFixed(r.ood_score(), 3) : "-";
  return row + Pad(label, 20) + "  " + Pad(score, 6) + "  " + Pad(ood, 6) + "  " +
         Pad(FormatFixed(o.result->milliseconds, 1), 9) + "  " + TopK(r) + "\n";
}

std::string ClassifyJson(const std::vector<ClassifyOutcome>& outcomes) {
  std::string out = "[";
  for (std::size_t i = 0; i < outcomes.size(); ++i) {
    const ClassifyOutcome& o = outcomes[i];
    std::string fields = "\"file\":" + JsonString(o.file) + ",\"ok\":" + (o.result ? "true" : "false") +
                         ",\"points_sent\":" + std::to_string(o.points_sent) + ",\"warnings\":" + JsonStrings(o.warnings);
    out += i ? ",\n " : "";
    if (o.result) {
      fields += ",\"round_trip_ms\":" + FormatFixed(o.result->milliseconds, 3);
      out += PrependFields(fields, MessageJson(o.result->response));
    } else {
      out += "{" + fields + ",\"error\":" + ErrorJson(o.result.error()) + "}";
    }
  }
  return out + "]\n";
}

std::string FusedClassifyJson(const std::vector<ClassifyOutcome>& outcomes, const v1::ClassifyCloudResponse& fused,
                              std::size_t views) {
  std::string array = ClassifyJson(outcomes);
  array.pop_back();  // its newline
  return "{\"views\":" + array + ",\n \"fused\":" +
         PrependFields("\"views\":" + std::to_string(views), MessageJson(fused)) + "}\n";
}

std::string ModelInfoTable(const v1::GetModelInfoResponse& info) {
  std::string classes;
  for (const std::string& c : info.classes()) {
    if (!classes.empty()) classes += ", ";
    classes += c;
  }
  const v1::Limits& l = info.limits();
  std::string out = Lines({{"model_id", info.model_id()},
                           {"descriptor", KindName(info.descriptor_kind())},
                           {"classes", std::to_string(info.classes_size()) + ": " + classes}},
                          "");
  out += "limits\n" + Lines({{"max_points", std::to_string(l.max_points())},
                             {"point_budget", std::to_string(l.point_budget())},
                             {"max_message_bytes", std::to_string(l.max_message_bytes())},
                             {"workers", std::to_string(l.workers())},
                             {"queue_capacity", std::to_string(l.queue_capacity())}},
                            "  ");
  out += "parameters\n" + Lines(Sorted(info.parameters()), "  ");
  out += "training\n" + Lines(Sorted(info.training_summary()), "  ");
  return out;
}

std::string DescriptorSummary(const v1::ComputeDescriptorResponse& d) {
  return "kind " + KindName(d.kind()) + ": " + std::to_string(d.rows()) + " x " + std::to_string(d.cols()) +
         " values, " + std::to_string(d.point_types_size()) + " point types (model " + d.model_id() + ")\n";
}

std::string DescriptorValues(const v1::ComputeDescriptorResponse& d, char separator) {
  std::string out;
  const int cols = std::max(d.cols(), 1);
  for (int i = 0; i < d.values_size(); ++i) {
    out += FormatNumber("%.9g", static_cast<double>(d.values(i)));
    out += (i + 1) % cols == 0 ? '\n' : separator;
  }
  if (!out.empty() && out.back() != '\n') out += '\n';
  return out;
}

std::string BenchText(const BenchReport& r) {
  const LatencySummary& l = r.latency;
  std::string out = Lines({{"calls", std::to_string(r.Calls()) + " (ok " + std::to_string(r.ok) + ", failed " +
                                         std::to_string(r.Failed()) + ", of which RESOURCE_EXHAUSTED " +
                                         std::to_string(r.Rejected()) + ")"},
                           {"concurrency", std::to_string(r.concurrency)},
                           {"wall time", FormatFixed(r.wall_seconds, 3) + " s"},
                           {"throughput", FormatFixed(r.Throughput(), 2) + " req/s"},
                           {"latency ms", "p50 " + FormatFixed(l.p50, 2) + "  p90 " + FormatFixed(l.p90, 2) + "  p99 " +
                                              FormatFixed(l.p99, 2) + "  max " + FormatFixed(l.max, 2) + "  mean " +
                                              FormatFixed(l.mean, 2)}},
                          "");
  for (const auto& [code, errors] : r.errors) {
    out += "error " + std::string(rpc::GrpcCodeName(code)) + " x" + std::to_string(errors.count) + ": " +
           errors.first_message + "\n";
  }
  return out;
}

std::string BenchJson(const BenchReport& r) {
  const LatencySummary& l = r.latency;
  std::string errors;
  for (const auto& [code, e] : r.errors) {
    if (!errors.empty()) errors += ',';
    errors += JsonString(rpc::GrpcCodeName(code)) + ":{\"count\":" + std::to_string(e.count) +
              ",\"first_message\":" + JsonString(e.first_message) + "}";
  }
  return "{\"concurrency\":" + std::to_string(r.concurrency) + ",\"calls\":" + std::to_string(r.Calls()) +
         ",\"ok\":" + std::to_string(r.ok) + ",\"failed\":" + std::to_string(r.Failed()) +
         ",\"rejected\":" + std::to_string(r.Rejected()) + ",\"wall_seconds\":" + FormatFixed(r.wall_seconds, 6) +
         ",\"throughput_rps\":" + FormatFixed(r.Throughput(), 3) + ",\"latency_ms\":{\"count\":" + std::to_string(l.count) +
         ",\"mean\":" + FormatFixed(l.mean, 3) + ",\"p50\":" + FormatFixed(l.p50, 3) + ",\"p90\":" + FormatFixed(l.p90, 3) +
         ",\"p99\":" + FormatFixed(l.p99, 3) + ",\"max\":" + FormatFixed(l.max, 3) + "},\"errors\":{" + errors + "}}\n";
}

}  // namespace gsh::client
