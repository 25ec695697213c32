/// Hostile input (issue 11): every app refuses bad files and flags with exit 2 and a message that
/// names the file (or flag) and the place; checkpoints are checksummed and checked on load.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "nn/archive.hpp"
#include "run_binary.hpp"

namespace {

namespace fs = std::filesystem;
using Result = cpo::e2e::BinaryRun;

fs::path scratch(const std::string& name) { return cpo::e2e::scratch_path("hostile", name); }
Result run(const std::string& command_line) { return cpo::e2e::run_binary(command_line); }
std::string quoted(const std::string& text) {
  std::string out = "'";
  for (const char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

const std::string kSource = CPO_SOURCE_DIR;
const std::string kCartpole = kSource + "/configs/cartpole_ppo.json";
const fs::path kBad = fs::path(CPO_TEST_DATA_DIR) / "bad";

/// "FILE: LOCATION: expected ..." where LOCATION is a JSON pointer, "line L[, column C]" or the root.
bool names_location(const std::string& err, const std::string& file) {
  const std::size_t at = err.find(file + ": ");
  if (at == std::string::npos) return false;
  const std::string rest = err.substr(at + file.size() + 2);
  return std::regex_search(rest, std::regex("^(/|line [0-9]+|\\(document root\\))"));
}

std::vector<fs::path> files_in(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

TEST(HostileInput, EveryFileOfTheBadCorpusExitsTwoNamingItsLocation) {
  std::size_t cases = 0;
  for (const fs::path& file : files_in(kBad / "config")) {
    const fs::path out = scratch("bad-config");
    const Result result = run("cpo-train --config " + file.string() + " --out " + out.string());
    EXPECT_EQ(result.exit_code, 2) << file << ": " << result.err;
    EXPECT_TRUE(names_location(result.err, file.string())) << file << ": " << result.err;
    EXPECT_FALSE(fs::exists(out)) << file << ": a run directory was created";
    ++cases;
  }
  for (const fs::path& file : files_in(kBad / "set")) {
    const std::string argument = cpo::read_file(file);
    const Result result = run("cpo-train --config " + kCartpole + " --set " + quoted(argument) + " --out " +
                              scratch("bad-set").string());
    EXPECT_EQ(result.exit_code, 2) << file << ": " << result.err;
    EXPECT_TRUE(names_location(result.err, "--set " + argument)) << file << ": " << result.err;
    ++cases;
  }
  for (const fs::path& file : files_in(kBad / "scm")) {
    const Result result = run("cpo-scm validate --scm " + file.string());
    EXPECT_EQ(result.exit_code, 2) << file << ": " << result.err;
    EXPECT_TRUE(names_location(result.err, file.string())) << file << ": " << result.err;
    ++cases;
  }
  for (const fs::path& file : files_in(kBad / "csv")) {
    const Result result = run("cpo-scm fit --graph " + kSource + "/configs/scm/simpson.json --data " + file.string() +
                              " --out " + scratch("fit.json").string());
    EXPECT_EQ(result.exit_code, 2) << file << ": " << result.err;
    EXPECT_TRUE(names_location(result.err, file.string())) << file << ": " << result.err;
    ++cases;
  }
  for (const fs::path& file : files_in(kBad / "eval")) {
    const Result result = run("cpo-compare --method m " + file.string());
    EXPECT_EQ(result.exit_code, 2) << file << ": " << result.err;
    EXPECT_TRUE(names_location(result.err, file.string())) << file << ": " << result.err;
    ++cases;
  }
  EXPECT_GE(cases, 39u);
}

/// `[[[ ... ]]]` (or {"a":{"a":...}}) nested `depth` deep around `leaf`.
std::string nested(std::size_t depth, const std::string& leaf = "1") {
  return std::string(depth, '[') + leaf + std::string(depth, ']');
}

TEST(HostileInput, ADocumentNested100000DeepIsRefusedWithTheDepthLimit) {
  const std::string deep = nested(100000);
  const std::string limit = "nested at most " + std::to_string(cpo::kMaxJsonDepth) + " deep";
  struct Case {
    std::string name, text, pointer;
  };
  const std::vector<Case> cases = {{"root.json", deep, "/0/0/0/0"},
                                   {"env.json", "{\"env\": " + deep + "}", "/env/0/0/0"},
                                   {"gamma.json", "{\"env\": {\"name\": \"cartpole\"}, \"ppo\": {\"gamma\": " + deep + "}}",
                                    "/ppo/gamma/0/0/0"}};
  for (const Case& c : cases) {
    const fs::path file = scratch(c.name);
    cpo::write_file_atomic(file, c.text);
    const Result result = run("cpo-train --config " + file.string() + " --out " + scratch("out").string());
    EXPECT_EQ(result.exit_code, 2) << c.name << ": " << result.err;
    EXPECT_NE(result.err.find(file.string() + ": " + c.pointer), std::string::npos) << c.name << ": " << result.err;
    EXPECT_NE(result.err.find(limit), std::string::npos) << result.err;
  }
  // 50,000 deep on the command line: one argument may not exceed 128 KiB (Linux's MAX_ARG_STRLEN).
  const Result set = run("cpo-train --config " + kCartpole + " --set '/env/options=" + nested(50000) + "'");
  EXPECT_EQ(set.exit_code, 2) << set.err;
  EXPECT_NE(set.err.find("--set /env/options="), std::string::npos);
  EXPECT_NE(set.err.find(limit), std::string::npos) << set.err.substr(0, 300);

  const fs::path spec = scratch("spec.json");
  cpo::write_file_atomic(spec, "{\"name\": \"x\", \"variables\": " + deep + "}");
  const Result scm = run("cpo-scm validate --scm " + spec.string());
  EXPECT_EQ(scm.exit_code, 2) << scm.err;
  EXPECT_NE(scm.err.find(spec.string() + ": /variables"), std::string::npos) << scm.err;

  const fs::path eval = scratch("eval.json");
  cpo::write_file_atomic(eval, "{\"run\": " + deep + "}");
  const Result compare = run("cpo-compare --method m " + eval.string());
  EXPECT_EQ(compare.exit_code, 2) << compare.err;
  EXPECT_NE(compare.err.find(eval.string() + ": /run"), std::string::npos) << compare.err;
}

TEST(HostileInput, EndlessAndDirectoryInputsAreRefused) {
  const Result zero = run("cpo-train --config /dev/zero --out " + scratch("zero").string());
  EXPECT_EQ(zero.exit_code, 2) << zero.err;
  EXPECT_NE(zero.err.find("/dev/zero: expected a file of at most 64 MiB"), std::string::npos) << zero.err;
  const Result zero_scm = run("cpo-compare --method m /dev/zero");
  EXPECT_EQ(zero_scm.exit_code, 2) << zero_scm.err;

  const fs::path dir = scratch("a_directory");
  fs::create_directories(dir);
  for (const std::string& command : {"cpo-train --config " + dir.string() + " --out " + scratch("o").string(),
                                     "cpo-compare --method m " + dir.string(), "cpo-scm validate --scm " + dir.string(),
                                     "cpo-cfs --matrix " + dir.string() + " --truth " + dir.string()}) {
    const Result result = run(command);
    EXPECT_EQ(result.exit_code, 2) << command << ": " << result.err;
    EXPECT_NE(result.err.find(dir.string() + ": expected a file, but it is a directory"), std::string::npos)
        << command << ": " << result.err;
  }
}

TEST(HostileInput, CommandLineValuesAreNamedAndRangeChecked) {
  const Result escape = run("cpo-train --config " + kCartpole + " --set '/ppo/clip~coef=0.1'");
  EXPECT_EQ(escape.exit_code, 2);
  EXPECT_NE(escape.err.find("--set /ppo/clip~coef=0.1: /ppo/clip~coef: expected a JSON pointer (RFC 6901)"),
            std::string::npos)
      << escape.err;
  EXPECT_EQ(escape.err.find("~0oef"), std::string::npos) << escape.err;

  const Result name = run("cpo-train --config " + kCartpole + " --set /env/name=5");
  EXPECT_EQ(name.exit_code, 2);
  EXPECT_NE(name.err.find("--set /env/name=5: /env/name: expected a registered env name"), std::string::npos)
      << name.err;

  const Result overflow = run("cpo-train --config " + kCartpole + " --set /ppo/gamma=1e400");
  EXPECT_EQ(overflow.exit_code, 2);
  EXPECT_NE(overflow.err.find("--set /ppo/gamma=1e400: /ppo/gamma: expected a number within the range of a double"),
            std::string::npos)
      << overflow.err;

  const Result rows = run("cpo-scm sample --scm " + kSource + "/configs/scm/example.json --n 0 --out " +
                          scratch("s.csv").string());
  EXPECT_EQ(rows.exit_code, 2);
  EXPECT_NE(rows.err.find("expected an integer ≥ 1, got 0"), std::string::npos) << rows.err;
  EXPECT_LT(rows.err.size(), 300u) << rows.err;

  const fs::path option = scratch("option.json");
  cpo::write_file_atomic(option, R"({"env": {"name": "pendulum", "options": {"friction": 1}}})");
  const Result unknown = run("cpo-train --config " + option.string() + " --out " + scratch("u").string());
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find(option.string() + ": /env/options/friction: expected an option of env 'pendulum' (g)"),
            std::string::npos)
      << unknown.err;
}

TEST(HostileInput, CompareRefusesInvalidDocumentsAndRepeatedMethods) {
  const fs::path good = fs::path(kSource) / "tests/fuzz/corpus/eval_document/good.json";
  const Result twice = run("cpo-compare --method a " + good.string() + " --method a " + good.string());
  EXPECT_EQ(twice.exit_code, 2);
  EXPECT_NE(twice.err.find("--method a: expected each method name once"), std::string::npos) << twice.err;
  const Result once = run("cpo-compare --method a " + good.string());
  EXPECT_EQ(once.exit_code, 0) << once.err;
}

/// Trains a tiny CartPole run with a checkpoint; returns its directory.
fs::path trained_run(const std::string& name, const std::string& extra = "") {
  const fs::path out = scratch(name);
  const Result train = run("cpo-train --config " + kCartpole +
                           " --set /train/total_steps=1024 --set /train/checkpoint_every=512 --out " + out.string() +
                           " " + extra);
  EXPECT_EQ(train.exit_code, 0) << train.err;
  return out;
}

TEST(HostileInput, EvalEnvOptionsGoThroughTheInputLayer) {
  const fs::path out = trained_run("env_option");
  const std::string eval = "cpo-eval --run " + out.string() + " --episodes 1 --env-option ";
  const Result bare = run(eval + "sutton_barto_reward");
  EXPECT_EQ(bare.exit_code, 2);
  EXPECT_NE(bare.err.find("--env-option sutton_barto_reward: expected KEY=VALUE"), std::string::npos) << bare.err;
  const Result overflow = run(eval + "x=1e400");
  EXPECT_EQ(overflow.exit_code, 2);
  EXPECT_NE(overflow.err.find("--env-option x=1e400: /x: expected a number within the range of a double"),
            std::string::npos)
      << overflow.err;
  const Result deep = run(eval + "'x=" + nested(50000) + "'");
  EXPECT_EQ(deep.exit_code, 2);
  EXPECT_NE(deep.err.find("nested at most " + std::to_string(cpo::kMaxJsonDepth) + " deep"), std::string::npos)
      << deep.err.substr(0, 300);
  const Result unknown = run(eval + "friction=1");
  EXPECT_EQ(unknown.exit_code, 2) << unknown.err;
  EXPECT_NE(unknown.err.find("friction"), std::string::npos) << unknown.err;
  EXPECT_FALSE(fs::exists(out / "eval.json")) << "a refused evaluation writes nothing";
}

TEST(HostileInput, ACorruptCheckpointIsRefusedNamingTheFileAndWhat) {
  const fs::path out = trained_run("corrupt");
  const fs::path bin = out / "checkpoint.bin";
  const std::string original = cpo::read_file(bin);

  std::string flipped = original;
  flipped[flipped.size() / 2] = static_cast<char>(flipped[flipped.size() / 2] ^ 0x04);
  cpo::write_file_atomic(bin, flipped);
  for (const std::string& command : {"cpo-eval --run " + out.string() + " --episodes 1", "cpo-train --resume " + out.string()}) {
    const Result result = run(command);
    EXPECT_EQ(result.exit_code, 2) << command << ": " << result.err;
    EXPECT_NE(result.err.find(bin.string() + ": checksum: expected CRC-32C"), std::string::npos) << result.err;
  }

  // A NaN (or 1e300) in the actor's weights with a valid checksum: refused, naming the tensor.
  for (const double poison : {std::nan(""), 1e300}) {
    cpo::nn::TensorArchive archive = cpo::nn::decode_archive(original, bin.string());
    std::string tensor;
    for (auto& [name, matrix] : archive.tensors) {
      if (name.rfind("actor", 0) == 0 && tensor.empty()) {
        tensor = name;
        matrix(0, 0) = poison;
      }
    }
    ASSERT_FALSE(tensor.empty());
    cpo::write_file_atomic(bin, cpo::nn::encode_archive(archive));
    for (const std::string& command : {"cpo-eval --run " + out.string() + " --episodes 1", "cpo-train --resume " + out.string()}) {
      const Result result = run(command);
      EXPECT_EQ(result.exit_code, 2) << command << ": " << result.err;
      EXPECT_NE(result.err.find(bin.string() + ": tensor " + tensor + ": expected finite values"), std::string::npos)
          << result.err;
    }
  }

  // An archive of format version 1 (before checksums) is refused with a clear message.
  std::string old = original;
  old[8] = 1;
  cpo::write_file_atomic(bin, old);
  const Result v1 = run("cpo-eval --run " + out.string() + " --episodes 1");
  EXPECT_EQ(v1.exit_code, 2);
  EXPECT_NE(v1.err.find("the file has version 1, written by an older cpo without a checksum"), std::string::npos) << v1.err;
}

TEST(HostileInput, ResumeRemovesOrphanedTempFilesAndHealsAStaleHeader) {
  const fs::path out = trained_run("orphans", "--stop-after 512");
  cpo::write_file_atomic(out / "checkpoint.bin.tmp.Ab3xYz", "torn");
  cpo::write_file_atomic(out / "checkpoint.json.tmp.Qw9eRt", "torn");
  cpo::json stale = cpo::read_json_file(out / "checkpoint.json");
  stale["iteration"] = 0;
  cpo::write_json_atomic(out / "checkpoint.json", stale);
  const Result resume = run("cpo-train --resume " + out.string());
  ASSERT_EQ(resume.exit_code, 0) << resume.err;
  EXPECT_FALSE(fs::exists(out / "checkpoint.bin.tmp.Ab3xYz"));
  EXPECT_FALSE(fs::exists(out / "checkpoint.json.tmp.Qw9eRt"));
  const cpo::json header = cpo::read_json_file(out / "checkpoint.json");
  const cpo::nn::TensorArchive archive = cpo::nn::load_archive(out / "checkpoint.bin");
  EXPECT_EQ(header, archive.meta.at("header"));
  EXPECT_EQ(header.at("global_step"), 1024);
}

TEST(HostileInput, ACollapsedRunIsWarnedAboutAndItsSummarySaysSo) {
  // The issue's case: lr = 1 with no effective clipping. Entropy collapses at once and approx_kl
  // explodes; the run goes on (no NaN), but it warns and its summary is not healthy.
  const Result result = run("cpo-train --config " + kCartpole +
                            " --set /ppo/learning_rate=1 --set /ppo/max_grad_norm=1e9 --set /ppo/clip_coef=1"
                            " --set /ppo/anneal_lr=false --set /ppo/anneal_clip=false --set /train/total_steps=1024"
                            " --out " + scratch("collapse").string() + " --json");
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_NE(result.err.find("policy collapsed: entropy"), std::string::npos) << result.err;
  EXPECT_NE(result.err.find("policy update exploded: approx_kl"), std::string::npos) << result.err;
  const cpo::json summary = cpo::parse_json(result.out, "stdout");
  EXPECT_FALSE(summary.at("healthy").get<bool>());
  ASSERT_EQ(summary.at("warnings").size(), 2u) << result.out;
  EXPECT_EQ(summary.at("warnings").at(0).at("kind"), "entropy_collapse");
  EXPECT_EQ(summary.at("warnings").at(1).at("kind"), "approx_kl_explosion");

  const Result healthy = run("cpo-train --config " + kCartpole + " --set /train/total_steps=1024 --out " +
                             scratch("healthy").string() + " --json");
  ASSERT_EQ(healthy.exit_code, 0) << healthy.err;
  EXPECT_TRUE(cpo::parse_json(healthy.out, "stdout").at("healthy").get<bool>()) << healthy.out;
}

}  // namespace
