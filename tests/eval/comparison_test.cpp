#include "eval/comparison.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/error.hpp"

namespace cpo::eval {
namespace {

/// A cpo-eval --json document with the fields the comparison reads.
EvalDocument doc(const std::string& method, const std::string& run, const std::string& condition, double ret,
                 double collision, std::optional<double> cfs = 0.5, double p99 = 0.2) {
  json d = {{"env", "driving"},
            {"condition", condition},
            {"run", run},
            {"return", {{"mean", ret}, {"sd", 1.0}}},
            {"success_rate", 1.0 - collision},
            {"collision_rate", collision},
            {"latency_ms", {{"mean", p99 / 2}, {"p50", p99 / 4}, {"p99", p99}}}};
  if (cfs) d["cfs"] = *cfs;
  return {method, run + "/eval-" + condition + ".json", d};
}

/// Two methods x three runs x two conditions with hand-checkable numbers.
std::vector<EvalDocument> two_methods() {
  std::vector<EvalDocument> docs;
  const double ppo_train[] = {9.0, 9.5, 10.0}, ppo_monsoon[] = {4.5, 4.75, 6.0};
  const double cpo_train[] = {8.0, 8.5, 9.0}, cpo_monsoon[] = {8.0, 8.5, 8.1};
  for (int s = 0; s < 3; ++s) {
    const std::string n = std::to_string(s);
    docs.push_back(doc("ppo", "ppo-" + n, "train", ppo_train[s], 0.10 + 0.01 * s));
    docs.push_back(doc("ppo", "ppo-" + n, "monsoon", ppo_monsoon[s], 0.30 + 0.01 * s));
    docs.push_back(doc("cpo", "cpo-" + n, "monsoon", cpo_monsoon[s], 0.05 + 0.01 * s));  // order does not matter
    docs.push_back(doc("cpo", "cpo-" + n, "train", cpo_train[s], 0.02 + 0.01 * s));
  }
  return docs;
}

TEST(Comparison, SummariesPerMethodConditionAndMetric) {
  const Comparison c = compare(two_methods(), {});
  EXPECT_EQ(c.methods, (std::vector<std::string>{"ppo", "cpo"}));
  EXPECT_EQ(c.baseline, "ppo");
  EXPECT_EQ(c.groups, (std::vector<std::string>{"train", "monsoon", "across"}));
  const Cell* ret = c.find("ppo", "train", "return");
  ASSERT_NE(ret, nullptr);
  EXPECT_EQ(ret->summary.n, 3u);
  EXPECT_DOUBLE_EQ(ret->summary.mean, 9.5);
  EXPECT_DOUBLE_EQ(ret->summary.sd, 0.5);
  // df = 2 has a closed-form quantile: t(p) = (2p - 1) / sqrt(2p(1 - p)).
  const double t975 = 0.95 / std::sqrt(2 * 0.975 * 0.025);
  EXPECT_NEAR(ret->summary.ci95[1] - 9.5, t975 * 0.5 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(c.find("cpo", "monsoon", "collision_rate")->summary.mean, 0.06, 1e-12);
  EXPECT_EQ(c.find("ppo", "train", "return_kept"), nullptr);  // the reference condition keeps 100% by definition
}

TEST(Comparison, DerivedMetricsArePerRun) {
  const Comparison c = compare(two_methods(), {});
  const Cell* kept = c.find("ppo", "monsoon", "return_kept");
  ASSERT_NE(kept, nullptr);
  // Runs sorted by name: ppo-0, ppo-1, ppo-2 -> 4.5/9, 4.75/9.5, 6/10.
  ASSERT_EQ(kept->values.size(), 3u);
  EXPECT_DOUBLE_EQ(kept->values[0], 0.5);
  EXPECT_DOUBLE_EQ(kept->values[1], 0.5);
  EXPECT_DOUBLE_EQ(kept->values[2], 0.6);
  const Cell* stability = c.find("cpo", "across", "stability");
  ASSERT_NE(stability, nullptr);
  // sd of {8, 8} = 0, {8.5, 8.5} = 0, {9, 8.1} = 0.9 / sqrt(2).
  EXPECT_NEAR(stability->values[0], 0.0, 1e-15);
  EXPECT_NEAR(stability->values[2], 0.9 / std::sqrt(2.0), 1e-12);
}

TEST(Comparison, WelchTestsAgainstTheBaseline) {
  const Comparison c = compare(two_methods(), {});
  const auto test = std::find_if(c.tests.begin(), c.tests.end(), [](const MetricTest& t) {
    return t.method == "cpo" && t.group == "train" && t.metric == "return";
  });
  ASSERT_NE(test, c.tests.end());
  // Equal sd 0.5 and n 3 on both sides: t = -1 / sqrt(0.25/3 * 2), df = 4.
  EXPECT_NEAR(test->welch.mean_difference, -1.0, 1e-12);
  EXPECT_NEAR(test->welch.t, -1.0 / std::sqrt(0.5 / 3.0), 1e-12);
  EXPECT_NEAR(test->welch.df, 4.0, 1e-12);
  EXPECT_NEAR(test->cohens_d, -2.0, 1e-12);
  for (const MetricTest& t : c.tests) EXPECT_NE(t.method, "ppo");
  // Choosing the other baseline flips the sign.
  const Comparison flipped = compare(two_methods(), {"cpo", "train"});
  const auto other = std::find_if(flipped.tests.begin(), flipped.tests.end(), [](const MetricTest& t) {
    return t.method == "ppo" && t.group == "train" && t.metric == "return";
  });
  ASSERT_NE(other, flipped.tests.end());
  EXPECT_NEAR(other->welch.t, -test->welch.t, 1e-12);
}

TEST(Comparison, JsonHasTheIssueShape) {
  const json j = comparison_to_json(compare(two_methods(), {}));
  for (const char* method : {"ppo", "cpo"}) {
    for (const char* cond : {"train", "monsoon"}) {
      for (const char* metric : {"return", "success_rate", "collision_rate", "cfs", "latency_p99_ms"}) {
        const json& cell = j.at("methods").at(method).at(cond).at(metric);
        EXPECT_TRUE(cell.at("mean").is_number()) << method << cond << metric;
        EXPECT_TRUE(cell.at("sd").is_number());
        EXPECT_EQ(cell.at("ci95").size(), 2u);
      }
    }
  }
  EXPECT_TRUE(j.at("tests").at("cpo_vs_ppo").at("monsoon").at("collision_rate").at("p").is_number());
  EXPECT_FALSE(j.contains("paper"));
}

TEST(Comparison, OptionalCfsAndUndefinedTests) {
  std::vector<EvalDocument> docs = {doc("a", "a-0", "train", 1.0, 0.0, std::nullopt),
                                    doc("b", "b-0", "train", 2.0, 0.0, std::nullopt)};
  const Comparison c = compare(docs, {});
  EXPECT_EQ(std::count(c.metrics.begin(), c.metrics.end(), "cfs"), 0);
  EXPECT_EQ(std::count(c.groups.begin(), c.groups.end(), "across"), 0);  // one condition: no stability
  ASSERT_FALSE(c.tests.empty());
  EXPECT_TRUE(std::isnan(c.tests.front().welch.p));  // one run per side: no test, reported as n/a
  EXPECT_TRUE(comparison_to_json(c).at("tests").at("b_vs_a").at("train").at("return").at("p").is_null());
  EXPECT_NE(comparison_markdown(c).find("n/a"), std::string::npos);
}

TEST(Comparison, BadDocumentsNameFileAndPointer) {
  std::vector<EvalDocument> docs = two_methods();
  docs[1].document.erase("collision_rate");
  try {
    compare(docs, {});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), docs[1].file);
    EXPECT_EQ(e.location(), "/collision_rate");
  }
  docs = two_methods();
  docs.push_back(docs[0]);
  EXPECT_THROW(compare(docs, {}), InputError);  // the same run and condition twice
  docs = two_methods();
  docs[0].document.erase("condition");
  EXPECT_THROW(compare(docs, {}), InputError);
  EXPECT_THROW(compare(two_methods(), {"dac", "train"}), InputError);
}

json paper_numbers() {
  return json::parse(R"({"label": "paper", "source": "Table 4", "notes": ["aggregated"],
    "methods": {"cpo": {"train": {"return": {"mean": 9.72, "sd": 0.31}, "collision_rate": {"mean": 0.032}},
                        "across": {"stability": {"mean": 0.31}}}}})");
}

TEST(Comparison, PaperNumbersArePrintedAndLabelled) {
  const Comparison c = compare(two_methods(), {});
  const json paper = paper_numbers();
  EXPECT_NO_THROW(validate_paper_numbers(paper, "paper.json"));
  const std::string md = comparison_markdown(c, paper);
  EXPECT_NE(md.find("| cpo (paper) | train | | 9.72 ± 0.31 |"), std::string::npos) << md;
  EXPECT_NE(md.find("3.2 ± n/a %"), std::string::npos) << md;
  EXPECT_NE(md.find("not ours"), std::string::npos);
  const std::string csv = comparison_csv(c, paper);
  EXPECT_NE(csv.find("paper,cpo,train,return,,9.72,0.31"), std::string::npos) << csv;
  EXPECT_EQ(comparison_to_json(c, paper).at("paper"), paper);
  json bad = paper;
  bad["methods"]["cpo"]["train"]["retrun"] = {{"mean", 1.0}};
  try {
    validate_paper_numbers(bad, "paper.json");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.location(), "/methods/cpo/train/retrun");
  }
}

TEST(Comparison, CsvIsRectangular) {
  const std::string csv = comparison_csv(compare(two_methods(), {}), paper_numbers());
  std::size_t expected = std::string::npos;
  std::size_t start = 0;
  int rows = 0;
  while (start < csv.size()) {
    const std::size_t end = csv.find('\n', start);
    const std::string line = csv.substr(start, end - start);
    const std::size_t commas = static_cast<std::size_t>(std::count(line.begin(), line.end(), ','));
    if (expected == std::string::npos) expected = commas;
    EXPECT_EQ(commas, expected) << line;
    start = end + 1;
    ++rows;
  }
  EXPECT_GT(rows, 20);
}

/// The golden file's plant_growth data set (tests/data/eval/stats_golden.json, SciPy and
/// statsmodels): three groups of 10, as the return of three methods' runs under "train", with a
/// second condition so the across group exists too.
json plant_growth() {
  std::ifstream in(std::string(CPO_TEST_DATA_DIR) + "/eval/stats_golden.json");
  const json golden = json::parse(in);
  for (const json& dataset : golden.at("datasets"))
    if (dataset.at("name") == "plant_growth") return dataset;
  ADD_FAILURE() << "no plant_growth data set";
  return json::object();
}

std::vector<EvalDocument> three_methods(const json& dataset) {
  const char* names[] = {"ppo", "dac", "cpo"};
  std::vector<EvalDocument> docs;
  for (std::size_t m = 0; m < 3; ++m) {
    const std::vector<double> returns = dataset.at("groups").at(m).get<std::vector<double>>();
    for (std::size_t r = 0; r < returns.size(); ++r) {
      const std::string run = std::string(names[m]) + "-" + std::to_string(r);
      docs.push_back(doc(names[m], run, "train", returns[r], 0.1));
      docs.push_back(doc(names[m], run, "monsoon", returns[r] - 1.0 - 0.1 * static_cast<double>(m), 0.2));
    }
  }
  return docs;
}

TEST(Comparison, AnovaAndTukeyAcrossThreeMethodsMatchTheGoldenValues) {
  const json dataset = plant_growth();
  const Comparison c = compare(three_methods(dataset), {});
  const auto found = std::find_if(c.anovas.begin(), c.anovas.end(),
                                  [](const MetricAnova& a) { return a.group == "train" && a.metric == "return"; });
  ASSERT_NE(found, c.anovas.end());
  EXPECT_EQ(found->methods, (std::vector<std::string>{"ppo", "dac", "cpo"}));
  EXPECT_NEAR(found->anova.f, dataset.at("anova").at("f").get<double>(), 1e-10);
  EXPECT_NEAR(found->anova.p, dataset.at("anova").at("p").get<double>(), 1e-10);
  EXPECT_DOUBLE_EQ(found->anova.df_between, 2.0);
  EXPECT_DOUBLE_EQ(found->anova.df_within, 27.0);
  ASSERT_EQ(found->pairs.size(), 3u);
  const char* pair_names[][2] = {{"ppo", "dac"}, {"ppo", "cpo"}, {"dac", "cpo"}};
  for (std::size_t i = 0; i < 3; ++i) {
    const json& e = dataset.at("tukey").at(i);
    EXPECT_EQ(found->pairs[i].method_a, pair_names[i][0]);
    EXPECT_EQ(found->pairs[i].method_b, pair_names[i][1]);
    EXPECT_NEAR(found->pairs[i].tukey.mean_difference, e.at("mean_difference").get<double>(), 1e-12);
    EXPECT_NEAR(found->pairs[i].tukey.p_adjusted, e.at("p").get<double>(), 1e-8);
    EXPECT_NEAR(found->pairs[i].tukey.ci95[0], e.at("ci95")[0].get<double>(), 1e-8);
    EXPECT_NEAR(found->pairs[i].tukey.ci95[1], e.at("ci95")[1].get<double>(), 1e-8);
  }
  EXPECT_FALSE(found->pairs[0].tukey.reject);
  EXPECT_TRUE(found->pairs[2].tukey.reject);  // dac - cpo: p = 0.012

  // Every (group, metric) with values for the three methods has one, the derived ones included:
  // 7 measured metrics in each of the two conditions, return kept under monsoon, stability.
  EXPECT_EQ(c.anovas.size(), 7u * 2u + 1u + 1u);
  // A metric equal in every run (collision 0.1 on train): F = 0, p = 1, every Tukey p = 1.
  const auto constant = std::find_if(c.anovas.begin(), c.anovas.end(), [](const MetricAnova& a) {
    return a.group == "train" && a.metric == "collision_rate";
  });
  ASSERT_NE(constant, c.anovas.end());
  EXPECT_DOUBLE_EQ(constant->anova.f, 0.0);
  EXPECT_DOUBLE_EQ(constant->anova.p, 1.0);
  for (const MethodPair& pair : constant->pairs) EXPECT_NEAR(pair.tukey.p_adjusted, 1.0, 1e-9);

  const json j = comparison_to_json(c);
  const json& train = j.at("anova").at("train").at("return");
  EXPECT_NEAR(train.at("f").get<double>(), dataset.at("anova").at("f").get<double>(), 1e-10);
  EXPECT_EQ(train.at("df_within").get<double>(), 27.0);
  ASSERT_EQ(train.at("tukey").size(), 3u);
  EXPECT_EQ(train.at("tukey")[2].at("a"), "dac");
  EXPECT_EQ(train.at("tukey")[2].at("b"), "cpo");
  EXPECT_NEAR(train.at("tukey")[2].at("p_adjusted").get<double>(), 0.012006423979493142, 1e-8);
  EXPECT_TRUE(j.at("anova").contains("across"));

  const std::string md = comparison_markdown(c);
  EXPECT_NE(md.find("| train | return | ppo, dac, cpo | 4.85 | 2, 27 | 0.0159 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| train | return | dac − cpo | -0.87 [-1.56, -0.17] | 0.0120 * |"), std::string::npos) << md;
}

TEST(Comparison, EnvOptionsNameTheGroupAndEpisodesArePooled) {
  std::vector<EvalDocument> docs;
  for (const double rain : {0.0, 0.5}) {
    for (int s = 0; s < 2; ++s) {
      EvalDocument d = doc("ppo", "ppo-" + std::to_string(s), "train", 5.0 + s - 4.0 * rain, 0.1);
      d.document["episodes"] = 10 + 10 * s;  // 10 and 20 episodes
      d.document["return"]["sd"] = 1.0 + s;
      if (rain > 0) d.document["env_options"] = {{"rain_intensity", rain}};
      docs.push_back(d);
    }
  }
  const Comparison c = compare(docs, {});
  EXPECT_EQ(c.groups, (std::vector<std::string>{"train", "train@rain_intensity=0.5", "across"}));
  ASSERT_EQ(c.episode_returns.size(), 2u);
  const EpisodeReturns& wet = c.episode_returns[1];
  EXPECT_EQ(wet.group, "train@rain_intensity=0.5");
  EXPECT_EQ(wet.runs, 2u);
  EXPECT_EQ(wet.summary.n, 30u);
  // Runs of means 3 (10 episodes, sd 1) and 4 (20 episodes, sd 2): mean 11/3, sd from the
  // within (9·1 + 19·4) and between (10·(2/3)² + 20·(1/3)²) sums of squares over 29.
  EXPECT_NEAR(wet.summary.mean, 11.0 / 3.0, 1e-12);
  EXPECT_NEAR(wet.summary.sd, std::sqrt((9.0 + 76.0 + 40.0 / 9.0 + 20.0 / 9.0) / 29.0), 1e-12);
  const json j = comparison_to_json(c);
  EXPECT_EQ(j.at("episodes").at("ppo").at("train@rain_intensity=0.5").at("return").at("n"), 30);
  EXPECT_EQ(condition_label(json{{"condition", "sensor_dropout"}, {"env_options", {{"sector_dropout", 0.25}}}}),
            "sensor_dropout@sector_dropout=0.25");
  docs[0].document["env_options"] = "rain";
  EXPECT_THROW(compare(docs, {}), InputError);
}

TEST(Comparison, TwoMethodsHaveNoAnova) {
  const Comparison c = compare(two_methods(), {});
  EXPECT_TRUE(c.anovas.empty());
  EXPECT_TRUE(comparison_to_json(c).at("anova").empty());
  EXPECT_EQ(comparison_markdown(c).find("ANOVA"), std::string::npos);
}

}  // namespace
}  // namespace cpo::eval
