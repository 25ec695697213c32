#include "core/json.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace cpo {
namespace {

const json spec = json::parse(R"({
  "name": "example",
  "variables": [{"name": "Z", "kind": "binary"}, {"name": "Y", "kind": "continuous", "sd": 0.1}],
  "steps": 1e6, "count": 3, "negative": -2, "flag": true, "widths": [64, 32], "path/with~": 1
})");

TEST(JsonAt, ReadsTypedValuesByPointer) {
  EXPECT_EQ(json_at<std::string>(spec, "/name", "spec.json"), "example");
  EXPECT_EQ(json_at<std::string>(spec, "/variables/1/name", "spec.json"), "Y");
  EXPECT_EQ(json_at<double>(spec, "/variables/1/sd", "spec.json"), 0.1);
  EXPECT_EQ(json_at<double>(spec, "/count", "spec.json"), 3.0) << "an integer is a number";
  EXPECT_EQ(json_at<std::int64_t>(spec, "/steps", "spec.json"), 1000000) << "1e6 is an integer";
  EXPECT_EQ(json_at<int>(spec, "/negative", "spec.json"), -2);
  EXPECT_EQ(json_at<std::size_t>(spec, "/count", "spec.json"), 3u);
  EXPECT_TRUE(json_at<bool>(spec, "/flag", "spec.json"));
  EXPECT_EQ(json_at<std::vector<int>>(spec, "/widths", "spec.json"), (std::vector<int>{64, 32}));
  EXPECT_EQ(json_at<json>(spec, "/variables/0", "spec.json")["kind"], "binary");
  EXPECT_EQ(json_at<int>(spec, json_pointer_join("", "path/with~"), "spec.json"), 1);
}

TEST(JsonAt, ErrorsNameFilePointerAndExpectation) {
  try {
    json_at<std::string>(spec, "/variables/1/sd", "spec.json");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_STREQ(error.what(), "spec.json: /variables/1/sd: expected a string, got 0.1");
  }
  try {
    json_at<double>(spec, "/variables/2/sd", "spec.json");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/variables/2/sd");
    EXPECT_EQ(error.expected(), "a number (the key is missing)");
  }
  try {
    json_at<std::vector<std::string>>(spec, "/widths", "spec.json");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/widths/0") << "the element is named";
  }
}

TEST(JsonAt, IntegersAreRangeCheckedAgainstTheTargetType) {
  EXPECT_THROW(json_at<std::uint8_t>(json{{"x", 300}}, "/x", "f"), InputError);
  EXPECT_THROW(json_at<unsigned>(spec, "/negative", "f"), InputError);
  EXPECT_THROW(json_at<int>(json{{"x", 2.5}}, "/x", "f"), InputError);
  EXPECT_THROW(json_at<int>(spec, "/flag", "f"), InputError);
  EXPECT_THROW(json_at<double>(spec, "/flag", "f"), InputError) << "booleans are not numbers";
  EXPECT_THROW(json_at<std::int64_t>(json{{"x", std::numeric_limits<std::uint64_t>::max()}}, "/x", "f"), InputError);
  EXPECT_EQ(json_at<std::uint64_t>(json{{"x", std::numeric_limits<std::uint64_t>::max()}}, "/x", "f"),
            std::numeric_limits<std::uint64_t>::max());
  EXPECT_EQ(json_at<unsigned>(json{{"x", json(7)}}, "/x", "f"), 7u) << "a signed non-negative value";
}

TEST(JsonAt, FallbackOnlyForAbsentKeys) {
  EXPECT_EQ(json_at_or<double>(spec, "/variables/0/sd", 0.5, "f"), 0.5);
  EXPECT_EQ(json_at_or<double>(spec, "/variables/1/sd", 0.5, "f"), 0.1);
  EXPECT_THROW(json_at_or<double>(spec, "/name", 0.5, "f"), InputError);
}

TEST(ParseJson, SyntaxErrorsCarryLineAndColumn) {
  try {
    parse_json("{\n  \"a\": 1,\n  \"b\": tru\n}", "x.json");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "x.json");
    EXPECT_EQ(error.location(), "line 3, column 11");
    EXPECT_EQ(error.expected().rfind("valid JSON (syntax error", 0), 0u) << error.expected();
  }
}

TEST(RejectUnknownKeys, NamesTheKeyAndSuggestsTheClosest) {
  const json mechanism = {{"type", "linear"}, {"coefs", json::object()}};
  try {
    reject_unknown_keys(mechanism, "/mechanisms/Y", {"type", "coef", "intercept", "noise"}, "scm.json");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/mechanisms/Y/coefs");
    EXPECT_EQ(error.expected(),
              "a key allowed at /mechanisms/Y (type, coef, intercept, noise), got unknown key \"coefs\" "
              "(did you mean \"coef\"?)");
  }
  EXPECT_NO_THROW(reject_unknown_keys(mechanism, "", {"type", "coefs"}, "scm.json"));
}

TEST(JsonText, PointerEscapingAndNumberFormatting) {
  EXPECT_EQ(json_pointer_join("/a", "b/c~d"), "/a/b~1c~0d");
  EXPECT_EQ(json_pointer_join("/a", std::size_t{3}), "/a/3");
  EXPECT_EQ(format_number(1.0), "1");
  EXPECT_EQ(format_number(1e6), "1000000");
  EXPECT_EQ(format_number(-0.0), "0");
  EXPECT_EQ(format_number(1e20), "1e+20");
  EXPECT_EQ(format_number(0.1), "0.1");
  EXPECT_EQ(format_number(std::nan("")), "nan");
  EXPECT_EQ(describe_json(json("abc")), "\"abc\"");
  EXPECT_EQ(describe_json(json::array({1, 2})), "an array [1,2]");
  EXPECT_EQ(describe_json(json(std::string(100, 'x'))).size(), 60u);
}

}  // namespace
}  // namespace cpo
