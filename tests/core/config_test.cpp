#include "core/config.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <set>
#include <stdexcept>

#include "input_error.hpp"
#include "test_schema.hpp"

namespace cpo {
namespace {

using test::test_schema;

const std::filesystem::path bad_configs = std::filesystem::path(CPO_TEST_DATA_DIR) / "core" / "bad_configs";

using test::input_error_of;

json minimal_user_config() { return json{{"env", {{"name", "cartpole"}}}}; }

TEST(ConfigResolve, MergesDefaultsIntoAMinimalConfig) {
  const json resolved = test_schema().resolve(minimal_user_config(), "run.json");
  const json expected = {
      {"seed", 1},
      {"env", {{"name", "cartpole"}, {"condition", "clear"}, {"options", json::object()}}},
      {"ppo", {{"clip_coef", 0.2}, {"learning_rate", 3e-4}, {"num_envs", 8}, {"anneal_lr", true}}},
      {"policy", {{"hidden", {64, 64}}}},
      {"eval", {{"quantiles", {0.5, 0.99}}, {"conditions", {"clear"}}}},
  };
  EXPECT_EQ(resolved, expected);
}

TEST(ConfigResolve, KeepsUserValuesAndFreeFormOptions) {
  json user = minimal_user_config();
  user["ppo"]["clip_coef"] = 1;  // the upper bound is inclusive
  user["ppo"]["num_envs"] = 1e3;  // an integral float is an integer
  user["env"]["options"] = {{"friction", 0.4}, {"lanes", {1, 2}}};
  const json resolved = test_schema().resolve(user, "run.json");
  EXPECT_TRUE(resolved["ppo"]["clip_coef"].is_number_float());
  EXPECT_EQ(resolved["ppo"]["clip_coef"].get<double>(), 1.0);
  EXPECT_TRUE(resolved["ppo"]["num_envs"].is_number_integer());
  EXPECT_EQ(resolved["ppo"]["num_envs"].get<std::int64_t>(), 1000);
  EXPECT_EQ(resolved["env"]["options"], user["env"]["options"]);
}

TEST(ConfigResolve, ErrorNamesFilePointerExpectationAndFoundValue) {
  json user = minimal_user_config();
  user["ppo"]["clip_coef"] = "abc";
  const InputError error = input_error_of([&] { test_schema().resolve(user, "configs/x.json"); });
  EXPECT_EQ(error.file(), "configs/x.json");
  EXPECT_EQ(error.location(), "/ppo/clip_coef");
  EXPECT_EQ(error.expected(), "a number in (0, 1], got \"abc\"");
  EXPECT_STREQ(error.what(), "configs/x.json: /ppo/clip_coef: expected a number in (0, 1], got \"abc\"");
}

TEST(ConfigResolve, UnknownKeyListsTheAllowedKeysAtItsLevel) {
  json user = minimal_user_config();
  user["ppo"]["gamma"] = 0.99;
  const InputError error = input_error_of([&] { test_schema().resolve(user, "a.json"); });
  EXPECT_EQ(error.location(), "/ppo/gamma");
  EXPECT_NE(error.expected().find("clip_coef, learning_rate, num_envs, anneal_lr"), std::string::npos)
      << error.expected();
  EXPECT_EQ(error.expected().find("did you mean"), std::string::npos) << "gamma is no typo of any key";

  const InputError top = input_error_of([&] { test_schema().resolve(json{{"sed", 3}}, "a.json"); });
  EXPECT_EQ(top.location(), "/sed");
  EXPECT_NE(top.expected().find("the top level (seed, env, ppo, policy, eval)"), std::string::npos) << top.expected();
  EXPECT_NE(top.expected().find("did you mean \"seed\"?"), std::string::npos) << top.expected();
}

TEST(ConfigResolve, RangesHonourExclusiveAndInclusiveBounds) {
  const ConfigKey* clip = test_schema().find("/ppo/clip_coef");
  ASSERT_NE(clip, nullptr);
  EXPECT_THROW(check_config_value(*clip, 0.0, "f"), InputError);
  EXPECT_THROW(check_config_value(*clip, 1.0000001, "f"), InputError);
  EXPECT_EQ(check_config_value(*clip, 1e-9, "f"), json(1e-9));
  EXPECT_EQ(check_config_value(*clip, 1, "f"), json(1.0));
  const ConfigKey* envs = test_schema().find("/ppo/num_envs");
  ASSERT_NE(envs, nullptr);
  EXPECT_EQ(check_config_value(*envs, 1024, "f"), json(1024));
  const InputError error = input_error_of([&] { check_config_value(*envs, 1025, "f"); });
  EXPECT_EQ(error.expected(), "an integer in [1, 1024], got 1025");
  EXPECT_THROW(check_config_value(*envs, true, "f"), InputError) << "a boolean is not a number";
}

TEST(ConfigResolve, ArrayErrorsNameTheElement) {
  json user = minimal_user_config();
  user["eval"]["quantiles"] = {0.5, 1.5};
  const InputError error = input_error_of([&] { test_schema().resolve(user, "a.json"); });
  EXPECT_EQ(error.location(), "/eval/quantiles/1");
  EXPECT_EQ(error.expected(), "an array of numbers, each in [0, 1], got 1.5");

  user = minimal_user_config();
  user["policy"]["hidden"] = {8, 8, 8, 8, 8};
  const InputError length = input_error_of([&] { test_schema().resolve(user, "a.json"); });
  EXPECT_EQ(length.location(), "/policy/hidden");
  EXPECT_EQ(length.expected(), "an array of 1 to 4 integers, each >= 1, got an array [8,8,8,8,8]");
}

TEST(ConfigResolve, SubDocumentErrorsCarryTheBasePointer) {
  ConfigSchema options;
  options.number("/friction", 0.8, "tyre-road friction coefficient (1)").in(0, 2);
  const InputError error =
      input_error_of([&] { options.resolve(json{{"friction", -1}}, "run.json", "/env/options"); });
  EXPECT_EQ(error.location(), "/env/options/friction");
  const InputError unknown = input_error_of([&] { options.resolve(json{{"fog", 1}}, "run.json", "/env/options"); });
  EXPECT_EQ(unknown.location(), "/env/options/fog");
  EXPECT_NE(unknown.expected().find("allowed at /env/options (friction)"), std::string::npos) << unknown.expected();
}

TEST(ConfigSchema, RejectsInconsistentDeclarations) {
  ConfigSchema schema;
  schema.number("/a/b", 1, "b");
  EXPECT_THROW(schema.number("/a/b", 1, "again"), std::logic_error);
  EXPECT_THROW(schema.number("/a", 1, "a parent of /a/b"), std::logic_error);
  EXPECT_THROW(schema.number("/a/b/c", 1, "a child of /a/b"), std::logic_error);
  EXPECT_THROW(schema.number("a", 1, "not a pointer"), std::logic_error);
  schema.number("/a/c", 5, "out of its own range").in(0, 1);
  EXPECT_THROW(schema.resolve(json::object(), "f"), std::logic_error);
  EXPECT_THROW((void)schema.markdown(), std::logic_error);
}

// Every file of the corpus, with the location its error must name and a piece of the message.
struct BadConfig {
  const char* file;
  const char* location;
  const char* fragment;
};

const BadConfig bad_config_corpus[] = {
    {"wrong_type.json", "/ppo/clip_coef", "expected a number in (0, 1], got \"abc\""},
    {"unknown_key.json", "/ppo/clip_cof", "did you mean \"clip_coef\"?"},
    {"unknown_section.json", "/optimizer", "a key allowed at the top level (seed, env, ppo, policy, eval)"},
    {"out_of_range.json", "/ppo/num_envs", "expected an integer in [1, 1024], got 0"},
    {"exclusive_bound.json", "/ppo/clip_coef", "expected a number in (0, 1], got 0"},
    {"not_json.json", "line 2, column 30", "expected valid JSON (syntax error"},
    {"empty.json", "line 1, column 1", "expected valid JSON"},
    {"missing_required.json", "/env/name", "a string (registered environment name), but this required key is missing"},
    {"bad_choice.json", "/env/condition", "expected one of \"clear\", \"fog\", got \"rain\""},
    {"array_element.json", "/policy/hidden/1", "each >= 1, got 0"},
    {"array_length.json", "/policy/hidden", "an array of 1 to 4 integers, each >= 1, got an array []"},
    {"section_not_object.json", "/ppo", "an object with the keys clip_coef, learning_rate, num_envs, anneal_lr, got 5"},
    {"integer_not_integral.json", "/ppo/num_envs", "got 2.5"},
    {"root_not_object.json", "(document root)", "a JSON object with the keys seed, env, ppo, policy, eval"},
    {"options_not_object.json", "/env/options", "expected an object, got \"fast\""},
    {"boolean_as_string.json", "/ppo/anneal_lr", "expected a boolean (true or false), got \"yes\""},
};

TEST(ConfigCorpus, EveryBrokenConfigIsRejectedWithFileAndPointer) {
  std::set<std::string> checked;
  for (const BadConfig& bad : bad_config_corpus) {
    SCOPED_TRACE(bad.file);
    const std::filesystem::path path = bad_configs / bad.file;
    ASSERT_TRUE(std::filesystem::exists(path));
    const InputError error = input_error_of([&] { load_config(path, test_schema()); });
    EXPECT_EQ(error.file(), path.string());
    EXPECT_EQ(error.location(), bad.location);
    const std::string message = error.what();
    EXPECT_EQ(message.rfind(path.string() + ": " + bad.location + ": ", 0), 0u) << message;
    EXPECT_NE(message.find(bad.fragment), std::string::npos) << message;
    checked.insert(bad.file);
  }
  for (const auto& entry : std::filesystem::directory_iterator(bad_configs)) {
    EXPECT_TRUE(checked.count(entry.path().filename().string())) << entry.path() << " is in the corpus but not checked";
  }
}

TEST(ConfigLoad, MissingFileIsAnInputErrorNamingIt) {
  const InputError error = input_error_of([] { load_config("/nonexistent/run.json", test_schema()); });
  EXPECT_EQ(error.file(), "/nonexistent/run.json");
}

TEST(ConfigLoad, OverridesParseJsonOrBareStrings) {
  const json config = load_config("", test_schema(),
                                  {"/env/name=cartpole", "/ppo/clip_coef=0.1", "/ppo/anneal_lr=false",
                                   "/policy/hidden=[32, 16, 8]", "/eval/conditions=[\"fog\", \"clear\"]",
                                   "/env/options/friction=0.5", "/env/options/mode=fast", "/env/condition=\"fog\"",
                                   "/ppo/clip_coef=0.3"});
  EXPECT_EQ(config["env"]["name"], "cartpole");
  EXPECT_EQ(config["ppo"]["clip_coef"], 0.3) << "a later --set wins";
  EXPECT_EQ(config["ppo"]["anneal_lr"], false);
  EXPECT_EQ(config["policy"]["hidden"], json({32, 16, 8}));
  EXPECT_EQ(config["eval"]["conditions"], json({"fog", "clear"}));
  EXPECT_EQ(config["env"]["options"], json({{"friction", 0.5}, {"mode", "fast"}}));
  EXPECT_EQ(config["env"]["condition"], "fog");
}

TEST(ConfigLoad, StringKeysTakeTheTextAsIs) {
  const json config = load_config("", test_schema(), {"/env/name=true", "/eval/conditions=[\"x\"]"});
  EXPECT_EQ(config["env"]["name"], "true");
}

TEST(ConfigLoad, OverrideOfAFileValueIsValidatedAndNamesTheFlag) {
  const std::filesystem::path fixable = bad_configs / "wrong_type.json";
  const json config = load_config(fixable, test_schema(), {"/ppo/clip_coef=0.25"});
  EXPECT_EQ(config["ppo"]["clip_coef"], 0.25) << "the override replaces the broken value before validation";

  const InputError range = input_error_of([&] { load_config("", test_schema(), {"/env/name=x", "/ppo/clip_coef=2"}); });
  EXPECT_EQ(range.file(), "--set /ppo/clip_coef=2");
  EXPECT_EQ(range.location(), "/ppo/clip_coef");
  EXPECT_EQ(range.expected(), "a number in (0, 1], got 2");

  const InputError word = input_error_of([&] { load_config("", test_schema(), {"/ppo/num_envs=many"}); });
  EXPECT_EQ(word.expected(), "an integer in [1, 1024], got \"many\"");
}

TEST(ConfigLoad, UndeclaredOverridePointersAreRejected) {
  const InputError typo = input_error_of([] { load_config("", test_schema(), {"/ppo/clip_cof=0.1"}); });
  EXPECT_EQ(typo.file(), "--set /ppo/clip_cof=0.1");
  EXPECT_EQ(typo.location(), "/ppo/clip_cof");
  EXPECT_NE(typo.expected().find("did you mean \"clip_coef\"?"), std::string::npos) << typo.expected();

  const InputError deep = input_error_of([] { load_config("", test_schema(), {"/optimizer/lr/x=1"}); });
  EXPECT_EQ(deep.location(), "/optimizer");

  const InputError below_leaf = input_error_of([] { load_config("", test_schema(), {"/ppo/num_envs/x=1"}); });
  EXPECT_NE(below_leaf.expected().find("/ppo/num_envs is a value of type integer"), std::string::npos) << below_leaf.expected();

  const InputError section = input_error_of([] { load_config("", test_schema(), {"/ppo=1"}); });
  EXPECT_NE(section.expected().find("a section with the keys clip_coef"), std::string::npos) << section.expected();

  const InputError syntax = input_error_of([] { load_config("", test_schema(), {"ppo.clip_coef=1"}); });
  EXPECT_EQ(syntax.file(), "--set ppo.clip_coef=1");
}

TEST(ConfigLoad, OverrideThroughANonObjectInTheFileNamesTheFile) {
  const std::filesystem::path path = bad_configs / "section_not_object.json";
  const InputError error = input_error_of([&] { load_config(path, test_schema(), {"/ppo/clip_coef=0.1"}); });
  EXPECT_EQ(error.file(), path.string());
  EXPECT_EQ(error.location(), "/ppo");
}

TEST(ConfigLoad, NumericOverrideComponentsAreObjectKeysNeverArrayIndices) {
  // Found by fuzz_config: json_pointer's operator[] makes a missing level an array when the next
  // component is a number, so "/env/options/90071992592540=1" allocated 90 trillion elements.
  const json config = load_config("", test_schema(), {"/env/name=x", "/env/options/90071992592540=1", "/env/options/a~1b=2"});
  EXPECT_EQ(config["env"]["options"], (json{{"90071992592540", 1}, {"a/b", 2}}));
  // A pointer deeper than the input layer's depth limit is refused before it builds anything.
  std::string deep = "/env/options";
  for (int i = 0; i < 4000; ++i) deep += "/x";
  const InputError error = input_error_of([&] { load_config("", test_schema(), {"/env/name=x", deep + "=1"}); });
  EXPECT_NE(error.expected().find("at most 128 levels deep (it has 4002)"), std::string::npos) << error.expected();
  EXPECT_EQ(error.file().substr(0, 6), "--set ");
}

TEST(ConfigLoad, NoFileMeansDefaultsAndRequiredKeysStillApply) {
  const InputError error = input_error_of([] { load_config("", test_schema()); });
  EXPECT_EQ(error.location(), "/env/name");
  EXPECT_EQ(load_config("", test_schema(), {"/env/name=x"})["ppo"]["num_envs"], 8);
}

TEST(ConfigDocs, MarkdownHasOneTablePerSectionFromTheDeclarations) {
  const std::string docs = test_schema().markdown();
  const std::string header = "| key | type | default | range / choices | description |\n|---|---|---|---|---|\n";
  EXPECT_EQ(docs.find("## Top level\n\n" + header + "| `/seed` | integer | `1` | >= 0 | base random seed (1) |\n"), 0u)
      << docs;
  EXPECT_NE(docs.find("## `/ppo`: PPO hyper-parameters\n\n" + header +
                      "| `/ppo/clip_coef` | number | `0.2` | (0, 1] | surrogate clip range epsilon (1) |\n"),
            std::string::npos)
      << docs;
  EXPECT_NE(docs.find("| `/env/name` | string | *required* |  | registered environment name |"), std::string::npos);
  EXPECT_NE(docs.find("| `/env/condition` | string (choice) | `\"clear\"` | clear, fog | named env condition |"),
            std::string::npos);
  EXPECT_NE(docs.find("| `/policy/hidden` | array of integers | `[64,64]` | length 1 to 4; each >= 1 |"),
            std::string::npos);
  EXPECT_NE(docs.find("| `/ppo/learning_rate` | number | `0.0003` | > 0 |"), std::string::npos);
  // One section heading for each first-level key, in declaration order.
  const std::size_t env = docs.find("## `/env`"), ppo = docs.find("## `/ppo`"), policy = docs.find("## `/policy`"),
                    eval = docs.find("## `/eval`");
  EXPECT_TRUE(env < ppo && ppo < policy && policy < eval) << docs;
}

TEST(ConfigDocs, TableCellsEscapePipes) {
  ConfigSchema schema;
  schema.choice("/mode", {"a|b", "c"}, "c", "either | or");
  EXPECT_NE(schema.markdown().find("| a\\|b, c | either \\| or |"), std::string::npos) << schema.markdown();
}

}  // namespace
}  // namespace cpo
