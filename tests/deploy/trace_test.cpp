#include "deploy/trace.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/error.hpp"
#include "core/fs.hpp"
#include "deploy/decision.hpp"
#include "deploy/replay.hpp"
#include "deploy/runtime.hpp"
#include "deploy/sim_target.hpp"
#include "../core/temp_dir.hpp"

namespace cpo::deploy {
namespace {

namespace nav = envs::navigation;
const std::filesystem::path kRun = std::filesystem::path(CPO_TEST_DATA_DIR) / "deploy" / "navigation_ppo";

TraceRecord sample_record() {
  TraceRecord r;
  r.decision = 7;
  r.time_s = 0.7;
  r.observation = Eigen::VectorXd::LinSpaced(nav::kObsSize, 0.1, 3.4);
  r.action = Eigen::Vector2d(0.5, -0.25);
  r.proposed_linear = 0.11;
  r.proposed_angular = -0.71;
  r.linear = 0.05;
  r.angular = -0.6;
  r.overrides = {{"linear_acceleration", "0.110 -> 0.050 m/s"}};
  r.explanation = json{{"seed", 42}, {"sentence", "s"}, {"beta", json::object()}};
  return r;
}

TEST(Trace, LineRoundTrips) {
  const TraceRecord r = sample_record();
  const std::string line = trace_record_to_json(r).dump();
  const TraceRecord back = parse_trace_line(line);
  EXPECT_EQ(back.decision, 7);
  EXPECT_DOUBLE_EQ(back.time_s, 0.7);
  EXPECT_EQ(back.observation, r.observation);
  EXPECT_EQ(back.action, r.action);
  EXPECT_DOUBLE_EQ(back.linear, 0.05);
  EXPECT_DOUBLE_EQ(back.angular, -0.6);
  ASSERT_EQ(back.overrides.size(), 1u);
  EXPECT_EQ(back.overrides[0].reason, "linear_acceleration");
  ASSERT_TRUE(back.explanation);
  EXPECT_EQ(back.explanation->at("seed"), 42);
  const json document = json::parse(line);
  EXPECT_TRUE(document.at("observation").contains("goal_distance"));
  EXPECT_TRUE(document.at("observation").contains("front_clearance"));
}

TEST(Trace, ParserRejectsEveryDefectWithItsPlace) {
  const json good = trace_record_to_json(sample_record());
  const auto rejects = [](const json& doc, const std::string& where) {
    try {
      parse_trace_line(doc.dump(), "t.jsonl", 3);
      ADD_FAILURE() << "accepted: " << doc.dump().substr(0, 80);
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), "t.jsonl");
      EXPECT_EQ(error.location(), "line 3" + where) << error.what();
    }
  };
  json d = good;
  d["obs"].erase(0);
  rejects(d, "/obs");
  d = good;
  d["obs"][5] = "x";
  rejects(d, "/obs/5");
  d = good;
  d["action"]["velocity"] = 1.5;
  rejects(d, "/action/velocity");
  d = good;
  d.erase("command");
  rejects(d, "/command");
  d = good;
  d["decision"] = -1;
  rejects(d, "/decision");
  d = good;
  d["overrides"][0]["reason"] = 3;
  rejects(d, "/overrides/0/reason");
  d = good;
  d["explanation"]["seed"] = -4;
  rejects(d, "/explanation/seed");
  rejects(json::array(), "");
  EXPECT_THROW(parse_trace_line("{\"decision\": 1,"), InputError);
  EXPECT_THROW(parse_trace_line(std::string(kMaxTraceLineBytes + 1, ' ')), InputError);
}

TEST(Trace, AKilledRunKeepsItsCompleteLines) {
  test::TempDir dir;
  const auto path = dir.path() / "trace.jsonl";
  {
    TraceWriter writer(path);
    writer.write(sample_record());
    writer.write(sample_record());
  }
  // A torn last line, as a kill mid-write would leave it.
  std::ofstream(path, std::ios::app) << "{\"decision\": 9, \"time_s\"";
  EXPECT_EQ(read_trace(path).size(), 2u);
  // A new writer starts a new file.
  { TraceWriter writer(path); }
  EXPECT_TRUE(read_trace(path).empty());
}

TEST(Replay, ReproducesTheRecordedExplanations) {
  DecisionMaker maker(kRun);
  SimTargetOptions sim_options;
  sim_options.seed = 11;
  sim_options.robot = maker.robot();
  SimTarget target(sim_options);
  RuntimeOptions options;
  options.goal_x = target.goal_x();
  options.goal_y = target.goal_y();
  options.duration_s = 3.0;
  options.seed = 99;
  test::TempDir dir;
  options.trace = dir.path() / "trace.jsonl";
  Runtime runtime(maker, target, SafetyLayer(safety_options(maker.robot())), options);
  const RuntimeSummary summary = runtime.run();
  ASSERT_EQ(summary.decisions, 30);

  // A fresh process's view: a new DecisionMaker re-explains from the recorded observations alone.
  DecisionMaker auditor(kRun);
  const json result = replay_file(auditor, *options.trace, "DECISION");
  EXPECT_EQ(result.at("format"), "trace");
  EXPECT_EQ(result.at("decisions"), 30);
  EXPECT_EQ(result.at("recorded"), 30);
  EXPECT_EQ(result.at("reproduced"), 30);
  const std::vector<TraceRecord> records = read_trace(*options.trace);
  for (std::size_t k = 0; k < records.size(); ++k) {
    const json& recorded = *records[k].explanation;
    EXPECT_EQ(result["explanations"][k]["sentence"], recorded.at("sentence"));
    EXPECT_FALSE(recorded.at("cause").get<std::string>().empty());
    EXPECT_EQ(recorded.at("beta").size(), 10u);  // the navigation SCM's observed variables
  }
  // A tampered observation no longer reproduces its explanation.
  std::vector<TraceRecord> tampered = records;
  tampered[5].observation(nav::obs_index(nav::obs_goal_heading)) += 2.0;
  const json changed = replay_records(auditor, tampered);
  EXPECT_EQ(changed.at("reproduced"), 29);
}

}  // namespace
}  // namespace cpo::deploy
