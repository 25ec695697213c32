// The cpo-scm queries (lib/scm/queries): documents, texts, written files, seeds and the flags
// that bad values are blamed on.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>

#include "../core/input_error.hpp"
#include "../core/temp_dir.hpp"
#include "core/error.hpp"
#include "core/fs.hpp"
#include "scm/queries.hpp"
#include "scm/scm.hpp"
#include "scm/table.hpp"

namespace cpo::scm {
namespace {

const std::filesystem::path kConfigs = std::filesystem::path(CPO_TEST_DATA_DIR) / ".." / ".." / "configs" / "scm";

std::string config(const char* name) { return (kConfigs / name).string(); }

using test::input_error_of;

TEST(ValidateQuery, SummarizesTheSpecAndChecksRoles) {
  const QueryResult result = validate_query({config("m_bias.json"), "action,reward"});
  EXPECT_EQ(result.document, (json{{"valid", true}, {"name", "m_bias"}, {"variables", 5}, {"edges", 5},
                                   {"mechanisms", 5}, {"simulable", true}}));
  EXPECT_EQ(result.text, config("m_bias.json") + ": valid SCM \"m_bias\" with 5 variables, 5 edges, 5 mechanisms\n");
  EXPECT_EQ(input_error_of([] { validate_query({config("m_bias.json"), "action,dose"}); }).location(), "--require");
  EXPECT_EQ(input_error_of([] { validate_query({config("m_bias.json"), "cost"}); }).file(), config("m_bias.json"));

  const test::TempDir dir;
  const std::filesystem::path graph = dir.path() / "graph.json";
  write_file_atomic(graph, R"({"name": "g", "variables": [{"name": "A"}, {"name": "B"}], "edges": [["A", "B"]]})");
  const QueryResult graph_only = validate_query({graph.string(), ""});
  EXPECT_EQ(graph_only.document.at("simulable"), false);
  EXPECT_NE(graph_only.text->find("(graph only"), std::string::npos) << *graph_only.text;
}

TEST(SampleQuery, WritesTheSeededTable) {
  const test::TempDir dir;
  SampleQuery query{config("simpson.json"), 500, (dir.path() / "a.csv").string(), 3};
  const QueryResult result = sample_query(query);
  EXPECT_EQ(result.text, "wrote 500 rows to " + query.out + "\n");
  EXPECT_EQ(result.document.at("rows"), 500);
  EXPECT_EQ(result.document.at("seed"), 3);
  const Table table = read_csv(query.out);
  ASSERT_EQ(table.values.rows(), 500);
  EXPECT_EQ(table.columns, (std::vector<std::string>{"severity", "treatment", "recovery"}));
  EXPECT_NEAR(result.document.at("means").at("recovery").get<double>(), table.values.col(2).mean(), 1e-12);

  const std::string first = read_file(query.out);
  sample_query(query);
  EXPECT_EQ(read_file(query.out), first);  // same seed, same rows
  query.seed = 4;
  sample_query(query);
  EXPECT_NE(read_file(query.out), first);
  EXPECT_EQ(SampleQuery{}.seed, kDefaultSeed);
}

// Simpson's paradox: treatment helps by +0.3 although the treated recover less in the data.
TEST(DoQuery, SimulatesOrAdjustsFromData) {
  DoQuery query;
  query.scm = config("simpson.json");
  query.set = {"treatment=1"};
  query.outcome = "recovery";
  query.samples = 20000;
  const QueryResult simulated = do_query(query);
  EXPECT_EQ(simulated.document.at("method"), "simulation");
  EXPECT_EQ(simulated.document.at("set"), (json{{"treatment", 1.0}}));
  EXPECT_EQ(simulated.document.at("samples"), 20000);
  EXPECT_NEAR(simulated.document.at("estimate").get<double>(), 0.3, 0.02);
  EXPECT_LT(simulated.document.at("standard_error").get<double>(), 0.01);
  EXPECT_EQ(simulated.text->rfind("E[recovery | do(treatment = 1)] = ", 0), 0u) << *simulated.text;
  EXPECT_NE(simulated.text->find("(simulation, 20000 samples)\n"), std::string::npos) << *simulated.text;

  const test::TempDir dir;
  const std::string data = (dir.path() / "d.csv").string();
  sample_query({query.scm, 20000, data, 4});
  query.data = data;
  const QueryResult adjusted = do_query(query);
  EXPECT_EQ(adjusted.document.at("adjustment_set"), json::array({"severity"}));
  EXPECT_NEAR(adjusted.document.at("estimate").get<double>(), 0.3, 0.03);
  EXPECT_NEAR(adjusted.document.at("naive").get<double>(), 0.0, 0.03);
  EXPECT_NE(adjusted.text->find("on {severity})\nnaive E[recovery | treatment = 1] = "), std::string::npos)
      << *adjusted.text;
}

TEST(DoQuery, BadInterventionsNameTheirFlag) {
  DoQuery query;
  query.scm = config("simpson.json");
  query.outcome = "recovery";
  EXPECT_EQ(input_error_of([&] { do_query(query); }).location(), "--set");  // none at all
  query.set = {"treatment=1"};
  query.shift = {"treatment=0.5"};
  EXPECT_EQ(input_error_of([&] { do_query(query); }).location(), "--shift");  // fixed and shifted
  query.shift = {"dose=1"};
  EXPECT_EQ(input_error_of([&] { do_query(query); }).location(), "--shift");
  query.shift.clear();
  query.set = {"treatment=high"};
  EXPECT_NE(input_error_of([&] { do_query(query); }).expected().find("a finite number"), std::string::npos);
  query.set = {"treatment=1,severity=0"};
  query.data = "unused.csv";  // refused before it is read
  EXPECT_EQ(input_error_of([&] { do_query(query); }).location(), "--set");
  query.outcome = "health";
  EXPECT_EQ(input_error_of([&] { do_query(query); }).location(), "--outcome");
}

TEST(CounterfactualQuery, KeepsTheAbductedNoise) {
  // Y = T + U2 + ε: with T = 1 and Y = 2 observed, U2 + ε = 1, so had T been 0, Y would be 1.
  CounterfactualQuery query;
  query.scm = config("m_bias.json");
  query.evidence = {"T=1", "Y=2"};
  query.set = {"T=0"};
  query.outcome = "Y";
  const QueryResult result = counterfactual_query(query);
  EXPECT_NEAR(result.document.at("estimate").get<double>(), 1.0, 1e-9);
  EXPECT_EQ(result.document.at("outcome"), "Y");
  EXPECT_EQ(result.text->rfind("E[Y in the counterfactual world | evidence] = ", 0), 0u) << *result.text;
  query.evidence = {"T=1,T=2"};
  EXPECT_EQ(input_error_of([&] { counterfactual_query(query); }).location(), "--evidence");
}

TEST(AdjustQuery, FindsABackdoorSetOrSaysThereIsNone) {
  const QueryResult simpson = adjust_query({config("simpson.json"), "treatment", "recovery"});
  EXPECT_EQ(simpson.document.at("identifiable"), true);
  EXPECT_EQ(simpson.document.at("adjustment_set"), json::array({"severity"}));
  EXPECT_EQ(simpson.text, "adjust for {severity}\n");
  EXPECT_EQ(adjust_query({config("m_bias.json"), "T", "Y"}).document.at("adjustment_set"), json::array());

  const test::TempDir dir;
  const std::filesystem::path latent = dir.path() / "latent.json";
  write_file_atomic(latent, R"({"name": "l", "variables": [{"name": "U", "role": "latent"}, {"name": "T"},
    {"name": "Y"}], "edges": [["U", "T"], ["U", "Y"], ["T", "Y"]]})");
  const QueryResult none = adjust_query({latent.string(), "T", "Y"});
  EXPECT_EQ(none.document.at("identifiable"), false);
  EXPECT_TRUE(none.document.at("adjustment_set").is_null());
  EXPECT_EQ(none.text->rfind("not identifiable", 0), 0u);
  EXPECT_EQ(input_error_of([&] { adjust_query({latent.string(), "T", "T"}); }).location(), "--outcome");
  EXPECT_EQ(input_error_of([&] { adjust_query({latent.string(), "X", "Y"}); }).location(), "--treatment");
}

TEST(DsepQuery, ConditioningOnAColliderConnects) {
  const QueryResult apart = dsep_query({config("m_bias.json"), "U1", "U2", ""});
  EXPECT_EQ(apart.document, (json{{"d_separated", true}}));
  EXPECT_EQ(apart.text, "d-separated\n");
  EXPECT_EQ(dsep_query({config("m_bias.json"), "U1", "U2", "M"}).text, "d-connected\n");
  EXPECT_EQ(dsep_query({config("m_bias.json"), "M", "Y", "U2,T"}).document.at("d_separated"), true);
  EXPECT_EQ(input_error_of([] { dsep_query({config("m_bias.json"), "", "Y", ""}); }).location(), "--x");
  EXPECT_EQ(input_error_of([] { dsep_query({config("m_bias.json"), "T", "Y", "Q"}); }).location(), "--given");
}

TEST(FitQuery, RecoversTheMechanismsAndWritesThem) {
  const test::TempDir dir;
  const std::string data = (dir.path() / "d.csv").string();
  sample_query({config("simpson.json"), 20000, data, 5});
  FitQuery query;
  query.scm = config("simpson.json");
  query.data = data;
  query.out = (dir.path() / "fit.json").string();
  const QueryResult result = fit_query(query);
  EXPECT_EQ(result.document.at("rows"), 20000);
  EXPECT_EQ(result.document.at("fitted").size(), 3u);
  EXPECT_EQ(result.text->rfind("wrote " + query.out + "\n", 0), 0u) << *result.text;
  EXPECT_NE(result.text->find("  recovery: linear, residual sd "), std::string::npos) << *result.text;
  const Scm fitted = load_scm_file(query.out);
  const Mechanism& recovery = fitted.mechanisms.at("recovery");
  const auto treatment = std::find(recovery.parents.begin(), recovery.parents.end(), "treatment") - recovery.parents.begin();
  ASSERT_LT(treatment, static_cast<std::ptrdiff_t>(recovery.parents.size()));
  EXPECT_NEAR(recovery.coef(treatment), 0.3, 0.02);
}

TEST(PerturbQuery, IsSeededAndNamesABadKind) {
  const test::TempDir dir;
  PerturbQuery query{config("m_bias.json"), "edges", 0.6, (dir.path() / "p.json").string(), 3};
  const QueryResult result = perturb_query(query);
  EXPECT_EQ(result.document.at("reversed").size() + result.document.at("removed").size() +
                result.document.at("added").size(),
            3u);  // round(0.6 × 5)
  EXPECT_EQ(result.document.at("seed"), 3);
  EXPECT_EQ(result.text->rfind("wrote " + query.out + ": ", 0), 0u);
  EXPECT_EQ(validate_query({query.out, ""}).document.at("valid"), true);
  EXPECT_EQ(perturb_query(query).document, result.document);  // same seed, same perturbation
  query.kind = "rewire";
  EXPECT_EQ(input_error_of([&] { perturb_query(query); }).location(), "--kind");
}

}  // namespace
}  // namespace cpo::scm
