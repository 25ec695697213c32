#include "eval/plot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <sstream>

#include "core/error.hpp"
#include "core/fs.hpp"
#include "core/run_dir.hpp"

extern char** environ;

namespace cpo::eval {

namespace {
/// A gnuplot single-quoted string literal ('' stands for a quote inside).
std::string quoted(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

/// The start of every script: a PNG of `width` x `height` px from a CSV with a header line,
/// 'nan' cells missing.
std::string script_start(const std::filesystem::path& png, std::size_t width, std::size_t height) {
  return "set terminal pngcairo size " + std::to_string(width) + "," + std::to_string(height) +
         " noenhanced\n"
         "set output " + quoted(png.string()) + "\n"
         "set datafile separator ','\n"
         "set datafile columnheaders\n"
         "set datafile missing 'nan'\n"
         "set grid\n";
}

/// Runs `script` with gnuplot from a temp file next to `png` (removed afterwards); false, with
/// gnuplot's stderr in `error`, when gnuplot is missing, fails or draws nothing.
bool run_gnuplot(const std::string& script, const std::filesystem::path& png, std::string& error) {
  const std::filesystem::path gnuplot = find_gnuplot();
  if (gnuplot.empty()) {
    error = "gnuplot is not installed (apt-get install gnuplot-nox)";
    return false;
  }
  const std::filesystem::path script_path = png.string() + ".gp";
  const std::filesystem::path log_path = png.string() + ".log";
  write_file_atomic(script_path, script);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::string program = gnuplot.string(), argument = script_path.string();
  char* argv[] = {program.data(), argument.data(), nullptr};
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, program.c_str(), &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  int status = 0;
  const bool ran = spawned == 0 && waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!ran) {
    std::string text;
    try {
      text = read_file(log_path, 1 << 16);
    } catch (const InputError& unreadable) {
      text = unreadable.what();
    }
    error = "gnuplot failed: " + text;
  }
  std::error_code ignored;
  std::filesystem::remove(script_path, ignored);
  std::filesystem::remove(log_path, ignored);
  return ran && std::filesystem::exists(png);
}

/// The number of `column` in a CSV header (1-based, as gnuplot counts), or 0.
std::size_t column_number(const std::vector<std::string>& header, const std::string& column) {
  const auto found = std::find(header.begin(), header.end(), column);
  return found == header.end() ? 0 : static_cast<std::size_t>(found - header.begin()) + 1;
}

}  // namespace

std::filesystem::path find_gnuplot() {
  const char* path = std::getenv("PATH");
  if (path == nullptr) return {};
  std::stringstream dirs(path);
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    if (dir.empty()) continue;
    const std::filesystem::path candidate = std::filesystem::path(dir) / "gnuplot";
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return {};
}

bool plot_metrics(const std::filesystem::path& metrics_csv, const std::filesystem::path& png,
                  const std::vector<std::string>& columns, const std::string& title, std::string& error) {
  // Columns are addressed by number: gnuplot connects lines across 'missing' (nan) cells only
  // for plain column numbers, and iterations without a finished episode log nan.
  std::vector<std::string> header;
  try {
    header = read_metrics(metrics_csv).columns;
  } catch (const InputError& bad) {
    error = bad.what();
    return false;
  }
  std::vector<std::size_t> numbers;
  for (const std::string& column : columns) {
    numbers.push_back(column_number(header, column));
    if (numbers.back() == 0) {
      error = "column " + column + " is not in " + metrics_csv.string();
      return false;
    }
  }
  std::string script = script_start(png, 900, 500) +
                       "set title " + quoted(title) + "\n"
                       "set xlabel 'env steps'\n"
                       "set key bottom right\n"
                       "plot";
  for (std::size_t k = 0; k < columns.size(); ++k) {
    script += std::string(k == 0 ? " " : ", ") + quoted(metrics_csv.string()) + " using 1:" + std::to_string(numbers[k]) +
              " with lines linewidth 2 title " + quoted(columns[k]);
  }
  script += "\n";
  return run_gnuplot(script, png, error);
}

bool plot_bands(const std::filesystem::path& csv, const std::filesystem::path& png, const std::string& title,
                const std::string& xlabel, const std::vector<BandPanel>& panels, std::string& error) {
  std::vector<std::string> header;
  try {
    const std::string text = read_file(csv);
    std::stringstream first_line(text.substr(0, text.find('\n')));
    for (std::string cell; std::getline(first_line, cell, ',');) header.push_back(cell);
  } catch (const InputError& bad) {
    error = bad.what();
    return false;
  }
  std::string script = script_start(png, 600 * std::max<std::size_t>(panels.size(), 1), 450) +
                       "set multiplot layout 1," + std::to_string(panels.size()) + " title " + quoted(title) + "\n"
                       "set xlabel " + quoted(xlabel) + "\n"
                       "set key bottom left\n"
                       "set style fill transparent solid 0.15 noborder\n";
  for (const BandPanel& panel : panels) {
    script += "set ylabel " + quoted(panel.ylabel) + "\nplot";
    for (std::size_t k = 0; k < panel.series.size(); ++k) {
      const BandSeries& series = panel.series[k];
      std::array<std::size_t, 3> numbers{};
      const std::array<const std::string*, 3> names{&series.mean, &series.low, &series.high};
      for (std::size_t c = 0; c < names.size(); ++c) {
        numbers[c] = column_number(header, *names[c]);
        if (numbers[c] == 0) {
          error = "column " + *names[c] + " is not in " + csv.string();
          return false;
        }
      }
      const std::string color = " linecolor " + std::to_string(k + 1);
      script += std::string(k == 0 ? " " : ", ") + quoted(csv.string()) + " using 1:" + std::to_string(numbers[1]) + ":" +
                std::to_string(numbers[2]) + " with filledcurves" + color + " notitle, " + quoted(csv.string()) +
                " using 1:" + std::to_string(numbers[0]) + " with linespoints linewidth 2 pointtype 7" + color +
                " title " + quoted(series.title);
    }
    script += "\n";
  }
  script += "unset multiplot\n";
  return run_gnuplot(script, png, error);
}

}  // namespace cpo::eval
