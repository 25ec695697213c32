/// cpo-scm driven as a user would: every subcommand, exit codes, and the bad-input corpus.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"
#include "rl/env.hpp"
#include "scm/scm.hpp"

namespace {

namespace fs = std::filesystem;
using cpo::json;

const fs::path kConfigs = fs::path(CPO_SOURCE_DIR) / "configs" / "scm";
const fs::path kData = fs::path(CPO_TEST_DATA_DIR) / "scm";

using CliRun = cpo::e2e::BinaryRun;

class ScmCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cpo_scm_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Runs build/bin/cpo-scm with `args` (shell words) and captures both streams.
  CliRun run(const std::string& args) const { return cpo::e2e::run_binary("cpo-scm " + args); }
  json run_json(const std::string& args) const {
    const CliRun result = run(args + " --json");
    EXPECT_EQ(result.exit_code, 0) << args << "\n" << result.err;
    return json::parse(result.out);
  }
  std::string config(const std::string& name) const { return (kConfigs / name).string(); }
  std::string temp(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

TEST_F(ScmCli, ValidateSummarizesTheSpec) {
  const json result = run_json("validate --scm " + config("example.json"));
  EXPECT_EQ(result["valid"], true);
  EXPECT_EQ(result["variables"], 3);
  EXPECT_EQ(result["edges"], 3);
  EXPECT_EQ(result["simulable"], false);  // only Y has a mechanism
  EXPECT_EQ(run_json("validate --scm " + config("simpson.json") + " --require action,reward")["simulable"], true);
}

TEST_F(ScmCli, AdjustAndDsep) {
  const json simpson = run_json("adjust --scm " + config("simpson.json") + " --treatment treatment --outcome recovery");
  EXPECT_EQ(simpson, json::parse(R"({"treatment": "treatment", "outcome": "recovery", "identifiable": true,
                                     "adjustment_set": ["severity"]})"));
  EXPECT_EQ(run_json("adjust --scm " + config("m_bias.json") + " --treatment T --outcome Y")["adjustment_set"], json::array());
  EXPECT_EQ(run_json("dsep --scm " + config("m_bias.json") + " --x U1 --y U2")["d_separated"], true);
  EXPECT_EQ(run_json("dsep --scm " + config("m_bias.json") + " --x U1 --y U2 --given M")["d_separated"], false);
  EXPECT_EQ(run_json("dsep --scm " + config("m_bias.json") + " --x M --y Y --given U2,T")["d_separated"], true);
}

TEST_F(ScmCli, AdjustSaysWhenNothingWorks) {
  cpo::write_file_atomic(dir_ / "latent.json", R"({"name": "latent",
    "variables": [{"name": "U", "role": "latent"}, {"name": "T"}, {"name": "Y"}],
    "edges": [["U", "T"], ["U", "Y"], ["T", "Y"]]})");
  const json result = run_json("adjust --scm " + temp("latent.json") + " --treatment T --outcome Y");
  EXPECT_EQ(result["identifiable"], false);
  EXPECT_TRUE(result["adjustment_set"].is_null());
}

TEST_F(ScmCli, SimpsonsParadoxFromDataAndBySimulation) {
  const json sampled = run_json("sample --scm " + config("simpson.json") + " --n 20000 --seed 4 --out " + temp("d.csv"));
  EXPECT_EQ(sampled["rows"], 20000);
  const json adjusted = run_json("do --scm " + config("simpson.json") + " --data " + temp("d.csv") +
                                 " --set treatment=1 --outcome recovery");
  EXPECT_EQ(adjusted["outcome"], "recovery");
  EXPECT_EQ(adjusted["set"], json::parse(R"({"treatment": 1.0})"));
  EXPECT_EQ(adjusted["adjustment_set"], json::parse(R"(["severity"])"));
  EXPECT_EQ(adjusted["method"], "stratification");
  EXPECT_NEAR(adjusted["estimate"].get<double>(), 0.3, 0.03);
  EXPECT_NEAR(adjusted["naive"].get<double>(), 0.0, 0.03);
  const json simulated = run_json("do --scm " + config("simpson.json") + " --set treatment=1 --outcome recovery");
  EXPECT_EQ(simulated["method"], "simulation");
  EXPECT_NEAR(simulated["estimate"].get<double>(), 0.3, 0.01);
  EXPECT_FALSE(simulated.contains("naive"));
}

TEST_F(ScmCli, SeedsMakeSamplesReproducible) {
  run_json("sample --scm " + config("m_bias.json") + " --n 50 --seed 5 --out " + temp("a.csv"));
  run_json("sample --scm " + config("m_bias.json") + " --n 50 --seed 5 --out " + temp("b.csv"));
  run_json("sample --scm " + config("m_bias.json") + " --n 50 --seed 6 --out " + temp("c.csv"));
  EXPECT_EQ(cpo::read_file(temp("a.csv")), cpo::read_file(temp("b.csv")));
  EXPECT_NE(cpo::read_file(temp("a.csv")), cpo::read_file(temp("c.csv")));
}

TEST_F(ScmCli, CounterfactualKeepsTheAbductedNoise) {
  // Y = T + U2 + ε: with T = 1, Y = 2 observed, U2 + ε = 1, so had T been 0, Y would be 1.
  const json result = run_json("counterfactual --scm " + config("m_bias.json") + " --evidence T=1,Y=2 --set T=0 --outcome Y");
  EXPECT_EQ(result["outcome"], "Y");
  EXPECT_NEAR(result["estimate"].get<double>(), 1.0, 1e-9);
}

TEST_F(ScmCli, FitRecoversTheMechanism) {
  run_json("sample --scm " + config("simpson.json") + " --n 20000 --out " + temp("d.csv"));
  cpo::write_file_atomic(dir_ / "graph.json", R"({"name": "simpson_graph",
    "variables": [{"name": "severity", "kind": "binary"}, {"name": "treatment", "kind": "binary"},
                  {"name": "recovery"}],
    "edges": [["severity", "treatment"], ["severity", "recovery"], ["treatment", "recovery"]]})");
  const json result = run_json("fit --graph " + temp("graph.json") + " --data " + temp("d.csv") + " --out " + temp("fit.json"));
  EXPECT_EQ(result["fitted"].size(), 3u);
  const cpo::scm::Scm fitted = cpo::scm::load_scm_file(temp("fit.json"));
  const auto& recovery = fitted.mechanisms.at("recovery");
  EXPECT_NEAR(recovery.coef(0), -1.0, 0.02);  // severity
  EXPECT_NEAR(recovery.coef(1), 0.3, 0.02);   // treatment
  EXPECT_NEAR(recovery.noise.sd, 0.1, 0.01);
}

TEST_F(ScmCli, PerturbWritesAValidSpec) {
  const json result = run_json("perturb --scm " + config("m_bias.json") +
                               " --kind edges --magnitude 0.6 --seed 3 --out " + temp("p.json"));
  EXPECT_EQ(result["reversed"].size() + result["removed"].size() + result["added"].size(), 3u);  // round(0.6 × 5)
  EXPECT_EQ(run_json("validate --scm " + temp("p.json"))["valid"], true);
  const json omitted = run_json("perturb --scm " + config("m_bias.json") +
                                " --kind omit_confounder --magnitude 1 --seed 3 --out " + temp("o.json"));
  EXPECT_EQ(omitted["omitted"].size(), 2u);  // U1 and U2 both have two children
  const CliRun bad = run("perturb --scm " + config("m_bias.json") + " --kind rewire --magnitude 1 --out " + temp("x.json"));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--kind"), std::string::npos) << bad.err;
}

TEST_F(ScmCli, LearnWritesASpecThatTheOtherSubcommandsUse) {
  // simpson.json: severity -> treatment, severity -> recovery, treatment -> recovery; 2,000 rows.
  run_json("sample --scm " + config("simpson.json") + " --n 2000 --seed 3 --out " + temp("d.csv"));
  const json learned = run_json("learn --data " + temp("d.csv") + " --roles " + config("simpson.json") + " --truth " +
                                config("simpson.json") + " --forbid '*->severity' --out " + temp("learned.json"));
  EXPECT_EQ(learned["method"], "notears");
  EXPECT_EQ(learned["rows"], 2000);
  EXPECT_TRUE(learned["accuracy"].contains("shd"));
  for (const json& edge : learned["edges"]) EXPECT_NE(edge[1], "severity");  // nothing causes severity
  const json summary = run_json("validate --scm " + temp("learned.json") + " --require reward");
  EXPECT_EQ(summary["simulable"], true);  // fitted mechanisms: the spec samples as it is
  EXPECT_EQ(run_json("sample --scm " + temp("learned.json") + " --n 10 --out " + temp("again.csv"))["rows"], 10);

  // Bad input exits 2 naming what was wrong.
  cpo::write_file_atomic(temp("flat.csv"), "severity,treatment,recovery\n1,0,0.5\n1,1,0.7\n1,0,0.2\n1,1,0.9\n");
  const CliRun flat = run("learn --data " + temp("flat.csv") + " --out " + temp("x.json"));
  EXPECT_EQ(flat.exit_code, 2);
  EXPECT_NE(flat.err.find("column severity"), std::string::npos) << flat.err;
  cpo::write_file_atomic(temp("short.csv"), "severity,treatment,recovery\n1,0,0.5\n0,1,0.7\n");
  const CliRun few = run("learn --data " + temp("short.csv") + " --out " + temp("x.json"));
  EXPECT_EQ(few.exit_code, 2);
  EXPECT_NE(few.err.find("line 2"), std::string::npos) << few.err;
  const CliRun cycle = run("learn --data " + temp("d.csv") + " --require 'severity->treatment' --require 'treatment->severity' --out " + temp("x.json"));
  EXPECT_EQ(cycle.exit_code, 2);
  EXPECT_NE(cycle.err.find("--require"), std::string::npos) << cycle.err;
  EXPECT_NE(cycle.err.find("severity -> treatment -> severity"), std::string::npos) << cycle.err;
  const CliRun unknown = run("learn --data " + temp("d.csv") + " --forbid 'severity->speed' --out " + temp("x.json"));
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("--forbid"), std::string::npos) << unknown.err;
  const CliRun method = run("learn --data " + temp("d.csv") + " --method pc --out " + temp("x.json"));
  EXPECT_EQ(method.exit_code, 2);
  EXPECT_NE(method.err.find("notears-mlp"), std::string::npos) << method.err;
  for (const std::string bad : {"--method notears-mlp --hidden 0", "--method notears-mlp --lambda2 -1",
                                 "--method notears-mlp --lambda1 -0.5", "--hidden 10", "--lambda2 0.1"}) {
    const CliRun refused = run("learn --data " + temp("d.csv") + " " + bad + " --out " + temp("x.json"));
    EXPECT_EQ(refused.exit_code, 2) << bad;
    EXPECT_NE(refused.err.find(bad.substr(bad.rfind("--"), bad.rfind(' ') - bad.rfind("--"))), std::string::npos)
        << bad << ": " << refused.err;
  }
}

TEST_F(ScmCli, LearnNotearsMlpWritesAFittedSpec) {
  run_json("sample --scm " + config("simpson.json") + " --n 400 --seed 3 --out " + temp("d.csv"));
  const std::string command = "learn --data " + temp("d.csv") + " --method notears-mlp --hidden 4 --roles " +
                              config("simpson.json") + " --truth " + config("simpson.json") +
                              " --forbid '*->severity' --seed 2 --out ";
  const json learned = run_json(command + temp("mlp.json"));
  EXPECT_EQ(learned["method"], "notears-mlp");
  EXPECT_EQ(learned["hidden"], json::array({4}));
  EXPECT_EQ(learned["lambda1"], 0.01);  // the method's own default
  EXPECT_LE(learned["h"].get<double>(), 1e-8);
  EXPECT_TRUE(learned["accuracy"].contains("shd"));
  for (const json& edge : learned["edges"]) EXPECT_NE(edge[1], "severity");
  EXPECT_EQ(run_json("validate --scm " + temp("mlp.json"))["simulable"], true);
  EXPECT_EQ(run_json(command + temp("again.json"))["edges"], learned["edges"]);  // same seed, same graph
}

TEST_F(ScmCli, BadCommandLineValuesExitTwo) {
  const CliRun unknown = run("do --scm " + config("simpson.json") + " --set dose=1 --outcome recovery");
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("--set"), std::string::npos) << unknown.err;
  EXPECT_NE(unknown.err.find("dose"), std::string::npos) << unknown.err;
  const CliRun malformed = run("do --scm " + config("simpson.json") + " --set treatment=high --outcome recovery");
  EXPECT_EQ(malformed.exit_code, 2);
  EXPECT_NE(malformed.err.find("a finite number"), std::string::npos) << malformed.err;
  EXPECT_EQ(run("dsep --scm " + config("m_bias.json") + " --x T").exit_code, 2);  // --y missing
}

TEST_F(ScmCli, BadInputCorpusExitsTwoNamingTheLocation) {
  const json manifest = json::parse(cpo::read_file(kData / "bad" / "manifest.json"));
  for (const json& entry : manifest) {
    const std::string file = (kData / entry["file"].get<std::string>()).string();
    SCOPED_TRACE(file);
    const std::string kind = entry["kind"];
    std::string args;
    if (kind == "spec") args = "validate --scm " + file;
    else if (kind == "roles") args = "validate --require action --scm " + file;
    else args = "do --scm " + (kData / entry["scm"].get<std::string>()).string() + " --data " + file + " --set T=1 --outcome Y";
    const CliRun result = run(args);
    EXPECT_EQ(result.exit_code, 2) << result.err;
    EXPECT_NE(result.err.find(file), std::string::npos) << result.err;
    EXPECT_NE(result.err.find(entry["location"].get<std::string>()), std::string::npos) << result.err;
    EXPECT_NE(result.err.find(entry["message"].get<std::string>()), std::string::npos) << result.err;
  }
}

TEST_F(ScmCli, ExportPrintsAnEnvironmentsGroundTruth) {
  std::string env_name;
  for (const auto& [name, description] : cpo::rl::registered_envs())
    if (env_name.empty() && cpo::rl::make_env(name)->ground_truth_scm()) env_name = name;
  if (env_name.empty()) GTEST_SKIP() << "no registered environment has a ground-truth SCM";
  const CliRun printed = run("export --env " + env_name);
  ASSERT_EQ(printed.exit_code, 0) << printed.err;
  const cpo::scm::Scm scm = cpo::scm::load_scm(json::parse(printed.out), env_name);
  EXPECT_FALSE(scm.variables.empty());
  EXPECT_EQ(json::parse(printed.out), cpo::scm::scm_to_json(scm));  // what is printed round-trips
  const json written = run_json("export --env " + env_name + " --out " + temp("gt.json"));
  EXPECT_EQ(written["env"], env_name);
  EXPECT_EQ(cpo::scm::scm_to_json(cpo::scm::load_scm_file(temp("gt.json"))), cpo::scm::scm_to_json(scm));
  const std::vector<std::string> conditions = cpo::rl::make_env(env_name)->spec().conditions;
  if (conditions.size() > 1) {  // --condition selects that condition's SCM, not the default's
    const json other = run_json("export --env " + env_name + " --condition " + conditions.back() + " --out " + temp("gt2.json"));
    EXPECT_EQ(other["condition"], conditions.back());
    EXPECT_NE(cpo::scm::scm_to_json(cpo::scm::load_scm_file(temp("gt2.json"))), cpo::scm::scm_to_json(scm));
  }
  EXPECT_EQ(run("export --env no_such_env").exit_code, 2);
}

}  // namespace
