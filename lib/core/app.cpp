#include "core/app.hpp"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <iostream>

#include "core/error.hpp"
#include "core/log.hpp"

namespace cpo {

namespace {

constexpr const char* log_level_option = "--log-level";

}  // namespace

void add_common_options(CLI::App& app, CommonOptions& options, const ConfigSchema* config_schema) {
  if (config_schema != nullptr) {
    app.add_option("--config", options.config_path,
                   "JSON config file (every key and default: --config-docs); without it the defaults apply")
        ->type_name("FILE.json");
    app.add_option("--set", options.overrides,
                   "override one config value, validated like the file: /json/pointer=VALUE, where VALUE is JSON "
                   "(number, true/false, [array], {object}, \"string\") or else a plain string; repeatable")
        ->type_name("/PTR=VALUE")
        ->allow_extra_args(false);
    app.add_flag_callback(
        "--config-docs",
        [config_schema] {
          std::cout << config_schema->markdown() << std::flush;
          throw CLI::Success();
        },
        "print the reference of every config key (Markdown: key, type, default, range, description) and exit");
  }
  app.add_flag("--json", options.json, "print the result as one JSON document on stdout (logs stay on stderr)");
  app.add_option("--seed", options.seed,
                 "base random seed; every env, worker and evaluation stream is derived from it")
      ->type_name("N")
      ->check(integer_at_least(0));
  app.add_option("--threads", options.threads, "worker threads")
      ->type_name("N")
      ->check(CLI::Range(1, 4096))
      ->capture_default_str();
  std::vector<std::string> level_names(std::begin(log_level_names), std::end(log_level_names));
  app.add_option(log_level_option, options.log_level, "log verbosity (logs go to stderr)")
      ->type_name("LEVEL")
      ->check(CLI::IsMember(level_names))
      ->capture_default_str();
}

void describe_seed_default(CLI::App& app, const std::string& text) {
  CLI::Option* seed = app.get_option("--seed");
  seed->description(seed->get_description() + " (default: " + text + ")");
}

int run_app(int argc, const char* const* argv, CLI::App& app, const std::function<void()>& body) {
  const std::string name = argc > 0 ? std::filesystem::path(argv[0]).filename().string() : app.get_name();
  setup_logging(spdlog::level::info);
  try {
    app.parse(argc, argv);
    if (const CLI::Option* level = app.get_option_no_throw(log_level_option); level != nullptr && level->count() > 0) {
      setup_logging(parse_log_level(level->as<std::string>()));
    }
    body();
    std::cout.flush();
    return 0;
  } catch (const CLI::ParseError& error) {
    if (error.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(error);  // --help
    std::cerr << name << ": " << error.what() << "\n" << name << ": run with --help for the options\n";
    return 2;
  } catch (const InputError& error) {
    std::cerr << name << ": " << error.what() << "\n";
    return 2;
  } catch (const std::exception& error) {
    std::cerr << name << ": error: " << error.what() << "\n";
    return 1;
  } catch (...) {
    std::cerr << name << ": error: unknown exception\n";
    return 1;
  }
}

json load_app_config(const CommonOptions& options, const ConfigSchema& schema, std::string_view seed_pointer) {
  std::vector<std::string> overrides = options.overrides;
  if (options.seed && schema.find(seed_pointer) != nullptr) {
    overrides.push_back(std::string(seed_pointer) + "=" + std::to_string(*options.seed));
  }
  return load_config(options.config_path, schema, overrides);
}

CLI::Validator integer_at_least(std::int64_t min) {
  const std::string expected = "expected an integer ≥ " + std::to_string(min);
  return CLI::Validator(
      [min, expected](std::string& text) -> std::string {
        std::int64_t value = 0;
        const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
        if (text.empty() || error != std::errc() || end != text.data() + text.size() || value < min) {
          return expected + ", got " + text;
        }
        return "";
      },
      "INT ≥ " + std::to_string(min));
}

CLI::Validator number_above(double bound) {
  const std::string expected = "expected a finite number > " + format_number(bound);
  return CLI::Validator(
      [bound, expected](std::string& text) -> std::string {
        double value = 0.0;
        const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
        if (text.empty() || error != std::errc() || end != text.data() + text.size() || !std::isfinite(value) ||
            !(value > bound)) {
          return expected + ", got " + text;
        }
        return "";
      },
      "NUMBER > " + format_number(bound));
}

void print_json(const json& result) {
  std::cout << result.dump(2, ' ', false, json::error_handler_t::replace) << '\n' << std::flush;
}

}  // namespace cpo
