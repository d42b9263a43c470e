#include "gsh/client/commands.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <span>
#include <utility>

#include "gsh/client/calls.h"
#include "gsh/client/fusion.h"
#include "gsh/client/output.h"
#include "gsh/figures.h"
#include "gsh/text.h"

namespace gsh::client {
namespace {

int Fail(const Console& console, const grpc::Status& status) {
  console.err << FormatError(status) << "\n";
  return 1;
}

// A channel to the server and what it serves (its classes and limits, from GetModelInfo).
struct Session {
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Classifier::Stub> stub;
  v1::GetModelInfoResponse info;
  std::size_t max_points() const { return info.limits().max_points(); }
};

CallResult<Session> Connect(const ConnectionOptions& connection) {
  auto channel = MakeChannel(connection);
  if (!channel) return std::unexpected(channel.error());
  Session session{*channel, v1::Classifier::NewStub(*channel), {}};
  auto info = GetModelInfo(*session.stub, connection.timeout_seconds);
  if (!info) return std::unexpected(info.error());
  session.info = std::move(*info);
  return session;
}

// The file as a request cloud within the server's point limit (which GetModelInfo reports).
CallResult<PreparedCloud> LoadForServer(const std::string& file, PrepareOptions prepare, std::size_t max_points,
                                        std::vector<std::string>* warnings) {
  prepare.max_points = max_points;
  auto prepared = PrepareCloud(file, prepare);
  if (!prepared) return std::unexpected(ToStatus(prepared.error(), file));
  if (std::string w = ReductionWarning(file, *prepared, max_points); !w.empty()) warnings->push_back(std::move(w));
  return std::move(*prepared);
}

void PrintWarnings(const Console& console, const std::vector<std::string>& warnings) {
  for (const std::string& w : warnings) console.err << "warning: " << w << "\n";
}

// One file for a one-file command: its warnings printed at once.
CallResult<PreparedCloud> LoadOne(const Console& console, const std::string& file, const PrepareOptions& prepare,
                                  const Session& session) {
  std::vector<std::string> warnings;
  auto prepared = LoadForServer(file, prepare, session.max_points(), &warnings);
  PrintWarnings(console, warnings);
  return prepared;
}

bool WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  return static_cast<bool>(out);
}

grpc::Status CannotWrite(const std::string& path) {
  return grpc::Status(grpc::StatusCode::PERMISSION_DENIED, "cannot write " + path);
}

// The threshold a fused answer is held to: the request's, else the model's (GetModelInfo's
// parameters), else none (0).
double FuseThreshold(const ClassifyArgs& args, const Session& session) {
  if (args.unknown_threshold > 0.0) return args.unknown_threshold;
  const auto& parameters = session.info.parameters();
  const auto it = parameters.find("unknown_threshold");
  if (it == parameters.end()) return 0.0;
  char* end = nullptr;
  const double value = std::strtod(it->second.c_str(), &end);
  return end != it->second.c_str() && value > 0.0 && value <= 1.0 ? value : 0.0;
}

// classify --fuse, after the files' rows: the answer of all the views that were classified.
int PrintFused(const ClassifyArgs& args, const Session& session, const std::vector<ClassifyOutcome>& outcomes,
               const std::vector<v1::ClassifyCloudResponse>& answers, std::size_t width, const Console& console) {
  auto fused = FuseViews(answers, FuseThreshold(args, session), static_cast<std::size_t>(args.top_k));
  if (!fused) {
    if (console.json) console.out << ClassifyJson(outcomes);
    return Fail(console, fused.error());
  }
  if (console.json) {
    console.out << FusedClassifyJson(outcomes, *fused, answers.size());
    return 0;
  }
  ClassifyOutcome row{FusedRowName(answers.size(), outcomes.size()), 0, {}, TimedClassification{*fused, 0.0}};
  for (const ClassifyOutcome& o : outcomes) {
    row.points_sent += o.points_sent;
    if (o.result) row.result->milliseconds += o.result->milliseconds;
  }
  console.out << ClassifyRow(row, width) << std::flush;
  return 0;
}

}  // namespace

std::string FusedRowName(std::size_t fused, std::size_t files) {
  return "fused (" + std::to_string(fused) + " of " + std::to_string(files) + " views)";
}

int RunClassify(const ConnectionOptions& connection, const ClassifyArgs& args, const Console& console) {
  auto session = Connect(connection);
  if (!session) return Fail(console, session.error());

  std::size_t width = 4;
  for (const std::string& f : args.files) width = std::max(width, f.size());
  if (args.fuse) width = std::max(width, FusedRowName(args.files.size(), args.files.size()).size());
  if (!console.json) console.out << ClassifyHeader(width) << std::flush;
  std::vector<ClassifyOutcome> outcomes;
  std::vector<v1::ClassifyCloudResponse> answers;  // --fuse: every class of each classified view
  int status = 0;
  for (const std::string& file : args.files) {
    ClassifyOutcome outcome{file, 0, {}, std::unexpected(grpc::Status::OK)};
    auto prepared = LoadForServer(file, args.prepare, session->max_points(), &outcome.warnings);
    if (prepared) {
      outcome.points_sent = prepared->cloud.size();
      const int top_k = args.fuse ? 0 : args.top_k;
      outcome.result = ClassifyCloud(*session->stub, MakeClassifyRequest(*prepared, top_k, file, args.unknown_threshold),
                                     connection.timeout_seconds);
    } else {
      outcome.result = std::unexpected(prepared.error());
    }
    PrintWarnings(console, outcome.warnings);
    if (!outcome.result) {
      grpc::Status s = outcome.result.error();
      const bool named = s.error_message().find(file) != std::string::npos;
      status = Fail(console, named ? s : grpc::Status(s.error_code(), file + ": " + s.error_message()));
    } else if (args.fuse) {
      answers.push_back(outcome.result->response);
      auto* labels = outcome.result->response.mutable_labels();  // shown as without --fuse
      if (args.top_k > 0 && labels->size() > args.top_k) {
        labels->DeleteSubrange(args.top_k, labels->size() - args.top_k);
      }
    }
    if (!console.json) console.out << ClassifyRow(outcome, width) << std::flush;
    outcomes.push_back(std::move(outcome));
  }
  if (args.fuse) {
    const int fused = PrintFused(args, *session, outcomes, answers, width, console);
    return status != 0 ? status : fused;
  }
  if (console.json) console.out << ClassifyJson(outcomes);
  return status;
}

int RunDescribe(const ConnectionOptions& connection, const DescribeArgs& args, const Console& console) {
  Result<v1::DescriptorKind> kind = v1::DESCRIPTOR_KIND_UNSPECIFIED;
  if (!args.kind.empty()) kind = ParseKind(args.kind);
  if (!kind) return Fail(console, ToStatus(kind.error(), "--kind"));
  auto session = Connect(connection);
  if (!session) return Fail(console, session.error());
  auto prepared = LoadOne(console, args.file, args.prepare, *session);
  if (!prepared) return Fail(console, prepared.error());
  auto descriptor =
      ComputeDescriptor(*session->stub, MakeDescriptorRequest(*prepared, *kind), connection.timeout_seconds);
  if (!descriptor) return Fail(console, grpc::Status(descriptor.error().error_code(),
                                                     args.file + ": " + descriptor.error().error_message()));
  if (!args.out_path.empty()) {
    const char separator = std::filesystem::path(args.out_path).extension() == ".csv" ? ',' : ' ';
    if (!WriteText(args.out_path, DescriptorValues(*descriptor, separator))) return Fail(console, CannotWrite(args.out_path));
  }
  if (!args.image_path.empty()) {
    const std::string title = std::filesystem::path(args.file).filename().string() + " - " + KindName(descriptor->kind());
    const std::string svg = GshMatrixSvg(descriptor->rows(), descriptor->cols(),
                                         std::span<const float>(descriptor->values().data(), descriptor->values().size()),
                                         title);
    if (!WriteText(args.image_path, svg)) return Fail(console, CannotWrite(args.image_path));
  }
  if (console.json) {
    console.out << MessageJson(*descriptor) << "\n";
  } else {
    console.out << DescriptorSummary(*descriptor);
    if (args.out_path.empty()) console.out << DescriptorValues(*descriptor, ' ');
  }
  return 0;
}

int RunInfo(const ConnectionOptions& connection, const Console& console) {
  auto session = Connect(connection);
  if (!session) return Fail(console, session.error());
  console.out << (console.json ? MessageJson(session->info) + "\n" : ModelInfoTable(session->info));
  return 0;
}

int RunHealth(const ConnectionOptions& connection, const std::string& service, const Console& console) {
  auto channel = MakeChannel(connection);
  if (!channel) return Fail(console, channel.error());
  auto status = CheckHealth(*channel, service, connection.timeout_seconds);
  if (!status) return Fail(console, status.error());
  const std::string name = ServingStatusName(*status);
  if (console.json) {
    console.out << "{\"service\":" << JsonString(service) << ",\"status\":" << JsonString(name) << "}\n";
  } else {
    console.out << name << "\n";
  }
  return *status == grpc::health::v1::HealthCheckResponse::SERVING ? 0 : 1;
}

int RunBenchCommand(const ConnectionOptions& connection, const BenchArgs& args, const Console& console) {
  auto session = Connect(connection);
  if (!session) return Fail(console, session.error());
  auto prepared = LoadOne(console, args.file, args.prepare, *session);
  if (!prepared) return Fail(console, prepared.error());
  BenchOptions options = args.bench;
  options.timeout_seconds = connection.timeout_seconds;
  auto report = RunBench(session->channel, MakeClassifyRequest(*prepared, args.top_k), options);
  if (!report) return Fail(console, report.error());
  console.out << (console.json ? BenchJson(*report) : BenchText(*report));
  if (args.allow_errors) return 0;
  int status = 0;
  for (const auto& [code, errors] : report->errors) {
    if (code == grpc::StatusCode::RESOURCE_EXHAUSTED) continue;
    status = Fail(console, grpc::Status(code, std::to_string(errors.count) + " calls failed; first: " +
                                                  errors.first_message));
  }
  if (report->ok == 0 && status == 0) {
    status = Fail(console, grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED, "no call succeeded"));
  }
  return status;
}

}  // namespace gsh::client
