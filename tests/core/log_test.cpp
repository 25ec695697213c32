#include "core/log.hpp"

#include <gtest/gtest.h>

#include "core/error.hpp"

namespace cpo {
namespace {

TEST(Logging, ParsesEveryLevelName) {
  EXPECT_EQ(parse_log_level("trace"), spdlog::level::trace);
  EXPECT_EQ(parse_log_level("debug"), spdlog::level::debug);
  EXPECT_EQ(parse_log_level("info"), spdlog::level::info);
  EXPECT_EQ(parse_log_level("warn"), spdlog::level::warn);
  EXPECT_EQ(parse_log_level("error"), spdlog::level::err);
  EXPECT_EQ(parse_log_level("off"), spdlog::level::off);
  try {
    parse_log_level("verbose");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_STREQ(error.what(), "--log-level: verbose: expected one of trace, debug, info, warn, error, off");
  }
}

TEST(Logging, LogsGoToStderrOnlyAtTheChosenLevel) {
  setup_logging(spdlog::level::warn);
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  spdlog::info("hidden message");
  spdlog::warn("shown message {}", 42);
  const std::string out = testing::internal::GetCapturedStdout();
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(out, "");
  EXPECT_EQ(err.find("hidden message"), std::string::npos);
  EXPECT_NE(err.find("shown message 42"), std::string::npos) << err;
  setup_logging(spdlog::level::info);
  EXPECT_EQ(spdlog::default_logger()->level(), spdlog::level::info);
}

}  // namespace
}  // namespace cpo
