// Every experiment config the project ships (configs/*.json, configs/ablation/*.json) loads and
// parses with the library the apps use (every env registered): a key renamed in the schema, or a
// typo in a new ablation, fails here rather than in the middle of a reproduction script.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/config.hpp"
#include "rl/experiment_config.hpp"

namespace cpo::e2e {
namespace {

TEST(ShippedConfigs, EveryExperimentConfigLoads) {
  const std::filesystem::path configs = std::filesystem::path(CPO_SOURCE_DIR) / "configs";
  int loaded = 0;
  for (const std::filesystem::path& dir : {configs, configs / "ablation"}) {
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      if (entry.path().extension() != ".json") continue;
      const std::string file = entry.path().string();
      EXPECT_NO_THROW(rl::parse_experiment(load_config(file, rl::ppo_experiment_schema()), file)) << file;
      ++loaded;
    }
  }
  EXPECT_GE(loaded, 30);
}

}  // namespace
}  // namespace cpo::e2e
