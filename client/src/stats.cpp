#include "gsh/client/stats.h"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace gsh::client {

double Percentile(std::span<const double> sorted, double q) {
  if (sorted.empty()) return 0.0;
  const double rank = std::ceil(std::clamp(q, 0.0, 100.0) / 100.0 * static_cast<double>(sorted.size()));
  const auto index = static_cast<std::size_t>(std::max(rank, 1.0)) - 1;
  return sorted[std::min(index, sorted.size() - 1)];
}

LatencySummary SummariseLatencies(std::vector<double> milliseconds) {
  LatencySummary out;
  if (milliseconds.empty()) return out;
  std::sort(milliseconds.begin(), milliseconds.end());
  out.count = milliseconds.size();
  out.mean = std::accumulate(milliseconds.begin(), milliseconds.end(), 0.0) / static_cast<double>(out.count);
  out.p50 = Percentile(milliseconds, 50.0);
  out.p90 = Percentile(milliseconds, 90.0);
  out.p99 = Percentile(milliseconds, 99.0);
  out.max = milliseconds.back();
  return out;
}

}  // namespace gsh::client
