#pragma once
// A directory of per-sample results, keyed by everything that determines them (the file's path,
// size and modification time, the sample's seed and view, every pipeline parameter, the codebook),
// so that rerunning gsh-train on the same files with the same parameters reads instead of
// recomputing. Best effort: an unreadable, truncated or corrupt entry is a miss, a failed write is
// ignored; entries are written atomically (temporary file renamed into place), so concurrent
// trainers can share a directory. Nothing is ever evicted: delete the directory to reclaim space.

#include <atomic>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "gsh/descriptor_matrix.h"

namespace gsh {

// Accumulates the parts of a key; Hex() is a 128-bit digest (two FNV-1a 64 streams), 32 chars.
class CacheKey {
 public:
  CacheKey& Add(std::string_view part);
  CacheKey& Add(double value);
  CacheKey& Add(std::uint64_t value);
  std::string Hex() const;

 private:
  void Mix(const void* data, std::size_t size);
  std::uint64_t a_ = 0xcbf29ce484222325ull;
  std::uint64_t b_ = 0x84222325cbf29ce4ull;
};

class FeatureCache {
 public:
  FeatureCache() = default;  // disabled: every Get misses, Put does nothing
  explicit FeatureCache(std::filesystem::path dir) : dir_(std::move(dir)) {}

  bool enabled() const { return !dir_.empty(); }
  const std::filesystem::path& dir() const { return dir_; }

  // Thread-safe.
  std::optional<DescriptorMatrix> Get(const std::string& key) const;
  void Put(const std::string& key, const DescriptorMatrix& values) const;
  // Whether an entry exists (not read, not counted; Get may still find it corrupt).
  bool Contains(const std::string& key) const;

  std::size_t hits() const { return hits_; }
  std::size_t misses() const { return misses_; }

 private:
  std::filesystem::path PathOf(const std::string& key) const;

  std::filesystem::path dir_;
  mutable std::atomic<std::size_t> hits_{0}, misses_{0};
};

}  // namespace gsh
