#include "core/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <string>

#include "core/error.hpp"

namespace cpo {

spdlog::level::level_enum parse_log_level(std::string_view text) {
  constexpr spdlog::level::level_enum levels[] = {spdlog::level::trace, spdlog::level::debug, spdlog::level::info,
                                                  spdlog::level::warn,  spdlog::level::err,   spdlog::level::off};
  static_assert(std::size(levels) == std::size(log_level_names));
  std::string choices;
  for (std::size_t i = 0; i < std::size(levels); ++i) {
    if (text == log_level_names[i]) return levels[i];
    choices += (i > 0 ? ", " : "") + std::string(log_level_names[i]);
  }
  throw InputError("--log-level", std::string(text), "one of " + choices);
}

void setup_logging(spdlog::level::level_enum level) {
  // One stderr logger named "cpo", created once; later calls only change its level.
  static const std::shared_ptr<spdlog::logger> logger = [] {
    auto created = std::make_shared<spdlog::logger>("cpo", std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
    created->set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
    spdlog::set_default_logger(created);
    return created;
  }();
  logger->set_level(level);
  logger->flush_on(spdlog::level::warn);
}

}  // namespace cpo
