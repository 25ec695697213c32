#include "core/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace cpo {

namespace {

std::string format_duration(double seconds) {
  const auto total = static_cast<long long>(std::llround(seconds));
  char text[48];
  std::snprintf(text, sizeof text, "%lld:%02lld:%02lld", total / 3600, total / 60 % 60, total % 60);
  return text;
}

}  // namespace

std::string format_progress_line(std::int64_t steps, std::int64_t total_steps, double steps_per_s,
                                 std::optional<double> metric, const std::string& metric_name) {
  char part[96];
  std::string line;
  if (total_steps > 0) {
    std::snprintf(part, sizeof part, "%lld/%lld steps  %.1f%%", static_cast<long long>(steps),
                  static_cast<long long>(total_steps), 100.0 * static_cast<double>(steps) / static_cast<double>(total_steps));
  } else {
    std::snprintf(part, sizeof part, "%lld steps", static_cast<long long>(steps));
  }
  line += part;
  if (steps_per_s > 0) {
    std::snprintf(part, sizeof part, steps_per_s >= 100 ? "  %.0f steps/s" : "  %.1f steps/s", steps_per_s);
    line += part;
    if (total_steps > 0) {
      const double remaining = static_cast<double>(std::max<std::int64_t>(total_steps - steps, 0));
      line += "  ETA " + format_duration(remaining / steps_per_s);
    }
  }
  if (metric) {
    std::snprintf(part, sizeof part, "%.4g", *metric);
    line += "  " + metric_name + " " + part;
  }
  return line;
}

Progress::Progress(ProgressDef def)
    : def_(std::move(def)),
      enabled_(def_.enabled.value_or(::isatty(::fileno(def_.out)) == 1)),
      start_(Clock::now()),
      last_draw_(start_),
      last_update_(start_),
      steps_(def_.start_steps) {}

Progress::~Progress() { finish(); }

void Progress::update(std::int64_t steps, std::optional<double> metric, Clock::time_point now) {
  steps_ = steps;
  if (metric) metric_ = metric;
  last_update_ = now;
  if (!enabled_ || finished_) return;
  if (std::chrono::duration<double>(now - last_draw_).count() >= def_.redraw_interval_s) draw(now);
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (!enabled_ || !drawn_) return;
  draw(last_update_);
  std::fputc('\n', def_.out);
  std::fflush(def_.out);
}

void Progress::draw(Clock::time_point now) {
  const double elapsed_s = std::chrono::duration<double>(now - start_).count();
  const double steps_per_s = elapsed_s > 0 ? static_cast<double>(steps_ - def_.start_steps) / elapsed_s : 0.0;
  const std::string counts = format_progress_line(steps_, def_.total_steps, steps_per_s, metric_, def_.metric_name);
  const std::string line = label_.empty() ? counts : label_ + "  " + counts;
  // Blank out what is left of a longer previous line.
  const std::size_t padding = last_width_ > line.size() ? last_width_ - line.size() : 0;
  std::fprintf(def_.out, "\r%s%*s", line.c_str(), static_cast<int>(padding), "");
  std::fflush(def_.out);
  last_width_ = line.size();
  last_draw_ = now;
  drawn_ = true;
}

}  // namespace cpo
