#pragma once
/// Figures through gnuplot (DESIGN.md §2: plots are gnuplot). A missing gnuplot is not an
/// error: the caller gets false and logs a warning, the run's data are unaffected.
#include <filesystem>
#include <string>
#include <vector>

namespace cpo::eval {

/// Where `gnuplot` is on PATH, or empty when it is not installed.
std::filesystem::path find_gnuplot();

/// Plots `columns` of a metrics CSV (first column "step") against env steps into a PNG
/// (900 x 500 px). Returns false when gnuplot is missing or fails (its stderr is captured into
/// `error`); the script is run from a temp file next to the PNG and removed afterwards.
bool plot_metrics(const std::filesystem::path& metrics_csv, const std::filesystem::path& png,
                  const std::vector<std::string>& columns, const std::string& title, std::string& error);

}  // namespace cpo::eval
