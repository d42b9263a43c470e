#pragma once
// Shared by the fuzz targets: a scratch directory per process (in /dev/shm, so the file targets do
// not wear a disk) and the checks that turn a silently wrong result into a crash libFuzzer reports.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "gsh/cloud.h"

namespace gsh::fuzz {

namespace fs = std::filesystem;

// Never compiled out, unlike assert: a failed invariant is a finding.
[[noreturn]] inline void Fail(std::string_view what) {
  std::fprintf(stderr, "gsh fuzz invariant violated: %.*s\n", static_cast<int>(what.size()), what.data());
  std::abort();
}

// <base>/gsh_fuzz_<pid>, removed at exit; base is $GSH_FUZZ_SCRATCH (run.sh's own folder, which
// it removes even after a crash skipped the exit handler), else /dev/shm, else the temp directory.
inline const fs::path& ScratchDir() {
  static const fs::path dir = [] {
    std::error_code ec;
    const char* scratch = std::getenv("GSH_FUZZ_SCRATCH");
    const fs::path base = scratch != nullptr                 ? fs::path(scratch)
                          : fs::is_directory("/dev/shm", ec) ? fs::path("/dev/shm")
                                                             : fs::temp_directory_path();
    fs::path d = base / ("gsh_fuzz_" + std::to_string(::getpid()));
    fs::create_directories(d);
    std::atexit([] { std::error_code ignored; fs::remove_all(ScratchDir(), ignored); });
    return d;
  }();
  return dir;
}

// GSH_FUZZ_VERBOSE=1 prints what each call answered: for checking seeds and reading a reproducer.
inline void Report(std::string_view call, bool ok, std::string_view detail) {
  static const bool verbose = std::getenv("GSH_FUZZ_VERBOSE") != nullptr;
  if (verbose) {
    std::fprintf(stderr, "%.*s: %s %.*s\n", static_cast<int>(call.size()), call.data(), ok ? "ok" : "error",
                 static_cast<int>(detail.size()), detail.data());
  }
}

inline void WriteFile(const fs::path& path, const std::uint8_t* data, std::size_t size) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) Fail("cannot write the scratch file " + path.string());
}

// What every cloud a loader or the pipeline hands on must satisfy: points, all finite; normals
// empty or one per point, all finite.
inline void CheckCloud(const Cloud& cloud, std::string_view what) {
  if (cloud.empty()) Fail(std::string(what) + ": an empty cloud returned as success");
  for (const auto& p : cloud.points) {
    if (!p.allFinite()) Fail(std::string(what) + ": a non-finite point returned as success");
  }
  if (!cloud.normals.empty() && cloud.normals.size() != cloud.points.size()) {
    Fail(std::string(what) + ": normals do not match the points");
  }
  for (const auto& n : cloud.normals) {
    if (!n.allFinite()) Fail(std::string(what) + ": a non-finite normal returned as success");
  }
}

}  // namespace gsh::fuzz
