#pragma once
// The pipeline and sampling choices of issue 13 as command-line flags, shared by gsh-train and
// gsh-eval so that a model and a protocol run are made the same way from the same words.

#include <initializer_list>
#include <string>
#include <utility>
#include <string_view>
#include <vector>

#include <CLI/CLI.hpp>

#include "gsh/codebook_training.h"
#include "gsh/training.h"

namespace gsh {

struct PipelineFlags {
  int types = CodebookParams{}.num_types;  // n_C, CodebookParams::num_types
  int bins = GshParams{}.num_bins;         // B, GshParams::num_bins
  std::string scale = "extent";      // spacing | extent (LocalScale)
  std::string local_feature = "fpfh";  // fpfh | rsd (LocalFeature)
  float extent_divisions = SpacingParams{}.extent_divisions;
  float fpfh_radius = FpfhParams{}.radius_factor;  // FpfhParams::radius_factor, in scales
  float fpfh_max_angle = FpfhParams{}.max_normal_angle_deg;  // FpfhParams::max_normal_angle_deg
  float outlier_ratio = OutlierParams{}.distance_ratio;  // OutlierParams::distance_ratio
  std::string gsh_norm = "joint";    // row | joint (GshNormalization)
  std::string gsh_range = "extent";  // diameter | extent (GshDistanceRange)
  std::string gsh_distance = "surface";  // surface | euclidean (GshDistance)
  float range_extents = GshParams{}.range_extents;
  int soft_types = SoftAssignParams{}.neighbours;          // SoftAssignParams::neighbours
  float soft_sharpness = SoftAssignParams{}.sharpness;
  bool separate_sampling = false;    // TrainOptions::shared_sampling off
  bool codebook_from_views = false;  // TrainOptions::codebook_from_views
  bool select_weights_on_views = false;  // TrainOptions::select_weights_on_views
  std::string point_files = "auto";  // as-is | complete | auto (TrainOptions::point_files)
  float view_noise = TrainOptions{}.view_noise;  // TrainOptions::view_noise
  float view_holes = TrainOptions{}.view_holes;  // TrainOptions::view_holes
  float view_occlusion = TrainOptions{}.view_occlusion;  // TrainOptions::view_occlusion
  float view_distance = ViewParams{}.distance_factor;  // TrainOptions::view_params.distance_factor
  std::string visibility = "hpr";    // hpr | mesh (TrainOptions::mesh_visibility)
  std::vector<float> view_elevations = TrainOptions{}.view_elevations;  // TrainOptions::view_elevations
  std::string svm = "auto";          // auto | exact | linear (TrainOptions::svm_path)
  std::size_t landmarks = LinearSvmParams{}.landmarks;  // LinearSvmParams::landmarks
};

// A comma list of view elevations in degrees (RingViewpoints), checked as ValidateViewElevations does.
inline void AddViewElevationsOption(CLI::App& app, const std::string& name, std::vector<float>& elevations,
                                    const std::string& help) {
  app.add_option(name, elevations, help)
      ->delimiter(',')
      ->expected(1, static_cast<int>(kMaxViewElevations))
      ->capture_default_str();
}

// What a cloud's descriptor is made with.
inline void AddDescriptorFlags(CLI::App& app, PipelineFlags& flags) {
  app.add_option("--types", flags.types, "number of surface types n_C")->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--bins", flags.bins, "GSH distance bins B")->capture_default_str()->check(CLI::Range(1, 10000));
  app.add_option("--scale", flags.scale,
                 "scale of the local radii: extent (the object's extent / --extent-divisions, cloud thinned to it) "
                 "or spacing (the point spacing, models before issue 13)")
      ->capture_default_str();
  app.add_option("--local-feature", flags.local_feature,
                 "the local descriptor the surface types are made of: fpfh (33 bins, the paper's choice) or rsd "
                 "(the minimum and maximum curvature radii, the paper's alternative)")
      ->capture_default_str();
  app.add_option("--extent-divisions", flags.extent_divisions, "with --scale extent: scale = extent / this")
      ->capture_default_str();
  app.add_option("--fpfh-radius", flags.fpfh_radius, "FPFH's support radius, in scales (--scale's unit)")
      ->capture_default_str();
  app.add_option("--fpfh-max-angle", flags.fpfh_max_angle,
                 "FPFH's neighbours: only those whose normal is within this many degrees of the point's "
                 "(0 = every neighbour in the radius, PCL's FPFH and the models before)")
      ->check(CLI::Range(0.0f, 180.0f))
      ->capture_default_str();
  app.add_option("--outlier-ratio", flags.outlier_ratio,
                 "sparse outliers (flying pixels, stray points) dropped first: a point whose mean distance to its 8 "
                 "nearest is over this many times the cloud's median (0 = keep every point, the models before)")
      ->check(CLI::Number)
      ->capture_default_str();
  app.add_option("--gsh-norm", flags.gsh_norm, "GSH values: row (each row sums to 1) or joint (the matrix sums to 1)")
      ->capture_default_str();
  app.add_option("--gsh-range", flags.gsh_range,
                 "GSH distances divided by: diameter (the object's own) or extent (--range-extents object "
                 "extents, longer in the last bin)")
      ->capture_default_str();
  app.add_option("--range-extents", flags.range_extents, "with --gsh-range extent: the binned range")
      ->capture_default_str();
  app.add_option("--gsh-distance", flags.gsh_distance,
                 "GSH pair distances: surface (shortest paths over the triangulated surface, the paper) or "
                 "euclidean (straight lines, no triangulation)")
      ->capture_default_str();
  app.add_option("--soft-types", flags.soft_types,
                 "BOW and GSH: each point weighted over its nearest this many surface types (1 = hard, the paper)")
      ->capture_default_str();
  app.add_option("--soft-sharpness", flags.soft_sharpness,
                 "with --soft-types > 1: the k-th nearest type weighs exp(-this x (d_k - d_1) / d_1)")
      ->capture_default_str();
}

// How training samples are made and fitted: sampling, views, the SVM.
inline void AddTrainingFlags(CLI::App& app, PipelineFlags& flags) {
  app.add_flag("--separate-sampling", flags.separate_sampling,
               "complete clouds sampled apart from the views (--points), as before issue 13");
  app.add_flag("--codebook-from-views", flags.codebook_from_views,
               "train the codebook on the complete cloud and all views of each training mesh");
  app.add_flag("--select-weights-on-views", flags.select_weights_on_views,
               "with complete clouds only: choose a combination's kernel weights on views of the training meshes");
  app.add_option("--point-files", flags.point_files,
                 "point files (no faces): as-is (one sample each), complete (whole objects: views rendered as for "
                 "meshes) or auto (decided per file by how much of it any of 26 cameras around it sees)")
      ->capture_default_str();
  app.add_option("--view-noise", flags.view_noise,
                 "training views as a depth camera gives them: each point moved along its camera ray by a Gaussian "
                 "whose standard deviation, a fraction of the object's extent, is drawn per view in [0, this] "
                 "(0 = clean views)")
      ->check(CLI::Range(0.0f, 0.2f))
      ->capture_default_str();
  app.add_option("--view-holes", flags.view_holes,
                 "training views with holes where a depth camera returns nothing: balls of 0.1 object extents "
                 "cut out until a fraction drawn per view in [0, this] of the view's points is gone "
                 "(0 = whole views)")
      ->check(CLI::Range(0.0f, 0.5f))
      ->capture_default_str();
  app.add_option("--view-occlusion", flags.view_occlusion,
                 "training views with another object in front: the points behind a straight edge across the "
                 "image, at a random angle, a fraction drawn per view in [0, this], dropped (0 = unoccluded views)")
      ->check(CLI::Range(0.0f, 0.7f))
      ->capture_default_str();
  app.add_option("--view-distance", flags.view_distance,
                 "the training views' cameras this many bounding radii from the object's centre (a nearer camera "
                 "sees less of it)")
      ->check(CLI::Range(1.25f, 100.0f))
      ->capture_default_str();
  app.add_option("--visibility", flags.visibility,
                 "which points of a mesh a training view keeps: hpr (Hidden Point Removal on its samples, the "
                 "paper's) or mesh (those a depth camera sees: a depth buffer of the mesh's triangles); point "
                 "files always use hpr")
      ->capture_default_str();
  AddViewElevationsOption(app, "--view-elevations", flags.view_elevations,
                          "the training views' cameras: 4 azimuths 90 degrees apart at each of these elevations "
                          "(degrees above the plane orthogonal to the up axis z; the paper's 30,60; 0 is level "
                          "with the object, negative below it)");
  app.add_option("--svm", flags.svm,
                 "SVM training: exact (libsvm on the whole kernel matrix, memory n^2), linear (Nystrom on "
                 "--landmarks samples and linear machines, memory n x landmarks) or auto (linear above " +
                     std::to_string(SvmTrainParams{}.max_samples) + " samples)")
      ->capture_default_str();
  app.add_option("--landmarks", flags.landmarks, "the linear SVM's Nystrom landmarks")
      ->check(CLI::Range(std::size_t{1}, std::size_t{20000}))
      ->capture_default_str();
}

inline void AddPipelineFlags(CLI::App& app, PipelineFlags& flags) {
  AddDescriptorFlags(app, flags);
  AddTrainingFlags(app, flags);
}

// The value a word names, from a list of (word, value); kInvalidArgument naming the flag and
// the words otherwise.
template <typename E>
Status PickWord(std::string_view flag, const std::string& word, std::initializer_list<std::pair<const char*, E>> words,
                E& out) {
  std::string known;
  for (const auto& [name, value] : words) {
    if (word == name) {
      out = value;
      return {};
    }
    known += (known.empty() ? "" : ", ") + std::string(name);
  }
  return MakeError(ErrorCode::kInvalidArgument, std::string(flag) + " '" + word + "': one of " + known);
}

// Sets the options from the flags; kInvalidArgument naming the flag on an unknown word.
inline Status ApplyPipelineFlags(const PipelineFlags& flags, TrainOptions& options) {
  PipelineParams& p = options.pipeline;
  for (const Status& ok :
       {PickWord<LocalScale>("--scale", flags.scale,
                             {{"extent", LocalScale::kObjectExtent}, {"spacing", LocalScale::kPointSpacing}},
                             p.spacing.scale),
        PickWord<LocalFeature>("--local-feature", flags.local_feature,
                               {{"fpfh", LocalFeature::kFpfh}, {"rsd", LocalFeature::kRsd}}, p.local_feature),
        PickWord<GshNormalization>("--gsh-norm", flags.gsh_norm,
                                   {{"row", GshNormalization::kPerRow}, {"joint", GshNormalization::kJoint}},
                                   p.gsh.normalization),
        PickWord<GshDistanceRange>("--gsh-range", flags.gsh_range,
                                   {{"diameter", GshDistanceRange::kDiameter},
                                    {"extent", GshDistanceRange::kExtent}},
                                   p.gsh.range),
        PickWord<GshDistance>("--gsh-distance", flags.gsh_distance,
                              {{"surface", GshDistance::kSurface}, {"euclidean", GshDistance::kEuclidean}},
                              p.gsh.distance)}) {
    if (!ok) return ok;
  }
  if (Status s = PickWord<bool>("--visibility", flags.visibility, {{"hpr", false}, {"mesh", true}},
                                options.mesh_visibility);
      !s) {
    return s;
  }
  const Result<PointFileMode> point_files = ParsePointFileMode(flags.point_files);
  if (!point_files) {
    return MakeError(ErrorCode::kInvalidArgument, "--point-files: " + point_files.error().message);
  }
  options.point_files = *point_files;
  const Result<SvmPath> svm_path = ParseSvmPath(flags.svm);
  if (!svm_path) return MakeError(ErrorCode::kInvalidArgument, "--svm: " + svm_path.error().message);
  options.svm_path = *svm_path;
  options.linear.landmarks = flags.landmarks;
  options.codebook.num_types = flags.types;
  p.gsh.num_bins = flags.bins;
  p.spacing.extent_divisions = flags.extent_divisions;
  p.fpfh.radius_factor = flags.fpfh_radius;
  p.fpfh.max_normal_angle_deg = flags.fpfh_max_angle;
  p.outliers.distance_ratio = flags.outlier_ratio;
  if (Status s = ValidateParams(p.outliers); !s) {
    return MakeError(ErrorCode::kInvalidArgument, "--outlier-ratio: " + s.error().message);
  }
  p.gsh.range_extents = flags.range_extents;
  p.types.neighbours = flags.soft_types;
  p.types.sharpness = flags.soft_sharpness;
  options.shared_sampling = !flags.separate_sampling;
  options.codebook_from_views = flags.codebook_from_views;
  options.select_weights_on_views = flags.select_weights_on_views;
  options.view_noise = flags.view_noise;
  options.view_params.distance_factor = flags.view_distance;
  options.view_holes = flags.view_holes;
  options.view_occlusion = flags.view_occlusion;
  options.view_elevations = flags.view_elevations;
  if (Status s = ValidateViewElevations(options.view_elevations); !s) {
    return MakeError(ErrorCode::kInvalidArgument, "--view-elevations: " + s.error().message);
  }
  return ValidatePipelineParams(p);
}

}  // namespace gsh
