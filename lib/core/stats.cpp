#include "core/stats.hpp"

#include <algorithm>
#include <stdexcept>
#include <vector>

namespace cpo {

double percentile(std::span<const double> values, double percent) {
  if (!(percent >= 0.0 && percent <= 100.0)) {
    throw std::invalid_argument("cpo statistics: percentile: percent must be in [0, 100]");
  }
  if (values.empty() || std::any_of(values.begin(), values.end(), [](double v) { return std::isnan(v); })) {
    return kUndefinedStatistic;
  }
  std::vector<double> sorted(values.begin(), values.end());
  const double position = percent / 100.0 * static_cast<double>(sorted.size() - 1);
  const auto below_index = static_cast<std::size_t>(std::floor(position));
  const double fraction = position - static_cast<double>(below_index);
  std::nth_element(sorted.begin(), sorted.begin() + below_index, sorted.end());
  const double below = sorted[below_index];
  if (below_index + 1 == sorted.size()) return below;
  const double above = *std::min_element(sorted.begin() + below_index + 1, sorted.end());
  // Interpolate from the nearer end, as numpy does, so that fraction 0 and 1 give the order
  // statistics exactly.
  const double difference = above - below;
  return fraction < 0.5 ? below + difference * fraction : above - difference * (1.0 - fraction);
}

}  // namespace cpo
