#pragma once
/// Tensor archive: the binary container of checkpoints and learned mechanisms.
///
/// Layout (all integers and doubles little-endian):
///   8 bytes  magic "CPOTNSR\0"
///   4 bytes  format version (uint32, currently 2)
///   8 bytes  JSON header length L (uint64)
///   L bytes  JSON header: {"meta": <user fields>, "tensors": [{"name", "rows", "cols"}, ...]}
///   then each tensor's rows*cols doubles, column-major, in the order of "tensors"
///   4 bytes  CRC-32C of every byte before it (new in version 2)
/// The file must end exactly after the checksum. Every load checks the checksum first, then
/// that every tensor value is finite and of magnitude at most kMaxTensorMagnitude, and names
/// the file and the tensor when one is not. Version 1 files (no checksum) are refused.
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>

#include "nn/tape.hpp"

namespace cpo::nn {

inline constexpr std::uint32_t kArchiveVersion = 2;
/// No parameter or statistic cpo stores comes near this; a larger value is corruption (its
/// square, which Adam and the normalizers compute, would overflow).
inline constexpr double kMaxTensorMagnitude = 1e150;

/// Named matrices plus free-form JSON metadata (RNG state, step counters, specs, ...).
struct TensorArchive {
  nlohmann::json meta = nlohmann::json::object();
  std::map<std::string, Matrix> tensors;
};

/// The archive's bytes in the format above.
std::string encode_archive(const TensorArchive& archive);
/// Parses bytes produced by encode_archive. `source` names the origin in errors (a path).
/// Throws InputError on a wrong magic, version, checksum, header, size or tensor value.
TensorArchive decode_archive(std::string_view bytes, const std::string& source);

/// Writes the archive atomically (temp file + rename).
void save_archive(const std::filesystem::path& path, const TensorArchive& archive);
/// Reads an archive; throws InputError naming the file and what is wrong.
TensorArchive load_archive(const std::filesystem::path& path);

/// Stores each parameter's value under its name.
void store_parameters(TensorArchive& archive, std::span<Parameter* const> params);
/// Copies the archive's tensors into the parameters with the same names. Throws InputError
/// (file `source`, location "tensor <name>") when a name is missing or a shape differs.
void restore_parameters(const TensorArchive& archive, std::span<Parameter* const> params,
                        const std::string& source);

/// The archive's tensor `name`, checked to be rows x cols (InputError otherwise, as above).
const Matrix& require_tensor(const TensorArchive& archive, const std::string& name, Index rows,
                             Index cols, const std::string& source);

}  // namespace cpo::nn
