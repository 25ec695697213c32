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

/// One curve of a band plot: the CSV columns of its mean and of its band's two ends.
struct BandSeries {
  std::string title;
  std::string mean, low, high;
};

/// One panel of a band plot: its y axis and its curves.
struct BandPanel {
  std::string ylabel;
  std::vector<BandSeries> series;
};

/// Plots `panels` side by side (600 x 450 px each) from a CSV with a header line: every curve
/// against the CSV's first column, its mean a line with points over a translucent band (e.g. a
/// 95% CI); 'nan' cells are missing. Returns false when gnuplot is missing or fails or a column
/// is not in the CSV (`error` says which).
bool plot_bands(const std::filesystem::path& csv, const std::filesystem::path& png, const std::string& title,
                const std::string& xlabel, const std::vector<BandPanel>& panels, std::string& error);

}  // namespace cpo::eval
