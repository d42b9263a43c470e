#pragma once
// The descriptor pipeline (paper Sec. IV): the stages composed, with diagnostics.
//
//   budget -> spacing -> normals -> local descriptors (FPFH | RSD) -> surface types (codebook)
//     -> GP3 triangulation -> connected surface graph -> all-pairs geodesics -> GSH
//
// The baselines stop early: BOW after the surface types, GFPFH uses them, VFH needs the
// normals only, ESF the points only.

#include <functional>
#include <span>
#include <string>
#include <vector>

#include "gsh/baselines.h"
#include "gsh/cloud.h"
#include "gsh/codebook.h"
#include "gsh/descriptor_matrix.h"
#include "gsh/error.h"
#include "gsh/features.h"
#include "gsh/geodesic.h"
#include "gsh/global_structure.h"
#include "gsh/preprocess.h"
#include "gsh/surface.h"

namespace gsh {

enum class LocalFeature { kFpfh, kRsd };

struct PipelineParams {
  OutlierParams outliers;              // applied first; distance_ratio = 0 turns it off
  BudgetParams budget;                 // then the point budget; max_points = 0 turns it off
  SpacingParams spacing;               // every radius below is a multiple of the spacing
  NormalParams normals;
  LocalFeature local_feature = LocalFeature::kFpfh;  // the paper's choice (Sec. V.C.1)
  FpfhParams fpfh;
  RsdParams rsd;
  SurfaceParams surface;
  SurfaceGraphParams graph;
  // BOW and GSH: each point over its nearest 3 types (codebook.h); neighbours = 1 is the paper's
  // hard assignment, and what a bundle without these fields means. GFPFH stays hard.
  SoftAssignParams types;
  bool weighted_geodesics = false;     // false: hop counts (the paper); true: edge lengths
  GeodesicParams geodesic;
  WeightedGeodesicParams weighted;     // its num_bins is ignored: the pipeline bins at gsh.num_bins
  GshParams gsh;
  VfhParams vfh;
  EsfParams esf;
  GfpfhParams gfpfh;
};

// Checks every parameter once (a bundle loader calls this), not on every request.
Status ValidatePipelineParams(const PipelineParams& params);

struct StageTime {
  std::string stage;  // "outliers", "budget", "spacing", "index", "normals", "local_features", "assign", "triangulate",
                      // "surface_graph", "geodesics", "gsh", "bow", "vfh", "esf", "gfpfh"
  double milliseconds = 0.0;
};

struct PipelineDiagnostics {
  std::size_t points_in = 0;    // points received
  std::size_t points_used = 0;  // after the point budget
  float spacing = 0.0f;         // estimated point spacing, in the cloud's units
  SurfaceDiagnostics surface;   // GSH only: triangles, components before joining, ...
  int max_geodesic_hops = 0;    // GSH only (hop counts): the object's geodesic diameter
  double max_geodesic_length = 0.0;  // GSH only (weighted or Euclidean): the range binned, in the cloud's units
  std::vector<StageTime> stages;

  double TotalMilliseconds() const;
};

// StopCheck (error.h) is called between stages, and inside the long ones; a non-OK status
// stops the pipeline and is returned as is (the server uses it for deadlines and cancellation).

// What the codebook is trained on: the budgeted cloud with its normals and one local descriptor
// row per point.
struct LocalFeatures {
  Cloud cloud;
  float spacing = 0.0f;
  DescriptorMatrix descriptors;
};

Result<LocalFeatures> ComputeLocalFeatures(const Cloud& cloud, const PipelineParams& params,
                                           PipelineDiagnostics* diagnostics = nullptr,
                                           const StopCheck& stop = {});

struct Descriptor {
  DescriptorKind kind = DescriptorKind::kGsh;
  int rows = 1;  // GSH: n_C (n_C + 1) / 2 type pairs; other kinds: 1
  int cols = 0;  // GSH: B bins; other kinds: the vector's length
  std::vector<float> values;  // rows x cols, row-major
  std::vector<int> labels;    // surface type of each used point (GSH, BOW, GFPFH)
  PipelineDiagnostics diagnostics;
};

// Everything about one cloud that does not depend on the codebook, for a set of descriptor kinds:
// the budgeted cloud (with normals when any kind needs them), its local descriptors (GSH, BOW,
// GFPFH), its connected surface graph (GSH) and the codebook-free descriptors (VFH, ESF).
// Computed once per cloud and shared by every descriptor of a bundle; the trainer's evaluator
// keeps these to try several codebooks without redoing the PCL stages.
struct PreparedCloud {
  Cloud cloud;
  float spacing = 0.0f;                 // the local scale; 0 unless normals were estimated (kPointSpacing)
  bool has_local_features = false;
  DescriptorMatrix local_features;      // one row per point of `cloud`
  bool has_surface = false;
  ConnectedSurface surface;
  std::vector<float> vfh, esf;          // empty unless asked for
  PipelineDiagnostics diagnostics;      // the stages run so far
};

// Stops at the first failing stage (errors as ComputeDescriptor's); kInvalidArgument on no kinds.
Result<PreparedCloud> PrepareCloud(const Cloud& cloud, std::span<const DescriptorKind> kinds,
                                   const PipelineParams& params = {}, const StopCheck& stop = {});

// The descriptor of a prepared cloud. The params must be those PrepareCloud was given;
// kFailedPrecondition when the cloud was not prepared for `kind` or a needed codebook is missing.
// Diagnostics hold only this step's stages (plus the prepared cloud's counts).
Result<Descriptor> DescribePrepared(const PreparedCloud& prepared, DescriptorKind kind, const Codebook* codebook,
                                    const PipelineParams& params = {}, const StopCheck& stop = {});

// One descriptor of one object cloud. The cloud must be finite (non-finite points are an error,
// not silently dropped: files are cleaned by gsh_io, requests must be clean). GSH, BOW and GFPFH
// need the codebook (its dimension must match the local feature), VFH and ESF ignore it.
// Stateless and thread-safe: many threads may share one codebook.
Result<Descriptor> ComputeDescriptor(const Cloud& cloud, DescriptorKind kind, const Codebook* codebook,
                                     const PipelineParams& params = {}, const StopCheck& stop = {});

}  // namespace gsh
