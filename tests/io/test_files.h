#pragma once
// Helpers for tests that write files: a fresh temporary folder per test.

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <pcl/point_types.h>

namespace gsh::testing {

// A PCL point with its normal, for files written by PCL's own writers.
inline pcl::PointNormal MakePointNormal(float x, float y, float z, float nx, float ny, float nz) {
  pcl::PointNormal p;
  p.x = x;
  p.y = y;
  p.z = z;
  p.normal_x = nx;
  p.normal_y = ny;
  p.normal_z = nz;
  p.curvature = 0.0f;
  return p;
}

inline std::filesystem::path FixturePath(const std::string& name) {
  return std::filesystem::path(GSH_FIXTURES_DIR) / "io" / name;
}

class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() /
            ("gsh-test-" + std::to_string(::getpid()) + "-" + info->test_suite_name() + "-" + info->name());
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::filesystem::path Write(const std::string& name, const std::string& bytes) const {
    const auto file = path_ / name;
    std::ofstream(file, std::ios::binary) << bytes;
    return file;
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline std::string RandomBytes(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::string out(n, '\0');
  for (auto& c : out) c = static_cast<char>(rng() & 0xff);
  return out;
}

}  // namespace gsh::testing
