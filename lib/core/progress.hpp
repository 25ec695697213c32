#pragma once
/// A one-line progress display for long work (training, sweeps): steps, steps/s, ETA and a
/// headline metric, redrawn in place with '\r' at most every `redraw_interval_s`, and only when
/// the output is a terminal, so logs and CI output stay clean.
///
///   Progress progress(ProgressDef{.total_steps = 1'000'000, .metric_name = "return"});
///   for (...) progress.update(global_step, mean_return);
///   progress.finish();
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>

namespace cpo {

struct ProgressDef {
  std::int64_t total_steps = 0;      ///< steps at completion (0: unknown, no ETA)
  std::int64_t start_steps = 0;      ///< steps already done (resume), excluded from steps/s
  std::string metric_name = "return";
  double redraw_interval_s = 0.2;    ///< at most ~5 redraws a second
  std::FILE* out = stderr;
  /// Draw at all? Defaults to "is `out` a terminal" (isatty), decided by the constructor when unset.
  std::optional<bool> enabled = std::nullopt;
};

/// The text of one progress line, e.g.
/// "  524288/1000000 steps  52.4%  8123 steps/s  ETA 0:00:58  return 187.3".
/// Without a total (0) there is no fraction or ETA; without a rate (<= 0) no ETA; an absent
/// metric is left out.
std::string format_progress_line(std::int64_t steps, std::int64_t total_steps, double steps_per_s,
                                 std::optional<double> metric, const std::string& metric_name);

class Progress {
 public:
  using Clock = std::chrono::steady_clock;

  explicit Progress(ProgressDef def);
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  /// Calls finish().
  ~Progress();

  /// Reports `steps` done so far and the latest headline metric; redraws when due.
  void update(std::int64_t steps, std::optional<double> metric = std::nullopt) { update(steps, metric, Clock::now()); }
  /// As above at time `now` (tests drive the clock).
  void update(std::int64_t steps, std::optional<double> metric, Clock::time_point now);
  /// Draws the final state and ends the line with a newline (once; no-op when never drawn).
  void finish();

  /// Text drawn before the counts from the next redraw on (e.g. which of many runs is going).
  void set_label(std::string label) { label_ = std::move(label); }

  bool enabled() const { return enabled_; }

 private:
  void draw(Clock::time_point now);

  ProgressDef def_;
  bool enabled_ = false;
  bool drawn_ = false;
  bool finished_ = false;
  Clock::time_point start_;
  Clock::time_point last_draw_;
  Clock::time_point last_update_;
  std::int64_t steps_ = 0;
  std::optional<double> metric_;
  std::string label_;
  std::size_t last_width_ = 0;
};

}  // namespace cpo
