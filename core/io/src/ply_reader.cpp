// PLY (the Stanford polygon format), read here rather than by PCL: fuzzing showed PCL's reader
// trusting header counts (12 GB allocated for "element vertex 1000000000" in a 100-byte file),
// taking negative face indices (its index type is signed) and aborting the process on an
// assertion when the vertex element had a list property. Those were patched around with a
// header check in front of PCL; this reader has no such holes to patch.
//
// What is read: "ply", "format ascii|binary_little_endian|binary_big_endian 1.0", comment and
// obj_info lines, elements with scalar properties (char uchar short ushort int uint float double,
// or int8 ... float64) and list properties, "end_header". The vertex element must have x, y, z
// (any scalar type); nx ny nz (or normal_x normal_y normal_z) are kept when all three are there;
// every other property (colour, confidence, lists) is read and dropped. The face element's
// vertex_indices (or vertex_index) list becomes a fan of triangles; faces of fewer than 3 corners
// carry no surface and are dropped. Other elements (edges, materials) are read and dropped. Every
// element count is checked against the bytes present before anything is allocated, every read
// against the end of the data, every index against the vertex count.
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "formats.h"

namespace gsh::io_detail {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;

enum class Scalar : std::uint8_t { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<Scalar> ScalarFromName(std::string_view name) {
  if (name == "char" || name == "int8") return Scalar::kInt8;
  if (name == "uchar" || name == "uint8") return Scalar::kUint8;
  if (name == "short" || name == "int16") return Scalar::kInt16;
  if (name == "ushort" || name == "uint16") return Scalar::kUint16;
  if (name == "int" || name == "int32") return Scalar::kInt32;
  if (name == "uint" || name == "uint32") return Scalar::kUint32;
  if (name == "float" || name == "float32") return Scalar::kFloat32;
  if (name == "double" || name == "float64") return Scalar::kFloat64;
  return std::nullopt;
}

std::size_t ScalarBytes(Scalar s) {
  switch (s) {
    case Scalar::kInt8:
    case Scalar::kUint8: return 1;
    case Scalar::kInt16:
    case Scalar::kUint16: return 2;
    case Scalar::kInt32:
    case Scalar::kUint32:
    case Scalar::kFloat32: return 4;
    case Scalar::kFloat64: return 8;
  }
  return 0;
}

bool IsIntegerType(Scalar s) { return s != Scalar::kFloat32 && s != Scalar::kFloat64; }

struct Property {
  std::string name;
  Scalar type = Scalar::kFloat32;  // a list's item type
  bool list = false;
  Scalar count_type = Scalar::kUint8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
  std::size_t line = 0;
};

enum class Format { kAscii, kLittleEndian, kBigEndian };

struct Header {
  Format format = Format::kAscii;
  std::vector<Element> elements;
  std::size_t lines = 0;        // header lines, "ply" to "end_header"
  std::size_t body_offset = 0;  // the first byte after the end_header line
};

using HeaderError = std::function<std::unexpected<Error>(std::size_t line, const std::string& what)>;

// "format ascii|binary_little_endian|binary_big_endian 1.0".
Status ParseFormat(std::string_view line, std::size_t pos, std::size_t number, Header& header, const HeaderError& bad) {
  const std::string_view format = NextWord(line, pos);
  const std::string_view version = NextWord(line, pos);
  if (format == "ascii") {
    header.format = Format::kAscii;
  } else if (format == "binary_little_endian") {
    header.format = Format::kLittleEndian;
  } else if (format == "binary_big_endian") {
    header.format = Format::kBigEndian;
  } else {
    return bad(number, "unknown format " + Quote(format) + " (ascii, binary_little_endian, binary_big_endian)");
  }
  if (version != "1.0") return bad(number, "format version " + Quote(version) + ", this reader knows 1.0");
  return {};
}

// "element <name> <count>".
Status ParseElement(std::string_view line, std::size_t pos, std::size_t number, Header& header, const HeaderError& bad) {
  Element element;
  element.name = std::string(NextWord(line, pos));
  element.line = number;
  const std::string_view count = NextWord(line, pos);
  double value = -1.0;
  if (element.name.empty() || !ParseNumber(count, value) || !IsWholeNumber(value) || value < 0 || value > 1e18) {
    return bad(number, "element " + Quote(element.name) + " has count " + Quote(count));
  }
  element.count = static_cast<std::uint64_t>(value);
  header.elements.push_back(std::move(element));
  return {};
}

// "property <type> <name>" or "property list <count type> <item type> <name>".
Status ParseProperty(std::string_view line, std::size_t pos, std::size_t number, Header& header, const HeaderError& bad) {
  if (header.elements.empty()) return bad(number, "a property before any element");
  Property property;
  std::string_view type = NextWord(line, pos);
  if (type == "list") {
    property.list = true;
    const std::string_view count_type = NextWord(line, pos);
    const auto counted = ScalarFromName(count_type);
    if (!counted || !IsIntegerType(*counted)) {
      return bad(number, "a list's count type " + Quote(count_type) + " is not an integer type");
    }
    property.count_type = *counted;
    type = NextWord(line, pos);
  }
  const auto scalar = ScalarFromName(type);
  if (!scalar) return bad(number, "unknown property type " + Quote(type));
  property.type = *scalar;
  property.name = std::string(NextWord(line, pos));
  if (property.name.empty()) return bad(number, "a property without a name");
  header.elements.back().properties.push_back(std::move(property));
  return {};
}

Result<Header> ParseHeader(const std::filesystem::path& path, std::string_view bytes) {
  const HeaderError bad = [&](std::size_t line, const std::string& what) {
    return std::unexpected(LineError(path, line, "bad PLY header: " + what));
  };
  Header header;
  TextLines lines(bytes);
  std::string_view line;
  std::size_t first = 0;
  if (!lines.Next(line) || NextWord(line, first) != "ply") {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": not a PLY file (the first line is not 'ply')");
  }
  bool format_seen = false;
  bool ended = false;
  while (!ended && lines.offset() <= kMaxHeaderBytes && lines.Next(line)) {
    const std::size_t number = lines.number();
    std::size_t pos = 0;
    const std::string_view keyword = NextWord(line, pos);
    Status ok;
    if (keyword.empty() || keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "end_header") {
      ended = true;
    } else if (keyword == "format") {
      ok = ParseFormat(line, pos, number, header, bad);
      format_seen = true;
    } else if (keyword == "element") {
      ok = ParseElement(line, pos, number, header, bad);
    } else if (keyword == "property") {
      ok = ParseProperty(line, pos, number, header, bad);
    } else {
      return bad(number, "unknown statement " + Quote(keyword));
    }
    if (!ok) return std::unexpected(ok.error());
  }
  if (!ended) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad PLY header: no end_header line in the first " +
                                               std::to_string(kMaxHeaderBytes) + " bytes");
  }
  if (!format_seen) return bad(lines.number(), "no format line");
  header.lines = lines.number();
  header.body_offset = std::min(lines.offset(), bytes.size());
  return header;
}

// The body, as a sequence of values of the types the header names.
class Body {
 public:
  Body(std::string_view bytes, Format format, std::size_t header_lines)
      : bytes_(bytes), format_(format), lines_(bytes), header_lines_(header_lines) {}

  // The next value; false at the end of the data or, for ascii, on a word that is not a number
  // (then `word` holds it).
  bool Read(Scalar type, double& out, std::string_view& word) {
    if (format_ == Format::kAscii) {
      word = NextToken();
      return !word.empty() && ParseNumber(word, out);
    }
    word = {};
    const std::size_t n = ScalarBytes(type);
    if (bytes_.size() - at_ < n) return false;
    std::array<unsigned char, 8> raw{};
    std::memcpy(raw.data(), bytes_.data() + at_, n);
    at_ += n;
    if ((format_ == Format::kBigEndian) != (std::endian::native == std::endian::big)) std::reverse(raw.begin(), raw.begin() + n);
    out = Decode(type, raw.data());
    return true;
  }

  // Where the reader is, for messages: "line N" (ascii) or "byte N" (binary).
  std::string Where() const {
    if (format_ == Format::kAscii) return "line " + std::to_string(header_lines_ + lines_.number());
    return "byte " + std::to_string(at_);
  }

 private:
  std::string_view NextToken() {
    for (;;) {
      const std::string_view token = NextWord(line_, pos_);
      if (!token.empty()) return token;
      if (!lines_.Next(line_)) return {};
      pos_ = 0;
    }
  }

  template <typename T>
  static double As(const unsigned char* raw) {
    T value;
    std::memcpy(&value, raw, sizeof value);
    return static_cast<double>(value);
  }

  static double Decode(Scalar type, const unsigned char* raw) {
    switch (type) {
      case Scalar::kInt8: return As<std::int8_t>(raw);
      case Scalar::kUint8: return As<std::uint8_t>(raw);
      case Scalar::kInt16: return As<std::int16_t>(raw);
      case Scalar::kUint16: return As<std::uint16_t>(raw);
      case Scalar::kInt32: return As<std::int32_t>(raw);
      case Scalar::kUint32: return As<std::uint32_t>(raw);
      case Scalar::kFloat32: return As<float>(raw);
      case Scalar::kFloat64: return As<double>(raw);
    }
    return 0.0;
  }

  std::string_view bytes_;
  Format format_;
  std::size_t at_ = 0;
  TextLines lines_;
  std::string_view line_;
  std::size_t pos_ = 0;
  std::size_t header_lines_;
};

std::optional<std::size_t> FindProperty(const Element& element, std::initializer_list<std::string_view> names) {
  for (std::size_t i = 0; i < element.properties.size(); ++i) {
    if (std::find(names.begin(), names.end(), element.properties[i].name) != names.end()) return i;
  }
  return std::nullopt;
}

// Each element needs at least this many bytes: binary, its scalars and list counts; ascii, one
// character and one separator per value.
std::uint64_t LeastBytes(const Element& element, Format format) {
  std::uint64_t bytes = 0;
  for (const Property& p : element.properties) {
    bytes += format == Format::kAscii ? 2 : ScalarBytes(p.list ? p.count_type : p.type);
  }
  return std::max<std::uint64_t>(bytes, 1);
}

// Where the geometry sits in the elements: the vertex element with its x, y, z (and normal)
// properties, the face element's index list; every element's count checked against the bytes.
struct Layout {
  const Element* vertex = nullptr;
  std::array<std::size_t, 3> xyz{};
  std::optional<std::array<std::size_t, 3>> normal;
  std::optional<std::size_t> face_list;
};

Result<Layout> FindLayout(const std::filesystem::path& path, const Header& header, std::uint64_t body_size) {
  const auto bad = [&](const Element& e, const std::string& what) {
    return std::unexpected(LineError(path, e.line, "bad PLY header: " + what));
  };
  Layout layout;
  std::uint64_t needed = 0;
  for (const Element& e : header.elements) {
    const std::uint64_t per = LeastBytes(e, header.format);
    if (e.count > body_size / per || (needed += e.count * per) > body_size) {
      return bad(e, "declares " + std::to_string(e.count) + " " + e.name + " elements, but only " +
                        std::to_string(body_size) + " bytes follow the header");
    }
    if (e.name == "vertex") {
      if (layout.vertex) return bad(e, "a second vertex element");
      layout.vertex = &e;
      const auto x = FindProperty(e, {"x"}), y = FindProperty(e, {"y"}), z = FindProperty(e, {"z"});
      if (!x || !y || !z) return bad(e, "the vertex element has no x, y and z properties");
      layout.xyz = {*x, *y, *z};
      for (std::size_t i : layout.xyz) {
        if (e.properties[i].list) return bad(e, "the vertex coordinate '" + e.properties[i].name + "' is a list");
      }
      const auto nx = FindProperty(e, {"nx", "normal_x"}), ny = FindProperty(e, {"ny", "normal_y"}),
                 nz = FindProperty(e, {"nz", "normal_z"});
      if (nx && ny && nz && !e.properties[*nx].list && !e.properties[*ny].list && !e.properties[*nz].list) {
        layout.normal = std::array<std::size_t, 3>{*nx, *ny, *nz};
      }
    } else if (e.name == "face" && e.count > 0) {  // PCL writes "element face 0" without properties
      layout.face_list = FindProperty(e, {"vertex_indices", "vertex_index"});
      if (!layout.face_list || !e.properties[*layout.face_list].list ||
          !IsIntegerType(e.properties[*layout.face_list].type)) {
        return bad(e, "the face element has no integer list vertex_indices");
      }
    }
  }
  if (!layout.vertex) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad PLY header: no vertex element");
  if (layout.vertex->count > static_cast<std::uint64_t>(std::numeric_limits<int>::max())) {
    return bad(*layout.vertex, "more vertices than this reader indexes");
  }
  return layout;
}

// Reads every instance of one element from the body; keeps the vertices' coordinates and normals
// and the faces' triangles (a fan over each face's corners), drops everything else.
class ElementDecoder {
 public:
  ElementDecoder(const std::filesystem::path& path, const Layout& layout, Body& body, std::uint64_t body_size)
      : path_(path), layout_(layout), body_(body), body_size_(body_size) {}

  Status Decode(const Element& e, Geometry& out) {
    const bool is_vertex = &e == layout_.vertex;
    const bool is_face = e.name == "face" && layout_.face_list;
    values_.assign(e.properties.size(), 0.0);
    for (std::uint64_t i = 0; i < e.count; ++i) {
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const Property& p = e.properties[k];
        std::string_view word;
        if (!p.list) {
          if (!body_.Read(p.type, values_[k], word)) return Truncated(word, e, i, p);
          continue;
        }
        if (auto ok = DecodeList(e, i, p, is_face && k == *layout_.face_list, out); !ok) return ok;
      }
      if (is_vertex) AddVertex(out.vertices);
    }
    return {};
  }

 private:
  std::unexpected<Error> Truncated(std::string_view word, const Element& e, std::uint64_t i, const Property& p) const {
    const std::string what = word.empty() ? "the data ends" : "value " + Quote(word) + " is not a number";
    return MakeError(ErrorCode::kDataLoss, Describe(path_) + ", " + body_.Where() + ": " + what + " in " + e.name +
                                               " " + std::to_string(i) + " of " + std::to_string(e.count) +
                                               " (property '" + p.name + "')");
  }

  // One list value; the face's corners are checked against the vertex count and fanned.
  Status DecodeList(const Element& e, std::uint64_t i, const Property& p, bool corners_here, Geometry& out) {
    std::string_view word;
    double count = 0.0;
    if (!body_.Read(p.count_type, count, word)) return Truncated(word, e, i, p);
    if (!IsWholeNumber(count) || count < 0 || count > static_cast<double>(body_size_)) {
      return MakeError(ErrorCode::kDataLoss, Describe(path_) + ", " + body_.Where() + ": " + e.name + " " +
                                                 std::to_string(i) + " has a list of " + FormatNumber(count) +
                                                 " values (property '" + p.name + "')");
    }
    const auto vertex_count = static_cast<long long>(layout_.vertex->count);
    if (corners_here) corners_.clear();
    for (std::uint64_t c = 0; c < static_cast<std::uint64_t>(count); ++c) {
      double item = 0.0;
      if (!body_.Read(p.type, item, word)) return Truncated(word, e, i, p);
      if (!corners_here) continue;
      if (!IsWholeNumber(item) || item < 0 || item >= static_cast<double>(vertex_count)) {
        return MakeError(ErrorCode::kDataLoss, Describe(path_) + ", " + body_.Where() + ": face " + std::to_string(i) +
                                                   " refers to vertex " + FormatNumber(item) + " of " +
                                                   std::to_string(vertex_count));
      }
      corners_.push_back(static_cast<long long>(item));
    }
    for (std::size_t c = 1; corners_here && c + 1 < corners_.size(); ++c) {  // a fan: (0, c, c+1)
      out.triangles.push_back(
          {static_cast<int>(corners_[0]), static_cast<int>(corners_[c]), static_cast<int>(corners_[c + 1])});
    }
    return {};
  }

  void AddVertex(Cloud& vertices) const {
    const auto& xyz = layout_.xyz;
    vertices.points.emplace_back(static_cast<float>(values_[xyz[0]]), static_cast<float>(values_[xyz[1]]),
                                 static_cast<float>(values_[xyz[2]]));
    if (const auto& n = layout_.normal) {
      vertices.normals.emplace_back(static_cast<float>(values_[(*n)[0]]), static_cast<float>(values_[(*n)[1]]),
                                    static_cast<float>(values_[(*n)[2]]));
    }
  }

  const std::filesystem::path& path_;
  const Layout& layout_;
  Body& body_;
  std::uint64_t body_size_;
  std::vector<double> values_;
  std::vector<long long> corners_;
};

}  // namespace

Result<Geometry> ReadPly(const std::filesystem::path& path) {
  auto bytes = ReadFileBytes(path);
  if (!bytes) return std::unexpected(bytes.error());
  auto header = ParseHeader(path, *bytes);
  if (!header) return std::unexpected(header.error());
  const std::string_view body_bytes = std::string_view(*bytes).substr(header->body_offset);
  Result<Layout> layout = FindLayout(path, *header, body_bytes.size());
  if (!layout) return std::unexpected(layout.error());
  Geometry out;
  out.vertices.points.reserve(layout->vertex->count);  // bounded by the file's size above
  if (layout->normal) out.vertices.normals.reserve(layout->vertex->count);
  Body body(body_bytes, header->format, header->lines);
  ElementDecoder decoder(path, *layout, body, body_bytes.size());
  for (const Element& e : header->elements) {
    if (auto ok = decoder.Decode(e, out); !ok) return std::unexpected(ok.error());
  }
  if (out.vertices.points.empty()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no vertices");
  return out;
}

}  // namespace gsh::io_detail
