#pragma once
// Private to core/src: the stages' entry points for a cloud that the pipeline has checked once,
// at its entry, and for parameters it has validated once. The public functions (features.h,
// surface.h, baselines.h) check their own input and validate their own parameters, then call
// these; the pipeline calls these directly, so that a request's cloud is checked for finiteness,
// magnitude and degeneracy once (not by every stage), converted to PCL once and indexed by one
// kd-tree (SearchSpace) shared by the spacing, normals, local descriptors and triangulation.
//
// What "checked" means here: finite coordinates no larger than kMaxCoordinate in magnitude
// (max_abs is the largest), at least kMinStagePoints points, not all identical, not collinear;
// a spacing passed in has passed CheckSpacing; normals passed in are finite unit vectors. A
// subset of a checked cloud keeps its finiteness and magnitude, not its geometry: the pipeline
// checks the budgeted cloud's geometry again (CheckObjectGeometry, pcl_convert.h).

#include <span>
#include <vector>

#include "gsh/baselines.h"
#include "gsh/cloud.h"
#include "gsh/descriptor_matrix.h"
#include "gsh/error.h"
#include "gsh/features.h"
#include "gsh/surface.h"
#include "pcl_convert.h"

namespace gsh::internal {

// EstimatePointSpacing; search (or nullptr) serves when it indexes exactly these points.
Result<float> PointSpacingOf(const Cloud& cloud, float max_abs, const SpacingParams& params, SearchSpace* search);
// EstimateLocalScale under LocalScale::kObjectExtent.
Result<float> ObjectScaleOf(const Cloud& cloud, float max_abs, const SpacingParams& params);
// search indexes `cloud`'s points (its normals are not read).
Result<Cloud> NormalsOf(const Cloud& cloud, float spacing, const NormalParams& params, SearchSpace& search);
// search indexes with_normals' points and holds its normals (SearchSpace::SetNormals).
Result<DescriptorMatrix> FpfhOf(const Cloud& with_normals, float spacing, const FpfhParams& params,
                                SearchSpace& search);
Result<DescriptorMatrix> RsdOf(const Cloud& with_normals, float spacing, const RsdParams& params, SearchSpace& search);
// search as for FpfhOf; used when its points are distinct, otherwise GP3 gets its own tree.
Result<Triangulation> TriangulateOn(const Cloud& with_normals, float spacing, const SurfaceParams& params,
                                    SearchSpace& search);
Result<ConnectedSurface> SurfaceGraphOf(const Cloud& cloud, std::span<const std::array<int, 3>> triangles,
                                        const SurfaceGraphParams& params);
// The baselines on a checked cloud whose centroid and radius are known (CheckObjectCloud).
Result<std::vector<float>> VfhOf(const Cloud& with_normals, const ObjectGeometry& geometry, const VfhParams& params);
Result<std::vector<float>> EsfOf(const Cloud& cloud, const ObjectGeometry& geometry, const EsfParams& params);
// GFPFH of a checked cloud whose labels (one per point, in [0, num_classes)) come from the codebook.
Result<std::vector<float>> GfpfhOf(const Cloud& cloud, const ObjectGeometry& geometry, std::span<const int> labels,
                                   int num_classes, const GfpfhParams& params);


}  // namespace gsh::internal
