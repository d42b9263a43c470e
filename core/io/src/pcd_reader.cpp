// PCD, read here into PCL's blob type (pcl::PCLPointCloud2) and converted from it; PCL's own
// reader reported many problems only on stderr or by returning partial data. The reader is a
// header parser, then the record layout, then one decoder per encoding (ascii, binary,
// binary_compressed), each checking what it reads against the bytes present.
#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iterator>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <pcl/PCLPointCloud2.h>

#include "formats.h"

namespace gsh::io_detail {
namespace {

struct FieldView {
  std::size_t offset = 0;
  std::uint8_t datatype = 0;
};

std::optional<FieldView> FindField(const pcl::PCLPointCloud2& cloud, const std::string& name) {
  for (const auto& field : cloud.fields) {
    if (field.name == name && field.count >= 1) return FieldView{field.offset, field.datatype};
  }
  return std::nullopt;
}

std::size_t DatatypeSize(std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8:
    case pcl::PCLPointField::UINT8: return 1;
    case pcl::PCLPointField::INT16:
    case pcl::PCLPointField::UINT16: return 2;
    case pcl::PCLPointField::INT32:
    case pcl::PCLPointField::UINT32:
    case pcl::PCLPointField::FLOAT32: return 4;
    case pcl::PCLPointField::FLOAT64: return 8;
    default: return 0;
  }
}

template <typename T>
float ReadAs(const std::uint8_t* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return static_cast<float>(value);
}

float ReadScalar(const std::uint8_t* p, std::uint8_t datatype) {
  switch (datatype) {
    case pcl::PCLPointField::INT8: return ReadAs<std::int8_t>(p);
    case pcl::PCLPointField::UINT8: return ReadAs<std::uint8_t>(p);
    case pcl::PCLPointField::INT16: return ReadAs<std::int16_t>(p);
    case pcl::PCLPointField::UINT16: return ReadAs<std::uint16_t>(p);
    case pcl::PCLPointField::INT32: return ReadAs<std::int32_t>(p);
    case pcl::PCLPointField::UINT32: return ReadAs<std::uint32_t>(p);
    case pcl::PCLPointField::FLOAT32: return ReadAs<float>(p);
    case pcl::PCLPointField::FLOAT64: return ReadAs<double>(p);
    default: return 0.0f;
  }
}

// Converts PCL's blob into our cloud: xyz always, normals when all three fields exist.
Result<Cloud> FromBlob(const std::filesystem::path& path, const pcl::PCLPointCloud2& blob) {
  const auto x = FindField(blob, "x");
  const auto y = FindField(blob, "y");
  const auto z = FindField(blob, "z");
  if (!x || !y || !z) return MakeError(ErrorCode::kDataLoss, Describe(path) + ": has no x, y, z fields");
  const std::size_t count = static_cast<std::size_t>(blob.width) * blob.height;
  if (blob.point_step == 0 || blob.data.size() < count * blob.point_step) {
    return MakeError(ErrorCode::kDataLoss,
                     Describe(path) + ": header declares " + std::to_string(count) +
                         " points but the data holds " +
                         std::to_string(blob.point_step ? blob.data.size() / blob.point_step : 0));
  }
  std::array<std::optional<FieldView>, 3> n = {FindField(blob, "normal_x"), FindField(blob, "normal_y"),
                                               FindField(blob, "normal_z")};
  const bool has_normals = n[0] && n[1] && n[2];
  for (const auto& f : {x, y, z, n[0], n[1], n[2]}) {
    if (f && (DatatypeSize(f->datatype) == 0 || f->offset + DatatypeSize(f->datatype) > blob.point_step)) {
      return MakeError(ErrorCode::kDataLoss, Describe(path) + ": a field lies outside its point record");
    }
  }
  Cloud cloud;
  cloud.points.reserve(count);
  if (has_normals) cloud.normals.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    // Organised clouds keep rows of row_step bytes; unorganised ones are packed.
    const std::size_t row = blob.height > 1 ? i / blob.width : 0;
    const std::size_t col = blob.height > 1 ? i % blob.width : i;
    const std::size_t row_step = blob.height > 1 ? blob.row_step : 0;
    const std::uint8_t* p = blob.data.data() + row * row_step + col * blob.point_step;
    if (p + blob.point_step > blob.data.data() + blob.data.size()) {
      return MakeError(ErrorCode::kDataLoss, Describe(path) + ": rows are shorter than the header says");
    }
    cloud.points.emplace_back(ReadScalar(p + x->offset, x->datatype), ReadScalar(p + y->offset, y->datatype),
                              ReadScalar(p + z->offset, z->datatype));
    if (has_normals) {
      cloud.normals.emplace_back(ReadScalar(p + n[0]->offset, n[0]->datatype),
                                 ReadScalar(p + n[1]->offset, n[1]->datatype),
                                 ReadScalar(p + n[2]->offset, n[2]->datatype));
    }
  }
  return cloud;
}

// PCD is read here, not by PCL's PCDReader: fuzzing showed that its header parser allocates what
// a garbage COUNT or SIZE declares (12 GB for a 100-byte file) and that its binary reader reads
// past its buffer on some consistent-looking headers. This reader checks every count against the
// bytes present before allocating, and fills the same PCLPointCloud2 that FromBlob converts.
constexpr std::uint64_t kMaxPcdValuesPerPoint = 1 << 16;

// The PCLPointField datatype of a PCD TYPE/SIZE pair; 0 when the pair is not valid.
std::uint8_t PcdDatatype(char type, std::uint64_t size) {
  switch (type) {
    case 'F': return size == 4 ? pcl::PCLPointField::FLOAT32 : size == 8 ? pcl::PCLPointField::FLOAT64 : 0;
    case 'I':
      return size == 1 ? pcl::PCLPointField::INT8 : size == 2 ? pcl::PCLPointField::INT16
             : size == 4 ? pcl::PCLPointField::INT32 : 0;
    case 'U':
      return size == 1 ? pcl::PCLPointField::UINT8 : size == 2 ? pcl::PCLPointField::UINT16
             : size == 4 ? pcl::PCLPointField::UINT32 : 0;
    default: return 0;
  }
}

bool ParsePositive(const std::string& word, std::uint64_t& out) {
  const auto [end, ec] = std::from_chars(word.data(), word.data() + word.size(), out);
  return ec == std::errc() && end == word.data() + word.size() && out > 0;
}

template <typename T>
void Store(std::uint8_t* p, double value) {
  const T v = static_cast<T>(value);
  std::memcpy(p, &v, sizeof(T));
}

// Writes an ascii value into the record as its field's type; false when it does not fit it.
bool StoreAs(std::uint8_t* p, std::uint8_t datatype, double v) {
  const auto in = [&](double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  switch (datatype) {
    case pcl::PCLPointField::FLOAT32: Store<float>(p, v); return true;
    case pcl::PCLPointField::FLOAT64: Store<double>(p, v); return true;
    case pcl::PCLPointField::INT8: if (!in(-128, 127)) return false; Store<std::int8_t>(p, v); return true;
    case pcl::PCLPointField::UINT8: if (!in(0, 255)) return false; Store<std::uint8_t>(p, v); return true;
    case pcl::PCLPointField::INT16: if (!in(-32768, 32767)) return false; Store<std::int16_t>(p, v); return true;
    case pcl::PCLPointField::UINT16: if (!in(0, 65535)) return false; Store<std::uint16_t>(p, v); return true;
    case pcl::PCLPointField::INT32: if (!in(-2147483648.0, 2147483647.0)) return false; Store<std::int32_t>(p, v); return true;
    case pcl::PCLPointField::UINT32: if (!in(0, 4294967295.0)) return false; Store<std::uint32_t>(p, v); return true;
    default: return false;
  }
}

// LZF (liblzf's format, as PCL writes binary_compressed); false on any reference or length
// outside the buffers, or an output of another size than expected.
bool LzfDecompress(const std::uint8_t* in, std::size_t in_size, std::uint8_t* out, std::size_t out_size) {
  const std::uint8_t* ip = in;
  const std::uint8_t* const in_end = in + in_size;
  std::uint8_t* op = out;
  std::uint8_t* const out_end = out + out_size;
  while (ip < in_end) {
    std::size_t ctrl = *ip++;
    if (ctrl < 32) {  // a literal run of ctrl + 1 bytes
      const std::size_t len = ctrl + 1;
      if (static_cast<std::size_t>(in_end - ip) < len || static_cast<std::size_t>(out_end - op) < len) return false;
      std::memcpy(op, ip, len);
      op += len;
      ip += len;
    } else {  // a back reference
      std::size_t len = ctrl >> 5;
      std::size_t back = (ctrl & 0x1f) << 8;
      if (len == 7) {
        if (ip >= in_end) return false;
        len += *ip++;
      }
      if (ip >= in_end) return false;
      back += *ip++;
      len += 2;
      if (static_cast<std::size_t>(op - out) < back + 1 || static_cast<std::size_t>(out_end - op) < len) return false;
      const std::uint8_t* ref = op - back - 1;
      for (std::size_t k = 0; k < len; ++k) *op++ = *ref++;  // may overlap: byte by byte
    }
  }
  return op == out_end;
}

// ---- PCD: header -> layout -> one decoder per encoding -------------------------------------------

enum class PcdEncoding { kAscii, kBinary, kCompressed };

// The header's lines as written, checked for form only; the body starts at body_offset.
struct PcdHeader {
  std::vector<std::string> fields, sizes, types, counts;
  std::uint64_t width = 0, height = 1, points = 0;
  bool has_width = false, has_points = false;
  PcdEncoding encoding = PcdEncoding::kAscii;
  std::size_t body_offset = 0;
};

using PcdError = std::function<std::unexpected<Error>(const std::string&)>;

// One header line's value into the header; false (with the error) on a bad line.
Status ReadPcdKeyword(const std::string& keyword, std::vector<std::string> words, PcdHeader& h, bool& data_seen,
                      const PcdError& bad) {
  const auto one = [&](std::uint64_t& out) { return words.size() == 1 && ParsePositive(words[0], out); };
  if (keyword == "VERSION" || keyword == "VIEWPOINT") return {};
  if (keyword == "FIELDS") {
    h.fields = std::move(words);
  } else if (keyword == "SIZE") {
    h.sizes = std::move(words);
  } else if (keyword == "TYPE") {
    h.types = std::move(words);
  } else if (keyword == "COUNT") {
    h.counts = std::move(words);
  } else if (keyword == "WIDTH") {
    if (!one(h.width)) return bad("WIDTH is not one positive integer");
    h.has_width = true;
  } else if (keyword == "HEIGHT") {
    if (!one(h.height)) return bad("HEIGHT is not one positive integer");
  } else if (keyword == "POINTS") {
    if (!one(h.points)) return bad("POINTS is not one positive integer");
    h.has_points = true;
  } else if (keyword == "DATA") {
    if (words.size() != 1 || (words[0] != "ascii" && words[0] != "binary" && words[0] != "binary_compressed")) {
      return bad("DATA is not ascii, binary or binary_compressed");
    }
    h.encoding = words[0] == "ascii" ? PcdEncoding::kAscii : words[0] == "binary" ? PcdEncoding::kBinary
                                                                                   : PcdEncoding::kCompressed;
    data_seen = true;
  } else {
    return bad("unknown header line '" + keyword + "'");
  }
  return {};
}

// The header up to its DATA line, each keyword once, the field lists of one length and the
// point count consistent.
Result<PcdHeader> ParsePcdHeader(std::string_view bytes, const PcdError& bad) {
  PcdHeader h;
  TextLines lines(bytes);
  std::set<std::string> seen;
  for (bool data_seen = false; !data_seen;) {
    std::string_view text;
    if (!lines.Next(text)) return bad("no DATA line");
    std::istringstream line{std::string(text)};
    std::string keyword;
    if (!(line >> keyword) || keyword[0] == '#') continue;
    if (!seen.insert(keyword).second) return bad(keyword + " is given twice");
    std::vector<std::string> words;
    for (std::string w; line >> w;) words.push_back(w);
    if (auto ok = ReadPcdKeyword(keyword, std::move(words), h, data_seen, bad); !ok) return std::unexpected(ok.error());
  }
  h.body_offset = lines.offset();
  if (h.fields.empty() || !h.has_width) return bad("no FIELDS or no WIDTH");
  if (h.sizes.size() != h.fields.size() || h.types.size() != h.fields.size() ||
      (!h.counts.empty() && h.counts.size() != h.fields.size())) {
    return bad("FIELDS, SIZE, TYPE and COUNT do not list the same number of fields");
  }
  if (h.width > UINT32_MAX || h.height > UINT32_MAX || h.width * h.height > UINT32_MAX) return bad("too many points");
  if (h.has_points && h.points != h.width * h.height) return bad("POINTS is not WIDTH x HEIGHT");
  h.points = h.width * h.height;
  return h;
}

// The blob's fields and record layout (no data yet) from the header's field lists.
Result<pcl::PCLPointCloud2> PcdLayout(const PcdHeader& h, const PcdError& bad) {
  pcl::PCLPointCloud2 blob;
  std::uint64_t step = 0, values = 0;
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    std::uint64_t size = 0, count = 1;
    if (!ParsePositive(h.sizes[i], size) || h.types[i].size() != 1) {
      return bad("field '" + h.fields[i] + "': bad SIZE or TYPE");
    }
    if (!h.counts.empty() && !ParsePositive(h.counts[i], count)) return bad("field '" + h.fields[i] + "': bad COUNT");
    const std::uint8_t datatype = PcdDatatype(h.types[i][0], size);
    if (datatype == 0) return bad("field '" + h.fields[i] + "': TYPE " + h.types[i] + " with SIZE " + h.sizes[i]);
    if (count > kMaxPcdValuesPerPoint || values + count > kMaxPcdValuesPerPoint) return bad("too many values per point");
    pcl::PCLPointField field;
    field.name = h.fields[i];
    field.offset = static_cast<std::uint32_t>(step);
    field.datatype = datatype;
    field.count = static_cast<std::uint32_t>(count);
    blob.fields.push_back(field);
    step += size * count;
    values += count;
  }
  blob.width = static_cast<std::uint32_t>(h.width);
  blob.height = static_cast<std::uint32_t>(h.height);
  blob.point_step = static_cast<std::uint32_t>(step);
  blob.row_step = static_cast<std::uint32_t>(step * h.width);
  blob.is_dense = false;
  return blob;
}

std::uint64_t ValuesPerPoint(const pcl::PCLPointCloud2& blob) {
  std::uint64_t values = 0;
  for (const auto& field : blob.fields) values += field.count;
  return values;
}

// A binary_compressed body: its 8-byte block header, read once.
struct CompressedBlock {
  std::uint32_t compressed = 0;  // bytes of LZF data after the header
  std::uint32_t raw = 0;         // bytes once decompressed
};

// The block header, checked against the file and the layout before anything is allocated.
Result<CompressedBlock> ReadCompressedBlock(std::string_view body, std::uint64_t raw_expected, const PcdError& bad) {
  CompressedBlock block;
  if (body.size() < 8) return bad("truncated compressed data");
  std::memcpy(&block.compressed, body.data(), 4);
  std::memcpy(&block.raw, body.data() + 4, 4);
  if (block.compressed > body.size() - 8) return bad("the compressed block is longer than the file");
  if (block.raw != raw_expected) return bad("the compressed block does not hold WIDTH x HEIGHT points");
  // LZF's longest back reference writes 264 bytes from 3, so no block expands more than 88-fold:
  // a larger claim is garbage, refused before allocating (a 1000x bound let a 4 MB file
  // zero-fill two 4 GB buffers before the decompression failed).
  if (block.raw > 88 * std::uint64_t{block.compressed} + 264) return bad("the compressed block claims too much data");
  return block;
}

Status DecodeCompressed(std::string_view body, const CompressedBlock& block, pcl::PCLPointCloud2& blob,
                        const PcdError& bad) {
  std::vector<std::uint8_t> fieldwise(blob.data.size());
  if (!LzfDecompress(reinterpret_cast<const std::uint8_t*>(body.data()) + 8, block.compressed, fieldwise.data(),
                     fieldwise.size())) {
    return bad("corrupt compressed data");
  }
  // Stored field by field (all points' x, then all y, ...): interleave into records.
  const std::uint64_t points = std::uint64_t{blob.width} * blob.height;
  std::size_t from = 0;
  for (const auto& field : blob.fields) {
    const std::size_t bytes_per = DatatypeSize(field.datatype) * field.count;
    for (std::uint64_t i = 0; i < points; ++i, from += bytes_per) {
      std::memcpy(blob.data.data() + i * blob.point_step + field.offset, fieldwise.data() + from, bytes_per);
    }
  }
  return {};
}

Status DecodeAscii(std::string_view body, pcl::PCLPointCloud2& blob, const PcdError& bad) {
  const char* c = body.data();
  const char* const end = body.data() + body.size();
  const std::uint64_t points = std::uint64_t{blob.width} * blob.height;
  for (std::uint64_t i = 0; i < points; ++i) {
    for (const auto& field : blob.fields) {
      const std::size_t size = DatatypeSize(field.datatype);
      for (std::uint32_t k = 0; k < field.count; ++k) {
        while (c < end && std::isspace(static_cast<unsigned char>(*c))) ++c;
        const char* token = c;
        while (c < end && !std::isspace(static_cast<unsigned char>(*c))) ++c;
        if (token == c) return bad("the data holds fewer values than WIDTH x HEIGHT points need");
        const std::string text(token, c);
        char* parsed = nullptr;
        const double v = std::strtod(text.c_str(), &parsed);
        std::uint8_t* dst = blob.data.data() + i * blob.point_step + field.offset + k * size;
        if (parsed != text.c_str() + text.size() || !StoreAs(dst, field.datatype, v)) {
          return bad("point " + std::to_string(i) + ": '" + text + "' is not a valid " + field.name + " value");
        }
      }
    }
  }
  return {};
}

Result<pcl::PCLPointCloud2> ParsePcd(const std::filesystem::path& path) {
  auto read = ReadFileBytes(path);
  if (!read) return std::unexpected(read.error());
  const std::string_view bytes = *read;
  const PcdError bad = [&](const std::string& what) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad PCD file: " + what);
  };
  Result<PcdHeader> header = ParsePcdHeader(bytes, bad);
  if (!header) return std::unexpected(header.error());
  Result<pcl::PCLPointCloud2> blob = PcdLayout(*header, bad);
  if (!blob) return std::unexpected(blob.error());
  const std::string_view body = bytes.substr(std::min(header->body_offset, bytes.size()));
  const std::uint64_t points = header->points, step = blob->point_step;
  // Every encoding needs at least a byte per point and value: bound the allocation by the file.
  const std::uint64_t least = header->encoding == PcdEncoding::kBinary  ? step
                              : header->encoding == PcdEncoding::kAscii ? 2 * ValuesPerPoint(*blob)
                                                                        : 0;
  if (least > 0 && points > body.size() / least) {
    return bad("declares " + std::to_string(points) + " points, the data holds fewer (" +
               std::to_string(body.size()) + " bytes)");
  }
  std::optional<CompressedBlock> block;
  if (header->encoding == PcdEncoding::kCompressed) {
    Result<CompressedBlock> read_block = ReadCompressedBlock(body, points * step, bad);
    if (!read_block) return std::unexpected(read_block.error());
    block = *read_block;
  }
  blob->data.resize(points * step);
  Status decoded;
  switch (header->encoding) {
    case PcdEncoding::kBinary: std::memcpy(blob->data.data(), body.data(), blob->data.size()); break;
    case PcdEncoding::kCompressed: decoded = DecodeCompressed(body, *block, *blob, bad); break;
    case PcdEncoding::kAscii: decoded = DecodeAscii(body, *blob, bad); break;
  }
  if (!decoded) return std::unexpected(decoded.error());
  return blob;
}

}  // namespace

Result<Cloud> ReadPcd(const std::filesystem::path& path) {
  auto blob = ParsePcd(path);
  if (!blob) return std::unexpected(blob.error());
  return FromBlob(path, *blob);
}

}  // namespace gsh::io_detail
