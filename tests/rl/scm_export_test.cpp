// cpo-scm export (lib/rl/scm_export): an env's ground-truth SCM as the result or as a file.
#include <gtest/gtest.h>

#include "../core/input_error.hpp"
#include "../core/temp_dir.hpp"
#include "../explain/crossing_world.hpp"
#include "core/error.hpp"
#include "line_world.hpp"
#include "rl/scm_export.hpp"
#include "scm/scm.hpp"

namespace cpo::rl {
namespace {

void register_test_envs() {
  testing::register_line_world();
  explain::testing::register_crossing_world();
}

using test::input_error_of;

TEST(ExportGroundTruth, PrintsOrWritesTheSpec) {
  register_test_envs();
  const json truth = scm::scm_to_json(scm::load_scm(explain::testing::crossing_scm()));
  const scm::QueryResult printed = export_ground_truth({"crossing_world", "", "", kDefaultSeed});
  EXPECT_EQ(printed.document, truth);
  EXPECT_FALSE(printed.text.has_value());  // the spec is the output, with or without --json

  const test::TempDir dir;
  const std::string out = (dir.path() / "gt.json").string();
  const scm::QueryResult written = export_ground_truth({"crossing_world", "default", out, kDefaultSeed});
  EXPECT_EQ(written.document, (json{{"env", "crossing_world"}, {"condition", "default"}, {"out", out}}));
  EXPECT_EQ(written.text, "wrote the ground-truth SCM of crossing_world (default) to " + out + "\n");
  EXPECT_EQ(scm::scm_to_json(scm::load_scm_file(out)), truth);
}

TEST(ExportGroundTruth, RefusesEnvsWithoutOne) {
  register_test_envs();
  const InputError unknown = input_error_of([] { export_ground_truth({"no_such_world", "", "", 1}); });
  EXPECT_EQ(unknown.location(), "--env");
  const InputError none = input_error_of([] { export_ground_truth({"line_world", "", "", 1}); });
  EXPECT_EQ(none.location(), "--env");
  EXPECT_NE(none.expected().find("\"line_world\" has none"), std::string::npos) << none.expected();
  EXPECT_EQ(input_error_of([] { export_ground_truth({"line_world", "icy", "", 1}); }).location(), "/env/condition");
}

}  // namespace
}  // namespace cpo::rl
