#pragma once
// The hostile-input table: requests a careless or malicious client can send, each with the status
// the server must answer. One list serves the e2e test (codes and messages, against the real
// gsh-server) and the hostile-input benchmark (how long each answer takes), so the README's table
// is the one both check. The server runs with HostileServerFlags().

#include <cmath>
#include <functional>
#include <limits>
#include <ostream>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "gsh/client/calls.h"
#include "gsh/v1/gsh.grpc.pb.h"

namespace gsh::e2e {

inline constexpr int kHostileMaxPoints = 5000;
inline constexpr int kHostileMaxMessageBytes = 1 << 20;

inline std::vector<std::string> HostileServerFlags() {
  return {"--workers", "1", "--max-points", std::to_string(kHostileMaxPoints), "--max-message-bytes",
          std::to_string(kHostileMaxMessageBytes)};
}

// Points on a sphere of the given radius (golden-angle spiral), centred at (2, 0, 0) so that
// viewpoint-dependent descriptors (VFH) have a viewpoint away from the centroid.
inline v1::Cloud SphereCloud(int points, float radius = 1.0f) {
  v1::Cloud cloud;
  for (int i = 0; i < points; ++i) {
    const float z = 1.0f - 2.0f * (static_cast<float>(i) + 0.5f) / static_cast<float>(points);
    const float r = std::sqrt(1.0f - z * z);
    const float phi = 2.3999632f * static_cast<float>(i);
    for (float v : {2.0f + radius * r * std::cos(phi), radius * r * std::sin(phi), radius * z}) cloud.add_xyz(v);
  }
  return cloud;
}

inline v1::Cloud CloudOf(const std::vector<float>& xyz) {
  v1::Cloud cloud;
  for (float v : xyz) cloud.add_xyz(v);
  return cloud;
}

struct HostileCase {
  std::string name;         // test and benchmark name
  std::string description;  // for the README table
  // ClassifyCloud request (the default) ...
  v1::ClassifyCloudRequest classify;
  // ... or, when set, a ComputeDescriptor request instead.
  bool describe = false;
  v1::ComputeDescriptorRequest descriptor;
  grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT;
  std::vector<std::string> message_has;  // each must appear in the status message
  // Cloud cases are also sent as ComputeDescriptor(ESF), which every model can compute.
  bool also_describe = true;
};

// GoogleTest names the case in its output instead of dumping its bytes.
inline void PrintTo(const HostileCase& c, std::ostream* out) { *out << c.name; }

// Sends the case's request; OK answers are returned as an OK status.
inline grpc::Status SendHostile(v1::Classifier::Stub& stub, const HostileCase& c, double timeout_s) {
  if (c.describe) {
    auto r = client::ComputeDescriptor(stub, c.descriptor, timeout_s);
    return r ? grpc::Status::OK : r.error();
  }
  auto r = client::ClassifyCloud(stub, c.classify, timeout_s);
  return r ? grpc::Status::OK : r.error();
}

inline std::vector<HostileCase> HostileCases() {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<HostileCase> cases;
  const auto cloud_case = [&](std::string name, std::string description, v1::Cloud cloud,
                              std::vector<std::string> message_has,
                              grpc::StatusCode code = grpc::StatusCode::INVALID_ARGUMENT) {
    HostileCase c;
    c.name = std::move(name);
    c.description = std::move(description);
    *c.classify.mutable_cloud() = std::move(cloud);
    c.code = code;
    c.message_has = std::move(message_has);
    cases.push_back(std::move(c));
  };

  cloud_case("Empty", "empty cloud", v1::Cloud{}, {"empty"});
  cloud_case("OnePoint", "1 point", CloudOf({0, 0, 0}), {"1 points"});
  cloud_case("TwoPoints", "2 points", CloudOf({0, 0, 0, 1, 1, 1}), {"2 points"});
  cloud_case("ThreePoints", "3 points", CloudOf({0, 0, 0, 1, 0, 0, 0, 1, 0}), {"3 points"});
  {
    std::vector<float> line;
    for (int i = 0; i < 500; ++i) line.insert(line.end(), {0.01f * static_cast<float>(i), 0.5f, 0.5f});
    cloud_case("Collinear", "500 collinear points", CloudOf(line), {"collinear"});
  }
  {
    std::vector<float> plane;
    for (int i = 0; i < 625; ++i) {
      plane.insert(plane.end(), {0.01f * static_cast<float>(i % 25), 0.01f * static_cast<float>(i / 25), 1.0f});
    }
    // A flat patch is a legitimate partial view (a table top, a box face): it is classified.
    cloud_case("Coplanar", "625 coplanar points (a flat patch: a valid view, classified)", CloudOf(plane), {},
               grpc::StatusCode::OK);
  }
  {
    std::vector<float> same;
    for (int i = 0; i < 500; ++i) same.insert(same.end(), {0.5f, 0.5f, 0.5f});
    cloud_case("AllIdentical", "500 copies of one point", CloudOf(same), {"identical"});
  }
  {
    v1::Cloud cloud = SphereCloud(1200);
    cloud.set_xyz(7, nan);
    cloud_case("NanCoordinate", "a NaN coordinate", cloud, {"xyz[7]", "not finite"});
  }
  {
    v1::Cloud cloud = SphereCloud(1200);
    cloud.set_xyz(0, -inf);
    cloud_case("InfCoordinate", "an infinite coordinate", cloud, {"xyz[0]", "not finite"});
  }
  {
    v1::Cloud cloud = SphereCloud(1200);
    for (float& v : *cloud.mutable_xyz()) v *= 1e38f;
    cloud_case("HugeCoordinates", "coordinates near 1e38 (squared distances overflow float)", cloud, {"exceeds"});
  }
  cloud_case("TinyCloud", "a cloud 1e-30 across", SphereCloud(1200, 1e-30f), {"below"});
  cloud_case("OverPointLimit", "one point over --max-points",
             SphereCloud(kHostileMaxPoints + 1),
             {std::to_string(kHostileMaxPoints + 1), std::to_string(kHostileMaxPoints)});
  // 80,000 points (960 KB): under the message limit, far over the point limit; rejected on the
  // count of xyz values before the cloud is copied out of the message.
  cloud_case("FarOverPointLimit", "16x --max-points, just under the message limit", SphereCloud(80000),
             {"80000", std::to_string(kHostileMaxPoints)});
  // gRPC itself refuses a message over --max-message-bytes, before the service sees it.
  cloud_case("OverMessageLimit", "a message over --max-message-bytes (1 MiB)", SphereCloud(100000),
             {"larger than max"}, grpc::StatusCode::RESOURCE_EXHAUSTED);
  {
    v1::Cloud cloud = SphereCloud(1200);
    cloud.add_xyz(1.0f);
    cloud_case("XyzNotMultipleOfThree", "xyz length not a multiple of 3", cloud, {"multiple of 3"});
  }
  {
    v1::Cloud cloud = SphereCloud(1200);
    for (int i = 0; i < 30; ++i) cloud.add_normals(i % 3 == 2 ? 1.0f : 0.0f);
    cloud_case("NormalsCountMismatch", "10 normals for 1200 points", cloud, {"normals", "30"});
  }
  {
    v1::Cloud cloud = SphereCloud(1200);
    for (int i = 0; i < cloud.xyz_size(); ++i) cloud.add_normals(i % 3 == 2 ? 1.0f : 0.0f);
    cloud.set_normals(5, nan);
    cloud_case("NanNormal", "a NaN normal", cloud, {"normals[5]", "not finite"});
  }
  {
    HostileCase c;
    c.name = "UnknownDescriptorKind";
    c.description = "ComputeDescriptor with descriptor kind 42";
    c.describe = true;
    *c.descriptor.mutable_cloud() = SphereCloud(1200);
    c.descriptor.set_kind(static_cast<v1::DescriptorKind>(42));
    c.message_has = {"42"};
    c.also_describe = false;
    cases.push_back(std::move(c));
  }
  for (int top_k : {-1, 1000}) {
    HostileCase c;
    c.name = top_k < 0 ? "NegativeTopK" : "TopKOverClassCount";
    c.description = "top_k = " + std::to_string(top_k);
    *c.classify.mutable_cloud() = SphereCloud(1200);
    c.classify.set_top_k(top_k);
    c.message_has = {"top_k", std::to_string(top_k)};
    c.also_describe = false;
    cases.push_back(std::move(c));
  }
  for (double threshold : {-0.5, 2.0}) {
    HostileCase c;
    c.name = threshold < 0 ? "NegativeUnknownThreshold" : "UnknownThresholdOverOne";
    c.description = "unknown_threshold = " + std::string(threshold < 0 ? "-0.5" : "2");
    *c.classify.mutable_cloud() = SphereCloud(1200);
    c.classify.set_unknown_threshold(threshold);
    c.message_has = {"unknown_threshold", threshold < 0 ? "-0.5" : "2"};
    c.also_describe = false;
    cases.push_back(std::move(c));
  }
  {
    HostileCase c;
    c.name = "LongClientTag";
    c.description = "a 10,000-byte `client_tag`";
    *c.classify.mutable_cloud() = SphereCloud(1200);
    c.classify.set_client_tag(std::string(10000, 't'));
    c.message_has = {"client_tag is 10000 bytes; at most 256"};
    c.also_describe = false;
    cases.push_back(std::move(c));
  }
  return cases;
}

}  // namespace gsh::e2e
