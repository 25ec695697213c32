#pragma once
/// File helpers. Every file cpo writes goes through write_file_atomic: a killed process leaves
/// either the old file or the new one, never a torn one.
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace cpo {

/// The largest file any reader accepts by default (tables, traces, tensor archives): 1 GiB.
/// A larger input, or an endless one such as /dev/zero, is refused instead of filling memory.
inline constexpr std::size_t kMaxInputFileBytes = std::size_t{1} << 30;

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

/// Reads a whole file: the one entry point of every input the apps read. Throws InputError naming
/// `path` when it cannot be opened, is a directory, or holds more than `max_bytes` (checked from
/// its size for a regular file, and while reading for a pipe or device, so /dev/zero stops there).
std::string read_file(const std::filesystem::path& path, std::size_t max_bytes = kMaxInputFileBytes);

/// Removes the temp files that write_file_atomic leaves behind when a process is killed
/// mid-write (`<name>.tmp.XXXXXX` in `dir`, for any name). Returns how many were removed.
/// Only for a directory that no other process is writing into.
std::size_t remove_orphaned_temp_files(const std::filesystem::path& dir);

}  // namespace cpo
