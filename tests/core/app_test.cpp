#include "core/app.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

#include "core/log.hpp"
#include "temp_dir.hpp"
#include "test_schema.hpp"

namespace cpo {
namespace {

using test::test_schema;

struct Outcome {
  int exit_code;
  std::string out;
  std::string err;
};

// Runs the harness as `cpo-test ARGS...` with a fresh app and `body`, capturing stdout and stderr.
Outcome run(std::vector<std::string> args, const std::function<void(const CommonOptions&)>& body,
            CommonOptions* parsed = nullptr) {
  CLI::App app{"A test app"};
  CommonOptions options;
  add_common_options(app, options, &test_schema());
  std::vector<std::string> positional;
  app.add_option("inputs", positional, "positional inputs");
  args.insert(args.begin(), "/some/dir/cpo-test");
  std::vector<const char*> argv;
  for (const auto& arg : args) argv.push_back(arg.c_str());
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  const int code = run_app(static_cast<int>(argv.size()), argv.data(), app, [&] { body(options); });
  Outcome outcome{code, testing::internal::GetCapturedStdout(), testing::internal::GetCapturedStderr()};
  if (parsed != nullptr) *parsed = options;
  return outcome;
}

void do_nothing(const CommonOptions&) {}

TEST(RunApp, SuccessIsExitZero) {
  const Outcome outcome = run({}, do_nothing);
  EXPECT_EQ(outcome.exit_code, 0);
  EXPECT_EQ(outcome.out, "");
}

TEST(RunApp, InputErrorIsExitTwoWithTheAppNameAndTheMessage) {
  const Outcome outcome = run({}, [](const CommonOptions&) { throw InputError("x.json", "/ppo/clip_coef", "a number"); });
  EXPECT_EQ(outcome.exit_code, 2);
  EXPECT_EQ(outcome.err, "cpo-test: x.json: /ppo/clip_coef: expected a number\n");
}

TEST(RunApp, OtherExceptionsAreExitOne) {
  EXPECT_EQ(run({}, [](const CommonOptions&) { throw std::runtime_error("disk full"); }).exit_code, 1);
  const Outcome outcome = run({}, [](const CommonOptions&) { throw std::logic_error("bug"); });
  EXPECT_EQ(outcome.exit_code, 1);
  EXPECT_EQ(outcome.err, "cpo-test: error: bug\n");
  EXPECT_EQ(run({}, [](const CommonOptions&) { throw 42; }).exit_code, 1);
}

TEST(RunApp, HelpIsExitZeroAndDescribesEveryCommonOption) {
  bool ran = false;
  const Outcome outcome = run({"--help"}, [&](const CommonOptions&) { ran = true; });
  EXPECT_EQ(outcome.exit_code, 0);
  EXPECT_FALSE(ran);
  for (const char* option : {"--config", "--set", "--config-docs", "--json", "--seed", "--threads", "--log-level"}) {
    EXPECT_NE(outcome.out.find(option), std::string::npos) << option << " missing from\n" << outcome.out;
  }
}

TEST(RunApp, ParseErrorsAreExitTwo) {
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {"--no-such-option"}, {"--threads", "0"}, {"--seed", "-1"}, {"--seed", "abc"}, {"--log-level", "loud"}}) {
    bool ran = false;
    const Outcome outcome = run(args, [&](const CommonOptions&) { ran = true; });
    EXPECT_EQ(outcome.exit_code, 2) << args[0];
    EXPECT_FALSE(ran);
    EXPECT_EQ(outcome.err.rfind("cpo-test: ", 0), 0u) << outcome.err;
  }
}

TEST(RunApp, CommonOptionsAreParsed) {
  CommonOptions parsed;
  const Outcome outcome = run({"--json", "--seed", "7", "--threads", "3", "--set", "/env/name=a", "--set",
                               "/ppo/clip_coef=0.1", "input.txt", "--log-level", "debug"},
                              do_nothing, &parsed);
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_TRUE(parsed.json);
  EXPECT_EQ(parsed.seed, 7u);
  EXPECT_EQ(parsed.threads, 3u);
  EXPECT_EQ(parsed.overrides, (std::vector<std::string>{"/env/name=a", "/ppo/clip_coef=0.1"}))
      << "--set takes one value per use and leaves positionals alone";
  EXPECT_EQ(spdlog::default_logger()->level(), spdlog::level::debug);
  setup_logging(spdlog::level::info);
}

TEST(RunApp, BadConfigFileIsExitTwoNamingFileAndPointer) {
  const std::string path = std::string(CPO_TEST_DATA_DIR) + "/core/bad_configs/wrong_type.json";
  const Outcome outcome =
      run({"--config", path}, [](const CommonOptions& options) { load_app_config(options, test_schema()); });
  EXPECT_EQ(outcome.exit_code, 2);
  EXPECT_EQ(outcome.err, "cpo-test: " + path + ": /ppo/clip_coef: expected a number in (0, 1], got \"abc\"\n");
}

TEST(RunApp, SeedFlagOverridesTheConfigSeed) {
  json config;
  const Outcome outcome = run({"--seed", "99", "--set", "/seed=5", "--set", "/env/name=a"},
                              [&](const CommonOptions& options) { config = load_app_config(options, test_schema()); });
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_EQ(config["seed"], 99);

  ConfigSchema nested;
  nested.integer("/train/seed", 1, "base seed (1)").at_least(0);
  const Outcome other = run({"--seed", "12"}, [&](const CommonOptions& options) {
    config = load_app_config(options, nested, "/train/seed");
  });
  ASSERT_EQ(other.exit_code, 0) << other.err;
  EXPECT_EQ(config["train"]["seed"], 12);
}

TEST(RunApp, JsonResultIsTheOnlyThingOnStdout) {
  const Outcome outcome = run({"--json"}, [](const CommonOptions& options) {
    spdlog::info("a log line");
    if (options.json) print_json({{"return", {{"mean", 1.5}}}});
  });
  ASSERT_EQ(outcome.exit_code, 0);
  EXPECT_EQ(json::parse(outcome.out), json({{"return", {{"mean", 1.5}}}}));
  EXPECT_NE(outcome.err.find("a log line"), std::string::npos);
}

TEST(RunApp, ConfigDocsPrintsTheSchemaReferenceAndExitsZero) {
  bool ran = false;
  const Outcome outcome = run({"--config-docs"}, [&](const CommonOptions&) { ran = true; });
  EXPECT_EQ(outcome.exit_code, 0);
  EXPECT_FALSE(ran);
  EXPECT_EQ(outcome.out, test_schema().markdown());
}

TEST(RunApp, AppsWithoutAConfigHaveNoConfigOptions) {
  CLI::App app{"no config"};
  CommonOptions options;
  add_common_options(app, options);
  EXPECT_EQ(app.get_option_no_throw("--config"), nullptr);
  EXPECT_EQ(app.get_option_no_throw("--set"), nullptr);
  EXPECT_NE(app.get_option_no_throw("--seed"), nullptr);
  EXPECT_NE(app.get_option_no_throw("--json"), nullptr);
}

}  // namespace
}  // namespace cpo
