#include "gsh/client/fusion.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace gsh::client {
namespace {

grpc::Status Invalid(const std::string& message) {
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "--fuse: " + message);
}

// Each class's sum of log probabilities over the views (floored), after checking that every view
// ranks the same classes, each once, from one model.
CallResult<std::map<std::string, double>> LogSums(std::span<const v1::ClassifyCloudResponse> views) {
  if (views.empty()) return std::unexpected(Invalid("no view was classified"));
  std::map<std::string, double> log_sum;  // by class name
  for (const v1::LabelScore& l : views.front().labels()) log_sum[l.label()] = 0.0;
  if (log_sum.size() < 2 || log_sum.size() != static_cast<std::size_t>(views.front().labels_size())) {
    return std::unexpected(Invalid("view 0 ranks " + std::to_string(views.front().labels_size()) +
                                   " labels; every class, each once, is needed (top_k 0)"));
  }
  for (std::size_t v = 0; v < views.size(); ++v) {
    const v1::ClassifyCloudResponse& r = views[v];
    const std::string view = "view " + std::to_string(v);
    if (r.model_id() != views.front().model_id()) return std::unexpected(Invalid(view + " comes from another model"));
    if (static_cast<std::size_t>(r.labels_size()) != log_sum.size()) {
      return std::unexpected(Invalid(view + " ranks " + std::to_string(r.labels_size()) + " labels, view 0 " +
                                     std::to_string(log_sum.size())));
    }
    for (const v1::LabelScore& l : r.labels()) {
      const auto it = log_sum.find(l.label());
      if (it == log_sum.end()) {
        return std::unexpected(Invalid(view + " ranks label '" + l.label() + "', view 0 does not"));
      }
      if (!(std::isfinite(l.score()) && l.score() >= 0.0f)) {
        return std::unexpected(Invalid(view + " has no finite score >= 0 for '" + l.label() + "'"));
      }
      it->second += std::log(std::max(static_cast<double>(l.score()), kFuseFloor));
    }
  }
  return log_sum;
}

}  // namespace

CallResult<v1::ClassifyCloudResponse> FuseViews(std::span<const v1::ClassifyCloudResponse> views, double threshold,
                                                std::size_t top_k) {
  auto log_sum = LogSums(views);
  if (!log_sum) return std::unexpected(log_sum.error());
  // exp of the log-sums less their maximum, so that many views do not underflow.
  double top = -INFINITY;
  for (const auto& [label, s] : *log_sum) top = std::max(top, s);
  std::vector<std::pair<std::string, double>> ranked;  // in name order, so ties stay by name
  double total = 0.0;
  for (const auto& [label, s] : *log_sum) {
    ranked.emplace_back(label, std::exp(s - top));
    total += ranked.back().second;
  }
  std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.second > b.second; });
  v1::ClassifyCloudResponse out;
  out.set_model_id(views.front().model_id());
  const std::size_t keep = top_k == 0 ? ranked.size() : std::min(top_k, ranked.size());
  for (std::size_t i = 0; i < keep; ++i) {
    v1::LabelScore* l = out.add_labels();
    l->set_label(ranked[i].first);
    l->set_score(static_cast<float>(ranked[i].second / total));
  }
  const bool every_ood =
      std::all_of(views.begin(), views.end(), [](const v1::ClassifyCloudResponse& r) { return r.has_ood_score(); });
  if (every_ood) {
    double sum = 0.0;
    for (const v1::ClassifyCloudResponse& r : views) sum += r.ood_score();
    const double mean = sum / static_cast<double>(views.size());
    out.set_ood_score(mean);
    out.set_unknown(threshold > 0.0 && mean > threshold);
  }
  return out;
}

}  // namespace gsh::client
