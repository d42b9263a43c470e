// OFF (Geomview's Object File Format, ascii), read here rather than by assimp: fuzzing showed that
// assimp's OFF parser takes the digits after any unknown first word ("N333") as a vertex count and
// allocates gigabytes for it, and valgrind showed it reading past a buffer while post-processing.
//
// What is read:  [ST][C][N][4][n]OFF keyword (optional), then NVertices NFaces [NEdges], then one
// vertex per line (x y z, or x y z w for 4OFF; for nOFF the dimension comes first and must be 3;
// normals after the coordinates for N; anything after that, such as colour or texture, ignored),
// then one face per line (k i1 .. ik, colour ignored). Comments start with '#'; blank lines are
// skipped. Polygons are split into a fan of triangles; faces of fewer than 3 vertices carry no
// surface and are dropped. Every count is checked against the lines present before anything is
// allocated, and every index against the vertex count.
#include <charconv>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "formats.h"

namespace gsh::io_detail {
namespace {

// The content lines of a file: comments cut, '\r' dropped, blank lines skipped; each remembers its
// 1-based line number for messages.
struct Line {
  std::string_view text;
  std::size_t number = 0;
};

std::vector<Line> ContentLines(std::string_view bytes) {
  std::vector<Line> lines;
  TextLines cursor(bytes);
  for (std::string_view text; cursor.Next(text);) {
    if (const auto hash = text.find('#'); hash != std::string_view::npos) text = text.substr(0, hash);
    const auto first = text.find_first_not_of(" \t\r\f\v");
    if (first != std::string_view::npos) {
      const auto last = text.find_last_not_of(" \t\r\f\v");
      lines.push_back({text.substr(first, last - first + 1), cursor.number()});
    }
  }
  return lines;
}

// The prefix letters of the keyword, in the order Geomview defines them.
struct OffFlags {
  bool texture = false;      // ST
  bool colour = false;       // C
  bool normals = false;      // N
  bool homogeneous = false;  // 4
  bool dimension = false;    // n
};

// Parses "[ST][C][N][4][n]" (what precedes "OFF"); false on anything else.
bool ParseKeywordPrefix(std::string_view prefix, OffFlags& flags) {
  const auto take = [&](std::string_view letters, bool& flag) {
    if (prefix.substr(0, letters.size()) == letters) {
      flag = true;
      prefix.remove_prefix(letters.size());
    }
  };
  take("ST", flags.texture);
  take("C", flags.colour);
  take("N", flags.normals);
  take("4", flags.homogeneous);
  take("n", flags.dimension);
  return prefix.empty();
}

using LineErrorFn = std::function<std::unexpected<Error>(std::size_t line, const std::string& what)>;

// The keyword, which may share its line with the counts ("OFF 8 6 0") or have the first count
// glued to it ("OFF8 6 0"): its flags, and what follows it on the first line into `rest`.
Status ParseOffKeyword(const Line& first, OffFlags& flags, std::string_view& rest, const LineErrorFn& bad) {
  rest = first.text;
  const std::size_t word_end = std::min(rest.find_first_of(" \t"), rest.size());
  const std::string_view word = rest.substr(0, word_end);
  // A keyword holds "OFF" ("4OFF" starts with a digit); a first word without it must be a count.
  const auto off = word.find("OFF");
  const bool keyword = off != std::string_view::npos || word.find_first_not_of("0123456789+-.") == 0;
  if (!keyword) return {};
  if (off == std::string_view::npos || !ParseKeywordPrefix(word.substr(0, off), flags)) {
    return bad(first.number, "not an OFF file: the first word is '" + std::string(word.substr(0, 40)) +
                                 "', not [ST][C][N][4][n]OFF");
  }
  rest = rest.substr(off + 3);
  const auto more = rest.find_first_not_of(" \t");
  rest = more == std::string_view::npos ? std::string_view{} : rest.substr(more);
  if (rest.substr(0, 6) == "BINARY") {
    return bad(first.number, "binary OFF is not supported (write it as ascii OFF, PLY or STL)");
  }
  return {};
}

// What the header declares, and where the vertex lines begin.
struct OffHeader {
  OffFlags flags;
  std::size_t vertices = 0;
  std::size_t faces = 0;
  std::size_t first_vertex_line = 0;  // index into the content lines
};

// The keyword, then the header numbers [Ndim] NVertices NFaces [NEdges], which may run over
// several lines (the header ends with the line that holds NFaces), checked against the lines
// present before anything is allocated.
Result<OffHeader> ParseOffHeader(const std::filesystem::path& path, const std::vector<Line>& lines,
                                 const LineErrorFn& bad) {
  OffHeader h;
  std::string_view rest;
  if (auto ok = ParseOffKeyword(lines[0], h.flags, rest, bad); !ok) return std::unexpected(ok.error());
  const std::size_t wanted = h.flags.dimension ? 3 : 2;
  std::vector<double> header;
  std::vector<double> values;
  std::size_t next = 0;  // the content line being read
  std::size_t header_line = lines[0].number;
  while (header.size() < wanted) {
    if (rest.empty()) {
      if (++next >= lines.size()) return bad(header_line, "the header ends before the vertex and face counts");
      rest = lines[next].text;
      header_line = lines[next].number;
    }
    if (const int token = ParseNumbers(rest, values); token >= 0) {
      return bad(header_line, "header token " + std::to_string(token + 1) + " is not a number");
    }
    for (double v : values) {
      if (!IsWholeNumber(v) || v < 0) return bad(header_line, "a header count is not a non-negative integer");
      header.push_back(v);
    }
    rest = {};
  }
  h.first_vertex_line = next + 1;  // past the line that held NFaces (NEdges, if there, is ignored)
  if (h.flags.dimension && header[0] != 3) {
    return bad(header_line, "vertices of dimension " + FormatNumber(header[0]) + " are not supported (only 3)");
  }
  const double vertex_count = header[wanted - 2];
  const double face_count = header[wanted - 1];
  const std::size_t available = lines.size() - h.first_vertex_line;
  // Every vertex and every face takes a line: counts beyond the lines present are a lie.
  if (vertex_count + face_count > static_cast<double>(available) ||
      vertex_count > static_cast<double>(std::numeric_limits<int>::max())) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad OFF header: declares " + FormatNumber(vertex_count) +
                                               " vertices and " + FormatNumber(face_count) + " faces, but only " +
                                               std::to_string(available) + " lines follow the counts");
  }
  h.vertices = static_cast<std::size_t>(vertex_count);
  h.faces = static_cast<std::size_t>(face_count);
  if (h.vertices == 0) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no vertices");
  return h;
}

// One vertex per line: x y z (x y z w for 4OFF), then the normal for NOFF; the rest ignored.
Status DecodeOffVertices(const OffHeader& h, std::span<const Line> lines, Cloud& out, const LineErrorFn& bad) {
  const std::size_t coordinates = h.flags.homogeneous ? 4 : 3;
  const std::size_t needed = coordinates + (h.flags.normals ? 3 : 0);
  out.points.reserve(h.vertices);
  if (h.flags.normals) out.normals.reserve(h.vertices);
  std::vector<double> values;
  for (std::size_t v = 0; v < h.vertices; ++v) {
    const Line& line = lines[v];
    if (const int token = ParseNumbers(line.text, values); token >= 0) {
      return bad(line.number, "vertex " + std::to_string(v) + ": token " + std::to_string(token + 1) +
                                  " is not a number");
    }
    if (values.size() < needed) {
      return bad(line.number, "vertex " + std::to_string(v) + " has " + std::to_string(values.size()) +
                                  " numbers, needs " + std::to_string(needed));
    }
    double scale = 1.0;
    if (h.flags.homogeneous) {
      if (values[3] == 0.0) return bad(line.number, "vertex " + std::to_string(v) + " has w = 0");
      scale = 1.0 / values[3];
    }
    out.points.emplace_back(static_cast<float>(values[0] * scale), static_cast<float>(values[1] * scale),
                            static_cast<float>(values[2] * scale));
    if (h.flags.normals) {
      out.normals.emplace_back(static_cast<float>(values[coordinates]), static_cast<float>(values[coordinates + 1]),
                               static_cast<float>(values[coordinates + 2]));
    }
  }
  return {};
}

// One face per line: k i1 .. ik (colour ignored), every index checked, split into a fan.
Status DecodeOffFaces(const OffHeader& h, std::span<const Line> lines, std::vector<std::array<int, 3>>& out,
                      const LineErrorFn& bad) {
  const auto vertex_limit = static_cast<double>(h.vertices);
  std::vector<double> values;
  for (std::size_t f = 0; f < h.faces; ++f) {
    const Line& line = lines[f];
    if (const int token = ParseNumbers(line.text, values); token >= 0) {
      return bad(line.number, "face " + std::to_string(f) + ": token " + std::to_string(token + 1) +
                                  " is not a number");
    }
    if (values.empty() || !IsWholeNumber(values[0]) || values[0] < 0) {
      return bad(line.number, "face " + std::to_string(f) + " does not start with its vertex count");
    }
    if (values[0] > static_cast<double>(values.size() - 1)) {
      return bad(line.number, "face " + std::to_string(f) + " declares " + FormatNumber(values[0]) +
                                  " vertices but lists " + std::to_string(values.size() - 1));
    }
    const auto corners = static_cast<std::size_t>(values[0]);
    for (std::size_t k = 1; k <= corners; ++k) {
      if (!IsWholeNumber(values[k]) || values[k] < 0 || values[k] >= vertex_limit) {
        return bad(line.number, "face " + std::to_string(f) + " refers to vertex " + FormatNumber(values[k]) +
                                    " of " + std::to_string(h.vertices));
      }
    }
    for (std::size_t k = 2; k < corners; ++k) {  // a fan: (1, k, k+1); fewer than 3 corners adds nothing
      out.push_back({static_cast<int>(values[1]), static_cast<int>(values[k]), static_cast<int>(values[k + 1])});
    }
  }
  return {};
}

}  // namespace

Result<Geometry> ReadOff(const std::filesystem::path& path) {
  auto bytes = ReadFileBytes(path);
  if (!bytes) return std::unexpected(bytes.error());
  const std::vector<Line> lines = ContentLines(*bytes);
  const LineErrorFn bad = [&](std::size_t line, const std::string& what) {
    return std::unexpected(LineError(path, line, what));
  };
  if (lines.empty()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no OFF data");
  Result<OffHeader> header = ParseOffHeader(path, lines, bad);
  if (!header) return std::unexpected(header.error());
  const std::span<const Line> body = std::span(lines).subspan(header->first_vertex_line);
  Geometry out;
  if (auto ok = DecodeOffVertices(*header, body.first(header->vertices), out.vertices, bad); !ok) {
    return std::unexpected(ok.error());
  }
  if (auto ok = DecodeOffFaces(*header, body.subspan(header->vertices), out.triangles, bad); !ok) {
    return std::unexpected(ok.error());
  }
  return out;
}

}  // namespace gsh::io_detail
