// OBJ and STL, read here rather than by assimp (used before): its OBJ importer spent 32 MB and
// 0.3 s on every small file under the fuzzer, so fuzzing barely reached it, and its OFF importer,
// from the same code base, trusted header counts and read past a buffer. Both formats are simple
// enough to read with every count and index checked.
//
// OBJ: `v x y z [anything]` vertices; `f` faces of `i`, `i/t`, `i//n` or `i/t/n` corners, 1-based
// or negative (relative to the vertices read so far); polygons as fans of triangles; `\` line
// continuations; `#` comments; every other statement (vt, vn, g, o, s, usemtl, l, p, ...) carries
// no surface and is skipped.
// STL: binary (80-byte header, a uint32 triangle count, 50 bytes per triangle; chosen when the file
// size matches the count, even if the header starts with "solid", as some exporters write) or
// ascii (solid / facet normal / outer loop / vertex x3 / endloop / endfacet / endsolid).
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "formats.h"

namespace gsh::io_detail {
namespace {

bool ParseFloat(std::string_view word, float& out) {
  double value = 0.0;
  if (!ParseNumber(word, value)) return false;
  out = static_cast<float>(value);
  return true;
}

// One OBJ corner "i", "i/t", "i//n" or "i/t/n": the vertex index as written (1-based or negative).
bool ParseCorner(std::string_view word, long long& index) {
  const std::string_view vertex = word.substr(0, word.find('/'));
  if (!vertex.empty() && vertex.front() == '+') return false;
  const auto [end, ec] = std::from_chars(vertex.data(), vertex.data() + vertex.size(), index);
  return ec == std::errc() && end == vertex.data() + vertex.size() && !vertex.empty();
}

using ObjError = std::function<std::unexpected<Error>(std::size_t line, const std::string& what)>;

// The next statement: a line, joined with the ones after it while it ends in '\' (at the end of
// the file, with nothing), its comment cut. false at the end of the text.
bool NextStatement(TextLines& lines, std::string& joined, std::string_view& line) {
  if (!lines.Next(line)) return false;
  joined.clear();
  while (true) {
    std::size_t last = line.size();
    while (last > 0 && IsBlank(line[last - 1])) --last;
    if (last == 0 || line[last - 1] != '\\') break;
    joined.append(line.substr(0, last - 1)).push_back(' ');
    if (!lines.Next(line)) {
      line = {};
      break;
    }
  }
  if (!joined.empty()) {
    joined.append(line);
    line = joined;
  }
  if (const auto hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
  return true;
}

// "v x y z [anything]", from `pos` (after the keyword).
Status ParseVertex(std::string_view line, std::size_t pos, std::size_t number, Cloud& vertices, const ObjError& bad) {
  Eigen::Vector3f p;
  for (int k = 0; k < 3; ++k) {
    const std::string_view word = NextWord(line, pos);
    if (word.empty()) return bad(number, "a vertex needs x y z, found " + std::to_string(k) + " numbers");
    if (!ParseFloat(word, p[k])) return bad(number, "vertex coordinate " + Quote(word) + " is not a number");
  }
  vertices.points.push_back(p);
  return {};
}

// "f c1 c2 c3 ...": the corners resolved to 0-based indices (negative ones against the vertices
// read so far), the polygon added as a fan; indices past the vertices so far are checked later.
Status ParseFace(std::string_view line, std::size_t pos, std::size_t number, Geometry& out,
                 std::vector<std::size_t>& face_lines, const ObjError& bad) {
  std::vector<long long> corners;
  const auto defined = static_cast<long long>(out.vertices.points.size());
  for (std::string_view word = NextWord(line, pos); !word.empty(); word = NextWord(line, pos)) {
    long long index = 0;
    if (!ParseCorner(word, index) || index == 0) {
      return bad(number, "face corner " + Quote(word) + " is not a vertex index (1-based or negative)");
    }
    if (index < 0 && index < -defined) {  // not -index: LLONG_MIN has no negation
      return bad(number, "face corner " + Quote(word) + " refers back past the first vertex (" +
                             std::to_string(defined) + " defined so far)");
    }
    corners.push_back(index > 0 ? index - 1 : defined + index);
  }
  if (corners.size() < 3) return bad(number, "a face needs at least 3 corners, has " + std::to_string(corners.size()));
  for (std::size_t k = 1; k + 1 < corners.size(); ++k) {  // a fan: (0, k, k+1)
    for (long long c : {corners[0], corners[k], corners[k + 1]}) {
      if (c > std::numeric_limits<int>::max()) return bad(number, "face index " + std::to_string(c + 1) + " is too large");
    }
    out.triangles.push_back({static_cast<int>(corners[0]), static_cast<int>(corners[k]), static_cast<int>(corners[k + 1])});
    face_lines.push_back(number);
  }
  return {};
}

}  // namespace

Result<Geometry> ReadObj(const std::filesystem::path& path) {
  auto bytes = ReadFileBytes(path);
  if (!bytes) return std::unexpected(bytes.error());
  const ObjError bad = [&](std::size_t line, const std::string& what) {
    return std::unexpected(LineError(path, line, what));
  };
  Geometry out;
  // Faces keep their 0-based indices unchecked until every vertex is known: a face may refer to a
  // vertex defined after it, which assimp and most writers accept.
  std::vector<std::size_t> face_lines;  // the line of each triangle, for messages
  std::string joined;                   // a statement continued over lines with '\'
  TextLines lines(*bytes);
  std::string_view line;
  for (std::size_t number = 1; NextStatement(lines, joined, line); number = lines.number() + 1) {
    std::size_t pos = 0;
    const std::string_view keyword = NextWord(line, pos);
    Status ok;
    if (keyword == "v") ok = ParseVertex(line, pos, number, out.vertices, bad);
    if (keyword == "f") ok = ParseFace(line, pos, number, out, face_lines, bad);
    if (!ok) return std::unexpected(ok.error());
  }
  if (out.vertices.points.empty()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no vertices");
  const auto count = static_cast<long long>(out.vertices.points.size());
  for (std::size_t t = 0; t < out.triangles.size(); ++t) {
    for (int c : out.triangles[t]) {
      if (c >= count) {
        return bad(face_lines[t], "a face refers to vertex " + std::to_string(c + 1) + " of " + std::to_string(count));
      }
    }
  }
  return out;
}

namespace {

constexpr std::size_t kStlHeaderBytes = 80;
constexpr std::size_t kStlTriangleBytes = 50;  // normal, 3 vertices (12 floats), attribute count

Result<Geometry> ReadBinaryStl(const std::filesystem::path& path, std::string_view bytes, std::uint32_t triangles) {
  Geometry out;
  out.vertices.points.reserve(std::size_t{3} * triangles);
  out.triangles.reserve(triangles);
  const char* p = bytes.data() + kStlHeaderBytes + 4;
  for (std::uint32_t t = 0; t < triangles; ++t, p += kStlTriangleBytes) {
    const int base = static_cast<int>(out.vertices.points.size());
    for (int v = 0; v < 3; ++v) {
      float xyz[3];
      std::memcpy(xyz, p + 12 + 12 * v, sizeof xyz);  // STL is little-endian, as is every host we build for
      out.vertices.points.emplace_back(xyz[0], xyz[1], xyz[2]);
    }
    out.triangles.push_back({base, base + 1, base + 2});
  }
  if (out.vertices.points.empty()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no triangles");
  return out;
}

Result<Geometry> ReadAsciiStl(const std::filesystem::path& path, std::string_view text) {
  const auto bad = [&](std::size_t line, const std::string& what) {
    return std::unexpected(LineError(path, line, what));
  };
  Geometry out;
  std::size_t facet_start = 0;  // index of the first vertex of the open facet
  bool in_facet = false;
  bool solid_seen = false;
  TextLines lines(text);
  for (std::string_view line; lines.Next(line);) {
    const std::size_t number = lines.number();
    std::size_t pos = 0;
    const std::string_view keyword = NextWord(line, pos);
    if (keyword.empty()) continue;
    if (!solid_seen) {
      if (keyword != "solid") return bad(number, "an ascii STL file starts with 'solid', not " + Quote(keyword));
      solid_seen = true;
    } else if (keyword == "facet") {
      if (in_facet) return bad(number, "'facet' inside an open facet");
      in_facet = true;
      facet_start = out.vertices.points.size();
    } else if (keyword == "vertex") {
      if (!in_facet) return bad(number, "'vertex' outside a facet");
      Eigen::Vector3f p;
      for (int k = 0; k < 3; ++k) {
        const std::string_view word = NextWord(line, pos);
        if (!ParseFloat(word, p[k])) return bad(number, "vertex coordinate " + Quote(word) + " is not a number");
      }
      out.vertices.points.push_back(p);
    } else if (keyword == "endfacet") {
      if (!in_facet) return bad(number, "'endfacet' without a facet");
      in_facet = false;
      const std::size_t corners = out.vertices.points.size() - facet_start;
      if (corners < 3) return bad(number, "a facet has " + std::to_string(corners) + " vertices, needs 3");
      if (out.vertices.points.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
        return bad(number, "too many vertices");
      }
      const auto first = static_cast<int>(facet_start);
      for (std::size_t k = 1; k + 1 < corners; ++k) {  // a polygon facet (not standard STL) as a fan
        out.triangles.push_back({first, first + static_cast<int>(k), first + static_cast<int>(k + 1)});
      }
    } else if (keyword != "outer" && keyword != "endloop" && keyword != "endsolid" && keyword != "solid") {
      return bad(number, "unknown ascii STL statement " + Quote(keyword));
    }
  }
  if (in_facet) return bad(lines.number(), "the file ends inside a facet");
  if (out.triangles.empty()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no facets");
  return out;
}

}  // namespace

Result<Geometry> ReadStl(const std::filesystem::path& path) {
  auto bytes = ReadFileBytes(path);
  if (!bytes) return std::unexpected(bytes.error());
  const std::string_view data = *bytes;
  if (data.size() >= kStlHeaderBytes + 4) {
    std::uint32_t triangles = 0;
    std::memcpy(&triangles, data.data() + kStlHeaderBytes, sizeof triangles);
    const std::uint64_t expected = kStlHeaderBytes + 4 + std::uint64_t{kStlTriangleBytes} * triangles;
    if (data.size() == expected) return ReadBinaryStl(path, data, triangles);
    const std::size_t first = data.find_first_not_of(" \t\r\n");
    if (first == std::string_view::npos || data.substr(first, 5) != "solid") {
      return MakeError(ErrorCode::kDataLoss,
                       Describe(path) + ": binary STL header declares " + std::to_string(triangles) + " triangles (" +
                           std::to_string(expected) + " bytes), but the file has " + std::to_string(data.size()) +
                           " bytes");
    }
  }
  return ReadAsciiStl(path, data);
}

}  // namespace gsh::io_detail
