// PLY headers declare element counts that PCL trusts: "element vertex 1000000000" in a 100-byte
// file makes it allocate 12 GB before reading a single vertex. The counts are checked here against
// the bytes that follow the header, each element needing at least its smallest encoding. Found by
// tests/fuzz (fuzz_ply). OFF, where assimp had the same flaw, now has its own reader.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "formats.h"

namespace gsh::io_detail {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;

// The leading decimal digits of `token` (as the libraries' parsers read them: "1\"0" is 1);
// ok is false when there are none. A count too large for 64 bits saturates.
std::uint64_t ParseCount(const std::string& token, bool& ok) {
  std::uint64_t value = 0;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  ok = end != token.data();
  if (ec == std::errc::result_out_of_range) return UINT64_MAX;
  return value;
}

// Bytes of one PLY scalar type; 0 for an unknown name.
std::uint64_t PlyTypeSize(const std::string& type) {
  if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") return 1;
  if (type == "short" || type == "ushort" || type == "int16" || type == "uint16") return 2;
  if (type == "int" || type == "uint" || type == "float" || type == "int32" || type == "uint32" || type == "float32") {
    return 4;
  }
  if (type == "double" || type == "float64") return 8;
  return 0;
}

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::uint64_t scalar_bytes = 0;  // binary: fixed-size properties plus each list's count
  std::uint64_t properties = 0;
  std::string list_property;  // the first list property's name, if any
};

}  // namespace

Status CheckPlyCounts(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, Describe(path) + ": cannot be opened");
  const auto bad = [&](const std::string& what) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad PLY header: " + what);
  };
  std::vector<PlyElement> elements;
  bool ascii = true;
  std::size_t header_bytes = 0;
  bool ended = false;
  for (std::string line; header_bytes < kMaxHeaderBytes && std::getline(in, line);) {
    header_bytes += line.size() + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "end_header") {
      ended = true;
      break;
    }
    if (keyword == "format") {
      std::string format;
      words >> format;
      ascii = format == "ascii";
    } else if (keyword == "element") {
      PlyElement element;
      std::string count;
      words >> element.name >> count;
      bool ok = false;
      element.count = ParseCount(count, ok);
      if (!ok) return bad("element '" + element.name + "' has count '" + count + "'");
      elements.push_back(element);
    } else if (keyword == "property") {
      if (elements.empty()) return bad("a property before any element");
      PlyElement& element = elements.back();
      std::string type;
      words >> type;
      ++element.properties;
      if (type == "list") {
        std::string count_type;
        words >> count_type;
        element.scalar_bytes += PlyTypeSize(count_type);
        if (element.list_property.empty()) {
          std::string item_type;
          words >> item_type >> element.list_property;
        }
      } else {
        element.scalar_bytes += PlyTypeSize(type);
      }
    }
  }
  if (!ended) return bad("no end_header line in the first " + std::to_string(kMaxHeaderBytes) + " bytes");

  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) return MakeError(ErrorCode::kNotFound, Describe(path) + ": cannot be read: " + ec.message());
  const std::uint64_t body = size > header_bytes ? size - header_bytes : 0;
  std::uint64_t needed = 0;
  for (const PlyElement& e : elements) {
    // PCL's reader asserts (aborting the process) on a vertex list property whose length varies.
    if (e.name == "vertex" && !e.list_property.empty()) {
      return bad("list property '" + e.list_property + "' in the vertex element is not supported");
    }
    // ascii: one character and one separator per value at least; binary: the fixed-size part.
    const std::uint64_t per = std::max<std::uint64_t>(1, ascii ? 2 * e.properties : e.scalar_bytes);
    if (e.count > body / per) {
      return bad("declares " + std::to_string(e.count) + " " + e.name + " elements, but only " +
                 std::to_string(body) + " bytes follow the header");
    }
    needed += e.count * per;
    if (needed > body) {
      return bad("its element counts need at least " + std::to_string(needed) + " bytes, but only " +
                 std::to_string(body) + " follow the header");
    }
  }
  return {};
}

}  // namespace gsh::io_detail
