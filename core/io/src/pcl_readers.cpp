// PCD and PLY through PCL's io module. PCL reports many problems only on stderr or by returning
// partial data, so every result is checked here against its own header.
#include <cstring>
#include <fstream>
#include <optional>

#include <pcl/PCLPointCloud2.h>
#include <pcl/PolygonMesh.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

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

// PCL's PCDReader::read trusts the header and crashes on some garbage, so the header is read
// first and checked against the file's size before the body is read.
Status CheckPcdHeader(const std::filesystem::path& path, pcl::PCDReader& reader) {
  pcl::PCLPointCloud2 header;
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0;
  int data_type = -1;
  unsigned int data_index = 0;
  int status = -1;
  try {
    status = reader.readHeader(path.string(), header, origin, orientation, version, data_type, data_index);
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad PCD header (" + e.what() + ")");
  }
  const auto bad = [&](const std::string& what) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": bad PCD header: " + what);
  };
  if (status < 0) return bad("not a PCD header, or its fields do not agree");
  if (header.fields.empty() || header.point_step == 0) return bad("no fields");
  for (const auto& field : header.fields) {
    const std::size_t size = DatatypeSize(field.datatype);
    if (size == 0 || field.count == 0) return bad("field '" + field.name + "' has no valid TYPE/SIZE/COUNT");
    if (field.offset + size * field.count > header.point_step) return bad("field sizes exceed the point size");
  }
  const std::uint64_t points = static_cast<std::uint64_t>(header.width) * header.height;
  std::error_code ec;
  const std::uint64_t file_size = std::filesystem::file_size(path, ec);
  if (ec || data_index > file_size) return bad("no data section");
  const std::uint64_t body = file_size - data_index;
  if (points == 0) return bad("declares no points");
  switch (data_type) {
    case 0:  // ascii: at least two bytes ("0\n") per point
      if (body < points * 2) return bad("declares " + std::to_string(points) + " points, the data holds fewer");
      break;
    case 1:  // binary
      if (body < points * header.point_step) {
        return bad("declares " + std::to_string(points) + " points, the data holds " +
                   std::to_string(body / header.point_step));
      }
      break;
    case 2: {  // binary_compressed: two uint32 sizes, then the LZF block
      std::ifstream in(path, std::ios::binary);
      std::uint32_t sizes[2] = {0, 0};
      in.seekg(static_cast<std::streamoff>(data_index));
      if (body < 8 || !in.read(reinterpret_cast<char*>(sizes), sizeof(sizes))) return bad("truncated compressed data");
      if (sizes[0] > body - 8) return bad("the compressed block is longer than the file");
      if (sizes[1] != points * header.point_step) return bad("the compressed block does not match the point count");
      break;
    }
    default: return bad("unknown DATA type");
  }
  return {};
}

}  // namespace

Result<Cloud> ReadPcd(const std::filesystem::path& path) {
  pcl::PCLPointCloud2 blob;
  pcl::PCDReader reader;
  // Our own reading of the counts first: PCL's readHeader already allocates what they declare.
  if (auto counts = CheckPcdCounts(path); !counts) return std::unexpected(counts.error());
  if (auto ok = CheckPcdHeader(path, reader); !ok) return std::unexpected(ok.error());
  int status = -1;
  try {
    Eigen::Vector4f origin;
    Eigen::Quaternionf orientation;
    int version = 0;
    status = reader.read(path.string(), blob, origin, orientation, version);
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": not a valid PCD file (" + e.what() + ")");
  }
  if (status < 0) {
    return MakeError(ErrorCode::kDataLoss,
                     Describe(path) + ": not a valid PCD file (PCL reader error " + std::to_string(status) +
                         "; truncated, garbage or a header whose counts do not match the data)");
  }
  return FromBlob(path, blob);
}

Result<Geometry> ReadPly(const std::filesystem::path& path) {
  if (auto counts = CheckPlyCounts(path); !counts) return std::unexpected(counts.error());
  pcl::PolygonMesh mesh;
  pcl::PLYReader reader;
  int status = -1;
  try {
    status = reader.read(path.string(), mesh);
  } catch (const std::exception& e) {
    return MakeError(ErrorCode::kDataLoss, Describe(path) + ": not a valid PLY file (" + e.what() + ")");
  }
  if (status < 0) {
    return MakeError(ErrorCode::kDataLoss,
                     Describe(path) + ": not a valid PLY file (truncated, garbage or wrong element counts)");
  }
  auto cloud = FromBlob(path, mesh.cloud);
  if (!cloud) return std::unexpected(cloud.error());
  Geometry out;
  out.vertices = std::move(*cloud);
  const auto n = static_cast<std::int64_t>(out.vertices.size());
  for (const auto& polygon : mesh.polygons) {
    const auto& v = polygon.vertices;
    for (auto index : v) {
      if (static_cast<std::int64_t>(index) < 0 || static_cast<std::int64_t>(index) >= n) {  // index_t is signed
        return MakeError(ErrorCode::kDataLoss, Describe(path) + ": a face refers to vertex " +
                                                   std::to_string(index) + " of " + std::to_string(n));
      }
    }
    for (std::size_t k = 2; k < v.size(); ++k) {  // fan triangulation of polygons
      out.triangles.push_back({static_cast<int>(v[0]), static_cast<int>(v[k - 1]), static_cast<int>(v[k])});
    }
  }
  return out;
}

}  // namespace gsh::io_detail
