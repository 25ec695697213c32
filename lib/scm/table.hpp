#pragma once
/// Tables of SCM variable values (samples, data sets) and their CSV form.
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

namespace cpo::scm {

struct Scm;

/// Rows = samples, one named column per variable.
struct Table {
  std::vector<std::string> columns;
  Eigen::MatrixXd values;
  /// Index of a column, or -1.
  int column(const std::string& name) const;
};

/// Parses CSV text: a header of column names, then one row of numbers per line. `file` names
/// the source in errors, which are cpo::InputError at "line L, column C".
Table parse_csv(const std::string& text, const std::string& file);
/// Reads a CSV file (see parse_csv).
Table read_csv(const std::filesystem::path& path);
/// The CSV text of a table (17 significant digits, so numbers read back exactly).
std::string format_csv(const Table& table);
/// Writes format_csv atomically.
void write_csv(const Table& table, const std::filesystem::path& path);

/// Matches a data table to an SCM by column name: every column must be a variable (InputError at
/// "line 1, column C" otherwise) and every name in `required` must be a column (InputError at
/// "line 1"). Returns the table with its columns in the SCM's variable order.
Table align_to_scm(const Table& table, const Scm& scm, const std::string& file,
                   const std::vector<std::string>& required);

}  // namespace cpo::scm
