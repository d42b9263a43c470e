#pragma once
// Partial views of complete objects (paper Sec. V.A): "incomplete/partial point clouds were
// acquired as a subset of points of the complete model that are visible from a given
// viewpoint", from 8 cameras at elevations 30 and 60 degrees and four azimuths 90 degrees apart,
// visibility by the Hidden Point Removal operator (Katz, Tal and Basri, SIGGRAPH 2007).
//
// Expected use (the trainer): sample the mesh densely, then take the views of that one cloud,
// so every view is a subset of the same points (moved into its camera's frame with sensor_frame).
//
//   Result<Cloud> dense = SampleSurface(mesh, {.num_points = kDenseViewSamples});
//   if (!dense) return std::unexpected(dense.error());
//   Result<std::vector<Cloud>> views = RenderPaperViews(*dense);  // 8 partial clouds
//
// or, in one call, RenderPaperViews(mesh). A view keeps about (1 - 1/distance_factor) / 2 of a
// convex object's points (40% at the default distance), fewer on self-occluding shapes.
//
// Everything here is deterministic (no randomness: qhull runs without joggling) and
// single-threaded.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "gsh/cloud.h"
#include "gsh/error.h"
#include "gsh/sampling.h"

namespace gsh {

// Dense enough that a view (~40% of the points) still exceeds the pipeline's 2048-point budget.
inline constexpr std::size_t kDenseViewSamples = 8000;

struct Viewpoint {
  float elevation_deg = 0.0f;  // above the plane orthogonal to ViewParams::up, in [-90, 90]
  float azimuth_deg = 0.0f;    // around up, counter-clockwise from the azimuth reference axis
};

// The paper's 8 cameras (Sec. V.A): elevations {30, 60} x azimuths {0, 90, 180, 270}, in that
// order (elevation-major).
std::vector<Viewpoint> PaperViewpoints();

// The paper's elevations, in degrees: RingViewpoints(kPaperViewElevations) is PaperViewpoints().
inline constexpr std::array<float, 2> kPaperViewElevations = {30.0f, 60.0f};
// At most this many elevations (4 cameras each) in one set: bounds the work per object.
inline constexpr std::size_t kMaxViewElevations = 8;

// Four cameras per elevation, at azimuths {0, 90, 180, 270}, elevation-major in the order given.
// The paper's elevations see an object only from above; a camera at the object's height (0) or
// below it sees what they never show (README, "Viewpoints").
std::vector<Viewpoint> RingViewpoints(std::span<const float> elevations_deg);
// The index in `set` of the first viewpoint with exactly `viewpoint`'s elevation and azimuth, or
// -1 when there is none (a protocol's fixed views among the rings given; a test camera whose view
// the training set already holds).
int IndexOfViewpoint(std::span<const Viewpoint> set, const Viewpoint& viewpoint);
// kInvalidArgument unless there are 1 to kMaxViewElevations distinct finite elevations, each in
// (-90, 90) (at +-90 the four azimuths would be one camera).
Status ValidateViewElevations(std::span<const float> elevations_deg);
// "30,60": the elevations as the flags take them (shortest round-trip form, "%g").
std::string ViewElevationsText(std::span<const float> elevations_deg);

struct HprParams {
  // gamma: the flipping sphere's radius is R = 10^gamma * max|p - C| (Katz et al. 2007; `param`
  // in their HPR.m). A hidden point a depth g behind a visible one at angle a from it (seen from
  // C) still reaches the hull when g < ~R a^2: a larger R passes more hidden points at
  // silhouettes and behind thin parts, a smaller one drops more visible points in concavities.
  // Against ray casting on 7 psb-dev meshes (8000 samples, 4 views each), gamma 2 / 2.25 / 2.5 /
  // 3 gave 5+17 / 9+13 / 14+9 / 34+4 % falsely visible + missed points (of the visible ones):
  // 2.25 errs least at kDenseViewSamples (the best gamma grows with density: 2 at 4000 points,
  // 2.5 at 16000). Valid in (0, 6]; past 6 float rounding of qhull's input swamps the depths.
  float radius_exponent = 2.25f;
};

// gamma for an n-point cloud: 2.25 at kDenseViewSamples and 0.25 more per doubling of the
// density, the measured optimum above (2 at 4000 points, 2.5 at 16000), clamped to [1.5, 3].
// For clouds whose density the caller does not choose (a point file); meshes are sampled to
// kDenseViewSamples and keep the default.
float HprRadiusExponentFor(std::size_t num_points);

struct ViewParams {
  // Camera distance from the object's centre, in bounding-sphere radii; > 1 keeps the camera
  // outside the object. The paper gives none; 5 is a tabletop object of 10-20 cm radius seen
  // from 0.5-1 m, as in its stereo database (Sec. V.A.2); the object spans 23 degrees of view.
  float distance_factor = 5.0f;
  // Elevation is measured from the plane orthogonal to `up`, azimuth around it. The meshes in
  // ../shared/data/psb-dev come in arbitrary orientations (the D* ones look PCA-aligned: longest
  // extent along x, shortest along z, which for cars and tables is the vertical); none is
  // consistently y-up, so we take the PCL/ROS convention. Any finite non-zero vector.
  Eigen::Vector3f up = Eigen::Vector3f::UnitZ();
  HprParams hpr;
  // Translate each view so its camera is at the origin, as a depth sensor delivers a cloud (in
  // its own frame). Only VFH sees the difference: its viewpoint component is measured from the
  // origin (PCL's default viewpoint); every other descriptor is translation invariant. The
  // trainer and evaluator turn it on (TrainOptions), so VFH is computed with the camera as its
  // viewpoint, as in the paper.
  bool sensor_frame = false;
  // Depth noise as a depth camera adds it: each visible point moved along its camera ray by a
  // Gaussian offset of this standard deviation, as a fraction of the object's extent
  // (EstimateObjectExtent of the complete cloud), in [0, 0.2]; 0 = none. Seeded by noise_seed:
  // the same seed gives the same view. Normals are dropped from a noisy view (they no longer fit).
  float depth_noise = 0.0f;
  std::uint64_t noise_seed = 1;
  // Flying pixels as a depth camera gives them at an object's silhouette, where a pixel mixes the
  // object's depth with the background's and segmentation keeps it with the object: this fraction
  // of the visible point count, in [0, 0.5], is added as copies of the view's most grazing points
  // (normal nearly across the camera ray; any points when the cloud has no normals), each pushed
  // away from the camera along its ray by a uniform [0, 0.3] object extents. Seeded by noise_seed;
  // normals are dropped (the new points have none). 0 = none.
  float flying_pixels = 0.0f;
  // Holes as a depth camera leaves them where a surface returns no depth (dark, shiny or
  // transparent patches): at least this fraction of the visible points, in [0, 0.5], removed in
  // balls of kViewHoleRadius object extents, each centred on a point drawn at random from those
  // left, until the fraction is reached. Seeded by noise_seed; 0 = none.
  float holes = 0.0f;
  // What a segmentation leaves of the table an object stands on: this fraction of the visible
  // point count, in [0, 0.5], added as points of the plane orthogonal to `up` through the
  // complete cloud's lowest point, each within kSupportPlaneReach object extents of a point of the
  // object's base (its points within 0.05 extents of that plane), outside the base's footprint
  // (no point of the base within 0.03 extents), and not hidden from the camera by the view's own
  // points (none within 0.02 extents of the ray). None when the camera is not above the plane.
  // Seeded by noise_seed; a view with normals gives the new points `up`. 0 = none.
  float support_plane = 0.0f;
  // The table removed again as a client whose segmentation knows its plane would remove it
  // (RemoveSupportPlane with that plane: the points within this many object extents of it, and
  // those beyond it), last, after noise; in [0, 0.2], 0 = not.
  float support_plane_removal = 0.0f;
  // Another object in front: the view's points behind a straight occluding edge across the image,
  // at an angle drawn at random, this fraction of them, in [0, 0.7], dropped (a segmentation
  // keeps what it sees of the object). Seeded by noise_seed; 0 = none.
  float occlusion = 0.0f;
};

// How far from the object's base ViewParams::support_plane's points reach, in object extents.
inline constexpr float kSupportPlaneReach = 0.15f;

// The radius of one of ViewParams::holes' balls, in object extents (1 cm on a 10 cm object: larger
// than the pipeline's point spacing of 1/12 extent, so a hole survives its thinning).
inline constexpr float kViewHoleRadius = 0.1f;

// ViewParams::holes on a view: balls of `radius` around points drawn at random (seeded) from those
// left, until at least `fraction` of the points is gone, the kept points in their order. A ball
// that would leave fewer than half of what the fraction keeps (and at least one point) is passed
// over and its centre not drawn again, so a view smaller than one ball keeps its points; the cut
// then stops short of the fraction once no centre is left. Each ball is one pass over the points
// left, a passed-over one a second: O(n) per ball.
Cloud CutHoles(const Cloud& view, float fraction, float radius, std::uint64_t seed);

// The trainer's and evaluator's views: the defaults, in the sensor frame.
inline ViewParams SensorFrameViews() {
  ViewParams params;
  params.sensor_frame = true;
  return params;
}

// The azimuth reference axis: the coordinate axis least aligned with `up` (the lowest index on
// ties) made orthogonal to it; azimuth 90 is up x reference. Up +z: reference +x, 90 at +y.
// Up +y: reference +x, 90 at -z. `up` must be finite and non-zero (unchecked here).
Eigen::Vector3f AzimuthReference(const Eigen::Vector3f& up);

// The camera on the sphere of radius distance_factor * r around the object's bounding-box
// centre c, where r = max |p - c| (distance_factor > 1: outside the bounding sphere).
// The box centre rather than the centroid: it does not move with the sampling density, and it
// moves with the object under translation and scaling. Fails (kInvalidArgument) on an empty or
// non-finite cloud, bad parameters or a bad viewpoint, and (kFailedPrecondition) when all points
// coincide.
Result<Eigen::Vector3f> CameraPosition(const Cloud& object, const Viewpoint& viewpoint, const ViewParams& params = {});

// Katz et al. 2007: with the camera C at the origin, spherical flipping
// p -> p + 2 (R - |p|) p / |p| (their Eq. 1), then the convex hull of the flipped points and C;
// p is visible iff its image is a hull vertex (their Sec. 3). Returns the visible points'
// indices in increasing order; exact duplicates share their visibility.
// Errors: empty cloud, non-finite or over-large coordinates (cloud or camera), bad params
// (kInvalidArgument); fewer than 4 points, the camera at a point, the camera on or inside the
// cloud's convex hull (HPR needs a viewpoint outside the object), points and camera coplanar (a
// flat cloud seen edge-on, collinear or identical points) (kFailedPrecondition); qhull failing
// on valid input (kInternal).
Result<std::vector<int>> HiddenPointRemoval(const Cloud& cloud, const Eigen::Vector3f& camera,
                                            const HprParams& params = {});

// The subset of `complete` visible from the viewpoint's camera (normals kept if present), with
// params.depth_noise along the camera rays, translated by -camera when params.sensor_frame.
Result<Cloud> RenderPartialView(const Cloud& complete, const Viewpoint& viewpoint, const ViewParams& params = {});

// What a depth camera sees of a mesh, exactly: the mesh drawn into a depth buffer from `camera`
// (a pinhole image of the sphere around the object), then each of `samples` (points on that
// mesh, e.g. SampleSurface's) kept when it is no deeper than the buffer at its pixel, within a
// tolerance of depth_tolerance x (a pixel's width + the buffer's depth slope there). HPR
// approximates this from the points alone and misses about a fifth of the visible ones at
// kDenseViewSamples (README, "Viewpoints"); with the mesh there is no need to. Returns the visible samples'
// indices in increasing order. Errors: bad params, non-finite input, out-of-range indices
// (kInvalidArgument); the camera inside the object's sphere (kFailedPrecondition); triangles
// covering more than max_pixel_visits_per_pixel images' worth of pixels (kResourceExhausted: the
// work is bounded before any is drawn).
struct MeshVisibilityParams {
  int resolution = 1024;                      // depth-buffer pixels across the sphere's image, [16, 4096]
  float depth_tolerance = 1.5f;               // x (pixel width + depth change per pixel) at the pixel
  float max_pixel_visits_per_pixel = 256.0f;  // triangles' bounding boxes, summed, in images
};
Result<std::vector<int>> MeshVisibility(const Mesh& mesh, const Cloud& samples, const Eigen::Vector3f& camera,
                                        const MeshVisibilityParams& params = {});

// RenderPartialView with MeshVisibility instead of HPR: `complete` must be points on `mesh`.
Result<Cloud> RenderPartialView(const Cloud& complete, const Mesh& mesh, const Viewpoint& viewpoint,
                                const ViewParams& params = {}, const MeshVisibilityParams& visibility = {});

// RenderPartialView for each of PaperViewpoints(), in that order.
Result<std::vector<Cloud>> RenderPaperViews(const Cloud& complete, const ViewParams& params = {});

// Is a bare point cloud a whole object (a CAD sampling, a merged scan) or one view of it? A view
// has a camera from which nearly all of its points are visible (its own); a whole object shows at
// most about half of itself to any camera (a convex one (1 - 1/distance_factor) / 2, less where it
// occludes itself). So the test is the largest visible fraction over cameras spread evenly around
// the cloud, and the origin, where a sensor's cloud has its camera. Measured on psb-dev and the
// real captures: README, "Training from point files".
struct CompletenessParams {
  std::size_t max_points = 2000;       // the test runs on a random subset of this many points
  int directions = 26;                 // cameras on a Fibonacci sphere, at ViewParams' distance
  double max_visible_fraction = 0.6;   // a cloud whose best camera sees no more is a whole object
  std::uint64_t seed = 1;              // of the subset
};
// The largest fraction of the cloud's points that HPR finds visible from one camera: each of
// params.directions cameras around the cloud, and the origin when it lies outside the cloud's
// convex hull (on the random subset, with HprRadiusExponentFor its size). Errors as
// RenderPartialView on a cloud no camera can see (empty, fewer than 4 points, non-finite,
// collinear or identical points) or bad params.
Result<double> MaxVisibleFraction(const Cloud& cloud, const CompletenessParams& params = {});
// MaxVisibleFraction <= params.max_visible_fraction.
Result<bool> LooksComplete(const Cloud& cloud, const CompletenessParams& params = {});

// SampleSurface(mesh, sample) once, then RenderPaperViews of that cloud.
Result<std::vector<Cloud>> RenderPaperViews(const Mesh& mesh, const ViewParams& params = {},
                                            const SampleParams& sample = {.num_points = kDenseViewSamples});

}  // namespace gsh
