/// The one input layer (issue 11): sizes, file types, nesting depth, duplicate keys, number range,
/// RFC 6901 pointers, and the CRC-32C of binary files.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/checksum.hpp"
#include "core/config.hpp"
#include "core/fs.hpp"
#include "core/json.hpp"
#include "input_error.hpp"
#include "temp_dir.hpp"

namespace cpo {
namespace {

using test::input_error_of;

TEST(InputLimits, NestingBeyondTheLimitIsRefusedWithItsPointer) {
  const std::size_t limit = kMaxJsonDepth;
  EXPECT_NO_THROW(parse_json(std::string(limit, '[') + std::string(limit, ']'), "f.json"));
  const InputError root = input_error_of([&] { parse_json(std::string(limit + 1, '[') + std::string(limit + 1, ']'), "f.json"); });
  EXPECT_EQ(root.file(), "f.json");
  std::string pointer;  // the 129th container is element 0 of the 128th array
  for (std::size_t level = 0; level < limit; ++level) pointer += "/0";
  EXPECT_EQ(root.location(), pointer);
  EXPECT_NE(root.expected().find("nested at most 128 deep"), std::string::npos);
  // 100,000 deep under a key: no stack overflow, the pointer of the value that is too deep.
  const std::string deep = "{\"ppo\": {\"gamma\": " + std::string(100000, '[') + std::string(100000, ']') + "}}";
  const InputError gamma = input_error_of([&] { parse_json(deep, "c.json"); });
  EXPECT_EQ(gamma.location().substr(0, 13), "/ppo/gamma/0/");
  const InputError objects = input_error_of([&] {
    std::string text;
    for (int i = 0; i < 200; ++i) text += "{\"a~b/c\": ";
    parse_json(text + "1" + std::string(200, '}'), "o.json");
  });
  EXPECT_EQ(objects.location().substr(0, 16), "/a~0b~1c/a~0b~1c");
}

TEST(InputLimits, DuplicateKeysAreRefusedAtTheirPointer) {
  const InputError top = input_error_of([] { parse_json(R"({"env": {"name": "a"}, "env": {"name": "b"}})", "c.json"); });
  EXPECT_EQ(top.location(), "/env");
  EXPECT_NE(top.expected().find("\"env\" is repeated"), std::string::npos);
  const InputError nested = input_error_of([] { parse_json(R"({"a": [1, {"x": 1, "y": 2, "x": 3}]})", "c.json"); });
  EXPECT_EQ(nested.location(), "/a/1/x");
  // The same key in different objects is fine.
  EXPECT_NO_THROW(parse_json(R"({"a": {"x": 1}, "b": {"x": 2}, "c": [{"x": 1}, {"x": 2}]})", "c.json"));
}

TEST(InputLimits, NumbersBeyondDoubleRangeAreRefusedAtTheirPointer) {
  for (const char* number : {"1e400", "-1e400", "123456789e999"}) {
    const InputError error = input_error_of([&] { parse_json(std::string(R"({"ppo": {"gamma": )") + number + "}}", "c.json"); });
    EXPECT_EQ(error.file(), "c.json");
    EXPECT_EQ(error.location(), "/ppo/gamma") << number;
    EXPECT_NE(error.expected().find("within the range of a double"), std::string::npos);
  }
  EXPECT_EQ(input_error_of([] { parse_json("[0, 1, 2e999]", "a.json"); }).location(), "/2");
  EXPECT_EQ(input_error_of([] { parse_json("[[0], [1, 1e999]]", "a.json"); }).location(), "/1/1");
  EXPECT_EQ(input_error_of([] { parse_json("1e999", "a.json"); }).location(), "(document root)");
  EXPECT_EQ(input_error_of([] { parse_json("1e999", "--set /x=1e999", "/x"); }).location(), "/x");
  EXPECT_EQ(parse_json("1e-400", "a.json").get<double>(), 0.0);  // underflow is a representable 0
  // A syntax error is its own type, so --set can fall back to a bare string.
  EXPECT_THROW(parse_json("{\"a\": }", "a.json"), JsonSyntaxError);
  EXPECT_THROW(parse_json("tru", "a.json"), JsonSyntaxError);
}

TEST(InputLimits, JsonPointersFollowRfc6901) {
  EXPECT_NO_THROW(check_json_pointer("", "x"));
  EXPECT_NO_THROW(check_json_pointer("/a~0b/c~1d", "x"));
  for (const char* bad : {"/ppo/clip~coef", "/a~", "/a~2", "a/b"}) {
    const InputError error = input_error_of([&] { check_json_pointer(bad, "--set"); });
    EXPECT_EQ(error.location(), bad);
  }
}

TEST(InputLimits, OverridesNameTheFlagForEveryRefusal) {
  ConfigSchema schema;
  schema.number("/ppo/clip_coef", 0.2, "clip (1)").above(0).at_most(1);
  schema.object("/env/options", "options");
  schema.string("/env/name", "a", "name").validated_by([](const json& value, const std::string& file, const std::string& at) {
    if (value != "a" && value != "b") throw InputError(file, at, "a or b");
  });
  EXPECT_EQ(input_error_of([&] { parse_override("/ppo/clip~coef=0.1", schema); }).file(), "--set /ppo/clip~coef=0.1");
  EXPECT_EQ(input_error_of([&] { parse_override("/ppo/clip_coef=1e400", schema); }).location(), "/ppo/clip_coef");
  EXPECT_EQ(input_error_of([&] { parse_override(R"(/env/options={"g": 1, "g": 2})", schema); }).location(), "/env/options/g");
  const InputError name = input_error_of([&] { parse_override("/env/name=5", schema); });
  EXPECT_EQ(name.file(), "--set /env/name=5");
  EXPECT_EQ(name.location(), "/env/name");
  EXPECT_EQ(parse_override("/env/name=b", schema).second, "b");
  // Found by fuzz_config: a bare word with invalid UTF-8 made the error message itself throw.
  for (const char* argument : {"/ppo/clip_coef=\xff", "/env/name=\xc3", "/env/options/x=\xfe"}) {
    const InputError utf8 = input_error_of([&] { parse_override(argument, schema); });
    EXPECT_EQ(utf8.file(), std::string("--set ") + argument);
  }
  EXPECT_NE(describe_json(json(std::string("\xff"))).find("\xef\xbf\xbd"), std::string::npos);  // U+FFFD
  // The validator also runs on the file.
  EXPECT_EQ(input_error_of([&] { schema.resolve(json{{"env", {{"name", "c"}}}}, "c.json"); }).location(), "/env/name");
}

TEST(InputLimits, ReadFileRefusesDirectoriesOversizedAndEndlessInputs) {
  const test::TempDir dir;
  const InputError directory = input_error_of([&] { read_file(dir.path()); });
  EXPECT_EQ(directory.file(), dir.path().string());
  EXPECT_NE(std::string(directory.what()).find("is a directory"), std::string::npos);
  const InputError json_directory = input_error_of([&] { read_json_file(dir.path()); });
  EXPECT_NE(std::string(json_directory.what()).find("is a directory"), std::string::npos);

  const auto file = dir.path() / "ten.txt";
  write_file_atomic(file, "0123456789");
  EXPECT_EQ(read_file(file, 10), "0123456789");
  EXPECT_NE(std::string(input_error_of([&] { read_file(file, 9); }).what()).find("at most 9 bytes (it has 10 bytes)"),
            std::string::npos);
  EXPECT_NE(std::string(input_error_of([&] { read_file("/dev/zero", 1 << 20); }).what()).find("at most 1 MiB"),
            std::string::npos);
  EXPECT_NE(std::string(input_error_of([&] { read_file(dir.path() / "missing"); }).what()).find("No such file"),
            std::string::npos);
}

TEST(InputLimits, OrphanedTempFilesOfAtomicWritesAreRemoved) {
  const test::TempDir dir;
  write_file_atomic(dir.path() / "checkpoint.bin", "x");
  write_file_atomic(dir.path() / "checkpoint.bin.tmp.a1B2c3", "torn");
  write_file_atomic(dir.path() / "config.json.tmp.Zz9Yy8", "torn");
  write_file_atomic(dir.path() / "notes.tmp.txt", "kept: not a mkstemp suffix");
  EXPECT_EQ(remove_orphaned_temp_files(dir.path()), 2u);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "checkpoint.bin"));
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "notes.tmp.txt"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "checkpoint.bin.tmp.a1B2c3"));
  EXPECT_EQ(remove_orphaned_temp_files(dir.path()), 0u);
}

TEST(Checksum, Crc32cMatchesTheStandardCheckValues) {
  EXPECT_EQ(crc32c("123456789"), 0xE3069283u);  // RFC 3720's check value
  EXPECT_EQ(crc32c(""), 0u);
  EXPECT_EQ(crc32c(std::string(32, '\0')), 0x8A9136AAu);  // RFC 3720 B.4: 32 bytes of zeros
  EXPECT_EQ(crc32c(std::string(32, '\xff')), 0x62A8AB43u);
  const std::string text = "the quick brown fox jumps over the lazy dog, twice or more";
  EXPECT_EQ(crc32c(text.substr(13), crc32c(text.substr(0, 13))), crc32c(text));  // incremental
  std::string flipped = text;
  flipped[20] ^= 1;
  EXPECT_NE(crc32c(flipped), crc32c(text));
}

}  // namespace
}  // namespace cpo
