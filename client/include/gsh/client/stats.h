#pragma once
// Latency statistics for the bench command.

#include <cstddef>
#include <span>
#include <vector>

namespace gsh::client {

// Nearest-rank percentile (q in [0, 100]) of ascending values: the smallest value with at least
// q % of the values at or below it, so it is always one of the measured values. 0 when empty.
double Percentile(std::span<const double> sorted, double q);

struct LatencySummary {
  std::size_t count = 0;
  double mean = 0.0;
  double p50 = 0.0;
  double p90 = 0.0;
  double p99 = 0.0;
  double max = 0.0;
};

LatencySummary SummariseLatencies(std::vector<double> milliseconds);

}  // namespace gsh::client
