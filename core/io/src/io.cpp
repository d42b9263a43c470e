// Format dispatch and the plain-text XYZ reader; the OFF, OBJ, STL, PCD and PLY readers live beside it.
#include "gsh/io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>

#include "formats.h"
#include "gsh/preprocess.h"

namespace gsh {
namespace {

constexpr std::array<std::string_view, 10> kExtensions = {".pcd", ".ply", ".obj", ".off", ".stl",
                                                          ".xyz", ".xyzn", ".txt", ".pts", ".asc"};

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

}  // namespace

FileKind FileKindFromPath(const std::filesystem::path& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".pcd") return FileKind::kPcd;
  if (ext == ".ply") return FileKind::kPly;
  if (ext == ".obj") return FileKind::kObj;
  if (ext == ".off") return FileKind::kOff;
  if (ext == ".stl") return FileKind::kStl;
  if (ext == ".xyzn") return FileKind::kXyzn;
  if (ext == ".xyz" || ext == ".txt" || ext == ".pts" || ext == ".asc") return FileKind::kXyz;
  return FileKind::kUnknown;
}

bool IsSupportedFile(const std::filesystem::path& path) {
  return FileKindFromPath(path) != FileKind::kUnknown;
}

std::span<const std::string_view> SupportedExtensions() { return kExtensions; }

namespace io_detail {
namespace {

bool IsSeparator(char c) {
  return c == ' ' || c == '\t' || c == ',' || c == ';' || c == '\r';
}

}  // namespace

bool ParseNumber(std::string_view token, double& out) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);  // from_chars rejects a leading '+'
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), out);
  return ec == std::errc() && end == token.data() + token.size() && !token.empty();
}

int ParseNumbers(std::string_view line, std::vector<double>& out) {
  out.clear();
  std::size_t i = 0;
  int token = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSeparator(line[i])) ++i;
    if (i >= line.size()) break;
    std::size_t end = i;
    while (end < line.size() && !IsSeparator(line[end])) ++end;
    double value = 0.0;
    if (!ParseNumber(line.substr(i, end - i), value)) return token;
    out.push_back(value);
    i = end;
    ++token;
  }
  return -1;
}

bool IsWholeNumber(double v) { return std::isfinite(v) && v == std::floor(v); }

std::string FormatNumber(double v) {
  if (IsWholeNumber(v) && std::abs(v) < 1e18) return std::to_string(static_cast<long long>(v));
  char buffer[32];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return ec == std::errc() ? std::string(buffer, end) : std::string("?");
}

std::string Describe(const std::filesystem::path& path) { return "file '" + path.string() + "'"; }

Status CheckReadable(const std::filesystem::path& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) {
    return MakeError(ErrorCode::kNotFound, Describe(path) + ": does not exist");
  }
  if (!std::filesystem::is_regular_file(status)) {
    return MakeError(ErrorCode::kInvalidArgument, Describe(path) + ": is not a regular file");
  }
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return MakeError(ErrorCode::kNotFound, Describe(path) + ": cannot be read: " + ec.message());
  if (size == 0) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": is empty");
  std::ifstream probe(path, std::ios::binary);
  if (!probe) return MakeError(ErrorCode::kNotFound, Describe(path) + ": cannot be opened");
  return {};
}

Result<std::string> ReadFileBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, Describe(path) + ": cannot be opened");
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": read error");
  return bytes;
}

Error LineError(const std::filesystem::path& path, std::size_t line, const std::string& what) {
  return Error{ErrorCode::kDataLoss, Describe(path) + ", line " + std::to_string(line) + ": " + what};
}

Result<Cloud> ReadXyz(const std::filesystem::path& path, bool with_normals) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  std::vector<double> values;
  std::size_t columns = 0;
  std::size_t line_number = 0;
  Cloud cloud;
  const std::size_t needed = with_normals ? 6 : 3;
  while (std::getline(in, line)) {
    ++line_number;
    std::string_view view(line);
    const auto start = view.find_first_not_of(" \t\r");
    if (start == std::string_view::npos) continue;
    if (view[start] == '#' || view.substr(start, 2) == "//") continue;
    const int bad = ParseNumbers(view, values);
    if (bad >= 0) {
      return std::unexpected(LineError(path, line_number, "token " + std::to_string(bad + 1) + " is not a number"));
    }
    if (columns == 0) {
      columns = values.size();
      if (columns < needed) {
        return std::unexpected(LineError(path, line_number, std::to_string(columns) + " columns, need at least " +
                                                                  std::to_string(needed)));
      }
    } else if (values.size() != columns) {
      return std::unexpected(LineError(path, line_number, std::to_string(values.size()) +
                                                              " columns where earlier lines have " +
                                                              std::to_string(columns)));
    }
    cloud.points.emplace_back(static_cast<float>(values[0]), static_cast<float>(values[1]),
                              static_cast<float>(values[2]));
    if (with_normals) {
      cloud.normals.emplace_back(static_cast<float>(values[3]), static_cast<float>(values[4]),
                                 static_cast<float>(values[5]));
    }
  }
  if (in.bad()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": read error");
  if (cloud.empty()) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": holds no points");
  return cloud;
}

}  // namespace io_detail

namespace {

Result<io_detail::Geometry> ReadGeometry(const std::filesystem::path& path, FileKind kind) {
  if (kind == FileKind::kPly) return io_detail::ReadPly(path);
  if (kind == FileKind::kOff) return io_detail::ReadOff(path);
  if (kind == FileKind::kStl) return io_detail::ReadStl(path);
  return io_detail::ReadObj(path);
}

bool IsMeshKind(FileKind kind) {
  return kind == FileKind::kPly || kind == FileKind::kObj || kind == FileKind::kOff ||
         kind == FileKind::kStl;
}

}  // namespace

Result<Mesh> LoadMesh(const std::filesystem::path& path) {
  const FileKind kind = FileKindFromPath(path);
  if (!IsMeshKind(kind)) {
    return MakeError(ErrorCode::kInvalidArgument,
                     io_detail::Describe(path) + ": is not a mesh format (.obj .off .stl .ply)");
  }
  if (auto ok = io_detail::CheckReadable(path); !ok) return std::unexpected(ok.error());
  auto geometry = ReadGeometry(path, kind);
  if (!geometry) return std::unexpected(geometry.error());
  if (geometry->triangles.empty()) {
    return MakeError(ErrorCode::kInvalidArgument, io_detail::Describe(path) + ": has no faces");
  }
  return Mesh{std::move(geometry->vertices.points), std::move(geometry->triangles)};
}

Result<bool> IsMeshFile(const std::filesystem::path& path) {
  const FileKind kind = FileKindFromPath(path);
  if (kind == FileKind::kUnknown) {
    return MakeError(ErrorCode::kInvalidArgument, io_detail::Describe(path) + ": unsupported file extension");
  }
  if (!IsMeshKind(kind)) return false;
  if (auto ok = io_detail::CheckReadable(path); !ok) return std::unexpected(ok.error());
  auto geometry = ReadGeometry(path, kind);
  if (!geometry) return std::unexpected(geometry.error());
  return !geometry->triangles.empty();
}

Result<Cloud> LoadCloud(const std::filesystem::path& path, const LoadParams& params) {
  const FileKind kind = FileKindFromPath(path);
  if (kind == FileKind::kUnknown) {
    std::string list;
    for (auto ext : kExtensions) {
      if (!list.empty()) list += ' ';
      list += ext;
    }
    return MakeError(ErrorCode::kInvalidArgument,
                     io_detail::Describe(path) + ": unsupported extension '" +
                         path.extension().string() + "' (supported: " + list + ")");
  }
  if (auto ok = io_detail::CheckReadable(path); !ok) return std::unexpected(ok.error());

  Result<Cloud> raw = MakeError(ErrorCode::kInternal, "unreachable");
  switch (kind) {
    case FileKind::kPcd: raw = io_detail::ReadPcd(path); break;
    case FileKind::kXyz: raw = io_detail::ReadXyz(path, false); break;
    case FileKind::kXyzn: raw = io_detail::ReadXyz(path, true); break;
    case FileKind::kPly:
    case FileKind::kObj:
    case FileKind::kOff:
    case FileKind::kStl: {
      auto geometry = ReadGeometry(path, kind);
      if (!geometry) return std::unexpected(geometry.error());
      if (geometry->triangles.empty()) {  // a PLY or OBJ of bare points is a cloud
        raw = std::move(geometry->vertices);
        break;
      }
      const Mesh mesh{std::move(geometry->vertices.points), std::move(geometry->triangles)};
      auto sampled = SampleSurface(mesh, params.sampling);
      if (!sampled) {
        return MakeError(sampled.error().code,
                         io_detail::Describe(path) + ": " + sampled.error().message);
      }
      raw = std::move(*sampled);
      break;
    }
    case FileKind::kUnknown: break;
  }
  if (!raw) return raw;
  const std::size_t read = raw->size();
  Cloud cloud = RemoveNonFinite(*raw);
  if (cloud.empty()) {
    return MakeError(ErrorCode::kInvalidArgument,
                     io_detail::Describe(path) + ": none of its " + std::to_string(read) +
                         " points has finite coordinates");
  }
  return cloud;
}

}  // namespace gsh
