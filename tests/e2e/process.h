#pragma once
// Child processes for the end-to-end tests and the service benchmark: run a binary to completion
// with its output captured, and keep a gsh-server running on a free loopback port.
// Test support: failures here are std::runtime_error, which GoogleTest reports with the message.

#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "gsh/client/calls.h"
#include "gsh/client/connection.h"

extern char** environ;

namespace gsh::e2e {

// Generous: the binaries may be ASan builds on a loaded two-core machine. Only a hang guard.
inline constexpr std::chrono::seconds kHangGuard{600};

inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// A folder under the system temp dir, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "gsh-e2e-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// A loopback port nobody listens on right now: bind port 0, read what the kernel chose, close.
// (Another process could take it before the server binds it; on a test machine that is rare.)
inline int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error("socket() failed");
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof addr;
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) {
    close(fd);
    throw std::runtime_error("cannot bind a loopback port");
  }
  close(fd);
  return ntohs(addr.sin_port);
}

inline client::ConnectionOptions ConnectionTo(const std::string& address) {
  client::ConnectionOptions options;
  options.address = address;
  return options;
}

// Starts argv[0] with stdout and stderr sent to the given files; extra_env entries ("NAME=value")
// are added to this process's environment.
inline pid_t Spawn(const std::vector<std::string>& argv, const std::filesystem::path& out_file,
                   const std::filesystem::path& err_file, const std::vector<std::string>& extra_env = {}) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::vector<std::string> env_strings(extra_env);
  for (char** e = environ; *e != nullptr; ++e) env_strings.emplace_back(*e);
  std::vector<char*> env;
  for (std::string& e : env_strings) env.push_back(e.data());
  env.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), env.data());
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(rc));
  return pid;
}

// Waits for the child; kills it and throws when it outlives `guard`. Returns the exit status, or
// 128 + signal for a child killed by a signal (as a shell reports it).
inline int WaitExit(pid_t pid, std::chrono::seconds guard, const std::string& what) {
  const auto end = std::chrono::steady_clock::now() + guard;
  for (;;) {
    int status = 0;
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (done < 0) throw std::runtime_error("waitpid failed for " + what);
    if (std::chrono::steady_clock::now() > end) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      throw std::runtime_error(what + " hung for more than " + std::to_string(guard.count()) + " s; killed");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

struct ProcessResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline ProcessResult RunProcess(const std::vector<std::string>& argv, const std::vector<std::string>& extra_env = {}) {
  TempDir dir;
  const pid_t pid = Spawn(argv, dir / "stdout", dir / "stderr", extra_env);
  ProcessResult result;
  result.exit_code = WaitExit(pid, kHangGuard, argv[0]);
  result.out = ReadFile(dir / "stdout");
  result.err = ReadFile(dir / "stderr");
  return result;
}

// A gsh-server child on 127.0.0.1:<free port>, SERVING once the constructor returns.
class ServerProcess {
 public:
  // `probe` is how the health check connects (TLS files for a TLS server); its address is set here.
  ServerProcess(const std::string& binary, const std::string& model, std::vector<std::string> extra_flags = {},
                client::ConnectionOptions probe = {})
      : port_(FreePort()), address_("127.0.0.1:" + std::to_string(port_)) {
    probe.address = address_;
    std::vector<std::string> argv = {binary, "--model", model, "--address", address_, "--log-level", "warn"};
    // No metrics endpoint unless a test asks for one (`--metrics-address` in extra_flags).
    if (std::find(extra_flags.begin(), extra_flags.end(), "--metrics-address") == extra_flags.end()) {
      argv.insert(argv.end(), {"--metrics-address", ""});
    }
    argv.insert(argv.end(), extra_flags.begin(), extra_flags.end());
    pid_ = Spawn(argv, log_dir_ / "stdout", log_dir_ / "stderr");
    WaitServing(probe);
  }
  ~ServerProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      int status = 0;
      waitpid(pid_, &status, 0);
    }
  }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  const std::string& address() const { return address_; }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  std::string Log() const { return ReadFile(log_dir_ / "stderr") + ReadFile(log_dir_ / "stdout"); }

  // SIGTERM, then the exit status once the server has drained (0 for a graceful shutdown).
  int Terminate() {
    Signal(SIGTERM);
    return WaitForExit(kHangGuard);
  }
  void Signal(int signal) {
    if (pid_ <= 0) throw std::runtime_error("the server is not running");
    kill(pid_, signal);
  }
  // The exit status; throws (after SIGKILL) when the server is still running after `guard`.
  int WaitForExit(std::chrono::seconds guard) {
    if (pid_ <= 0) throw std::runtime_error("the server is not running");
    const int code = WaitExit(pid_, guard, "gsh-server");
    pid_ = -1;
    return code;
  }

 private:
  void WaitServing(const client::ConnectionOptions& probe) {
    const auto end = std::chrono::steady_clock::now() + kHangGuard;
    std::string last = "no answer yet";
    while (std::chrono::steady_clock::now() < end) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        throw std::runtime_error("gsh-server exited during start-up:\n" + Log());
      }
      // A fresh channel per probe: one that failed to connect before the server listened would
      // wait out gRPC's reconnect backoff (1 s, then 1.6 s, ...) before trying again.
      auto channel = client::MakeChannel(probe);
      if (!channel) throw std::runtime_error(client::FormatError(channel.error()));
      auto health = client::CheckHealth(*channel, "", 2.0);
      if (health && *health == grpc::health::v1::HealthCheckResponse::SERVING) return;
      last = health ? client::ServingStatusName(*health) : client::FormatError(health.error());
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    throw std::runtime_error("gsh-server not SERVING after " + std::to_string(kHangGuard.count()) + " s (" + last +
                             "):\n" + Log());
  }

  TempDir log_dir_;
  int port_;
  std::string address_;
  pid_t pid_ = -1;
};

}  // namespace gsh::e2e
