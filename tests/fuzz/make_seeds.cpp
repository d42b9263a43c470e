// Writes the binary seeds of tests/fuzz/corpus: fuzz_bundle/ (the small bundle, whole, as a
// payload, truncated and with a wrong version) and fuzz_request/ (classify and describe requests
// on small synthetic clouds). The text formats' seeds are written by hand. Deterministic, so a
// rerun rewrites the same bytes:
//   gsh_fuzz_seeds tests/fuzz/corpus
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <pcl/console/print.h>

#include "fuzz_support.h"
#include "gsh/classifier.h"
#include "gsh/svm_training.h"
#include "gsh/rpc.h"
#include "small_bundle.h"
#include "support/synthetic_shapes.h"

namespace {

namespace fs = std::filesystem;

void Write(const fs::path& path, char prefix, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.put(prefix);
  out << bytes;
  if (!out) gsh::fuzz::Fail("cannot write " + path.string());
  std::printf("%s  %zu bytes\n", path.c_str(), bytes.size() + 1);
}

void WriteBundleSeeds(const gsh::ModelBundle& bundle, const fs::path& dir) {
  fs::create_directories(dir);
  const std::string encoded = gsh::EncodeBundle(bundle);
  constexpr std::size_t kHeader = 24;
  Write(dir / "whole.bin", '\0', encoded);                      // even first byte: the file as is
  Write(dir / "payload.bin", '\1', encoded.substr(kHeader));     // odd: a payload, header added
  Write(dir / "header_only.bin", '\0', encoded.substr(0, kHeader));
  Write(dir / "truncated_half.bin", '\0', encoded.substr(0, encoded.size() / 2));
  Write(dir / "payload_truncated.bin", '\1', encoded.substr(kHeader, (encoded.size() - kHeader) / 3));
  std::string wrong_version = encoded;
  wrong_version[8] = '\2';
  Write(dir / "wrong_version.bin", '\0', wrong_version);
}

template <typename Request>
std::string Serialised(const gsh::Cloud& cloud, bool with_normals, auto&& fill) {
  Request request;
  gsh::Cloud c = cloud;
  if (!with_normals) c.normals.clear();
  gsh::rpc::CloudToProto(c, request.mutable_cloud());
  fill(request);
  return request.SerializeAsString();
}

void WriteRequestSeeds(const fs::path& dir) {
  using gsh::v1::ClassifyCloudRequest;
  using gsh::v1::ComputeDescriptorRequest;
  namespace t = gsh::test;
  fs::create_directories(dir);
  // Classify (first byte even; 0x06 also cancels at the third stop check).
  Write(dir / "classify_sphere.bin", '\0',
        Serialised<ClassifyCloudRequest>(t::MakeSphere(200), false, [](auto& r) { r.set_top_k(0); }));
  Write(dir / "classify_box_top1.bin", '\0', Serialised<ClassifyCloudRequest>(t::MakeBoxSurface(150), true, [](auto& r) {
          r.set_top_k(1);
          r.set_client_tag("box");
        }));
  Write(dir / "classify_cylinder_stop3.bin", '\x06',
        Serialised<ClassifyCloudRequest>(t::MakeCylinder(120), false, [](auto& r) { r.set_top_k(2); }));
  Write(dir / "classify_plane.bin", '\0',
        Serialised<ClassifyCloudRequest>(t::MakePlanePatch(80), false, [](auto&) {}));
  Write(dir / "classify_line.bin", '\0', Serialised<ClassifyCloudRequest>(t::MakeLine(20), false, [](auto&) {}));
  Write(dir / "classify_three_points.bin", '\0',
        Serialised<ClassifyCloudRequest>(t::MakeSphere(3), false, [](auto&) {}));
  // The sphere with a support plane under it (z = -0.8, 0.05): Cloud.support_plane's path.
  Write(dir / "classify_sphere_support_plane.bin", '\0',
        Serialised<ClassifyCloudRequest>(t::MakeSphere(200), false, [](auto& r) {
          r.set_top_k(0);
          for (float v : {0.0f, 0.0f, 1.0f, 0.8f, 0.05f}) r.mutable_cloud()->add_support_plane(v);
        }));
  // Describe (first byte odd), one per kind and the model's own.
  for (int kind = 0; kind <= 5; ++kind) {
    Write(dir / ("describe_kind" + std::to_string(kind) + ".bin"), '\1',
          Serialised<ComputeDescriptorRequest>(t::MakeTorus(120), kind == 3, [kind](auto& r) {
            r.set_kind(static_cast<gsh::v1::DescriptorKind>(kind));
          }));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <corpus dir>\n", argv[0]);
    return 2;
  }
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  gsh::SilenceLibsvmOutput();
  const fs::path out = argv[1];
  auto bundle = gsh::fuzz::TrainSmallBundle(gsh::fuzz::ScratchDir());
  if (!bundle) gsh::fuzz::Fail("cannot train the small bundle: " + bundle.error().message);
  WriteBundleSeeds(*bundle, out / "fuzz_bundle");
  WriteRequestSeeds(out / "fuzz_request");
  return 0;
}
