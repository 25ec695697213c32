/// End-to-end tests of cpo-sensitivity: the quick experiment on the driving env (every SCM error,
/// 2 seeds, one rollout per run), its files, the perturbed SCMs reproduced by cpo-scm perturb,
/// the continuation of a finished experiment, and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace {

using cpo::json;
namespace fs = std::filesystem;
using Result = cpo::e2e::BinaryRun;
constexpr auto& run = cpo::e2e::run_binary;

const std::string kCpoConfig = std::string(CPO_SOURCE_DIR) + "/configs/driving_cpo.json";
const std::string kPaper = std::string(CPO_SOURCE_DIR) + "/configs/paper/table5.json";

std::string quick_command(const fs::path& out) {
  return "cpo-sensitivity --config " + kCpoConfig + " --quick --conditions train,monsoon --jobs 2 --paper " + kPaper +
         " --log-level warn --json --out " + out.string();
}

json read(const fs::path& path) { return json::parse(cpo::read_file(path)); }

TEST(Sensitivity, QuickExperimentOnDrivingWritesTable5AndFigure2AndContinues) {
  const fs::path out = cpo::e2e::scratch_path("sensitivity", "quick");
  const Result first = run(quick_command(out));
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const json table = json::parse(first.out);
  EXPECT_EQ(table, read(out / "table5.json"));
  EXPECT_EQ(table.at("env"), "driving");
  EXPECT_EQ(table.at("conditions"), (json{"train", "monsoon"}));
  EXPECT_EQ(table.at("seeds"), (json{1, 2}));
  EXPECT_EQ(table.at("steps"), 8192);  // one rollout of 8 envs x 1024 steps
  EXPECT_EQ(table.at("call").at("trained"), 8);
  const json& rows = table.at("rows");
  ASSERT_EQ(rows.size(), 4u);
  const char* labels[] = {"none", "edges:0.3", "omit_confounder", "functional_form"};
  for (std::size_t r = 0; r < rows.size(); ++r) {
    EXPECT_EQ(rows[r].at("error"), labels[r]);
    EXPECT_EQ(rows[r].at("n"), 2);
    for (const char* condition : {"train", "monsoon"}) {
      const json& cell = rows[r].at("conditions").at(condition);
      for (const char* metric : {"return", "cfs", "failure_rate"}) {
        EXPECT_EQ(cell.at(metric).at("n"), 2) << labels[r] << " " << condition << " " << metric;
        EXPECT_TRUE(cell.at(metric).at("mean").is_number()) << labels[r] << " " << condition << " " << metric;
      }
      const double failure = cell.at("failure_rate").at("mean").get<double>();
      EXPECT_GE(failure, 0.0);
      EXPECT_LE(failure, 1.0);
    }
  }
  EXPECT_TRUE(rows[0].at("conditions").at("train").at("failure_rate_increase").is_null()) << "none is the baseline";
  EXPECT_EQ(rows[0].at("shd").at("mean"), 0);
  EXPECT_EQ(rows[0].at("identified_per_action"), (json{{"steer", 2}, {"accel", 0}}))
      << "the true graph: accel's effect is confounded by latent causes (road friction, a pedestrian)";
  EXPECT_EQ(rows[1].at("shd").at("mean"), 20) << "round(0.3 x 65 edges) changed";
  for (const char* file : {"table5.md", "table5.csv", "figure2.csv", "figure2.png", "experiment.json"})
    EXPECT_TRUE(fs::exists(out / file)) << file;
  EXPECT_NE(cpo::read_file(out / "table5.md").find("| edges:0.3 (paper) |"), std::string::npos);

  // Each run's SCM is the one cpo-scm perturb draws at the run's perturbation seed.
  const fs::path truth = out.parent_path() / "truth.json";
  ASSERT_EQ(run("cpo-scm export --env driving --condition train --out " + truth.string()).exit_code, 0);
  for (const char* kind : {"edges", "omit_confounder", "functional_form"}) {
    const fs::path dir = out / "runs" / (std::string(kind) == "edges" ? "edges-0.3" : kind) / "seed-2";
    const json perturbation = read(dir / "perturbation.json");
    const fs::path again = out.parent_path() / (std::string(kind) + ".json");
    const Result perturbed = run("cpo-scm perturb --scm " + truth.string() + " --kind " + kind + " --magnitude " +
                                 cpo::format_number(perturbation.at("magnitude").get<double>()) + " --seed " +
                                 std::to_string(perturbation.at("perturb_seed").get<std::uint64_t>()) + " --out " +
                                 again.string());
    ASSERT_EQ(perturbed.exit_code, 0) << perturbed.err;
    EXPECT_EQ(read(again), read(dir / "scm.json")) << kind;
    EXPECT_EQ(read(dir / "config.json").at("cpo").at("scm"), "expert:" + (dir / "scm.json").string());
    const json evaluation = read(dir / "eval-monsoon.json");
    EXPECT_EQ(evaluation.at("condition"), "monsoon");
    EXPECT_TRUE(std::isfinite(evaluation.at("cfs").get<double>()));
  }
  const json omitted = read(out / "runs" / "omit_confounder" / "seed-1" / "perturbation.json").at("omitted");
  ASSERT_EQ(omitted.size(), 1u);
  for (const json& variable : read(out / "runs" / "omit_confounder" / "seed-1" / "scm.json").at("variables"))
    EXPECT_NE(variable.at("name"), omitted[0]);

  // The same command again reuses every run and rebuilds the same table.
  const Result again = run(quick_command(out));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const json second = json::parse(again.out);
  EXPECT_EQ(second.at("call").at("reused"), 8);
  EXPECT_EQ(second.at("call").at("trained"), 0);
  EXPECT_EQ(second.at("rows"), rows);
  // ... and a different experiment in the same directory is refused.
  const Result changed = run(quick_command(out) + " --steps 16384");
  EXPECT_EQ(changed.exit_code, 2);
  EXPECT_NE(changed.err.find("/config/train/total_steps"), std::string::npos) << changed.err;
  fs::remove_all(out.parent_path());
}

TEST(Sensitivity, BadInputExitsTwoNamingTheOptionOrPointer) {
  const fs::path out = cpo::e2e::scratch_path("sensitivity", "bad");
  const auto refused = [&](const std::string& arguments, const std::string& named) {
    const Result bad = run("cpo-sensitivity " + arguments + " --out " + out.string());
    EXPECT_EQ(bad.exit_code, 2) << arguments << ": " << bad.err;
    EXPECT_NE(bad.err.find(named), std::string::npos) << arguments << ": " << bad.err;
  };
  refused("--config " + kCpoConfig + " --errors none,rewire", "--errors: rewire");
  refused("--config " + kCpoConfig + " --errors edges:1.5", "--errors: edges:1.5");
  refused("--config " + kCpoConfig + " --magnitudes 0,1.5", "--magnitudes: 1.5");
  refused("--config " + kCpoConfig + " --conditions train,nowhere", "--conditions: nowhere");
  refused("--config " + kCpoConfig + " --seeds 2 --seed-list 1,2", "--seed");
  refused("--config " + std::string(CPO_SOURCE_DIR) + "/configs/driving_ppo.json", "/cpo");
  refused("--config " + std::string(CPO_SOURCE_DIR) + "/configs/cartpole_ppo.json --set /cpo/lambda=1", "/env/name");
  refused("--config " + kCpoConfig + " --set /cpo/lambda=0", "/cpo/lambda");
  refused("--config " + kCpoConfig + " --paper /nonexistent/table5.json", "/nonexistent/table5.json");
  EXPECT_FALSE(fs::exists(out / "runs")) << "nothing trains on bad input";
  const Result help = run("cpo-sensitivity --help");
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("--magnitudes"), std::string::npos);
  fs::remove_all(out.parent_path());
}

}  // namespace
