#include "core/run_dir.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <stdexcept>

#include "temp_dir.hpp"

namespace cpo {
namespace {

using test::TempDir;

void append_raw(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::app);
  out << bytes;
}

std::vector<std::string> directory_entries(const std::filesystem::path& dir) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) names.push_back(entry.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST(RunDir, CreateWritesTheResolvedConfigAtomically) {
  TempDir temp;
  const RunDir run = create_run_dir(temp.path() / "runs" / "a");
  EXPECT_TRUE(std::filesystem::is_directory(run.figures()));
  const json config = {{"env", {{"name", "cartpole"}}}, {"ppo", {{"clip_coef", 0.2}}}};
  write_run_config(run, config);
  EXPECT_EQ(read_run_config(open_run_dir(run.root)), config);
  EXPECT_EQ(read_file(run.config_json()).back(), '\n');
  EXPECT_EQ(directory_entries(run.root), (std::vector<std::string>{"config.json", "figures"})) << "no temp files left";
  EXPECT_EQ(run.checkpoint_bin(), run.root / "checkpoint.bin");
  EXPECT_EQ(run.checkpoint_json(), run.root / "checkpoint.json");
  EXPECT_EQ(run.metrics_csv(), run.root / "metrics.csv");
  EXPECT_EQ(run.eval_json(), run.root / "eval.json");
  EXPECT_EQ(run.traces_jsonl(), run.root / "traces.jsonl");
}

TEST(RunDir, CreateRefusesToOverwriteARun) {
  TempDir temp;
  const RunDir run = create_run_dir(temp.path() / "a");
  write_run_config(run, json::object());
  try {
    create_run_dir(run.root);
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), run.root.string());
    EXPECT_NE(error.expected().find("already holds a run"), std::string::npos);
  }
}

TEST(RunDir, OpeningAMissingOrEmptyRunNamesIt) {
  TempDir temp;
  const std::filesystem::path missing = temp.path() / "nope";
  try {
    open_run_dir(missing);
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), missing.string());
    EXPECT_NE(std::string(error.what()).find("does not exist"), std::string::npos);
  }
  std::filesystem::create_directories(temp.path() / "empty");
  EXPECT_THROW(open_run_dir(temp.path() / "empty"), InputError);
  write_file_atomic(temp.path() / "file", "x");
  EXPECT_THROW(open_run_dir(temp.path() / "file"), InputError);
}

TEST(Metrics, FirstRowFixesTheColumnsAndValuesRoundTrip) {
  TempDir temp;
  const auto path = temp.path() / "metrics.csv";
  {
    MetricsWriter writer(path);
    writer.append(128, {{"charts/episodic_return", 0.1}, {"losses/approx_kl", 1e-300}});
    writer.append(256, {{"losses/approx_kl", -2.5}});  // a missing column is an empty cell
    EXPECT_EQ(writer.columns(), (std::vector<std::string>{"step", "charts/episodic_return", "losses/approx_kl"}));
    EXPECT_THROW(writer.append(384, {{"charts/sps", 1.0}}), std::invalid_argument);
  }
  EXPECT_EQ(read_file(path), "step,charts/episodic_return,losses/approx_kl\n128,0.1,1e-300\n256,,-2.5\n");
  const MetricsTable table = read_metrics(path);
  ASSERT_EQ(table.rows.size(), 2u);
  EXPECT_EQ(table.rows[0], (std::vector<double>{128, 0.1, 1e-300}));
  EXPECT_TRUE(std::isnan(table.rows[1][1]));
  EXPECT_EQ(table.rows[1][2], -2.5);
}

TEST(Metrics, ReopeningKeepsTheHeaderAndAppends) {
  TempDir temp;
  const auto path = temp.path() / "metrics.csv";
  MetricsWriter(path).append(1, {{"a", 1}, {"b", 2}});
  MetricsWriter again(path);
  EXPECT_EQ(again.columns(), (std::vector<std::string>{"step", "a", "b"}));
  again.append(2, {{"b", 3}, {"a", 4}});  // order of the row does not matter once the header exists
  EXPECT_EQ(read_file(path), "step,a,b\n1,1,2\n2,4,3\n");
}

TEST(Metrics, BadColumnNamesAreProgramErrors) {
  TempDir temp;
  EXPECT_THROW(MetricsWriter(temp.path() / "m1.csv").append(0, {{"a,b", 1}}), std::invalid_argument);
  EXPECT_THROW(MetricsWriter(temp.path() / "m2.csv").append(0, {{"step", 1}}), std::invalid_argument);
  EXPECT_THROW(MetricsWriter(temp.path() / "m3.csv").append(0, {{"a", 1}, {"a", 2}}), std::invalid_argument);
}

TEST(Metrics, TruncateForResumeKeepsRowsUpToTheCheckpointAndDropsATornLine) {
  TempDir temp;
  const auto path = temp.path() / "metrics.csv";
  {
    MetricsWriter writer(path);
    for (int step = 100; step <= 500; step += 100) writer.append(step, {{"charts/episodic_return", step / 10.0}});
  }
  append_raw(path, "600,6");  // killed mid-write
  EXPECT_THROW(MetricsWriter{path}, std::runtime_error) << "appending after a torn line would corrupt the table";
  EXPECT_EQ(read_metrics(path).rows.size(), 5u) << "readers ignore the torn line";

  EXPECT_EQ(truncate_metrics(path, 300), 3u);
  EXPECT_EQ(read_file(path), "step,charts/episodic_return\n100,10\n200,20\n300,30\n");
  MetricsWriter resumed(path);
  resumed.append(400, {{"charts/episodic_return", 41}});
  EXPECT_EQ(read_metrics(path).rows.back(), (std::vector<double>{400, 41}));
  EXPECT_EQ(directory_entries(temp.path()), (std::vector<std::string>{"metrics.csv"}));
  EXPECT_EQ(truncate_metrics(temp.path() / "absent.csv", 10), 0u);
  EXPECT_FALSE(std::filesystem::exists(temp.path() / "absent.csv"));
}

TEST(Metrics, MalformedFilesAreInputErrorsWithTheLine) {
  TempDir temp;
  const auto path = temp.path() / "metrics.csv";
  write_file_atomic(path, "step,a\n1,2\n2,2,3\n");
  try {
    read_metrics(path);
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "line 3");
    EXPECT_EQ(error.expected(), "2 comma-separated cells, got 3");
  }
  write_file_atomic(path, "step,a\n1,x\n");
  try {
    read_metrics(path);
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "line 2, column 2");
  }
  write_file_atomic(path, "time,a\n");
  EXPECT_THROW(read_metrics(path), InputError);
  EXPECT_THROW(MetricsWriter{path}, InputError);
}

TEST(JsonLines, WritesOneDocumentPerLineAndReadsThemBack) {
  TempDir temp;
  const auto path = temp.path() / "traces.jsonl";
  {
    JsonLinesWriter writer(path);
    writer.write({{"step", 1}, {"action", 0.5}});
    writer.write({{"step", 2}, {"top_cause", "pedestrian_vy"}, {"beta", 0.67}});
  }
  EXPECT_EQ(read_file(path), "{\"action\":0.5,\"step\":1}\n{\"beta\":0.67,\"step\":2,\"top_cause\":\"pedestrian_vy\"}\n");
  JsonLinesWriter(path).write({{"step", 3}});
  append_raw(path, "{\"step\":");  // torn
  const std::vector<json> records = read_json_lines(path);
  ASSERT_EQ(records.size(), 3u);
  EXPECT_EQ(records[2]["step"], 3);

  write_file_atomic(path, "{\"a\":1}\nnot json\n");
  try {
    read_json_lines(path);
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "line 2, column 2");  // the column of the line where the JSON breaks
  }
}

}  // namespace
}  // namespace cpo
