#pragma once
/// Logging: spdlog's default logger, writing to stderr only (stdout is reserved for results,
/// e.g. `--json`). Use spdlog::info(...) etc. anywhere after setup_logging.
#include <spdlog/spdlog.h>

#include <string_view>

namespace cpo {

/// The accepted `--log-level` names, in increasing severity.
inline constexpr std::string_view log_level_names[] = {"trace", "debug", "info", "warn", "error", "off"};

/// "trace" | "debug" | "info" | "warn" | "error" | "off" -> spdlog level.
/// Throws InputError("--log-level", text, "one of trace, debug, ...") otherwise.
spdlog::level::level_enum parse_log_level(std::string_view text);

/// Makes the default spdlog logger write to stderr (coloured on a terminal) at `level`.
/// Safe to call again (e.g. once before and once after parsing the command line).
void setup_logging(spdlog::level::level_enum level);

}  // namespace cpo
