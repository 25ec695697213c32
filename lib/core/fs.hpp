#pragma once
/// File helpers. Every file cpo writes goes through write_file_atomic: a killed process leaves
/// either the old file or the new one, never a torn one.
#include <filesystem>
#include <string>
#include <string_view>

namespace cpo {

/// Writes `bytes` to `path` atomically: a temp file in the same directory, fsync, rename.
/// Creates missing parent directories. Throws std::runtime_error on I/O failure.
void write_file_atomic(const std::filesystem::path& path, std::string_view bytes);

/// A file opened for appending whole lines: each append_line is one write(2) on an O_APPEND
/// descriptor, so a killed process leaves at most a torn last line. Move-only.
class AppendOnlyFile {
 public:
  /// Opens (creating) `path` for appending; creates missing parent directories.
  /// Throws std::runtime_error on failure.
  explicit AppendOnlyFile(const std::filesystem::path& path);
  AppendOnlyFile(AppendOnlyFile&& other) noexcept;
  AppendOnlyFile& operator=(AppendOnlyFile&& other) noexcept;
  AppendOnlyFile(const AppendOnlyFile&) = delete;
  AppendOnlyFile& operator=(const AppendOnlyFile&) = delete;
  ~AppendOnlyFile();

  /// Appends `line` and a newline. Throws std::runtime_error on I/O failure.
  void append_line(std::string_view line);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

/// Reads a whole file. Throws InputError(path, "", "a readable file") when it cannot be opened.
std::string read_file(const std::filesystem::path& path);

}  // namespace cpo
