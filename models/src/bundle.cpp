#include "gsh/bundle.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <system_error>

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/io/zero_copy_stream_impl_lite.h>

#include "gsh/v1/bundle.pb.h"

namespace gsh {
namespace {

constexpr std::string_view kMagic = "GSHMODEL";
constexpr std::size_t kHeaderSize = 8 + 4 + 4 + 8;
// protobuf parses at most INT_MAX bytes (its size argument is an int): 2^31 itself would wrap.
constexpr std::uint64_t kMaxPayload = (std::uint64_t{1} << 31) - 1;

// CRC-32 (IEEE 802.3, reflected, as zlib computes it).
std::uint32_t Crc32(std::string_view bytes) {
  static constexpr auto kTable = [] {
    std::array<std::uint32_t, 256> table{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      table[i] = c;
    }
    return table;
  }();
  std::uint32_t crc = 0xFFFFFFFFu;
  for (char ch : bytes) crc = kTable[(crc ^ static_cast<std::uint8_t>(ch)) & 0xFFu] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

template <typename T>
void PutLittleEndian(std::string& out, T value) {
  for (std::size_t i = 0; i < sizeof(T); ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xFF));
}

template <typename T>
T GetLittleEndian(std::string_view bytes, std::size_t at) {
  T value = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) {
    value |= static_cast<T>(static_cast<std::uint8_t>(bytes[at + i])) << (8 * i);
  }
  return value;
}

v1::PipelineConfig ToProto(const PipelineParams& p) {
  v1::PipelineConfig c;
  c.set_budget_max_points(p.budget.max_points);
  c.set_budget_method(static_cast<int>(p.budget.method));
  c.set_budget_presample_factor(p.budget.presample_factor);
  c.set_budget_seed(p.budget.seed);
  c.set_spacing_neighbor_rank(p.spacing.neighbor_rank);
  c.set_normal_radius_factor(p.normals.radius_factor);
  c.set_normal_min_neighbors(p.normals.min_neighbors);
  c.set_normal_fallback_k(p.normals.fallback_k);
  c.set_normal_orientation(static_cast<int>(p.normals.orientation));
  c.set_normal_propagation_k(p.normals.propagation_k);
  c.set_local_feature(static_cast<int>(p.local_feature));
  c.set_fpfh_radius_factor(p.fpfh.radius_factor);
  c.set_fpfh_fallback_k(p.fpfh.fallback_k);
  c.set_fpfh_max_normal_angle_deg(p.fpfh.max_normal_angle_deg);  // 0 (off) is not written
  c.set_rsd_radius_factor(p.rsd.radius_factor);
  c.set_rsd_plane_radius_factor(p.rsd.plane_radius_factor);
  c.set_rsd_num_subdivisions(p.rsd.num_subdivisions);
  c.set_rsd_min_neighbors(p.rsd.min_neighbors);
  c.set_rsd_fallback_k(p.rsd.fallback_k);
  c.set_surface_search_radius_factor(p.surface.search_radius_factor);
  c.set_surface_mu(p.surface.mu);
  c.set_surface_max_nearest_neighbors(p.surface.max_nearest_neighbors);
  c.set_surface_max_surface_angle_deg(p.surface.max_surface_angle_deg);
  c.set_surface_min_angle_deg(p.surface.min_angle_deg);
  c.set_surface_max_angle_deg(p.surface.max_angle_deg);
  c.set_surface_normal_consistency(p.surface.normal_consistency);
  c.set_graph_join_components(p.graph.join_components);
  c.set_weighted_geodesics(p.weighted_geodesics);
  c.set_geodesic_max_vertices(p.geodesic.max_vertices);
  c.set_weighted_max_vertices(p.weighted.max_vertices);
  c.set_gsh_num_bins(p.gsh.num_bins);
  c.set_esf_triples(p.esf.triples);
  c.set_esf_min_triangle_fraction(p.esf.min_triangle_fraction);
  c.set_esf_seed(p.esf.seed);
  c.set_gfpfh_cells_across(p.gfpfh.cells_across);
  c.set_gfpfh_max_occupied_cells(p.gfpfh.max_occupied_cells);
  c.set_spacing_scale(static_cast<int>(p.spacing.scale));
  c.set_gsh_normalization(static_cast<int>(p.gsh.normalization));
  c.set_gsh_range(static_cast<int>(p.gsh.range));
  c.set_gsh_distance(static_cast<int>(p.gsh.distance));
  // Only where they mean something, so that an old configuration keeps its fingerprint.
  if (p.spacing.scale == LocalScale::kObjectExtent) {
    c.set_spacing_extent_divisions(p.spacing.extent_divisions);
    c.set_spacing_resample_factor(p.spacing.resample_factor);
  }
  if (p.gsh.range != GshDistanceRange::kDiameter) c.set_gsh_range_extents(p.gsh.range_extents);
  if (p.types.neighbours > 1) {
    c.set_soft_neighbours(p.types.neighbours);
    c.set_soft_sharpness(p.types.sharpness);
  }
  if (p.outliers.distance_ratio != 0.0f) {
    c.set_outlier_distance_ratio(p.outliers.distance_ratio);
    c.set_outlier_neighbours(p.outliers.neighbours);
    c.set_outlier_max_points(p.outliers.max_points);
  }
  return c;
}

// The fields every bundle carries, whatever its modes.
void LocalStagesFromProto(const v1::PipelineConfig& c, PipelineParams& p) {
  p.budget.max_points = c.budget_max_points();
  p.budget.method = static_cast<BudgetMethod>(c.budget_method());
  p.budget.presample_factor = c.budget_presample_factor();
  p.budget.seed = c.budget_seed();
  p.spacing.neighbor_rank = c.spacing_neighbor_rank();
  p.normals.radius_factor = c.normal_radius_factor();
  p.normals.min_neighbors = c.normal_min_neighbors();
  p.normals.fallback_k = c.normal_fallback_k();
  p.normals.orientation = static_cast<NormalOrientation>(c.normal_orientation());
  p.normals.propagation_k = c.normal_propagation_k();
  p.local_feature = static_cast<LocalFeature>(c.local_feature());
  p.fpfh.radius_factor = c.fpfh_radius_factor();
  p.fpfh.fallback_k = c.fpfh_fallback_k();
  p.fpfh.max_normal_angle_deg = c.fpfh_max_normal_angle_deg();
  p.rsd.radius_factor = c.rsd_radius_factor();
  p.rsd.plane_radius_factor = c.rsd_plane_radius_factor();
  p.rsd.num_subdivisions = c.rsd_num_subdivisions();
  p.rsd.min_neighbors = c.rsd_min_neighbors();
  p.rsd.fallback_k = c.rsd_fallback_k();
  p.surface.search_radius_factor = c.surface_search_radius_factor();
  p.surface.mu = c.surface_mu();
  p.surface.max_nearest_neighbors = c.surface_max_nearest_neighbors();
  p.surface.max_surface_angle_deg = c.surface_max_surface_angle_deg();
  p.surface.min_angle_deg = c.surface_min_angle_deg();
  p.surface.max_angle_deg = c.surface_max_angle_deg();
  p.surface.normal_consistency = c.surface_normal_consistency();
  p.graph.join_components = c.graph_join_components();
  p.weighted_geodesics = c.weighted_geodesics();
  p.geodesic.max_vertices = c.geodesic_max_vertices();
  p.weighted.max_vertices = c.weighted_max_vertices();
  p.gsh.num_bins = c.gsh_num_bins();
  p.esf.triples = c.esf_triples();
  p.esf.min_triangle_fraction = c.esf_min_triangle_fraction();
  p.esf.seed = c.esf_seed();
  p.gfpfh.cells_across = c.gfpfh_cells_across();
  p.gfpfh.max_occupied_cells = c.gfpfh_max_occupied_cells();
  p.spacing.scale = static_cast<LocalScale>(c.spacing_scale());
}

Result<PipelineParams> FromProto(const v1::PipelineConfig& c) {
  PipelineParams p;
  if (c.budget_method() < 0 || c.budget_method() > 1 || c.normal_orientation() < 0 || c.normal_orientation() > 2 ||
      c.local_feature() < 0 || c.local_feature() > 1 || c.spacing_scale() < 0 || c.spacing_scale() > 1 ||
      c.gsh_normalization() < 0 || c.gsh_normalization() > 1 || c.gsh_range() < 0 || c.gsh_range() > 1 ||
      c.gsh_distance() < 0 || c.gsh_distance() > 1) {
    return MakeError(ErrorCode::kDataLoss, "an enumerated pipeline parameter is out of range");
  }
  LocalStagesFromProto(c, p);
  // Fields written only where they mean something (ToProto); one present elsewhere is not a
  // bundle this module wrote, and would not survive a re-encoding.
  // (By bits: protobuf writes -0.0, which compares equal to 0.)
  const auto set = [](float v) { return std::bit_cast<std::uint32_t>(v) != 0; };
  if ((p.spacing.scale != LocalScale::kObjectExtent &&
       (set(c.spacing_extent_divisions()) || set(c.spacing_resample_factor()))) ||
      (c.gsh_range() == static_cast<int>(GshDistanceRange::kDiameter) && set(c.gsh_range_extents())) ||
      (c.soft_neighbours() <= 1 && (c.soft_neighbours() != 0 || set(c.soft_sharpness()))) ||
      (!set(c.outlier_distance_ratio()) && (c.outlier_neighbours() != 0 || c.outlier_max_points() != 0))) {
    return MakeError(ErrorCode::kDataLoss, "a pipeline parameter is set for a mode the bundle does not use");
  }
  if (p.spacing.scale == LocalScale::kObjectExtent) {
    p.spacing.extent_divisions = c.spacing_extent_divisions();
    p.spacing.resample_factor = c.spacing_resample_factor();
  }
  p.gsh.normalization = static_cast<GshNormalization>(c.gsh_normalization());
  p.gsh.range = static_cast<GshDistanceRange>(c.gsh_range());
  p.gsh.distance = static_cast<GshDistance>(c.gsh_distance());
  if (p.gsh.range != GshDistanceRange::kDiameter) p.gsh.range_extents = c.gsh_range_extents();
  // Absent: hard assignment, as every bundle before soft assignment was made.
  p.types.neighbours = c.soft_neighbours() > 1 ? c.soft_neighbours() : 1;
  if (c.soft_neighbours() > 1) p.types.sharpness = c.soft_sharpness();
  // Absent: no outlier stage, as every bundle before it was made.
  p.outliers.distance_ratio = c.outlier_distance_ratio();
  if (set(c.outlier_distance_ratio())) {
    p.outliers.neighbours = c.outlier_neighbours();
    p.outliers.max_points = c.outlier_max_points();
  }
  return p;
}

v1::TrainingSummary ToProto(const TrainingSummary& s) {
  v1::TrainingSummary t;
  t.set_command_line(s.command_line);
  t.set_created_utc(s.created_utc);
  t.set_data_dir(s.data_dir);
  t.set_views(s.views);
  for (const auto& [k, v] : s.objects_per_class) (*t.mutable_objects_per_class())[k] = v;
  for (const auto& [k, v] : s.samples_per_class) (*t.mutable_samples_per_class())[k] = v;
  t.set_cv_accuracy(s.cv_accuracy);
  t.set_cv_accuracy_std(s.cv_accuracy_std);
  t.set_cv_folds(s.cv_folds);
  t.set_chosen_c(s.chosen_c);
  t.set_chosen_gamma_factor(s.chosen_gamma_factor);
  t.set_gsh_version(s.gsh_version);
  for (const auto& [k, v] : s.notes) (*t.mutable_notes())[k] = v;
  return t;
}

TrainingSummary FromProto(const v1::TrainingSummary& t) {
  TrainingSummary s;
  s.command_line = t.command_line();
  s.created_utc = t.created_utc();
  s.data_dir = t.data_dir();
  s.views = t.views();
  s.objects_per_class.insert(t.objects_per_class().begin(), t.objects_per_class().end());
  s.samples_per_class.insert(t.samples_per_class().begin(), t.samples_per_class().end());
  s.cv_accuracy = t.cv_accuracy();
  s.cv_accuracy_std = t.cv_accuracy_std();
  s.cv_folds = t.cv_folds();
  s.chosen_c = t.chosen_c();
  s.chosen_gamma_factor = t.chosen_gamma_factor();
  s.gsh_version = t.gsh_version();
  s.notes.insert(t.notes().begin(), t.notes().end());
  return s;
}

v1::SvmData ToProto(const SvmModel& m) {
  v1::SvmData d;
  d.set_num_classes(m.num_classes);
  d.set_decision(static_cast<int>(m.decision));
  d.mutable_labels()->Add(m.labels.begin(), m.labels.end());
  d.mutable_kernel_block_sizes()->Add(m.kernel.block_sizes.begin(), m.kernel.block_sizes.end());
  d.mutable_kernel_weights()->Add(m.kernel.weights.begin(), m.kernel.weights.end());
  d.mutable_kernel_gammas()->Add(m.kernel.gammas.begin(), m.kernel.gammas.end());
  d.set_dimension(static_cast<int>(m.Dimension()));
  for (const auto& sv : m.support_vectors) d.mutable_support_vectors()->Add(sv.begin(), sv.end());
  d.mutable_num_support_vectors()->Add(m.num_support_vectors.begin(), m.num_support_vectors.end());
  for (const auto& row : m.coefficients) d.mutable_coefficients()->Add(row.begin(), row.end());
  d.mutable_rho()->Add(m.rho.begin(), m.rho.end());
  d.mutable_prob_a()->Add(m.prob_a.begin(), m.prob_a.end());
  d.mutable_prob_b()->Add(m.prob_b.begin(), m.prob_b.end());
  return d;
}

Result<SvmModel> FromProto(const v1::SvmData& d) {
  SvmModel m;
  if (d.decision() != static_cast<int>(SvmDecision::kOneVsOne) && d.decision() != static_cast<int>(SvmDecision::kOneVsRest)) {
    return MakeError(ErrorCode::kDataLoss, "unknown SVM decision kind " + std::to_string(d.decision()));
  }
  m.decision = static_cast<SvmDecision>(d.decision());
  m.num_classes = d.num_classes();
  m.labels.assign(d.labels().begin(), d.labels().end());
  m.kernel.block_sizes.assign(d.kernel_block_sizes().begin(), d.kernel_block_sizes().end());
  m.kernel.weights.assign(d.kernel_weights().begin(), d.kernel_weights().end());
  m.kernel.gammas.assign(d.kernel_gammas().begin(), d.kernel_gammas().end());
  const int dim = d.dimension();
  if (dim <= 0 || d.support_vectors_size() % dim != 0) {
    return MakeError(ErrorCode::kDataLoss, "the support vectors do not fill whole rows of the stated dimension");
  }
  const int l = d.support_vectors_size() / dim;
  for (int i = 0; i < l; ++i) {
    m.support_vectors.emplace_back(d.support_vectors().begin() + i * dim, d.support_vectors().begin() + (i + 1) * dim);
  }
  m.num_support_vectors.assign(d.num_support_vectors().begin(), d.num_support_vectors().end());
  // In 64 bits: (num_classes - 1) * l in int wraps for a crafted bundle (2^30 + 2 classes and 4
  // support vectors claim 4 coefficients), and the copy below would read far past them.
  // The class count bounded by data present (one label each) before it sizes anything: with no
  // support vectors, 0 coefficients match any count, and 2^30 classes made 2^30 empty rows
  // (24 GB; found by fuzzing).
  if (m.num_classes < 2 || static_cast<std::int64_t>(d.labels_size()) != m.num_classes) {
    return MakeError(ErrorCode::kDataLoss, "the SVM states " + std::to_string(m.num_classes) + " classes and " +
                                               std::to_string(d.labels_size()) + " labels");
  }
  const int rows = m.decision == SvmDecision::kOneVsRest ? m.num_classes : m.num_classes - 1;
  if (static_cast<std::int64_t>(d.coefficients_size()) != static_cast<std::int64_t>(rows) * l) {
    return MakeError(ErrorCode::kDataLoss, "the SVM coefficients do not match its classes and support vectors");
  }
  for (int k = 0; k < rows; ++k) {
    m.coefficients.emplace_back(d.coefficients().begin() + k * l, d.coefficients().begin() + (k + 1) * l);
  }
  m.rho.assign(d.rho().begin(), d.rho().end());
  m.prob_a.assign(d.prob_a().begin(), d.prob_a().end());
  m.prob_b.assign(d.prob_b().begin(), d.prob_b().end());
  return m;
}

}  // namespace

Result<int> DescriptorLength(DescriptorKind kind, const PipelineParams& params, const Codebook* codebook) {
  if (NeedsCodebook(kind) && codebook == nullptr) {
    return MakeError(ErrorCode::kInvalidArgument, std::string(DescriptorKindName(kind)) + " needs a codebook");
  }
  switch (kind) {
    case DescriptorKind::kGsh: return NumTypePairs(codebook->NumTypes()) * params.gsh.num_bins;
    case DescriptorKind::kBow: return codebook->NumTypes();
    case DescriptorKind::kVfh: return kVfhSize;
    case DescriptorKind::kEsf: return kEsfSize;
    case DescriptorKind::kGfpfh: return kGfpfhSize;
  }
  return MakeError(ErrorCode::kInvalidArgument, "unknown descriptor kind");
}

Status ValidateBundle(const ModelBundle& bundle) {
  const auto invalid = [](const std::string& what) { return MakeError(ErrorCode::kInvalidArgument, what); };
  if (bundle.descriptors.empty()) return invalid("the bundle names no descriptor");
  if (auto ok = ValidatePipelineParams(bundle.pipeline); !ok) return invalid("pipeline: " + ok.error().message);
  bool needs_codebook = false;
  for (auto kind : bundle.descriptors) needs_codebook = needs_codebook || NeedsCodebook(kind);
  if (needs_codebook && !bundle.codebook) return invalid("its descriptors need a codebook and it has none");
  if (bundle.codebook) {
    if (auto ok = ValidateCodebook(*bundle.codebook); !ok) return invalid("codebook: " + ok.error().message);
    const int expected = bundle.pipeline.local_feature == LocalFeature::kFpfh ? kFpfhColumns : kRsdColumns;
    if (bundle.codebook->Dimension() != expected) {
      return invalid("codebook dimension " + std::to_string(bundle.codebook->Dimension()) +
                     " does not match the local feature's " + std::to_string(expected));
    }
  }
  if (auto ok = ValidateSvmModel(bundle.svm); !ok) return invalid("svm: " + ok.error().message);
  std::size_t total = 0;
  std::vector<int> blocks;
  for (auto kind : bundle.descriptors) {
    auto length = DescriptorLength(kind, bundle.pipeline, bundle.codebook ? &*bundle.codebook : nullptr);
    if (!length) return std::unexpected(length.error());
    total += static_cast<std::size_t>(*length);
    blocks.push_back(*length);
  }
  if (bundle.svm.Dimension() != total) {
    return invalid("the SVM expects " + std::to_string(bundle.svm.Dimension()) + " features, the descriptors give " +
                   std::to_string(total));
  }
  if (bundle.descriptors.size() > 1 && bundle.svm.kernel.block_sizes != blocks) {
    return invalid("the SVM's kernel blocks do not follow the descriptors' lengths");
  }
  if (bundle.ood) {
    const OodCalibration& o = *bundle.ood;
    const auto ascending_in = [](const std::vector<float>& v, float low, float high) {
      return std::is_sorted(v.begin(), v.end()) &&
             std::all_of(v.begin(), v.end(), [&](float x) { return std::isfinite(x) && x >= low && x <= high; });
    };
    constexpr float kInf = std::numeric_limits<float>::infinity();
    if (o.k < 1 || o.k > 100 || o.held_out.empty() || !ascending_in(o.held_out, -kInf, kInf) ||
        !(o.threshold > 0.0 && o.threshold <= 1.0)) {
      return invalid("the out-of-distribution calibration is malformed (k, ascending finite scores, threshold in (0, 1])");
    }
    const bool combined = !o.held_out_confidence.empty() || !o.held_out_atypicality.empty();
    if (combined && (o.held_out_confidence.size() != o.held_out.size() ||
                     o.held_out_atypicality.size() != o.held_out.size() ||
                     !ascending_in(o.held_out_confidence, 0.0f, 1.0f) ||
                     !ascending_in(o.held_out_atypicality, 0.0f, 2.0f))) {
      return invalid("the out-of-distribution calibration's confidences and atypicalities are malformed (one per "
                     "held-out sample, ascending, in [0, 1] and [0, 2])");
    }
  }
  if (static_cast<int>(bundle.classes.size()) != bundle.svm.num_classes) {
    return invalid(std::to_string(bundle.classes.size()) + " class names for " +
                   std::to_string(bundle.svm.num_classes) + " SVM classes");
  }
  return {};
}

std::string PipelineFingerprint(const PipelineParams& params) {
  // PipelineConfig has no map fields: plain serialisation is already deterministic.
  return ToProto(params).SerializeAsString();
}

std::string EncodeBundle(const ModelBundle& bundle) {
  v1::ModelBundle message;
  message.set_model_id(bundle.model_id);
  for (auto kind : bundle.descriptors) message.add_descriptors(static_cast<v1::DescriptorKind>(static_cast<int>(kind) + 1));
  *message.mutable_pipeline() = ToProto(bundle.pipeline);
  if (bundle.codebook) {
    auto* c = message.mutable_codebook();
    c->set_num_types(bundle.codebook->NumTypes());
    c->set_dimension(bundle.codebook->Dimension());
    c->mutable_centres()->Add(bundle.codebook->centres.data(),
                              bundle.codebook->centres.data() + bundle.codebook->centres.size());
    c->set_offset(bundle.codebook->offset);
  }
  *message.mutable_svm() = ToProto(bundle.svm);
  for (const auto& name : bundle.classes) message.add_classes(name);
  *message.mutable_summary() = ToProto(bundle.summary);
  if (bundle.ood) {
    auto* o = message.mutable_ood();
    o->set_k(bundle.ood->k);
    o->mutable_held_out()->Add(bundle.ood->held_out.begin(), bundle.ood->held_out.end());
    o->set_threshold(bundle.ood->threshold);
    o->mutable_held_out_confidence()->Add(bundle.ood->held_out_confidence.begin(), bundle.ood->held_out_confidence.end());
    o->mutable_held_out_atypicality()->Add(bundle.ood->held_out_atypicality.begin(),
                                          bundle.ood->held_out_atypicality.end());
  }

  // Deterministic: map fields in key order, so the same bundle always gives the same bytes.
  std::string payload;
  {
    google::protobuf::io::StringOutputStream stream(&payload);
    google::protobuf::io::CodedOutputStream coded(&stream);
    coded.SetSerializationDeterministic(true);
    message.SerializeToCodedStream(&coded);
  }
  return FrameBundlePayload(payload);
}

std::string FrameBundlePayload(std::string_view payload) {
  std::string out(kMagic);
  PutLittleEndian<std::uint32_t>(out, kBundleFormatVersion);
  PutLittleEndian<std::uint32_t>(out, Crc32(payload));
  PutLittleEndian<std::uint64_t>(out, payload.size());
  out += payload;
  return out;
}

namespace {

// The header (magic, version, CRC-32, length) checked; the payload it frames.
Result<std::string_view> FramedPayload(std::string_view bytes, const std::string& where) {
  const auto data_loss = [&](const std::string& what) { return MakeError(ErrorCode::kDataLoss, where + ": " + what); };
  // A file that does not start like a bundle is named as such, however short it is.
  if (bytes.substr(0, kMagic.size()) != kMagic.substr(0, std::min(bytes.size(), kMagic.size()))) {
    return data_loss("not a gsh model bundle (bad magic number)");
  }
  if (bytes.size() < kHeaderSize) {
    return data_loss("truncated: " + std::to_string(bytes.size()) + " bytes, the header alone needs " +
                     std::to_string(kHeaderSize));
  }
  const auto version = GetLittleEndian<std::uint32_t>(bytes, 8);
  if (version != kBundleFormatVersion) {
    return MakeError(ErrorCode::kFailedPrecondition, where + ": format version " + std::to_string(version) +
                                                         ", this build reads version " +
                                                         std::to_string(kBundleFormatVersion));
  }
  const auto crc = GetLittleEndian<std::uint32_t>(bytes, 12);
  const auto length = GetLittleEndian<std::uint64_t>(bytes, 16);
  if (length > kMaxPayload || length != bytes.size() - kHeaderSize) {
    return data_loss("truncated or padded: the header declares " + std::to_string(length) + " payload bytes, " +
                     std::to_string(bytes.size() - kHeaderSize) + " follow it");
  }
  const std::string_view payload = bytes.substr(kHeaderSize);
  if (Crc32(payload) != crc) return data_loss("corrupted (checksum mismatch)");
  return payload;
}

}  // namespace

Result<ModelBundle> DecodeBundle(std::string_view bytes, std::string_view source) {
  const std::string where = "model bundle '" + std::string(source) + "'";
  const auto data_loss = [&](const std::string& what) { return MakeError(ErrorCode::kDataLoss, where + ": " + what); };
  Result<std::string_view> payload = FramedPayload(bytes, where);
  if (!payload) return std::unexpected(payload.error());
  v1::ModelBundle message;
  if (!message.ParseFromArray(payload->data(), static_cast<int>(payload->size()))) {
    return data_loss("corrupted (the payload does not parse)");
  }

  ModelBundle bundle;
  bundle.model_id = message.model_id();
  for (int kind : message.descriptors()) {
    if (kind < 1 || kind > 5) return data_loss("unknown descriptor kind " + std::to_string(kind));
    bundle.descriptors.push_back(static_cast<DescriptorKind>(kind - 1));
  }
  auto pipeline = FromProto(message.pipeline());
  if (!pipeline) return data_loss(pipeline.error().message);
  bundle.pipeline = *pipeline;
  if (message.has_codebook()) {
    const auto& c = message.codebook();
    if (c.num_types() < 1 || c.dimension() < 1 ||
        static_cast<std::int64_t>(c.centres_size()) != std::int64_t{c.num_types()} * c.dimension()) {
      return data_loss("the codebook's centres do not match its size");
    }
    Codebook codebook;
    codebook.centres = Eigen::Map<const DescriptorMatrix>(c.centres().data(), c.num_types(), c.dimension());
    codebook.offset = c.offset();
    bundle.codebook = std::move(codebook);
  }
  auto svm = FromProto(message.svm());
  if (!svm) return data_loss(svm.error().message);
  bundle.svm = std::move(*svm);
  bundle.classes.assign(message.classes().begin(), message.classes().end());
  bundle.summary = FromProto(message.summary());
  if (message.has_ood()) {
    const auto& o = message.ood();
    bundle.ood = OodCalibration{o.k(),
                                {o.held_out().begin(), o.held_out().end()},
                                o.threshold(),
                                {o.held_out_confidence().begin(), o.held_out_confidence().end()},
                                {o.held_out_atypicality().begin(), o.held_out_atypicality().end()}};
  }
  if (auto ok = ValidateBundle(bundle); !ok) {
    return MakeError(ErrorCode::kInvalidArgument, where + ": inconsistent: " + ok.error().message);
  }
  return bundle;
}

Status WriteBundle(const ModelBundle& bundle, const std::filesystem::path& path) {
  if (auto ok = ValidateBundle(bundle); !ok) return ok;
  const std::string bytes = EncodeBundle(bundle);
  const auto temporary = std::filesystem::path(path.string() + ".partial");
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) return MakeError(ErrorCode::kNotFound, "cannot write '" + temporary.string() + "'");
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out.flush()) return MakeError(ErrorCode::kDataLoss, "short write to '" + temporary.string() + "'");
  }
  std::error_code ec;
  std::filesystem::rename(temporary, path, ec);
  if (ec) return MakeError(ErrorCode::kInternal, "cannot rename to '" + path.string() + "': " + ec.message());
  return {};
}

Result<ModelBundle> ReadBundle(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return MakeError(ErrorCode::kNotFound, "model bundle '" + path.string() + "': no such file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "model bundle '" + path.string() + "': cannot be opened");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return DecodeBundle(bytes, path.string());
}

}  // namespace gsh
