#pragma once
// Local surface characteristics (paper Sec. IV, step 1): point spacing, normals, FPFH, RSD.
//
// Every radius is a multiple of the cloud's point spacing, so a stage sees the same
// neighbourhoods whatever the object's scale or units. All stages are single-threaded and
// deterministic; PCL stays inside the .cpp files.

#include <cstddef>

#include <Eigen/Core>

#include "gsh/cloud.h"
#include "gsh/descriptor_matrix.h"
#include "gsh/error.h"

namespace gsh {

// Limits of the inputs every PCL-backed stage accepts (beyond them it returns an error).
inline constexpr std::size_t kMinStagePoints = 4;  // fewer points span no surface patch
inline constexpr float kMaxCoordinate = 1e15f;     // |x|,|y|,|z| cap: sums of squared spans stay < 1e31 << FLT_MAX
inline constexpr float kMinSpacing = 1e-15f;       // squared spacing stays far above FLT_MIN (1.2e-38)
// The spacing must exceed this fraction of the largest |coordinate|: float steps there are then
// under 1% of a spacing. A cloud far from the origin should be centred first (gsh::Centre).
inline constexpr float kMinSpacingToCoordinate = 1e-5f;

// What every radius of the local stages is a multiple of ("the scale").
enum class LocalScale {
  // The median point spacing (EstimatePointSpacing). Radii then cover a fixed number of points,
  // so they shrink on denser clouds: a partial view at a sensor's density and a complete
  // training cloud see physically different patches. Kept for the bundles made with it.
  kPointSpacing = 0,
  // The object's robust extent (EstimateObjectExtent) / extent_divisions, and the cloud thinned
  // to about that spacing (farthest-point sampling) before the local stages: the same physical
  // patches and the same density for a complete object, a partial view of it and a sensor cloud
  // at any density, since a view keeps the extent of the object it shows.
  kObjectExtent = 1,
};

struct SpacingParams {
  int neighbor_rank = 6;  // k: the spacing is the median distance to the k-th nearest distinct neighbour
  LocalScale scale = LocalScale::kObjectExtent;
  // kObjectExtent: scale = extent / this. 12 (from 30 before): the coarser patches carry over
  // from complete objects to views (README "Ablation", row 6: GSH+ESF +9.8 points in protocol
  // (c) on seeds 1-3, +10.0 on seeds 4-6). Bundles record their own value.
  float extent_divisions = 12.0f;
  // kObjectExtent: farthest-point sampling stops below this many scales between points (0 =
  // off). 0.65 gives a median point spacing of about 1.2 scales; at 30 divisions a complete
  // psb-dev object keeps ~1100 points (median) and a view ~40% of that; fewer at coarser scales.
  float resample_factor = 0.65f;
};

// The largest spread of the cloud along its principal axes, between the 1st and 99th
// percentiles of the projections (so a few stray sensor points do not set it): invariant to
// rotation, translation and point order, proportional to scale, and for a view of an object
// close to the complete object's (a view spans the object's silhouette). Fails like
// EstimatePointSpacing on degenerate input (all points identical: kFailedPrecondition).
Result<float> EstimateObjectExtent(const Cloud& cloud);

// The scale of the local stages under params.scale: the point spacing, or the extent divided by
// extent_divisions.
Result<float> EstimateLocalScale(const Cloud& cloud, const SpacingParams& params = {});

// Median over the distinct points of the distance to their k-th nearest distinct neighbour.
// k = 6 (one hexagonal ring) makes it close to the distance between adjacent samples for
// grid, blue-noise and random sampling alike, and insensitive to clumps and exact duplicates.
// Fails on an empty cloud, non-finite or over-large coordinates (kInvalidArgument), on no more
// than k distinct points, or when the spacing is too small to resolve (kFailedPrecondition).
Result<float> EstimatePointSpacing(const Cloud& cloud, const SpacingParams& params = {});

enum class NormalOrientation {
  // Consistent over the surface (Hoppe et al. 1992): propagated along a minimum spanning tree
  // of the k-nearest-neighbour graph weighted 1 - |n_i . n_j|, from a seed oriented away from
  // the centroid (the point maximising |n . (p - c)|, one seed per graph component). Outwards
  // on closed objects, concave parts and flat regions included; invariant to rigid motion.
  kPropagated,
  kAwayFromCentroid,  // n . (p - c) >= 0 per point: ambiguous where n is perpendicular to p - c
  kTowardsViewpoint,  // towards NormalParams::viewpoint (the sensor of a partial view)
};

struct NormalParams {
  float radius_factor = 2.5f;  // support radius in spacings (~25-35 neighbours on a surface)
  int min_neighbors = 5;       // a point with fewer distinct points within the radius (itself included)...
  int fallback_k = 10;         // ...uses its fallback_k nearest neighbours instead
  NormalOrientation orientation = NormalOrientation::kPropagated;
  int propagation_k = 8;  // kPropagated: nearest neighbours per point in the propagation graph
  Eigen::Vector3f viewpoint = Eigen::Vector3f::Zero();  // only for kTowardsViewpoint

  float SearchRadius(float spacing) const { return radius_factor * spacing; }
};

// The cloud with one unit normal per point (input normals are ignored and replaced), from the
// least-squares plane of each point's radius neighbourhood (PCL NormalEstimation's estimator).
// Orientation: see NormalOrientation. kPropagated (default) and kAwayFromCentroid depend on the
// geometry only, which is what keeps FPFH invariant to rotation and translation; a fixed
// viewpoint (PCL's default, the origin) is not. For a partial view of an object the propagated
// normals point out of the object, i.e. towards the viewer.
// A neighbourhood that is itself collinear gives an arbitrary normal perpendicular to the line;
// a collinear or single-point cloud is refused (kFailedPrecondition), and so is a point whose
// fallback_k nearest neighbours include fewer than 3 distinct positions (a clump of copies).
Result<Cloud> EstimateNormals(const Cloud& cloud, float spacing, const NormalParams& params = {});

struct FpfhParams {
  float radius_factor = 5.0f;  // support radius in spacings; twice the normal radius (PCL: must exceed it)
  int fallback_k = 10;         // a point with no other point within the radius uses its k nearest
  // A point's neighbourhood keeps only the neighbours whose normals lie within this angle of its
  // own (the pairs of its SPFH and the SPFHs its FPFH weighs); 0 = every neighbour in the radius,
  // PCL's FPFH and every bundle made before. A partial view holds only surfaces that face its
  // camera, while a ball on a complete object also takes in what faces away: the far sheet of a
  // thin part, the other side of an edge. Keeping the surface that faces the point's own way
  // makes a complete object's descriptors those a view of it shows (README, "Results on
  // psb-dev", row 7). In [0, 180].
  float max_normal_angle_deg = 60.0f;

  float SearchRadius(float spacing) const { return radius_factor * spacing; }
};

inline constexpr int kFpfhColumns = 33;  // 3 angle histograms x 11 bins, each summing to 100
// (Tried and dropped: folding each angle histogram about its middle bin, so that surfaces whose
// normals point the other way look alike. GSH (b)/(c) 0.634/0.357, BOW 0.423/0.228, against
// 0.646/0.377 and 0.462/0.288 unfolded: the normals' sign carries shape, README "Results".)

// FPFH (Rusu et al. 2009) of every point, by pcl::FPFHEstimation's arithmetic over a radius
// search (its rows to the bit with max_normal_angle_deg = 0): one row per point, kFpfhColumns
// columns. FPFH is built from angles between normals, so it is invariant to rotation,
// translation and (with the radius in spacings) uniform scale. A point with no other point
// within the radius (none facing its way, with max_normal_angle_deg) would get an all-zero row;
// it is recomputed from its fallback_k nearest neighbours, all of them. Requires unit normals
// (kInvalidArgument otherwise).
Result<DescriptorMatrix> ComputeFpfh(const Cloud& with_normals, float spacing, const FpfhParams& params = {});

struct RsdParams {
  float radius_factor = 5.0f;         // support radius in spacings (same support as FPFH)
  float plane_radius_factor = 40.0f;  // in spacings: larger radii count as flat (Marton et al.: ~7x support)
  int num_subdivisions = 5;           // distance bins of the angle-distance fit (PCL default)
  int min_neighbors = 5;              // a point with fewer distinct points within the radius...
  int fallback_k = 10;                // ...uses its fallback_k nearest neighbours instead

  float SearchRadius(float spacing) const { return radius_factor * spacing; }
  float PlaneRadius(float spacing) const { return plane_radius_factor * spacing; }
};

inline constexpr int kRsdColumns = 2;  // r_min, r_max

// RSD (Marton et al. 2010): the minimum and maximum local curvature radii of every point, from
// PCL's pcl::computeRSD (the estimator inside pcl::RSDEstimation) on each radius
// neighbourhood. PCL returns radii in the cloud's units; the columns here are divided by the
// spacing, so they are scale invariant and lie in [0, 1.1 * plane_radius_factor].
// Requires unit normals (kInvalidArgument otherwise).
Result<DescriptorMatrix> ComputeRsd(const Cloud& with_normals, float spacing, const RsdParams& params = {});

// Each params struct checked on its own (kInvalidArgument): finite positive factors, counts in
// range. The stages check again; these let a bundle loader reject a configuration up front.
Status ValidateParams(const SpacingParams& params);
Status ValidateParams(const NormalParams& params);
Status ValidateParams(const FpfhParams& params);
Status ValidateParams(const RsdParams& params);

}  // namespace gsh
