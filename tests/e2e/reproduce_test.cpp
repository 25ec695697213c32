// scripts/reproduce.sh: Table 4 in quick mode on one tier (the navigation tier, small settings),
// then Table 3 from the same run cache (nothing retrained), and the usage errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace {

using cpo::json;
namespace fs = std::filesystem;

std::string reproduce(const std::string& args) {
  return "CPO_BUILD_DIR=" + fs::path(CPO_BIN_DIR).parent_path().string() +
         " SHIFT_SEEDS='1 2' SHIFT_STEPS=8192 SHIFT_EPISODES=2 SHIFT_CONDITIONS='train lighting_variance' " +
         std::string(CPO_SOURCE_DIR) + "/scripts/reproduce.sh " + args;
}

TEST(Reproduce, Table4QuickOnOneTierThenTable3FromTheSameRuns) {
  const fs::path out = cpo::e2e::scratch_path("reproduce", "quick");
  const cpo::e2e::BinaryRun table4 = cpo::e2e::run_command(reproduce("table4 --quick --tiers navigation --out " + out.string()));
  ASSERT_EQ(table4.exit_code, 0) << table4.err;
  const json t4 = json::parse(cpo::read_file(out / "table4.json"));
  EXPECT_EQ(t4.at("mode"), "quick");
  for (const char* method : {"cpo", "ppo", "ppo_shap", "ppo_lime"}) {
    const json& row = t4.at("methods").at(method).at("per_tier").at("navigation");
    EXPECT_EQ(row.at("return").at("n"), 2) << method;
    EXPECT_EQ(row.at("stability").at("n"), 2) << method;
    EXPECT_FALSE(t4.at("methods").at(method).at("aggregate").is_null()) << method;
  }
  // The navigation tier has no DAC config: not available, never a made-up row.
  EXPECT_TRUE(t4.at("methods").at("dac").at("per_tier").at("navigation").is_null());
  EXPECT_TRUE(t4.at("methods").at("dac").at("aggregate").is_null());
  const std::string md4 = cpo::read_file(out / "table4.md");
  EXPECT_NE(md4.find("| dac | navigation | not available |"), std::string::npos) << md4;
  EXPECT_NE(md4.find("| cpo (paper) | aggregate | 9.72 |"), std::string::npos) << md4;
  EXPECT_NE(md4.find("quick run"), std::string::npos) << md4;
  EXPECT_TRUE(fs::exists(out / "table4.csv"));

  // Table 3 reuses the run cache: the same CPO runs, nothing trained again.
  const auto trained_at = fs::last_write_time(out / "navigation" / "cpo-seed1.train.json");
  const cpo::e2e::BinaryRun table3 = cpo::e2e::run_command(reproduce("table3 --quick --tiers navigation --out " + out.string()));
  ASSERT_EQ(table3.exit_code, 0) << table3.err;
  EXPECT_EQ(fs::last_write_time(out / "navigation" / "cpo-seed1.train.json"), trained_at);
  const json t3 = json::parse(cpo::read_file(out / "table3.json"));
  const json& nav = t3.at("tiers").at("navigation");
  EXPECT_EQ(nav.at("cfs").at("n"), 2);
  EXPECT_EQ(nav.at("met").at("cfs").get<bool>(), nav.at("cfs").at("mean").get<double>() >= 0.75);
  EXPECT_EQ(nav.at("met").at("collision_rate").get<bool>(), nav.at("collision_rate").at("mean").get<double>() <= 0.10);
  EXPECT_EQ(nav.at("paper").at("column"), "TurtleBot3 (Real)");
  const std::string md3 = cpo::read_file(out / "table3.md");
  EXPECT_NE(md3.find("| CFS | >= 0.75 |"), std::string::npos) << md3;
  EXPECT_NE(md3.find("TurtleBot3 (Real) (paper)"), std::string::npos) << md3;
  fs::remove_all(out.parent_path());
}

TEST(Reproduce, BadUsageExitsTwo) {
  for (const auto& [args, message] : std::vector<std::pair<std::string, std::string>>{
           {"figure3", "figure3 is not built yet"},
           {"table9", "usage"},
           {"table3 --tiers carla", "unknown tier 'carla'"},
           {"table3 --jobs 0", "--jobs expects an integer >= 1"},
       }) {
    const cpo::e2e::BinaryRun run = cpo::e2e::run_command(reproduce(args));
    EXPECT_EQ(run.exit_code, 2) << args;
    EXPECT_NE(run.err.find(message), std::string::npos) << args << ": " << run.err;
  }
}

}  // namespace
