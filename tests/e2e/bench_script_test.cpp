// scripts/bench.sh: the benchmark record CI keeps (one JSON document of figures with the machine,
// commit and command of each) and its comparison with an earlier record.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/fs.hpp"
#include "core/json.hpp"
#include "run_binary.hpp"

namespace {

using cpo::json;
namespace fs = std::filesystem;

std::string bench(const std::string& args) {
  return "CPO_BUILD_DIR=" + fs::path(CPO_BIN_DIR).parent_path().string() + " " + std::string(CPO_SOURCE_DIR) +
         "/scripts/bench.sh " + args;
}

TEST(BenchScript, WritesARecordAndComparesWithABaseline) {
  const fs::path dir = cpo::e2e::scratch_path("bench", "record");
  fs::create_directories(dir);
  const fs::path first = dir / "first.json";
  const cpo::e2e::BinaryRun run = cpo::e2e::run_command(bench("--quick --only nn_mlp --json --out " + first.string()));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const json record = json::parse(run.out);
  EXPECT_EQ(record, json::parse(cpo::read_file(first))) << "--json prints the document it wrote";
  EXPECT_EQ(record.at("schema"), "cpo-bench/1");
  EXPECT_EQ(record.at("mode"), "quick");
  EXPECT_EQ(record.at("commit").get<std::string>().size(), 40u);
  EXPECT_GE(record.at("machine").at("cores").get<int>(), 1);
  ASSERT_FALSE(record.at("benchmarks").empty());
  for (const json& figure : record.at("benchmarks")) {
    EXPECT_EQ(figure.at("binary"), "bench_nn_mlp");
    EXPECT_GT(figure.at("cpu_time").get<double>(), 0.0) << figure.dump();
    EXPECT_GT(figure.at("iterations").get<long>(), 0) << figure.dump();
    EXPECT_NE(figure.at("command").get<std::string>().find("bench_nn_mlp --benchmark_min_time=0.05"), std::string::npos);
  }

  // A second run against the first: one row per figure of both, with the ratio.
  const cpo::e2e::BinaryRun again =
      cpo::e2e::run_command(bench("--quick --only nn_mlp --out " + (dir / "second.json").string() + " --compare " +
                                  first.string()));
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const std::string name = record.at("benchmarks").at(0).at("name").get<std::string>();
  EXPECT_NE(again.err.find("| bench_nn_mlp " + name + " | cpu_time (ns) |"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find("informative only"), std::string::npos) << again.err;
  fs::remove_all(dir.parent_path());
}

TEST(BenchScript, BadUsageExitsTwo) {
  const cpo::e2e::BinaryRun unknown = cpo::e2e::run_command(bench("--only warp_drive"));
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_NE(unknown.err.find("--only warp_drive: not one of"), std::string::npos) << unknown.err;
  const cpo::e2e::BinaryRun margin = cpo::e2e::run_command(bench("--margin -1"));
  EXPECT_EQ(margin.exit_code, 2);
  const fs::path dir = cpo::e2e::scratch_path("bench", "bad");
  fs::create_directories(dir);
  cpo::write_file_atomic(dir / "not_a_record.json", "{\"schema\": \"other\"}");
  const cpo::e2e::BinaryRun baseline = cpo::e2e::run_command(bench("--compare " + (dir / "not_a_record.json").string()));
  EXPECT_EQ(baseline.exit_code, 2);
  EXPECT_NE(baseline.err.find("expected a document written by scripts/bench.sh"), std::string::npos) << baseline.err;
  fs::remove_all(dir.parent_path());
}

}  // namespace
