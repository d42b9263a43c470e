#pragma once
// Paths the e2e tests and the service bench get from CMake, and the shared fixture pieces.

#include <filesystem>
#include <string>
#include <vector>

#include <grpcpp/create_channel.h>

#include "e2e/process.h"
#include "gsh/client/calls.h"
#include "gsh/v1/gsh.grpc.pb.h"

namespace gsh::e2e {

inline const std::string kServerBinary = GSH_SERVER_BINARY;
inline const std::string kClientBinary = GSH_CLIENT_BINARY;
inline const std::string kDefaultModel = GSH_DEFAULT_MODEL;

// gsh-client with --address pointing at `address` in front of the subcommand's arguments.
inline ProcessResult RunClient(const std::string& address, std::vector<std::string> args,
                               const std::vector<std::string>& extra_env = {}) {
  std::vector<std::string> argv = {kClientBinary, "--address", address, "--timeout", "300"};
  argv.insert(argv.end(), args.begin(), args.end());
  return RunProcess(argv, extra_env);
}

inline std::unique_ptr<v1::Classifier::Stub> MakeStub(const std::string& address) {
  return v1::Classifier::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

inline std::vector<std::string> ModelClasses(const std::string& address) {
  auto stub = MakeStub(address);
  auto info = client::GetModelInfo(*stub, 60.0);
  if (!info) throw std::runtime_error("GetModelInfo: " + client::FormatError(info.error()));
  return {info->classes().begin(), info->classes().end()};
}

}  // namespace gsh::e2e
