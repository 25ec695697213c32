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

/// Reads a whole file. Throws InputError(path, "", "a readable file") when it cannot be opened.
std::string read_file(const std::filesystem::path& path);

}  // namespace cpo
