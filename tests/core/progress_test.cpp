#include "core/progress.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>

namespace cpo {
namespace {

std::string contents(std::FILE* file) {
  std::fflush(file);
  std::rewind(file);
  std::string text;
  for (int c = std::fgetc(file); c != EOF; c = std::fgetc(file)) text += static_cast<char>(c);
  return text;
}

TEST(ProgressLine, ShowsStepsRateEtaAndMetric) {
  EXPECT_EQ(format_progress_line(250'000, 1'000'000, 5000, 187.25, "return"),
            "250000/1000000 steps  25.0%  5000 steps/s  ETA 0:02:30  return 187.2");
  EXPECT_EQ(format_progress_line(10, 0, 2.5, std::nullopt, "return"), "10 steps  2.5 steps/s");
  EXPECT_EQ(format_progress_line(0, 100, 0, std::nullopt, "return"), "0/100 steps  0.0%");
  EXPECT_EQ(format_progress_line(100, 7'300'100, 1000, -3.5, "cost"),
            "100/7300100 steps  0.0%  1000 steps/s  ETA 2:01:40  cost -3.5");
}

TEST(Progress, RedrawsAtMostFiveTimesASecondAndEndsWithANewline) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  const auto t0 = Progress::Clock::now();
  {
    Progress progress(ProgressDef{.total_steps = 1000, .out = out, .enabled = true});
    // 100 updates over one second, every 10 ms: only ~5 may be drawn.
    for (int i = 1; i <= 100; ++i) {
      progress.update(i * 10, 1.5 * i, t0 + std::chrono::milliseconds(10 * i));
    }
    progress.finish();
  }
  const std::string text = contents(out);
  std::fclose(out);
  const auto redraws = std::count(text.begin(), text.end(), '\r');
  EXPECT_GE(redraws, 5);
  EXPECT_LE(redraws, 6) << text;
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1);
  EXPECT_EQ(text.back(), '\n');
  const std::string last = text.substr(text.rfind('\r') + 1);
  EXPECT_EQ(last.rfind("1000/1000 steps  100.0%", 0), 0u) << last;
  EXPECT_NE(last.find("return 150"), std::string::npos) << last;
}

TEST(Progress, ShorterLinesBlankOutTheRestOfTheLongerOne) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  const auto t0 = Progress::Clock::now();
  std::string text;
  {
    Progress progress(ProgressDef{.total_steps = 0, .out = out, .enabled = true});
    progress.update(1, -123456.0, t0 + std::chrono::seconds(1));
    progress.update(2, std::nullopt, t0 + std::chrono::seconds(2));
    text = contents(out);
  }
  std::fclose(out);
  const std::size_t second = text.rfind('\r');
  const std::size_t first_length = second - 1;
  EXPECT_EQ(text.size() - second - 1, first_length) << "the redraw covers the previous line";
}

TEST(Progress, ALabelIsDrawnBeforeTheCounts) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  const auto t0 = Progress::Clock::now();
  {
    Progress progress(ProgressDef{.total_steps = 100, .out = out, .enabled = true});
    progress.set_label("run 2/4 none/seed-1");
    progress.update(50, std::nullopt, t0 + std::chrono::seconds(1));
  }
  const std::string text = contents(out);
  std::fclose(out);
  EXPECT_EQ(text.substr(0, text.find("  50/100")), "\rrun 2/4 none/seed-1") << text;
}

TEST(Progress, SilentWhenNotATerminal) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  {
    Progress progress(ProgressDef{.total_steps = 10, .out = out});  // a regular file is no terminal
    EXPECT_FALSE(progress.enabled());
    const auto t0 = Progress::Clock::now();
    for (int i = 1; i <= 10; ++i) progress.update(i, 1.0, t0 + std::chrono::seconds(i));
  }
  EXPECT_EQ(contents(out), "");
  std::fclose(out);
}

TEST(Progress, NothingIsPrintedForWorkFasterThanOneRedraw) {
  std::FILE* out = std::tmpfile();
  ASSERT_NE(out, nullptr);
  {
    Progress progress(ProgressDef{.total_steps = 10, .out = out, .enabled = true});
    progress.update(10, 1.0, Progress::Clock::now());
  }
  EXPECT_EQ(contents(out), "");
  std::fclose(out);
}

}  // namespace
}  // namespace cpo
