#pragma once
// Locating ../shared/data. When it is missing the data-driven suites skip locally, but fail
// under CI=true, so CI can never pass without having read the data.

#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace gsh::testing {

inline std::filesystem::path SharedDataDir() {
  if (const char* env = std::getenv("GSH_SHARED_DATA"); env != nullptr && *env != '\0') return env;
  return GSH_SHARED_DATA_DIR;
}

inline bool RunningInCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

}  // namespace gsh::testing

// Use at the top of a test body: skips (locally) or fails (CI=true) when `dir` is missing.
#define GSH_REQUIRE_DATA_DIR(dir)                                                               \
  do {                                                                                          \
    if (!std::filesystem::is_directory(dir)) {                                                  \
      if (::gsh::testing::RunningInCi()) FAIL() << "CI=true but the data folder is missing: " << (dir); \
      GTEST_SKIP() << "data folder missing: " << (dir);                                         \
    }                                                                                           \
  } while (0)
