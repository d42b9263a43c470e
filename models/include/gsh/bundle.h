#pragma once
// The model bundle: one file holding everything the server needs to classify (pipeline
// parameters, codebook, SVM, class names) and how it was made. This module alone reads and
// writes it, so the trainer and the server cannot disagree.
//
// On disk: "GSHMODEL" (8 bytes) | format version (u32 LE) | CRC-32 of the payload (u32 LE) |
// payload length (u64 LE) | payload (the gsh.v1.ModelBundle protobuf, proto/gsh/v1/bundle.proto).

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "gsh/baselines.h"
#include "gsh/classifier.h"
#include "gsh/codebook.h"
#include "gsh/error.h"
#include "gsh/pipeline.h"

namespace gsh {

inline constexpr std::uint32_t kBundleFormatVersion = 1;

struct TrainingSummary {
  std::string command_line;
  std::string created_utc;
  std::string data_dir;
  std::string views;  // "complete", "partial" or "both"
  std::map<std::string, int> objects_per_class;
  std::map<std::string, int> samples_per_class;
  double cv_accuracy = 0.0;  // cross-validation grouped by object instance
  double cv_accuracy_std = 0.0;
  int cv_folds = 0;
  double chosen_c = 0.0;
  double chosen_gamma_factor = 0.0;
  std::string gsh_version;
  std::map<std::string, std::string> notes;
};

// What "typical" means for the model (issue 13): SupportSimilarity of held-out training samples
// (each against the support vectors of other objects), so that a query's similarity can be
// ranked against theirs (OodScore, gsh/classify.h). Bundles made since the combined score also
// hold the same samples' confidence (the top class probability of the cross-validation fold model
// that held the sample's object out) and their atypicality (OodAtypicality: the fraction of
// samples more similar plus the fraction more confident), so that a query is ranked by both;
// older bundles have neither and rank by similarity alone.
struct OodCalibration {
  int k = 3;                             // SupportSimilarity's k
  std::vector<float> held_out;           // the samples' similarities, ascending
  double threshold = 0.95;               // OOD score above which an answer is `unknown`
  std::vector<float> held_out_confidence;   // ascending, as many as held_out; or empty
  std::vector<float> held_out_atypicality;  // ascending, as many as held_out; or empty
};

struct ModelBundle {
  std::string model_id;
  std::vector<DescriptorKind> descriptors;  // the feature vector concatenates these, in order
  PipelineParams pipeline;
  std::optional<Codebook> codebook;  // present when a descriptor needs surface types
  SvmModel svm;
  std::vector<std::string> classes;  // name of SVM label i
  TrainingSummary summary;
  std::optional<OodCalibration> ood;  // absent in bundles made before issue 13
};

// Length of one descriptor's values under the bundle's parameters (GSH: pairs x bins).
Result<int> DescriptorLength(DescriptorKind kind, const PipelineParams& params, const Codebook* codebook);

// Checks that the parts agree: parameters valid, codebook present and valid where needed, the
// SVM's dimension equal to the descriptors' total length and its classes to the names.
Status ValidateBundle(const ModelBundle& bundle);

std::string EncodeBundle(const ModelBundle& bundle);
// The header (magic, format version, CRC-32, length) + `payload`: the frame EncodeBundle puts
// around the serialised message. Public for the bundle fuzzer, which mutates payloads.
std::string FrameBundlePayload(std::string_view payload);
// Bytes that differ whenever any pipeline parameter differs (the bundle's own encoding of them).
std::string PipelineFingerprint(const PipelineParams& params);
// `source` names the bytes' origin in error messages (a path).
Result<ModelBundle> DecodeBundle(std::string_view bytes, std::string_view source = "bundle");

// Writes atomically (a temporary file renamed into place) after validating.
Status WriteBundle(const ModelBundle& bundle, const std::filesystem::path& path);
// Fails with a clear message on a missing, truncated, corrupted, wrong-version or inconsistent
// file.
Result<ModelBundle> ReadBundle(const std::filesystem::path& path);

}  // namespace gsh
