#pragma once
/// The shared app harness: the options every cpo app offers (same names, same help text) and
/// `run_app`, which parses, sets up logging, runs the app's body and maps failures to exit codes
/// (0 success or --help, 1 runtime failure, 2 bad usage or invalid input).
///
///   int main(int argc, char** argv) {
///     CLI::App app{"Train a policy"};
///     CommonOptions common;
///     add_common_options(app, common, &train_config_schema());
///     std::string out = "runs/latest";
///     app.add_option("--out", out, "run directory to create");
///     return run_app(argc, argv, app, [&] {
///       json config = load_app_config(common, train_config_schema());
///       ...
///       if (common.json) print_json(result);
///     });
///   }
#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/config.hpp"
#include "core/json.hpp"
#include "core/rng.hpp"

namespace cpo {

/// The values of the common options after parsing.
struct CommonOptions {
  std::string config_path;             ///< --config FILE.json (empty: defaults only)
  bool json = false;                   ///< --json: result as one JSON document on stdout
  std::optional<std::uint64_t> seed;   ///< --seed N (unset: the config's /seed or the app default)
  std::size_t threads = 1;             ///< --threads N worker threads (>= 1)
  std::vector<std::string> overrides;  ///< --set /ptr=VALUE, in command-line order
  std::string log_level = "info";      ///< --log-level
};

/// Adds --json, --seed, --threads and --log-level to `app`, binding them to `options`. With a
/// `config_schema` (apps that read a config) also --config, --set (repeatable) and
/// --config-docs (prints `config_schema->markdown()` and exits 0). The schema must outlive `app`.
/// --log-level takes effect during parsing (it reconfigures the default logger).
void add_common_options(CLI::App& app, CommonOptions& options, const ConfigSchema* config_schema = nullptr);

/// Ends the help of --seed with "(default: `text`)": what the app does without --seed (most apps:
/// kDefaultSeed). Call after add_common_options.
void describe_seed_default(CLI::App& app, const std::string& text = std::to_string(kDefaultSeed));

/// Parses the command line into `app`, sets up logging (stderr), runs `body` and returns the exit
/// code: 0 on success and for --help; 2 for a CLI11 parse error or a cpo::InputError; 1 for any
/// other exception. Error messages go to stderr prefixed with the app name (`cpo-train: ...`).
int run_app(int argc, const char* const* argv, CLI::App& app, const std::function<void()>& body);

/// load_config(options.config_path, schema, options.overrides), where --seed N, when given and the
/// schema declares `seed_pointer`, acts as a last `--set <seed_pointer>=N`.
json load_app_config(const CommonOptions& options, const ConfigSchema& schema, std::string_view seed_pointer = "/seed");

/// A CLI11 check for an integer option: "expected an integer ≥ `min`, got 0" (CLI11's own
/// PositiveNumber prints the whole range of a double instead).
CLI::Validator integer_at_least(std::int64_t min);
/// A CLI11 check for a number option: "expected a finite number > `bound`, got 0".
CLI::Validator number_above(double bound);

/// Prints `result` as one pretty JSON document (and a newline) on stdout, flushed.
void print_json(const json& result);

}  // namespace cpo
