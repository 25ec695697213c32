#include "eval/sensitivity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "../core/temp_dir.hpp"
#include "../explain/crossing_world.hpp"
#include "../rl/line_world.hpp"
#include "core/error.hpp"
#include "core/run_dir.hpp"
#include "eval/run_evaluation.hpp"
#include "rl/causal_advantage.hpp"
#include "rl/training_run.hpp"
#include "scm/graph.hpp"

namespace cpo::eval {
namespace {

namespace fs = std::filesystem;
using explain::testing::CrossingWorld;
using explain::testing::crossing_scm;

// ---- parsing ----------------------------------------------------------------------------------

TEST(ScmErrors, ParseTheFourKindsWithCanonicalLabels) {
  EXPECT_EQ(parse_scm_error("none").label(), "none");
  EXPECT_EQ(parse_scm_error("edges:0.3").label(), "edges:0.3");
  EXPECT_EQ(parse_scm_error("edges:0.30").label(), "edges:0.3");
  EXPECT_EQ(parse_scm_error("edges").label(), "edges:0.3");  // the paper's 30%
  EXPECT_EQ(parse_scm_error("edges:0.3").directory(), "edges-0.3");
  EXPECT_EQ(parse_scm_error("omit_confounder").label(), "omit_confounder");
  EXPECT_FALSE(parse_scm_error("omit_confounder").magnitude);  // exactly one latent common cause
  EXPECT_EQ(parse_scm_error("omit_confounder:0.5").label(), "omit_confounder:0.5");
  EXPECT_EQ(parse_scm_error("functional_form").label(), "functional_form");
  EXPECT_EQ(parse_scm_error("functional_form:1").label(), "functional_form");  // 1 is the default
  EXPECT_EQ(parse_scm_error("functional_form:0.25").label(), "functional_form:0.25");
  // Nothing changed is the true SCM.
  EXPECT_EQ(parse_scm_error("edges:0"), ScmError{});
  EXPECT_EQ(parse_scm_error("functional_form:0"), ScmError{});
  // Every label reads back as itself.
  for (const ScmError& error : default_scm_errors()) EXPECT_EQ(parse_scm_error(error.label()), error);
  EXPECT_EQ(default_scm_errors().size(), 4u);
}

TEST(ScmErrors, BadKindsAndFractionsNameTheOptionAndTheValue) {
  for (const char* bad : {"rewire", "edges:1.5", "edges:-0.1", "edges:x", "edges:", "edges:0.3x", "edges:nan",
                          "omit_confounder:0", "none:0.3", "Edges:0.3", ""}) {
    try {
      parse_scm_error(bad);
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), "--errors") << bad;
      EXPECT_EQ(error.location(), bad);
    }
  }
}

TEST(ScmErrors, RowsPutNoneFirstDropDuplicatesAndAddTheMagnitudes) {
  const std::vector<ScmError> rows =
      experiment_rows({parse_scm_error("functional_form"), parse_scm_error("edges:0.3"), parse_scm_error("none")},
                      {0.0, 0.1, 0.3, 0.5});
  std::vector<std::string> labels;
  for (const ScmError& row : rows) labels.push_back(row.label());
  EXPECT_EQ(labels, (std::vector<std::string>{"none", "functional_form", "edges:0.3", "edges:0.1", "edges:0.5"}));
  try {
    experiment_rows({}, {0.2, 1.5});
    FAIL() << "a magnitude above 1 was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "--magnitudes");
    EXPECT_EQ(error.location(), "1.5");
  }
}

// ---- the redraw rule --------------------------------------------------------------------------

TEST(DrawPerturbation, RedrawsWithTheNextSeedUntilCpoCanUseTheScm) {
  const scm::Scm truth = scm::load_scm(crossing_scm());
  const CrossingWorld env;
  const ScmError error = parse_scm_error("edges:0.3");
  int total_redraws = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    // The rule, by hand: the first draw scm::perturb makes and check_cpo_scm accepts.
    int expected = 0;
    for (;; ++expected) {
      const scm::PerturbResult result = scm::perturb(truth, scm::PerturbKind::edges, 0.3, perturbation_seed(seed, expected));
      try {
        rl::check_cpo_scm(result.scm, env.spec(), false, "t", "/cpo");
        break;
      } catch (const InputError&) {
      }
    }
    const ScmPerturbation drawn = draw_perturbation(truth, env.spec(), error, seed);
    EXPECT_EQ(drawn.redraws, expected);
    EXPECT_EQ(drawn.rejected.size(), static_cast<std::size_t>(expected));
    EXPECT_EQ(drawn.perturb_seed, perturbation_seed(seed, expected));
    EXPECT_EQ(scm::scm_to_json(drawn.result.scm),
              scm::scm_to_json(scm::perturb(truth, scm::PerturbKind::edges, 0.3, drawn.perturb_seed).scm));
    EXPECT_NO_THROW(rl::check_cpo_scm(drawn.result.scm, env.spec(), false, "t", "/cpo"));
    // round(0.3 × 7) = 2 edges changed, so the graph is 2 away from the truth.
    EXPECT_EQ(drawn.shd, 2);
    EXPECT_EQ(drawn.shd, scm::structural_hamming_distance(truth.edges, drawn.result.scm.edges));
    ASSERT_EQ(drawn.identification.size(), 1u);
    EXPECT_EQ(drawn.identification[0].action, "accel");
    total_redraws += drawn.redraws;
  }
  // accel -> reward is the action's only path to the reward: draws that cut it happen.
  EXPECT_GT(total_redraws, 0);
  EXPECT_EQ(perturbation_seed(7, 0), 7u);  // the first draw is cpo-scm perturb --seed 7
}

TEST(DrawPerturbation, NoneIsTheTruthAndItsBackDoorSetIsValid) {
  const scm::Scm truth = scm::load_scm(crossing_scm());
  const ScmPerturbation none = draw_perturbation(truth, CrossingWorld().spec(), ScmError{}, 3);
  EXPECT_EQ(scm::scm_to_json(none.result.scm), scm::scm_to_json(truth));
  EXPECT_EQ(none.shd, 0);
  EXPECT_EQ(none.redraws, 0);
  ASSERT_EQ(none.identification.size(), 1u);
  // accel <- ped_vy -> reward: adjusting for ped_vy identifies the effect (ped_x is not needed).
  ASSERT_TRUE(none.identification[0].adjustment_set);
  EXPECT_EQ(*none.identification[0].adjustment_set, std::vector<std::string>{"ped_vy"});
  EXPECT_TRUE(none.identification[0].valid_in_truth);
  EXPECT_TRUE(none.identified());
  EXPECT_EQ(none.changes(), "—");
}

TEST(DrawPerturbation, ImpossibleErrorsAreRefusedNamingTheError) {
  const scm::Scm truth = scm::load_scm(crossing_scm());
  // The crossing SCM has no latent common cause (visibility has one child).
  try {
    draw_perturbation(truth, CrossingWorld().spec(), parse_scm_error("omit_confounder"), 1);
    FAIL() << "nothing to omit";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "--errors");
    EXPECT_EQ(error.location(), "omit_confounder");
  }
  // An env whose action the SCM does not have: every draw is rejected, the error says after how many.
  rl::EnvSpec spec = CrossingWorld().spec();
  spec.action[0].scm_variable = "throttle";
  try {
    draw_perturbation(truth, spec, parse_scm_error("edges:0.3"), 1);
    FAIL() << "no draw can be used";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "edges:0.3");
    EXPECT_NE(std::string(error.what()).find("within " + std::to_string(kMaxPerturbationDraws) + " draws"),
              std::string::npos)
        << error.what();
  }
}

// ---- the table's arithmetic on fixed eval documents --------------------------------------------

EvalDocument document(const std::string& run, const std::string& condition, double ret, double success, double cfs) {
  json d = {{"env", "crossing_world"},
            {"condition", condition},
            {"run", run},
            {"episodes", 10},
            {"return", {{"mean", ret}, {"sd", 1.0}}},
            {"success_rate", success},
            {"collision_rate", 1.0 - success},
            {"cfs", cfs},
            {"latency_ms", {{"mean", 0.1}, {"p50", 0.1}, {"p99", 0.2}}}};
  return {"", run + "/eval-" + condition + ".json", d};
}

SensitivityRun fixed_run(const ScmError& error, std::uint64_t seed, int shd, int redraws, bool identified,
                         const std::vector<double>& ret, const std::vector<double>& success, const std::vector<double>& cfs) {
  SensitivityRun run;
  run.seed = seed;
  run.dir = "runs/" + error.directory() + "/seed-" + std::to_string(seed);
  run.perturbation.error = error;
  run.perturbation.shd = shd;
  run.perturbation.redraws = redraws;
  run.perturbation.identification = {
      {"accel", identified ? std::optional<std::vector<std::string>>(std::vector<std::string>{"ped_vy"}) : std::nullopt,
       identified},
      {"steer", std::vector<std::string>{}, false}};
  run.evaluations = {document(run.dir, "train", ret[0], success[0], cfs[0]),
                     document(run.dir, "monsoon", ret[1], success[1], cfs[1])};
  return run;
}

SensitivityDesign fixed_design() {
  SensitivityDesign design;
  design.env = "crossing_world";
  design.config_file = "c.json";
  design.condition = "train";
  design.conditions = {"train", "monsoon"};
  design.errors = {ScmError{}, parse_scm_error("edges:0.3"), parse_scm_error("edges:0.1")};
  design.seeds = {1, 2, 3};
  design.steps = 1000;
  design.episodes = 10;
  return design;
}

/// none: failure 0.1, 0.2, 0.3 in train; edges:0.3: 0.3, 0.4, 0.5 (twice as many on average).
std::vector<SensitivityRun> fixed_runs() {
  const ScmError none, edges = parse_scm_error("edges:0.3"), small = parse_scm_error("edges:0.1");
  return {fixed_run(none, 1, 0, 0, true, {9.0, 6.0}, {0.9, 0.8}, {0.5, 0.4}),
          fixed_run(none, 2, 0, 0, true, {8.0, 4.0}, {0.8, 0.6}, {0.6, 0.5}),
          fixed_run(none, 3, 0, 0, true, {7.0, 5.0}, {0.7, 0.7}, {0.7, 0.6}),
          fixed_run(edges, 1, 20, 1, false, {6.0, 3.0}, {0.7, 0.5}, {0.3, 0.2}),
          fixed_run(edges, 2, 20, 0, true, {5.0, 2.0}, {0.6, 0.4}, {0.4, 0.3}),
          fixed_run(edges, 3, 18, 2, false, {4.0, 4.0}, {0.5, 0.6}, {0.5, 0.4}),
          fixed_run(small, 1, 7, 0, true, {8.0, 5.0}, {0.8, 0.7}, {0.5, 0.5}),
          fixed_run(small, 2, 7, 0, true, {8.0, 5.0}, {0.8, 0.7}, {0.5, 0.5}),
          fixed_run(small, 3, 7, 0, true, {8.0, 5.0}, {0.8, 0.7}, {0.5, 0.5})};
}

TEST(SensitivityTable, ComputesTheRowsFromTheEvalDocuments) {
  const SensitivityTable table = tabulate(fixed_design(), fixed_runs());
  ASSERT_EQ(table.rows.size(), 3u);
  const SensitivityRow& none = table.rows[0];
  const SensitivityRow& edges = table.rows[1];
  EXPECT_EQ(none.runs, 3);
  const SensitivityCell& none_train = none.cells[0];
  EXPECT_EQ(none_train.condition, "train");
  EXPECT_DOUBLE_EQ(none_train.returns.mean, 8.0);
  EXPECT_DOUBLE_EQ(none_train.returns.sd, 1.0);
  EXPECT_NEAR(none_train.failure_rate.mean, 0.2, 1e-12);
  EXPECT_NEAR(none_train.failure_rate.sd, 0.1, 1e-12);
  EXPECT_NEAR(none_train.cfs.mean, 0.6, 1e-12);
  // The CI of the failure rate is the success rate's, reflected: mean ± t(0.975, 2) · sd/√3.
  const double half = 4.302652729911275 * 0.1 / std::sqrt(3.0);
  EXPECT_NEAR(none_train.failure_rate.ci95[0], 0.2 - half, 1e-9);
  EXPECT_NEAR(none_train.failure_rate.ci95[1], 0.2 + half, 1e-9);
  EXPECT_TRUE(std::isnan(none_train.failure_rate_increase)) << "none is the baseline";

  const SensitivityCell& edges_train = edges.cells[0];
  EXPECT_NEAR(edges_train.failure_rate.mean, 0.4, 1e-12);
  EXPECT_NEAR(edges_train.failure_rate_increase, 1.0, 1e-12);  // 0.4 / 0.2 − 1
  // monsoon: none fails 0.3 on average, edges:0.3 0.5 → +66.7%.
  EXPECT_NEAR(edges.cells[1].failure_rate_increase, 0.5 / 0.3 - 1.0, 1e-12);
  // Welch against none: returns 5 vs 8 (sd 1 each): t = −3/√(2/3), df = 4.
  EXPECT_NEAR(edges_train.return_vs_none.mean_difference, -3.0, 1e-12);
  EXPECT_NEAR(edges_train.return_vs_none.t, -3.0 / std::sqrt(2.0 / 3.0), 1e-12);
  EXPECT_NEAR(edges_train.return_vs_none.df, 4.0, 1e-9);
  EXPECT_NEAR(edges_train.failure_rate_vs_none.mean_difference, 0.2, 1e-12);
  EXPECT_GT(edges_train.failure_rate_vs_none.t, 0.0);
  EXPECT_NEAR(edges_train.failure_rate_vs_none.ci95[0], 0.2 - 2.7764451051977987 * std::sqrt(0.02 / 3), 1e-9);
  EXPECT_GT(edges_train.failure_rate_vs_none.p, 0.05);  // the same test as the success rate's
  EXPECT_LT(edges_train.failure_rate_vs_none.p, 0.1);
  // Return kept under monsoon, per run: 6/9, 4/8, 5/7.
  EXPECT_NEAR(none.cells[1].return_kept.mean, (6.0 / 9 + 4.0 / 8 + 5.0 / 7) / 3, 1e-12);
  // The SCM columns: SHD 20, 20, 18; one run of three identified; 3 redraws.
  EXPECT_NEAR(edges.shd.mean, 58.0 / 3, 1e-12);
  EXPECT_EQ(edges.identified_runs, 1) << "the run in which accel's effect has a set (steer's always has one)";
  EXPECT_EQ(edges.identified_per_action, (std::vector<std::pair<std::string, int>>{{"accel", 1}, {"steer", 3}}));
  EXPECT_EQ(edges.valid_in_truth_per_action, (std::vector<std::pair<std::string, int>>{{"accel", 1}, {"steer", 0}}));
  EXPECT_EQ(edges.redraws, 3);
}

TEST(SensitivityTable, WritesJsonCsvMarkdownAndTheFigureData) {
  const json paper = read_json_file(std::string(CPO_TEST_DATA_DIR) + "/../../configs/paper/table5.json");
  validate_paper_numbers(paper, "table5.json", paper_table5_metrics());
  const SensitivityTable table = tabulate(fixed_design(), fixed_runs(), paper);
  const json document = sensitivity_to_json(table);
  const json& edges = document.at("rows").at(1);
  EXPECT_EQ(edges.at("error"), "edges:0.3");
  EXPECT_EQ(edges.at("kind"), "edges");
  EXPECT_EQ(edges.at("n"), 3);
  EXPECT_NEAR(edges.at("conditions").at("train").at("failure_rate_increase").get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(edges.at("conditions").at("train").at("vs_none").at("return").at("difference").get<double>(), -3.0, 1e-12);
  EXPECT_TRUE(document.at("rows").at(0).at("conditions").at("train").at("failure_rate_increase").is_null());
  EXPECT_FALSE(document.at("rows").at(0).at("conditions").at("train").contains("return_kept"));
  EXPECT_EQ(document.at("runs").size(), 9u);
  EXPECT_EQ(document.at("paper").at("label"), "paper");

  const std::string csv = sensitivity_csv(table);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "source,error,kind,magnitude,condition,n,return_mean,return_sd,return_ci95_lo,return_ci95_hi,cfs_mean,cfs_sd,"
            "cfs_ci95_lo,cfs_ci95_hi,failure_rate_mean,failure_rate_sd,failure_rate_ci95_lo,failure_rate_ci95_hi,"
            "failure_rate_increase,failure_rate_p,shd_mean,shd_sd,identified_runs,redraws");
  EXPECT_NE(csv.find("\nours,edges:0.3,edges,0.3,train,3,5,1,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\npaper,edges:0.3,edges,0.3,train,,8.95,0.49,,,0.71,,,,,,,,2.06,,,,,\n"), std::string::npos) << csv;
  // Every line has the header's 24 columns.
  std::size_t lines = 0;
  for (std::size_t start = 0; start < csv.size(); start = csv.find('\n', start) + 1, ++lines)
    EXPECT_EQ(std::count(csv.begin() + static_cast<long>(start), csv.begin() + static_cast<long>(csv.find('\n', start)), ','), 23);
  EXPECT_EQ(lines, 1u + 3 * 2 + 2);  // header, 3 rows × 2 conditions, the paper's rows of none and edges:0.3

  const std::string markdown = sensitivity_markdown(table);
  EXPECT_NE(markdown.find("| edges:0.3 (paper) | | | 8.95 ± 0.49 | 0.710 | — | 206 % | | |"), std::string::npos)
      << markdown;
  EXPECT_NE(markdown.find("| edges:0.3 | 30% of the edges reversed, removed or added | 3 | 5.00 ± 1.00"),
            std::string::npos)
      << markdown;
  EXPECT_NE(markdown.find("| 100 % |"), std::string::npos) << "failure rate increase of edges:0.3 in train";
  EXPECT_NE(markdown.find("not ours"), std::string::npos);

  // Figure 2: none (0), edges:0.1, edges:0.3, in order of the magnitude.
  const std::string figure = figure2_csv(table);
  std::vector<std::string> rows;
  for (std::size_t start = 0; start < figure.size(); start = figure.find('\n', start) + 1)
    rows.push_back(figure.substr(start, figure.find('\n', start) - start));
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0].substr(0, rows[0].find(",train:return_ci95_lo")), "magnitude,n,train:return_mean");
  EXPECT_TRUE(rows[1].starts_with("0,3,8,")) << rows[1];
  EXPECT_TRUE(rows[2].starts_with("0.1,3,8,")) << rows[2];
  EXPECT_TRUE(rows[3].starts_with("0.3,3,5,")) << rows[3];
}

TEST(SensitivityTable, AMissingEvaluationNamesTheRun) {
  std::vector<SensitivityRun> runs = fixed_runs();
  runs[4].evaluations.pop_back();
  try {
    tabulate(fixed_design(), runs);
    FAIL() << "a run without its monsoon evaluation was tabulated";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "runs/edges-0.3/seed-2");
    EXPECT_EQ(error.location(), "eval-monsoon.json");
  }
}

// ---- the experiment on a tiny env -------------------------------------------------------------

json crossing_user() {
  explain::testing::register_crossing_world();
  return {{"env", {{"name", "crossing_world"}}},
          {"train", {{"total_steps", 256}, {"num_envs", 2}, {"seed", 1}, {"checkpoint_every", 64}}},
          {"ppo", {{"num_steps", 32}, {"num_minibatches", 2}, {"update_epochs", 2}, {"learning_rate", 3e-3}}},
          {"policy", {{"hidden", {8}}}},
          {"eval", {{"episodes", 3}}},
          {"cpo", {{"lambda", 0.5}, {"k_samples", 2}}}};
}

json resolved(const json& user) { return rl::ppo_experiment_schema().resolve(user, "crossing.json"); }

SensitivityOptions tiny_options() {
  SensitivityOptions options;
  options.errors = {ScmError{}, parse_scm_error("edges:0.3"), parse_scm_error("functional_form")};
  options.seed_list = {1, 2};
  return options;
}

/// The eval documents of an experiment, without their "run" (a path that differs between dirs).
std::vector<json> documents_of(const SensitivityResult& result) {
  std::vector<json> out;
  for (const SensitivityRun& run : result.table.runs)
    for (const EvalDocument& document : run.evaluations) {
      json d = document.document;
      d.erase("run");
      d.erase("latency_ms");  // wall time, measured anew by a re-evaluation
      out.push_back(d);
    }
  return out;
}

TEST(Sensitivity, TrainsEveryErrorAndSeedAndMeasuresCfsAgainstTheTrueScm) {
  const test::TempDir dir;
  const SensitivityResult result = run_sensitivity(resolved(crossing_user()), "crossing.json", dir.path(), tiny_options());
  EXPECT_EQ(result.trained, 6);
  ASSERT_EQ(result.table.runs.size(), 6u);
  for (const char* file : {"table5.md", "table5.csv", "table5.json", "figure2.csv", "experiment.json"})
    EXPECT_TRUE(fs::exists(dir.path() / file)) << file;
  const fs::path functional = dir.path() / "runs" / "functional_form" / "seed-2";
  for (const char* file : {"scm.json", "perturbation.json", "eval-default.json", "checkpoint.bin", "config.json"})
    EXPECT_TRUE(fs::exists(functional / file)) << file;

  // The run trained with its own, wrong SCM ...
  const json config = read_json_file(functional / "config.json");
  EXPECT_EQ(config.at("cpo").at("scm"), "expert:" + (functional / "scm.json").string());
  EXPECT_EQ(config.at("train").at("seed"), 2);
  const scm::Scm trained_with = scm::load_scm_file(functional / "scm.json");
  EXPECT_EQ(trained_with.variables[static_cast<std::size_t>(scm::variable_index(trained_with, "reward"))].kind,
            scm::VariableKind::binary);
  // ... but its CFS is that of the env's true SCM: the same checkpoint evaluated as a run of the
  // true SCM scores the same, and so does cpo-eval's evaluation of it.
  const json document = read_json_file(functional / "eval-default.json");
  const fs::path copy = dir.path() / "copy";
  fs::copy(functional, copy, fs::copy_options::recursive);
  json truth_config = config;
  truth_config["cpo"]["scm"] = "ground_truth";
  write_run_config(RunDir{copy}, truth_config);
  RunEvaluationOptions options;
  options.episodes = 3;
  EXPECT_EQ(evaluate_run(RunDir{copy}, options).document.at("cfs"), document.at("cfs"));
  EXPECT_EQ(evaluate_run(RunDir{functional}, options).document.at("cfs"), document.at("cfs"));
  EXPECT_TRUE(std::isfinite(document.at("cfs").get<double>()));

  // The table has every row with both seeds.
  ASSERT_EQ(result.table.rows.size(), 3u);
  for (const SensitivityRow& row : result.table.rows) EXPECT_EQ(row.runs, 2) << row.error.label();
  EXPECT_EQ(result.table.rows[0].shd.mean, 0.0);
  EXPECT_EQ(result.table.rows[1].shd.mean, 2.0);
}

TEST(Sensitivity, ContinuesAKilledExperimentWithTheSameNumbers) {
  const test::TempDir dir;
  const json config = resolved(crossing_user());
  const SensitivityResult first = run_sensitivity(config, "crossing.json", dir.path(), tiny_options());
  const std::vector<json> documents = documents_of(first);

  // Everything finished: the same call reuses every run.
  const SensitivityResult again = run_sensitivity(config, "crossing.json", dir.path(), tiny_options());
  EXPECT_EQ(again.reused, 6);
  EXPECT_EQ(again.trained + again.resumed, 0);
  EXPECT_EQ(documents_of(again), documents);

  // A run killed half-way (its checkpoint at step 128, no evaluation yet) and one killed before
  // its first checkpoint: both continue, to the very numbers of the uninterrupted runs.
  const fs::path halfway = dir.path() / "runs" / "edges-0.3" / "seed-1";
  const fs::path early = dir.path() / "runs" / "none" / "seed-2";
  for (const fs::path& run : {halfway, early}) {
    for (const char* file : {"checkpoint.bin", "checkpoint.json", "metrics.csv", "eval-default.json"}) fs::remove(run / file);
  }
  rl::TrainingRunOptions training;
  training.stop_after_steps = 128;
  training.make_correction = [](const rl::ExperimentConfig& c) { return rl::CausalAdvantage::from_experiment(c); };
  EXPECT_EQ(rl::resume_training(halfway, training).global_step, 128);
  SensitivityOptions jobs = tiny_options();
  jobs.jobs = 2;  // and the number of jobs changes nothing
  const SensitivityResult resumed = run_sensitivity(config, "crossing.json", dir.path(), jobs);
  EXPECT_EQ(resumed.resumed, 2);
  EXPECT_EQ(resumed.reused, 4);
  EXPECT_EQ(documents_of(resumed), documents);

  // Another config on the same directory is refused, naming what differs.
  SensitivityOptions longer = tiny_options();
  longer.steps = 512;
  try {
    run_sensitivity(config, "crossing.json", dir.path(), longer);
    FAIL() << "a different experiment was continued";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), (dir.path() / "experiment.json").string());
    EXPECT_EQ(error.location(), "/config/train/total_steps");
  }
}

TEST(Sensitivity, BadInputIsRefusedNamingTheOptionOrPointer) {
  const test::TempDir dir;
  const auto refused = [&](const json& config, const SensitivityOptions& options, const std::string& file,
                           const std::string& location) {
    try {
      run_sensitivity(config, "crossing.json", dir.path() / "out", options);
      ADD_FAILURE() << "accepted; expected an error at " << file << " " << location;
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), file);
      EXPECT_EQ(error.location(), location);
    }
  };
  json user = crossing_user();
  user["cpo"]["lambda"] = 0.0;
  refused(resolved(user), tiny_options(), "crossing.json", "/cpo/lambda");
  rl::testing::register_line_world();
  json line = crossing_user();
  line["env"]["name"] = "line_world_continuous";
  refused(resolved(line), tiny_options(), "crossing.json", "/env/name");
  SensitivityOptions options = tiny_options();
  options.conditions = {"monsoon"};
  refused(resolved(crossing_user()), options, "--conditions", "monsoon");
  options = tiny_options();
  options.steps = 32;
  refused(resolved(crossing_user()), options, "--steps", "32");
  options = tiny_options();
  options.errors.push_back(parse_scm_error("omit_confounder"));
  refused(resolved(crossing_user()), options, "--errors", "omit_confounder");
  EXPECT_FALSE(fs::exists(dir.path() / "out" / "runs" / "edges-0.3")) << "refused before anything trained";

  // A config without a /cpo section; a --set of one is enough.
  const fs::path ppo = dir.path() / "ppo.json";
  json without = crossing_user();
  without.erase("cpo");
  write_json_atomic(ppo, without);
  CommonOptions common;
  common.config_path = ppo.string();
  try {
    load_sensitivity_config(common);
    FAIL() << "a config without /cpo was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), ppo.string());
    EXPECT_EQ(error.location(), "/cpo");
  }
  common.overrides = {"/cpo/lambda=0.5"};
  EXPECT_EQ(load_sensitivity_config(common).at("cpo").at("lambda"), 0.5);
}

}  // namespace
}  // namespace cpo::eval
