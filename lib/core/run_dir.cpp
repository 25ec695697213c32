#include "core/run_dir.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <stdexcept>

namespace cpo {

namespace {

// The newline-terminated lines of `text`; a last line without its newline is a torn write.
std::vector<std::string_view> complete_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t start = 0;
  for (std::size_t end = text.find('\n'); end != std::string_view::npos; end = text.find('\n', start)) {
    lines.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}

std::vector<std::string_view> split_cells(std::string_view line) {
  std::vector<std::string_view> cells;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    cells.push_back(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) return cells;
    start = comma + 1;
  }
}

std::string line_location(std::size_t index) { return "line " + std::to_string(index + 1); }

std::vector<std::string> parse_metrics_header(std::string_view line, const std::filesystem::path& path) {
  std::vector<std::string> columns;
  for (const std::string_view cell : split_cells(line)) columns.emplace_back(cell);
  if (columns.empty() || columns.front() != "step") {
    throw InputError(path.string(), "line 1", "a metrics header whose first column is \"step\", got \"" +
                                                  std::string(line.substr(0, 60)) + "\"");
  }
  return columns;
}

bool parse_step(std::string_view cell, std::int64_t& step) {
  const auto result = std::from_chars(cell.data(), cell.data() + cell.size(), step);
  return result.ec == std::errc() && result.ptr == cell.data() + cell.size();
}

void check_column_name(const std::string& name) {
  if (name.empty() || name == "step" || name.find_first_of(",\"\n\r") != std::string::npos) {
    throw std::invalid_argument("metrics: \"" + name + "\" cannot be a column name (empty, \"step\", or with , \" or a newline)");
  }
}

}  // namespace

RunDir create_run_dir(const std::filesystem::path& root) {
  const RunDir run{root};
  if (std::filesystem::exists(root) && !std::filesystem::is_directory(root)) {
    throw InputError(root.string(), "", "a directory for the run, but a file of that name exists");
  }
  if (std::filesystem::exists(run.config_json())) {
    throw InputError(root.string(), "", "a new run directory, but it already holds a run (config.json); "
                                        "choose another directory or resume that run");
  }
  std::filesystem::create_directories(run.figures());
  return run;
}

RunDir open_run_dir(const std::filesystem::path& root) {
  const RunDir run{root};
  if (!std::filesystem::exists(root)) throw InputError(root.string(), "", "an existing run directory (it does not exist)");
  if (!std::filesystem::is_directory(root)) {
    throw InputError(root.string(), "", "a run directory (this is not a directory)");
  }
  if (!std::filesystem::exists(run.config_json())) {
    throw InputError(root.string(), "", "a run directory holding config.json (written when a run starts)");
  }
  return run;
}

void write_run_config(const RunDir& run, const json& resolved_config) {
  write_json_atomic(run.config_json(), resolved_config);
}

json read_run_config(const RunDir& run) { return read_json_file(run.config_json()); }

MetricsWriter::MetricsWriter(const std::filesystem::path& path) : file_(path) {
  std::ifstream in(path, std::ios::binary);
  std::string header;
  if (!std::getline(in, header)) return;  // a new, empty file: the first row sets the columns
  columns_ = parse_metrics_header(header, path);
  in.clear();
  in.seekg(-1, std::ios::end);
  if (in.get() != '\n') {
    throw std::runtime_error("metrics: " + path.string() + " ends in a torn line; truncate_metrics it before appending");
  }
}

void MetricsWriter::append(std::int64_t step, const MetricsRow& values) {
  if (columns_.empty()) {
    columns_.push_back("step");
    for (const auto& [name, value] : values) {
      check_column_name(name);
      if (std::find(columns_.begin(), columns_.end(), name) != columns_.end()) {
        throw std::invalid_argument("metrics: column \"" + name + "\" appears twice in the first row");
      }
      columns_.push_back(name);
    }
    std::string header;
    for (const auto& column : columns_) header += (header.empty() ? "" : ",") + column;
    file_.append_line(header);
  }
  std::vector<std::string> cells(columns_.size());
  cells[0] = std::to_string(step);
  for (const auto& [name, value] : values) {
    const auto column = std::find(columns_.begin() + 1, columns_.end(), name);
    if (column == columns_.end()) {
      throw std::invalid_argument("metrics: column \"" + name + "\" is not in the header of " + file_.path().string() +
                                  " (the first row fixes the columns)");
    }
    cells[static_cast<std::size_t>(column - columns_.begin())] = format_number(value);
  }
  std::string line;
  for (std::size_t i = 0; i < cells.size(); ++i) line += (i > 0 ? "," : "") + cells[i];
  file_.append_line(line);
}

MetricsTable read_metrics(const std::filesystem::path& path) {
  const std::string text = read_file(path);
  const std::vector<std::string_view> lines = complete_lines(text);
  MetricsTable table;
  if (lines.empty()) return table;
  table.columns = parse_metrics_header(lines[0], path);
  for (std::size_t index = 1; index < lines.size(); ++index) {
    const std::vector<std::string_view> cells = split_cells(lines[index]);
    if (cells.size() != table.columns.size()) {
      throw InputError(path.string(), line_location(index),
                       std::to_string(table.columns.size()) + " comma-separated cells, got " + std::to_string(cells.size()));
    }
    std::vector<double> row;
    row.reserve(cells.size());
    for (std::size_t column = 0; column < cells.size(); ++column) {
      const std::string_view cell = cells[column];
      double value = std::numeric_limits<double>::quiet_NaN();
      if (!cell.empty()) {
        const auto result = std::from_chars(cell.data(), cell.data() + cell.size(), value);
        if (result.ec != std::errc() || result.ptr != cell.data() + cell.size()) {
          throw InputError(path.string(), line_location(index) + ", column " + std::to_string(column + 1),
                           "a number, got \"" + std::string(cell) + "\"");
        }
      }
      row.push_back(value);
    }
    table.rows.push_back(std::move(row));
  }
  return table;
}

std::size_t truncate_metrics(const std::filesystem::path& path, std::int64_t last_step) {
  if (!std::filesystem::exists(path)) return 0;
  const std::string text = read_file(path);
  const std::vector<std::string_view> lines = complete_lines(text);
  if (lines.empty()) {
    write_file_atomic(path, "");
    return 0;
  }
  parse_metrics_header(lines[0], path);
  std::string kept(lines[0]);
  kept += '\n';
  std::size_t rows = 0;
  for (std::size_t index = 1; index < lines.size(); ++index) {
    const std::string_view line = lines[index];
    std::int64_t step = 0;
    if (!parse_step(line.substr(0, line.find(',')), step)) {
      throw InputError(path.string(), line_location(index) + ", column 1", "an integer step, got \"" +
                                                                              std::string(line.substr(0, line.find(','))) + "\"");
    }
    if (step > last_step) continue;
    kept.append(line);
    kept += '\n';
    ++rows;
  }
  write_file_atomic(path, kept);
  return rows;
}

JsonLinesWriter::JsonLinesWriter(const std::filesystem::path& path) : file_(path) {}

void JsonLinesWriter::write(const json& record) {
  // Replace invalid UTF-8 rather than throw: a trace must never stop a run.
  file_.append_line(record.dump(-1, ' ', false, json::error_handler_t::replace));
}

std::vector<json> read_json_lines(const std::filesystem::path& path) {
  const std::string text = read_file(path);
  std::vector<json> records;
  const std::vector<std::string_view> lines = complete_lines(text);
  for (std::size_t index = 0; index < lines.size(); ++index) {
    if (lines[index].find_first_not_of(" \t\r") == std::string_view::npos) continue;
    try {
      records.push_back(parse_json(lines[index], path.string()));
    } catch (const InputError& error) {
      // The document is one line: its "line 1, column C" is column C of this line.
      const std::string& place = error.location();
      const std::string within = place.rfind("line 1, ", 0) == 0 ? place.substr(8) : place;
      throw InputError(path.string(), line_location(index) + ", " + within,
                       "one JSON document per line: " + error.expected());
    }
  }
  return records;
}

}  // namespace cpo
