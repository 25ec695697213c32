// lib/eval/statistics against SciPy and statsmodels on fixed data sets (issue 19): the golden
// values in tests/data/eval/stats_golden.json were computed once by scripts/stats_golden.py (the
// command and the library versions are stored in the file); this test needs no Python.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "eval/statistics.hpp"

namespace cpo::eval {
namespace {

using nlohmann::json;

json golden() {
  std::ifstream in(std::string(CPO_TEST_DATA_DIR) + "/eval/stats_golden.json");
  EXPECT_TRUE(in.good()) << "tests/data/eval/stats_golden.json is missing";
  return json::parse(in);
}

std::vector<std::vector<double>> groups_of(const json& dataset) {
  return dataset.at("groups").get<std::vector<std::vector<double>>>();
}

/// |actual - expected| <= tolerance * max(1, |expected|).
void expect_close(double actual, double expected, double tolerance, const std::string& what) {
  EXPECT_NEAR(actual, expected, tolerance * std::max(1.0, std::abs(expected))) << what;
}

TEST(StatisticsGolden, TheFileSaysHowItWasMade) {
  const json g = golden();
  EXPECT_NE(g.at("command").get<std::string>().find("scripts/stats_golden.py"), std::string::npos);
  EXPECT_TRUE(g.at("versions").contains("scipy"));
  EXPECT_TRUE(g.at("versions").contains("statsmodels"));
  EXPECT_GE(g.at("datasets").size(), 10u);
}

TEST(StatisticsGolden, WelchAndCohensDMatchScipy) {
  int pairs = 0;
  const json g = golden();
  for (const json& dataset : g.at("datasets")) {
    const std::vector<std::vector<double>> groups = groups_of(dataset);
    for (const json& expected : dataset.at("welch")) {
      const auto& a = groups.at(expected.at("a").get<std::size_t>());
      const auto& b = groups.at(expected.at("b").get<std::size_t>());
      const std::string what = dataset.at("name").get<std::string>() + " " + expected.at("a").dump() + "-" +
                               expected.at("b").dump();
      const WelchResult r = welch_t_test(a, b);
      expect_close(r.t, expected.at("t"), 1e-10, what + " t");
      expect_close(r.df, expected.at("df"), 1e-10, what + " df");
      // p to 1e-10 absolute and, in the tails, relative.
      EXPECT_NEAR(r.p, expected.at("p").get<double>(), 1e-10 + 1e-8 * expected.at("p").get<double>()) << what << " p";
      expect_close(r.mean_difference, expected.at("mean_difference"), 1e-12, what + " difference");
      // SciPy 1.10's t.ppf is good to ~1e-9 (statistics_test.cpp): the interval to 1e-8.
      expect_close(r.ci95[0], expected.at("ci95")[0], 1e-8, what + " ci low");
      expect_close(r.ci95[1], expected.at("ci95")[1], 1e-8, what + " ci high");
      expect_close(cohens_d(a, b), expected.at("cohens_d"), 1e-11, what + " d");
      ++pairs;
    }
  }
  EXPECT_GE(pairs, 50);
}

TEST(StatisticsGolden, AnovaMatchesScipyAndStatsmodels) {
  const json g = golden();
  for (const json& dataset : g.at("datasets")) {
    const std::vector<std::vector<double>> groups = groups_of(dataset);
    if (groups.size() < 2) continue;
    const std::string what = dataset.at("name").get<std::string>();
    const json& expected = dataset.at("anova");
    const AnovaResult r = one_way_anova(groups);
    expect_close(r.f, expected.at("f"), 1e-10, what + " F");
    EXPECT_NEAR(r.p, expected.at("p").get<double>(), 1e-12 + 1e-8 * expected.at("p").get<double>()) << what;
    expect_close(r.f, expected.at("statsmodels_f"), 1e-10, what + " F (statsmodels)");
    EXPECT_NEAR(r.p, expected.at("statsmodels_p").get<double>(), 1e-12 + 1e-8 * expected.at("statsmodels_p").get<double>())
        << what;
  }
}

TEST(StatisticsGolden, TukeyMatchesScipyAndStatsmodelsTables) {
  int compared = 0;
  const json g = golden();
  for (const json& dataset : g.at("datasets")) {
    const std::vector<std::vector<double>> groups = groups_of(dataset);
    if (groups.size() < 2) continue;
    const std::vector<TukeyPair> pairs = tukey_hsd(groups);
    const json& expected = dataset.at("tukey");
    ASSERT_EQ(pairs.size(), expected.size()) << dataset.at("name");
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const json& e = expected[i];
      const std::string what = dataset.at("name").get<std::string>() + " pair " + std::to_string(i);
      ASSERT_EQ(pairs[i].group_a, e.at("a").get<std::size_t>()) << what;
      ASSERT_EQ(pairs[i].group_b, e.at("b").get<std::size_t>()) << what;
      expect_close(pairs[i].mean_difference, e.at("mean_difference"), 1e-12, what + " difference");
      // SciPy's exact studentized range: to the documented ~1e-9 of our CDF and its quantile.
      EXPECT_NEAR(pairs[i].p_adjusted, e.at("p").get<double>(), 1e-8) << what << " p";
      expect_close(pairs[i].ci95[0], e.at("ci95")[0], 1e-8, what + " ci low");
      expect_close(pairs[i].ci95[1], e.at("ci95")[1], 1e-8, what + " ci high");
      // statsmodels: the same difference (its sign is mean_b - mean_a); its p-values and intervals
      // come from an interpolated table (~1e-3; p clipped to [0.001, 0.9]).
      expect_close(pairs[i].mean_difference, -e.at("statsmodels_meandiff").get<double>(), 1e-12, what + " statsmodels");
      const double sm_p = e.at("statsmodels_p").get<double>();
      if (sm_p > 0.001 && sm_p < 0.9) {
        EXPECT_NEAR(pairs[i].p_adjusted, sm_p, 5e-3) << what << " p (statsmodels)";
      }
      expect_close(-pairs[i].ci95[1], e.at("statsmodels_ci95")[0], 5e-3, what + " ci (statsmodels)");
      expect_close(-pairs[i].ci95[0], e.at("statsmodels_ci95")[1], 5e-3, what + " ci (statsmodels)");
      ++compared;
    }
  }
  EXPECT_GE(compared, 50);
}

}  // namespace
}  // namespace cpo::eval
