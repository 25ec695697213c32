#include "nn/archive.hpp"

#include <bit>
#include <cstring>

#include <cmath>
#include <cstdio>

#include "core/checksum.hpp"
#include "core/error.hpp"
#include "core/fs.hpp"
#include "core/json.hpp"

namespace cpo::nn {

namespace {
constexpr char kMagic[8] = {'C', 'P', 'O', 'T', 'N', 'S', 'R', '\0'};
constexpr std::size_t kPreambleBytes = sizeof(kMagic) + 4 + 8;  // magic, version, header length
constexpr std::size_t kChecksumBytes = 4;

std::string hex32(std::uint32_t value) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%08x", value);
  return text;
}

/// Throws InputError naming the tensor and the first value that is not finite or too large.
void check_values(const Matrix& m, const std::string& name, const std::string& source) {
  for (Index j = 0; j < m.cols(); ++j) {
    for (Index i = 0; i < m.rows(); ++i) {
      const double value = m(i, j);
      if (std::isfinite(value) && std::fabs(value) <= kMaxTensorMagnitude) continue;
      throw InputError(source, "tensor " + name,
                       "finite values of magnitude at most 1e150, but element (" + std::to_string(i) + ", " +
                           std::to_string(j) + ") is " + format_number(value) +
                           " (a diverged or corrupted state; it is not loaded)");
    }
  }
}

std::string shape_text(Index rows, Index cols) { return std::to_string(rows) + "x" + std::to_string(cols); }

// Explicit little-endian byte order, so files move between machines unchanged.
void put_le(std::string& out, std::uint64_t bits, int bytes) {
  for (int k = 0; k < bytes; ++k) out.push_back(static_cast<char>((bits >> (8 * k)) & 0xFF));
}
std::uint64_t get_le(std::string_view in, std::size_t offset, int bytes) {
  std::uint64_t bits = 0;
  for (int k = 0; k < bytes; ++k)
    bits |= static_cast<std::uint64_t>(static_cast<unsigned char>(in[offset + static_cast<std::size_t>(k)])) << (8 * k);
  return bits;
}
}  // namespace

std::string encode_archive(const TensorArchive& archive) {
  nlohmann::json header;
  header["meta"] = archive.meta;
  header["tensors"] = nlohmann::json::array();
  std::size_t doubles = 0;
  for (const auto& [name, m] : archive.tensors) {
    header["tensors"].push_back({{"name", name}, {"rows", m.rows()}, {"cols", m.cols()}});
    doubles += static_cast<std::size_t>(m.size());
  }
  const std::string header_text = header.dump();
  std::string out(kMagic, sizeof(kMagic));
  out.reserve(kPreambleBytes + header_text.size() + 8 * doubles);
  put_le(out, kArchiveVersion, 4);
  put_le(out, header_text.size(), 8);
  out += header_text;
  for (const auto& entry : archive.tensors) {
    const Matrix& m = entry.second;
    for (Index k = 0; k < m.size(); ++k) put_le(out, std::bit_cast<std::uint64_t>(m.data()[k]), 8);
  }
  put_le(out, crc32c(out), 4);
  return out;
}

TensorArchive decode_archive(std::string_view bytes, const std::string& source) {
  if (bytes.size() < kPreambleBytes || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw InputError(source, "", "a cpo tensor archive (it does not start with the magic bytes \"CPOTNSR\")");
  const auto version = static_cast<std::uint32_t>(get_le(bytes, sizeof(kMagic), 4));
  if (version == 1)
    throw InputError(source, "format version",
                     std::to_string(kArchiveVersion) +
                         " (the file has version 1, written by an older cpo without a checksum; train the run again "
                         "with this version)");
  if (version != kArchiveVersion)
    throw InputError(source, "format version",
                     std::to_string(kArchiveVersion) + " (the file has version " + std::to_string(version) + ")");
  if (bytes.size() < kPreambleBytes + kChecksumBytes)
    throw InputError(source, "checksum", "a CRC-32C after the data (the file is truncated)");
  const std::string_view body = bytes.substr(0, bytes.size() - kChecksumBytes);
  const auto stored = static_cast<std::uint32_t>(get_le(bytes, body.size(), 4));
  if (const std::uint32_t computed = crc32c(body); computed != stored)
    throw InputError(source, "checksum",
                     "CRC-32C " + hex32(computed) + " of the contents, but the file says " + hex32(stored) +
                         " (it is corrupt: truncated, a flipped bit, or edited)");
  bytes = body;
  const std::uint64_t header_size = get_le(bytes, sizeof(kMagic) + 4, 8);
  if (header_size > bytes.size() - kPreambleBytes)
    throw InputError(source, "header", std::to_string(header_size) + " bytes of JSON header (the file is truncated)");
  const nlohmann::json header = parse_json(bytes.substr(kPreambleBytes, header_size), source + " (header)");
  if (!header.is_object() || !header.contains("tensors") || !header["tensors"].is_array())
    throw InputError(source, "/tensors", "an array listing the tensors");

  TensorArchive archive;
  if (header.contains("meta")) archive.meta = header["meta"];
  std::size_t offset = kPreambleBytes + header_size;
  const auto& tensors = header["tensors"];
  for (std::size_t k = 0; k < tensors.size(); ++k) {
    const auto& entry = tensors[k];
    const std::string pointer = "/tensors/" + std::to_string(k);
    if (!entry.is_object() || !entry.contains("name") || !entry["name"].is_string() || !entry.contains("rows") ||
        !entry["rows"].is_number_unsigned() || !entry.contains("cols") || !entry["cols"].is_number_unsigned())
      throw InputError(source, pointer, "{\"name\": string, \"rows\": count, \"cols\": count}");
    const std::string name = entry["name"].get<std::string>();
    const auto rows = entry["rows"].get<std::uint64_t>();
    const auto cols = entry["cols"].get<std::uint64_t>();
    const std::size_t left = bytes.size() - offset;
    if (rows > left || cols > left || rows * cols > left / 8)
      throw InputError(source, "tensor " + name,
                       std::to_string(rows * cols * 8) + " bytes of data (the file is truncated: " +
                           std::to_string(left) + " bytes left)");
    if (archive.tensors.contains(name)) throw InputError(source, pointer, "a tensor name that appears only once (\"" + name + "\")");
    Matrix m(static_cast<Index>(rows), static_cast<Index>(cols));
    for (Index i = 0; i < m.size(); ++i, offset += 8) m.data()[i] = std::bit_cast<double>(get_le(bytes, offset, 8));
    check_values(m, name, source);
    archive.tensors.emplace(name, std::move(m));
  }
  if (offset != bytes.size())
    throw InputError(source, "", "the file to end after the last tensor and the checksum (" +
                                     std::to_string(bytes.size() - offset) + " extra bytes)");
  return archive;
}

void save_archive(const std::filesystem::path& path, const TensorArchive& archive) {
  write_file_atomic(path, encode_archive(archive));
}

TensorArchive load_archive(const std::filesystem::path& path) { return decode_archive(read_file(path), path.string()); }

void store_parameters(TensorArchive& archive, std::span<Parameter* const> params) {
  for (const Parameter* p : params) archive.tensors[p->name] = p->value;
}

const Matrix& require_tensor(const TensorArchive& archive, const std::string& name, Index rows, Index cols,
                             const std::string& source) {
  const auto found = archive.tensors.find(name);
  if (found == archive.tensors.end())
    throw InputError(source, "tensor " + name, "a tensor of shape " + shape_text(rows, cols) + " (the file has none of that name)");
  const Matrix& m = found->second;
  if (m.rows() != rows || m.cols() != cols)
    throw InputError(source, "tensor " + name,
                     "shape " + shape_text(rows, cols) + " (the file has " + shape_text(m.rows(), m.cols()) + ")");
  return m;
}

void restore_parameters(const TensorArchive& archive, std::span<Parameter* const> params, const std::string& source) {
  // Check everything first so a failed load leaves the parameters untouched.
  for (const Parameter* p : params) require_tensor(archive, p->name, p->value.rows(), p->value.cols(), source);
  for (Parameter* p : params) p->value = archive.tensors.at(p->name);
}

}  // namespace cpo::nn
