#include "gsh/feature_cache.h"

#include <cstring>
#include <fstream>
#include <random>
#include <system_error>
#include <vector>

namespace gsh {
namespace {

constexpr char kMagic[8] = {'G', 'S', 'H', 'C', 'A', 'C', 'H', 'E'};
constexpr std::uint32_t kVersion = 1;

std::uint64_t Fnv1a(const char* data, std::size_t size) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < size; ++i) h = (h ^ static_cast<std::uint8_t>(data[i])) * 0x100000001b3ull;
  return h;
}

struct Header {
  char magic[8];
  std::uint32_t version;
  std::uint32_t rows;
  std::uint32_t cols;
  std::uint32_t reserved;
  std::uint64_t checksum;  // FNV-1a of the values' bytes
};

}  // namespace

void CacheKey::Mix(const void* data, std::size_t size) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  for (std::size_t i = 0; i < size; ++i) {
    a_ = (a_ ^ bytes[i]) * 0x100000001b3ull;
    b_ = (b_ ^ static_cast<std::uint8_t>(bytes[i] + 0x9d)) * 0x100000001b3ull;
  }
}

CacheKey& CacheKey::Add(std::string_view part) {
  const std::uint64_t size = part.size();  // length first: ("ab","c") and ("a","bc") differ
  Mix(&size, sizeof size);
  Mix(part.data(), part.size());
  return *this;
}

CacheKey& CacheKey::Add(double value) {
  Mix(&value, sizeof value);
  return *this;
}

CacheKey& CacheKey::Add(std::uint64_t value) {
  Mix(&value, sizeof value);
  return *this;
}

std::string CacheKey::Hex() const {
  char out[33];
  std::snprintf(out, sizeof out, "%016llx%016llx", static_cast<unsigned long long>(a_),
                static_cast<unsigned long long>(b_));
  return out;
}

std::filesystem::path FeatureCache::PathOf(const std::string& key) const {
  return dir_ / key.substr(0, 2) / (key + ".bin");
}

std::optional<DescriptorMatrix> FeatureCache::Get(const std::string& key) const {
  if (!enabled()) return std::nullopt;
  std::ifstream in(PathOf(key), std::ios::binary);
  Header header{};
  if (in && in.read(reinterpret_cast<char*>(&header), sizeof header) &&
      std::memcmp(header.magic, kMagic, sizeof kMagic) == 0 && header.version == kVersion &&
      static_cast<std::uint64_t>(header.rows) * header.cols <= (1ull << 28)) {
    std::vector<float> values(static_cast<std::size_t>(header.rows) * header.cols);
    const auto bytes = static_cast<std::streamsize>(values.size() * sizeof(float));
    if (in.read(reinterpret_cast<char*>(values.data()), bytes) && in.peek() == std::char_traits<char>::eof() &&
        Fnv1a(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float)) == header.checksum) {
      ++hits_;
      DescriptorMatrix m(header.rows, header.cols);
      for (std::size_t i = 0; i < values.size(); ++i) {
        m(static_cast<Eigen::Index>(i / header.cols), static_cast<Eigen::Index>(i % header.cols)) = values[i];
      }
      return m;
    }
  }
  ++misses_;
  return std::nullopt;
}

bool FeatureCache::Contains(const std::string& key) const {
  std::error_code ec;
  return enabled() && std::filesystem::is_regular_file(PathOf(key), ec);
}

void FeatureCache::Put(const std::string& key, const DescriptorMatrix& m) const {
  if (!enabled()) return;
  const std::filesystem::path path = PathOf(key);
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) return;
  std::vector<float> values(static_cast<std::size_t>(m.rows() * m.cols()));
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) values[static_cast<std::size_t>(r * m.cols() + c)] = m(r, c);
  }
  Header header{};
  std::memcpy(header.magic, kMagic, sizeof kMagic);
  header.version = kVersion;
  header.rows = static_cast<std::uint32_t>(m.rows());
  header.cols = static_cast<std::uint32_t>(m.cols());
  header.checksum = Fnv1a(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(float));
  thread_local std::mt19937_64 random{std::random_device{}()};
  std::filesystem::path temporary = path;
  temporary += ".tmp" + std::to_string(random());
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(&header), sizeof header);
    out.write(reinterpret_cast<const char*>(values.data()), static_cast<std::streamsize>(values.size() * sizeof(float)));
    if (!out) {
      out.close();
      std::filesystem::remove(temporary, ec);
      return;
    }
  }
  std::filesystem::rename(temporary, path, ec);
  if (ec) std::filesystem::remove(temporary, ec);
}

}  // namespace gsh
