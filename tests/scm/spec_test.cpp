#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "core/error.hpp"
#include "core/fs.hpp"
#include "scm/scm.hpp"
#include "scm/table.hpp"

namespace cpo::scm {
namespace {

const std::filesystem::path kData = std::filesystem::path(CPO_TEST_DATA_DIR) / "scm";

const bool kDoubleRegistered = register_custom_mechanism(
    "test_double_sum",
    [](const ParentBatch& parents, const nlohmann::json& params) -> Eigen::VectorXd {
      return params.value("factor", 2.0) * parents.rowwise().sum();
    },
    "factor × the sum of the parents");

nlohmann::json design_example() {
  return nlohmann::json::parse(R"({"name": "example",
    "variables": [{"name": "Z", "kind": "binary", "role": "observed"},
                  {"name": "T", "kind": "binary", "role": "observed"},
                  {"name": "Y", "kind": "continuous", "role": "reward", "units": "1"}],
    "edges": [["Z", "T"], ["Z", "Y"], ["T", "Y"]],
    "mechanisms": {"Y": {"type": "linear", "coef": {"Z": -0.2, "T": 0.05}, "intercept": 0.9,
                         "noise": {"type": "gaussian", "sd": 0.1}}}})");
}

nlohmann::json every_mechanism() {
  return nlohmann::json::parse(R"({"name": "all_types",
    "variables": [{"name": "A", "bounds": [-3, 3], "units": "m"}, {"name": "B"},
                  {"name": "P", "role": "cost"}, {"name": "S", "kind": "binary"},
                  {"name": "M", "role": "latent"}, {"name": "C", "role": "action"}],
    "edges": [["A", "P"], ["B", "P"], ["A", "S"], ["A", "M"], ["B", "M"], ["A", "C"], ["B", "C"]],
    "mechanisms": {
      "A": {"type": "linear", "intercept": 1.5, "noise": {"type": "uniform", "lo": -1, "hi": 2}},
      "B": {"type": "linear", "noise": {"type": "none"}},
      "P": {"type": "product", "factors": ["A", "B", "A"], "scale": 0.5},
      "S": {"type": "binary", "coef": {"A": 2.0}, "intercept": -0.1, "threshold": 0.25,
            "noise": {"type": "gaussian", "sd": 0.3}},
      "M": {"type": "mlp", "parents": ["B", "A"], "activation": "relu",
            "layers": [{"weight": [[0.1, -0.2], [0.3, 0.4]], "bias": [0.01, -0.02]},
                       {"weight": [[1.5, -0.5]], "bias": [0.7]}], "noise": {"type": "gaussian", "sd": 0.05}},
      "C": {"type": "custom", "function": "test_double_sum", "params": {"factor": 3.0}, "offset": 0.25}}})");
}

TEST(ScmSpec, LoadsTheDesignExample) {
  const Scm scm = load_scm(design_example());
  EXPECT_EQ(scm.name, "example");
  ASSERT_EQ(scm.variables.size(), 3u);
  EXPECT_EQ(scm.variables[2].role, VariableRole::reward);
  EXPECT_EQ(scm.variables[2].units, "1");
  EXPECT_EQ(parents_of(scm, "Y"), (std::vector<std::string>{"Z", "T"}));
  const Mechanism& y = scm.mechanisms.at("Y");
  EXPECT_EQ(y.type, MechanismType::linear);
  EXPECT_DOUBLE_EQ(y.coef(0), -0.2);
  EXPECT_DOUBLE_EQ(y.coef(1), 0.05);
  EXPECT_DOUBLE_EQ(y.intercept, 0.9);
  EXPECT_DOUBLE_EQ(y.noise.sd, 0.1);
  EXPECT_EQ(topological_order(scm), (std::vector<int>{0, 1, 2}));
}

TEST(ScmSpec, RoundTripsEveryMechanismType) {
  const Scm first = load_scm(every_mechanism());
  const nlohmann::json saved = scm_to_json(first);
  const Scm second = load_scm(saved);
  EXPECT_EQ(scm_to_json(second), saved);
  // Through a file too, and the reloaded model computes the same values.
  const auto path = std::filesystem::temp_directory_path() / "cpo_scm_roundtrip.json";
  save_scm_file(second, path);
  const Scm third = load_scm_file(path);
  std::filesystem::remove(path);
  EXPECT_EQ(scm_to_json(third), saved);
  ParentBatch ab(2, 2);
  ab << 1.0, 2.0, -0.5, 0.25;
  for (const char* name : {"P", "M", "C"}) {
    const Mechanism& a = first.mechanisms.at(name);
    const Mechanism& b = third.mechanisms.at(name);
    ParentBatch in(2, 2);
    for (std::size_t p = 0; p < a.parents.size(); ++p) in.col(static_cast<Eigen::Index>(p)) = ab.col(a.parents[p] == "A" ? 0 : 1);
    EXPECT_EQ(mechanism_signal(a, in), mechanism_signal(b, in)) << name;
  }
}

TEST(ScmSpec, EvaluatesMechanismsByTheirFormulas) {
  const Scm scm = load_scm(every_mechanism());
  ParentBatch ab(2, 2);  // columns A, B
  ab << 1.0, 2.0, -0.5, 0.25;
  EXPECT_DOUBLE_EQ(mechanism_signal(scm.mechanisms.at("P"), ab)(0), 0.5 * 1.0 * 2.0 * 1.0);
  EXPECT_DOUBLE_EQ(mechanism_signal(scm.mechanisms.at("P"), ab)(1), 0.5 * -0.5 * 0.25 * -0.5);
  // M reads its parents in the order ["B", "A"].
  ParentBatch ba(1, 2);
  ba << 2.0, 1.0;
  const double h0 = std::max(0.0, 0.1 * 2.0 - 0.2 * 1.0 + 0.01);
  const double h1 = std::max(0.0, 0.3 * 2.0 + 0.4 * 1.0 - 0.02);
  EXPECT_NEAR(mechanism_signal(scm.mechanisms.at("M"), ba)(0), 1.5 * h0 - 0.5 * h1 + 0.7, 1e-12);
  const Mechanism& c = scm.mechanisms.at("C");
  EXPECT_DOUBLE_EQ(apply_mechanism(c, ab, Eigen::VectorXd::Constant(2, 0.5))(0), 3.0 * 3.0 + 0.25 + 0.5);
  ParentBatch a(2, 1);
  a << 0.2, 0.1;
  const Eigen::VectorXd s = apply_mechanism(scm.mechanisms.at("S"), a, Eigen::VectorXd::Zero(2));
  EXPECT_EQ(s(0), 1.0);  // 0.4 - 0.1 > 0.25
  EXPECT_EQ(s(1), 0.0);  // 0.2 - 0.1 < 0.25
}

TEST(ScmSpec, GraphWithoutMechanismsIsEnoughToLoad) {
  nlohmann::json spec = design_example();
  spec.erase("mechanisms");
  const Scm scm = load_scm(spec);
  EXPECT_TRUE(scm.mechanisms.empty());
  EXPECT_THROW(require_mechanisms(scm), InputError);
  EXPECT_EQ(scm_to_json(load_scm(scm_to_json(scm))), scm_to_json(scm));
}

TEST(ScmSpec, CustomRegistryListsFunctions) {
  EXPECT_TRUE(kDoubleRegistered);
  EXPECT_NE(find_custom_mechanism("test_double_sum"), nullptr);
  EXPECT_EQ(find_custom_mechanism("absent"), nullptr);
  EXPECT_THROW(register_custom_mechanism("test_double_sum", nullptr, ""), std::logic_error);
  bool listed = false;
  for (const auto& [name, description] : registered_custom_mechanisms())
    listed = listed || (name == "test_double_sum" && description == "factor × the sum of the parents");
  EXPECT_TRUE(listed);
}

TEST(ScmSpec, RequireRoleNamesTheMissingRole) {
  const Scm scm = load_scm(design_example());
  EXPECT_EQ(require_role(scm, VariableRole::reward), (std::vector<std::string>{"Y"}));
  try {
    require_role(scm, VariableRole::action, "spec.json");
    FAIL() << "no action variable";
  } catch (const InputError& error) {
    EXPECT_EQ(error.location(), "/variables");
    EXPECT_NE(error.expected().find("action"), std::string::npos);
  }
}

// Every entry of the corpus must fail with its documented location and message.
TEST(ScmSpec, BadInputCorpusNamesTheLocation) {
  const auto manifest = nlohmann::json::parse(read_file(kData / "bad" / "manifest.json"));
  ASSERT_GE(manifest.size(), 15u);
  for (const auto& entry : manifest) {
    const std::string file = (kData / entry["file"].get<std::string>()).string();
    SCOPED_TRACE(file);
    try {
      const std::string kind = entry["kind"];
      if (kind == "spec") {
        load_scm_file(file);
      } else if (kind == "roles") {
        require_role(load_scm_file(file), VariableRole::action, file);
      } else {
        const Scm scm = load_scm_file(kData / entry["scm"].get<std::string>());
        align_to_scm(read_csv(file), scm, file, {"Z", "T", "Y"});
      }
      ADD_FAILURE() << "accepted";
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), file);
      EXPECT_EQ(error.location(), entry["location"].get<std::string>());
      EXPECT_NE(std::string(error.what()).find(entry["message"].get<std::string>()), std::string::npos) << error.what();
    }
  }
}

TEST(ScmTable, CsvRoundTripsExactly) {
  Table table{{"a", "b"}, Eigen::MatrixXd(2, 2)};
  table.values << 0.1, -1e-300, 1.0 / 3.0, 12345.678;
  const Table back = parse_csv(format_csv(table), "mem.csv");
  EXPECT_EQ(back.columns, table.columns);
  EXPECT_EQ(back.values, table.values);
}

TEST(ScmTable, AlignsColumnsToVariableOrder) {
  const Scm scm = load_scm(design_example());
  const Table data = parse_csv("Y,Z\n1.5,0\n2.5,1\n", "d.csv");
  const Table aligned = align_to_scm(data, scm, "d.csv", {"Z"});
  EXPECT_EQ(aligned.columns, (std::vector<std::string>{"Z", "Y"}));
  EXPECT_EQ(aligned.values(1, 1), 2.5);
  EXPECT_EQ(aligned.values(1, 0), 1.0);
}

}  // namespace
}  // namespace cpo::scm
