#pragma once
// Comparing trainers' metrics rows bit for bit (determinism and resume tests).
#include <gtest/gtest.h>

#include <cmath>

#include "core/run_dir.hpp"

namespace cpo::rl::testing {

/// The row without its one wall-clock column.
inline MetricsRow without_timing(MetricsRow row) {
  std::erase_if(row, [](const auto& entry) { return entry.first == "charts/sps"; });
  return row;
}

/// The same keys and bit-identical values (NaN matches NaN).
inline void expect_same_rows(const MetricsRow& a, const MetricsRow& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].first, b[k].first);
    if (std::isnan(a[k].second)) {
      EXPECT_TRUE(std::isnan(b[k].second)) << a[k].first;
    } else {
      EXPECT_EQ(a[k].second, b[k].second) << a[k].first;  // bit-identical, not approximately
    }
  }
}

}  // namespace cpo::rl::testing
