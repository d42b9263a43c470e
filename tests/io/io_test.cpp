// Reading every supported format from small committed fixtures.
#include "gsh/io.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <cmath>
#include <string>
#include <utility>

#include <gtest/gtest.h>
#include <pcl/PolygonMesh.h>
#include <pcl/conversions.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>

#include "io/test_files.h"

namespace gsh {
namespace {

using testing::FixturePath;
using testing::ReadBytes;
using testing::TempDir;

bool AllFinite(const Cloud& cloud) {
  for (const auto& p : cloud.points) {
    if (!p.allFinite()) return false;
  }
  return true;
}

TEST(FileKind, ByExtensionCaseInsensitive) {
  EXPECT_EQ(FileKindFromPath("a/b.PCD"), FileKind::kPcd);
  EXPECT_EQ(FileKindFromPath("x.Obj"), FileKind::kObj);
  EXPECT_EQ(FileKindFromPath("x.xyzn"), FileKind::kXyzn);
  EXPECT_EQ(FileKindFromPath("x.txt"), FileKind::kXyz);
  EXPECT_EQ(FileKindFromPath("x.gltf"), FileKind::kUnknown);
  EXPECT_EQ(FileKindFromPath("noext"), FileKind::kUnknown);
  EXPECT_TRUE(IsSupportedFile("m.stl"));
  EXPECT_FALSE(IsSupportedFile("m.stl.gz"));
}

TEST(LoadMesh, ObjQuadsWithDoubleSlashFaces) {
  auto mesh = LoadMesh(FixturePath("cube_quads.obj"));
  ASSERT_TRUE(mesh) << mesh.error().message;
  EXPECT_EQ(mesh->triangles.size(), 12u);  // 6 quads, triangulated
}

TEST(LoadMesh, ObjNegativeIndicesAndFullFaceSyntax) {
  auto mesh = LoadMesh(FixturePath("tetra_negative.obj"));
  ASSERT_TRUE(mesh) << mesh.error().message;
  ASSERT_EQ(mesh->triangles.size(), 4u);
  // The first face is "f -4 -2 -3", i.e. vertices (0,0,0), (0,1,0), (1,0,0).
  const auto& t = mesh->triangles[0];
  EXPECT_EQ(mesh->vertices[static_cast<std::size_t>(t[0])], Eigen::Vector3f(0, 0, 0));
  EXPECT_EQ(mesh->vertices[static_cast<std::size_t>(t[1])], Eigen::Vector3f(0, 1, 0));
  EXPECT_EQ(mesh->vertices[static_cast<std::size_t>(t[2])], Eigen::Vector3f(1, 0, 0));
}

TEST(LoadMesh, OffAsciiStlBinaryStlPlyMesh) {
  for (const char* name : {"cube.off", "cube_mesh_ascii.ply"}) {
    auto mesh = LoadMesh(FixturePath(name));
    ASSERT_TRUE(mesh) << name << ": " << mesh.error().message;
    EXPECT_EQ(mesh->triangles.size(), 12u) << name;
  }
  for (const char* name : {"tetra_ascii.stl", "tetra_binary.stl"}) {
    auto mesh = LoadMesh(FixturePath(name));
    ASSERT_TRUE(mesh) << name << ": " << mesh.error().message;
    EXPECT_EQ(mesh->triangles.size(), 4u) << name;
  }
}

// One tetrahedron in each of the OFF dialects the reader accepts: every one gives the same mesh.
// The tetrahedron (0,0,0) (1,0,0) (0,1,0) (0,0,1) with faces 021 013 032 123, as the dialect
// tests below write it.
void ExpectTetrahedron(const std::filesystem::path& path, const char* name) {
  auto mesh = LoadMesh(path);
  ASSERT_TRUE(mesh) << name << ": " << mesh.error().message;
  ASSERT_EQ(mesh->vertices.size(), 4u) << name;
  EXPECT_EQ(mesh->vertices[1], Eigen::Vector3f(1, 0, 0)) << name;
  EXPECT_EQ(mesh->vertices[2], Eigen::Vector3f(0, 1, 0)) << name;
  EXPECT_EQ(mesh->vertices[3], Eigen::Vector3f(0, 0, 1)) << name;
  ASSERT_EQ(mesh->triangles.size(), 4u) << name;
  EXPECT_EQ(mesh->triangles[1], (std::array<int, 3>{0, 1, 3})) << name;
}

TEST(LoadMesh, OffKeywordVariantsAllReadTheSameTetrahedron) {
  const std::string faces = "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  const std::string plain = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  const std::pair<const char*, std::string> variants[] = {
      {"plain", "OFF\n4 4 6\n" + plain + faces},
      {"no keyword", "4 4 6\n" + plain + faces},
      {"counts on the keyword line", "OFF 4 4 6\n" + plain + faces},
      {"count glued to the keyword", "OFF4 4\n" + plain + faces},
      {"comments, blank lines, CRLF", "# made by hand\r\nOFF\r\n\r\n4 4 6 # counts\r\n" + plain + "# faces\n" + faces},
      {"COFF, vertex and face colours", "COFF\n4 4 6\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n"
                                        "0 0 1 9 9 9 255\n3 0 2 1 1 0 0\n3 0 1 3 0.5 0.5 0.5 1\n3 0 3 2\n3 1 2 3 7\n"},
      {"NOFF", "NOFF\n4 4 6\n0 0 0 0 0 -1\n1 0 0 1 0 0\n0 1 0 0 1 0\n0 0 1 0 0 1\n" + faces},
      {"4OFF, homogeneous", "4OFF\n4 4 6\n0 0 0 1\n2 0 0 2\n0 0.5 0 0.5\n0 0 -3 -3\n" + faces},
      {"nOFF of dimension 3", "nOFF\n3\n4 4 6\n" + plain + faces},
      {"STCNOFF", "STCNOFF\n4 4 6\n0 0 0 0 0 -1 1 0 0 0 0\n1 0 0 1 0 0 1 0 0 1 0\n0 1 0 0 1 0 1 0 0 0 1\n"
                  "0 0 1 0 0 1 1 0 0 1 1\n" + faces},
  };
  TempDir dir;
  for (const auto& [name, text] : variants) ExpectTetrahedron(dir.Write("tetra.off", text), name);
}

// Binary PLY bytes: each value written as `type` in the given byte order.
class PlyBytes {
 public:
  explicit PlyBytes(bool big_endian) : big_(big_endian) {}
  template <typename T>
  PlyBytes& Put(T value) {
    char raw[sizeof(T)];
    std::memcpy(raw, &value, sizeof(T));
    if (big_) std::reverse(raw, raw + sizeof(T));  // every host we build for is little-endian
    bytes_.append(raw, sizeof(T));
    return *this;
  }
  const std::string& str() const { return bytes_; }

 private:
  bool big_;
  std::string bytes_;
};

TEST(LoadMesh, PlyDialectsAllReadTheSameTetrahedron) {
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const std::string plain = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  const std::string faces = "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  const std::string face_header = "element face 4\nproperty list uchar int vertex_indices\n";
  const auto binary = [&](bool big, const std::string& format) {
    std::string header = "ply\nformat " + format + " 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
                         "property double z\nproperty uchar red\nelement face 4\n"
                         "property list uint ushort vertex_indices\nproperty float quality\nend_header\n";
    PlyBytes body(big);
    const double v[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (const auto& p : v) body.Put(p[0]).Put(p[1]).Put(p[2]).Put(std::uint8_t{200});
    const std::uint16_t f[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
    for (const auto& t : f) body.Put(std::uint32_t{3}).Put(t[0]).Put(t[1]).Put(t[2]).Put(0.5f);
    return header + body.str();
  };
  const std::pair<const char*, std::string> variants[] = {
      {"ascii", "ply\nformat ascii 1.0\nelement vertex 4\n" + xyz + face_header + "end_header\n" + plain + faces},
      {"comments, obj_info, CRLF, values over lines",
       "ply\r\ncomment made by hand\r\nobj_info a tetrahedron\r\nformat ascii 1.0\r\nelement vertex 4\r\n" + xyz +
           face_header + "end_header\r\n0 0 0\r\n1 0\n0\n0 1 0 0 0 1\r\n" + faces},
      {"colours, normals, a vertex list, vertex_index, an edge element",
       "ply\nformat ascii 1.0\nelement vertex 4\n" + xyz +
           "property float nx\nproperty float ny\nproperty float nz\nproperty uchar red\n"
           "property list uchar float extra\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n"
           "element face 4\nproperty list uchar int vertex_index\nend_header\n"
           "0 0 0 0 0 -1 9 0\n1 0 0 1 0 0 9 2 5 5\n0 1 0 0 1 0 9 1 5\n0 0 1 0 0 1 9 0\n0 1\n" + faces},
      {"faces before vertices", "ply\nformat ascii 1.0\n" + face_header + "element vertex 4\n" + xyz +
                                    "end_header\n" + faces + plain},
      {"binary little-endian, double coordinates, ushort indices", binary(false, "binary_little_endian")},
      {"binary big-endian", binary(true, "binary_big_endian")},
  };
  TempDir dir;
  for (const auto& [name, text] : variants) ExpectTetrahedron(dir.Write("tetra.ply", text), name);

  // Normals, when all three are there, reach the cloud of a point file.
  const auto points = dir.Write("points.ply", "ply\nformat ascii 1.0\nelement vertex 2\n" + xyz +
                                                  "property float normal_x\nproperty float normal_y\n"
                                                  "property float normal_z\nend_header\n0 0 0 0 0 1\n1 0 0 0 1 0\n");
  auto cloud = LoadCloud(points);
  ASSERT_TRUE(cloud) << cloud.error().message;
  ASSERT_TRUE(cloud->HasNormals());
  EXPECT_EQ(cloud->normals[1], Eigen::Vector3f(0, 1, 0));
  // Polygons become fans; faces of 1 or 2 corners add nothing.
  const auto polygons = dir.Write("square.ply", "ply\nformat ascii 1.0\nelement vertex 4\n" + xyz +
                                                    "element face 3\nproperty list uchar int vertex_indices\n"
                                                    "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n2 0 1\n1 3\n");
  auto square = LoadMesh(polygons);
  ASSERT_TRUE(square) << square.error().message;
  ASSERT_EQ(square->triangles.size(), 2u);
  EXPECT_EQ(square->triangles[1], (std::array<int, 3>{0, 2, 3}));
}

// PCL's writer adds a camera element and, for organised clouds, a range_grid element of lists.
TEST(LoadCloud, PlyFilesWrittenByPclReadBack) {
  TempDir dir;
  pcl::PointCloud<pcl::PointNormal> source;
  for (int i = 0; i < 20; ++i) {
    const auto f = static_cast<float>(i);
    source.push_back(testing::MakePointNormal(f, -0.25f * f, 2.0f, 0.0f, 1.0f, 0.0f));
  }
  source.width = 5;  // organised, 5 x 4
  source.height = 4;
  for (const bool binary : {false, true}) {
    for (const bool camera : {false, true}) {
      const auto path = dir.path() / ("pcl_" + std::to_string(binary) + std::to_string(camera) + ".ply");
      pcl::PLYWriter writer;
      ASSERT_EQ(writer.write(path.string(), source, binary, camera), 0);
      auto cloud = LoadCloud(path);
      ASSERT_TRUE(cloud) << path << ": " << cloud.error().message;
      ASSERT_EQ(cloud->size(), 20u) << path;
      ASSERT_TRUE(cloud->HasNormals()) << path;
      EXPECT_EQ(cloud->points[13], Eigen::Vector3f(13.0f, -3.25f, 2.0f)) << path;
      EXPECT_EQ(cloud->normals[13], Eigen::Vector3f(0.0f, 1.0f, 0.0f)) << path;
    }
  }
  // A mesh: a unit square as two triangles.
  pcl::PointCloud<pcl::PointXYZ> corners;
  for (const auto& [x, y] : {std::pair{0.0f, 0.0f}, {1.0f, 0.0f}, {1.0f, 1.0f}, {0.0f, 1.0f}}) {
    corners.push_back(pcl::PointXYZ(x, y, 0.0f));
  }
  pcl::PolygonMesh mesh;
  pcl::toPCLPointCloud2(corners, mesh.cloud);
  mesh.polygons.resize(2);
  mesh.polygons[0].vertices = {0, 1, 2};
  mesh.polygons[1].vertices = {0, 2, 3};
  for (const bool binary : {false, true}) {
    const auto path = dir.path() / (binary ? "square_binary.ply" : "square_ascii.ply");
    ASSERT_EQ(binary ? pcl::io::savePLYFileBinary(path.string(), mesh) : pcl::io::savePLYFile(path.string(), mesh), 0);
    auto read = LoadMesh(path);
    ASSERT_TRUE(read) << path << ": " << read.error().message;
    ASSERT_EQ(read->vertices.size(), 4u) << path;
    EXPECT_EQ(read->vertices[2], Eigen::Vector3f(1, 1, 0)) << path;
    ASSERT_EQ(read->triangles.size(), 2u) << path;
    EXPECT_EQ(read->triangles[1], (std::array<int, 3>{0, 2, 3})) << path;
  }
}

TEST(LoadMesh, OffPolygonsBecomeFansAndPointsOrEdgesAddNoSurface) {
  TempDir dir;
  const auto path = dir.Write("pentagon.off",
                              "OFF\n5 3 0\n0 0 0\n2 0 0\n3 1 0\n1 2 0\n-1 1 0\n5 0 1 2 3 4\n2 0 1\n1 4\n");
  auto mesh = LoadMesh(path);
  ASSERT_TRUE(mesh) << mesh.error().message;
  ASSERT_EQ(mesh->triangles.size(), 3u);
  EXPECT_EQ(mesh->triangles[0], (std::array<int, 3>{0, 1, 2}));
  EXPECT_EQ(mesh->triangles[2], (std::array<int, 3>{0, 3, 4}));
  // A file of bare vertices is a cloud, not a mesh.
  const auto points = dir.Write("points.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n");
  EXPECT_FALSE(LoadMesh(points));
  auto cloud = LoadCloud(points);
  ASSERT_TRUE(cloud) << cloud.error().message;
  EXPECT_EQ(cloud->size(), 3u);
}

TEST(LoadMesh, ObjForwardReferencesContinuationsAndIgnoredStatements) {
  TempDir dir;
  const auto path = dir.Write("square.obj",
                              "mtllib m.mtl\no square\ng side\nusemtl red\ns 1\nvn 0 0 1\nvt 0 0\n"
                              "f 1//1 2//1 \\\n  3//1 4//1\n"  // refers to vertices defined below
                              "v 0 0 0\nv 1 0 0 0.5 0.5 0.5\nv 1 1 0\nv +0 1 0\nl 1 2\np 3\n");
  auto mesh = LoadMesh(path);
  ASSERT_TRUE(mesh) << mesh.error().message;
  ASSERT_EQ(mesh->vertices.size(), 4u);
  EXPECT_EQ(mesh->vertices[3], Eigen::Vector3f(0, 1, 0));
  ASSERT_EQ(mesh->triangles.size(), 2u);
  EXPECT_EQ(mesh->triangles[1], (std::array<int, 3>{0, 2, 3}));
  // Only vertices: a cloud.
  const auto points = dir.Write("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n");
  EXPECT_FALSE(LoadMesh(points));
  auto cloud = LoadCloud(points);
  ASSERT_TRUE(cloud) << cloud.error().message;
  EXPECT_EQ(cloud->size(), 3u);
}

TEST(LoadMesh, StlBinaryUnderASolidHeaderAndAsciiPolygonFacets) {
  TempDir dir;
  // Some exporters begin binary files with "solid": the size, matching the count, decides.
  std::string binary = ReadBytes(FixturePath("tetra_binary.stl"));
  binary.replace(0, 5, "solid");
  auto mesh = LoadMesh(dir.Write("solid_binary.stl", binary));
  ASSERT_TRUE(mesh) << mesh.error().message;
  EXPECT_EQ(mesh->triangles.size(), 4u);
  auto ascii = LoadMesh(FixturePath("tetra_ascii.stl"));
  ASSERT_TRUE(ascii) << ascii.error().message;
  ASSERT_EQ(ascii->vertices.size(), mesh->vertices.size());
  for (std::size_t i = 0; i < ascii->vertices.size(); ++i) {
    EXPECT_TRUE(ascii->vertices[i].isApprox(mesh->vertices[i], 1e-6f)) << i;
  }
  const auto quad = dir.Write("quad.stl",
                              "solid q\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 1 1 0\n"
                              "vertex 0 1 0\nendloop\nendfacet\nendsolid q\n");
  auto fan = LoadMesh(quad);
  ASSERT_TRUE(fan) << fan.error().message;
  EXPECT_EQ(fan->triangles.size(), 2u);
}

TEST(LoadMesh, RejectsPointFormatsAndFacelessPly) {
  EXPECT_FALSE(LoadMesh(FixturePath("points.xyz")));
  auto faceless = LoadMesh(FixturePath("points_normals_binary.ply"));
  ASSERT_FALSE(faceless);
  EXPECT_NE(faceless.error().message.find("no faces"), std::string::npos);
}

TEST(LoadCloud, MeshesAreSampledToTheRequestedCountOnTheSurface) {
  LoadParams params;
  params.sampling.num_points = 500;
  for (const char* name : {"cube_quads.obj", "cube.off", "cube_mesh_ascii.ply"}) {
    auto cloud = LoadCloud(FixturePath(name), params);
    ASSERT_TRUE(cloud) << name << ": " << cloud.error().message;
    ASSERT_EQ(cloud->size(), 500u) << name;
    ASSERT_TRUE(cloud->HasNormals());
    for (const auto& p : cloud->points) {
      // On the unit cube's surface: inside [0,1]^3 with one coordinate at 0 or 1.
      ASSERT_TRUE((p.array() >= -1e-6f).all() && (p.array() <= 1 + 1e-6f).all());
      const float to_face = std::min((p.array()).abs().minCoeff(), (p.array() - 1).abs().minCoeff());
      ASSERT_LT(to_face, 1e-5f);
    }
  }
}

TEST(LoadCloud, SameFileSameSeedSameCloud) {
  LoadParams params;
  params.sampling.num_points = 300;
  params.sampling.seed = 42;
  auto a = LoadCloud(FixturePath("tetra_binary.stl"), params);
  auto b = LoadCloud(FixturePath("tetra_binary.stl"), params);
  params.sampling.seed = 43;
  auto c = LoadCloud(FixturePath("tetra_binary.stl"), params);
  ASSERT_TRUE(a && b && c);
  EXPECT_EQ(a->points, b->points);
  EXPECT_NE(a->points, c->points);
}

TEST(LoadCloud, PcdOrganisedDropsNanAndToleratesRgb) {
  auto cloud = LoadCloud(FixturePath("organised_nan.pcd"));
  ASSERT_TRUE(cloud) << cloud.error().message;
  EXPECT_EQ(cloud->size(), 8u);  // 12 cells, 4 of them NaN
  EXPECT_TRUE(AllFinite(*cloud));
  EXPECT_FALSE(cloud->HasNormals());
}

TEST(LoadCloud, PcdBinaryKeepsNormals) {
  auto cloud = LoadCloud(FixturePath("normals_binary.pcd"));
  ASSERT_TRUE(cloud) << cloud.error().message;
  ASSERT_EQ(cloud->size(), 20u);
  ASSERT_TRUE(cloud->HasNormals());
  EXPECT_NEAR(cloud->points[3].z(), 0.3f, 1e-6f);
  EXPECT_NEAR(cloud->normals[3].x(), std::cos(0.9f), 1e-6f);
}

TEST(LoadCloud, PlyPointsKeepNormals) {
  auto cloud = LoadCloud(FixturePath("points_normals_binary.ply"));
  ASSERT_TRUE(cloud) << cloud.error().message;
  ASSERT_EQ(cloud->size(), 20u);
  ASSERT_TRUE(cloud->HasNormals());
  EXPECT_NEAR(cloud->normals[5].y(), std::sin(1.5f), 1e-6f);
}

TEST(LoadCloud, PlainTextXyzAndXyzn) {
  auto xyz = LoadCloud(FixturePath("points.xyz"));
  ASSERT_TRUE(xyz) << xyz.error().message;
  EXPECT_EQ(xyz->size(), 20u);
  EXPECT_FALSE(xyz->HasNormals());
  auto xyzn = LoadCloud(FixturePath("points.xyzn"));
  ASSERT_TRUE(xyzn) << xyzn.error().message;
  EXPECT_EQ(xyzn->size(), 20u);
  EXPECT_TRUE(xyzn->HasNormals());
  EXPECT_EQ(xyz->points, xyzn->points);
}

TEST(IsMeshFile, TellsMeshesFromPointFiles) {
  EXPECT_TRUE(*IsMeshFile(FixturePath("cube.off")));
  EXPECT_TRUE(*IsMeshFile(FixturePath("cube_mesh_ascii.ply")));
  EXPECT_FALSE(*IsMeshFile(FixturePath("points_normals_binary.ply")));
  EXPECT_FALSE(*IsMeshFile(FixturePath("organised_nan.pcd")));
  EXPECT_FALSE(IsMeshFile("x.unknown"));
}

}  // namespace
}  // namespace gsh
