// Real views on which the pipeline once failed, read from tests/fixtures/pipeline: each must now
// go through every stage of the GSH path.
#include <filesystem>

#include <gtest/gtest.h>

#include "gsh/io.h"
#include "gsh/pipeline.h"
#include "gsh/surface.h"

namespace gsh {
namespace {

const std::filesystem::path kFixtures = std::filesystem::path(GSH_FIXTURES_DIR) / "pipeline";

// A view with holes on which PCL's greedy projection triangulation closes a triangle on a vertex
// it already holds: the surface graph refused the triangle, and with it the whole request
// (INVALID_ARGUMENT for a valid cloud). Such triangles are now left out and counted.
TEST(RealViews, AViewWhoseTriangulationRepeatsAVertexGetsItsSurface) {
  Result<Cloud> view = LoadCloud(kFixtures / "degenerate_triangle_view.pcd");
  ASSERT_TRUE(view) << view.error().message;
  ASSERT_EQ(view->size(), 2365u);
  const DescriptorKind kinds[] = {DescriptorKind::kGsh};
  const PipelineParams params;
  Result<PreparedCloud> prepared = PrepareCloud(*view, kinds, params);
  ASSERT_TRUE(prepared) << prepared.error().message;
  EXPECT_TRUE(prepared->has_surface);
  EXPECT_GT(prepared->surface.diagnostics.triangles, 0);
  Result<Triangulation> triangulation = Triangulate(prepared->cloud, prepared->spacing, params.surface);
  ASSERT_TRUE(triangulation) << triangulation.error().message;
  EXPECT_GT(triangulation->degenerate_triangles, 0) << "the fixture no longer shows GP3's repeated vertex";
  for (const auto& t : triangulation->triangles) {
    EXPECT_TRUE(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
  }
}

}  // namespace
}  // namespace gsh
