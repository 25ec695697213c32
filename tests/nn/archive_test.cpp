// The tensor archive: bit-exact round trips and clear rejection of damaged or mismatched files.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>

#include "core/checksum.hpp"
#include "core/error.hpp"
#include "core/fs.hpp"
#include "gradcheck.hpp"
#include "nn/archive.hpp"

namespace cpo::nn {
namespace {

using testing::make_param;
using testing::random_matrix;

TensorArchive sample_archive() {
  Rng rng(1);
  TensorArchive archive;
  archive.meta = {{"env", "cartpole"}, {"global_step", 123456}, {"rng", {1u, 2u, 3u, 18446744073709551615u}}};
  archive.tensors["policy/l0/weight"] = random_matrix(64, 4, rng);
  archive.tensors["policy/l0/bias"] = random_matrix(1, 64, rng);
  Matrix special(2, 3);
  // Non-finite values are refused on load (ArchiveIntegrity below); the extremes allowed round-trip.
  special << 0.0, -0.0, std::numeric_limits<double>::denorm_min(), kMaxTensorMagnitude, -kMaxTensorMagnitude,
      -1.0 / 3.0;
  archive.tensors["special"] = special;
  archive.tensors["empty"] = Matrix(0, 3);
  return archive;
}

bool bit_equal(const Matrix& a, const Matrix& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<std::size_t>(a.size())) == 0);
}

std::string message_of(const std::function<void()>& action) {
  try {
    action();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError thrown";
  return "";
}

struct ArchiveFile : ::testing::Test {
  std::filesystem::path dir = std::filesystem::temp_directory_path() /
                              ("cpo_nn_archive_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                               "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::path path = dir / "checkpoint.bin";
  void TearDown() override { std::filesystem::remove_all(dir); }
};

TEST_F(ArchiveFile, RoundTripsBitExactly) {
  const TensorArchive original = sample_archive();
  save_archive(path, original);
  const TensorArchive loaded = load_archive(path);
  EXPECT_EQ(loaded.meta, original.meta);
  ASSERT_EQ(loaded.tensors.size(), original.tensors.size());
  for (const auto& [name, m] : original.tensors) {
    ASSERT_TRUE(loaded.tensors.contains(name)) << name;
    EXPECT_TRUE(bit_equal(loaded.tensors.at(name), m)) << name;
  }
  EXPECT_EQ(encode_archive(loaded), read_file(path));  // re-encoding is byte-identical
}

TEST(Archive, HasTheDocumentedLayout) {
  TensorArchive archive;
  Matrix m(2, 1);
  m << 1.0, -2.0;
  archive.tensors["x"] = m;
  const std::string bytes = encode_archive(archive);
  EXPECT_EQ(std::memcmp(bytes.data(), "CPOTNSR\0", 8), 0);
  EXPECT_EQ(bytes[8], 2);  // version 2, little-endian
  EXPECT_EQ(bytes[9], 0);
  std::uint64_t header_size = 0;
  for (int k = 7; k >= 0; --k) header_size = (header_size << 8) | static_cast<unsigned char>(bytes[12 + static_cast<std::size_t>(k)]);
  const auto header = nlohmann::json::parse(bytes.substr(20, header_size));
  EXPECT_EQ(header["tensors"][0], (nlohmann::json{{"name", "x"}, {"rows", 2}, {"cols", 1}}));
  ASSERT_EQ(bytes.size(), 20 + header_size + 16 + 4);
  std::uint64_t bits = 0;
  for (int k = 7; k >= 0; --k) bits = (bits << 8) | static_cast<unsigned char>(bytes[20 + header_size + 8 + static_cast<std::size_t>(k)]);
  EXPECT_EQ(std::bit_cast<double>(bits), -2.0);
  std::uint32_t crc = 0;
  for (int k = 3; k >= 0; --k) crc = (crc << 8) | static_cast<unsigned char>(bytes[bytes.size() - 4 + static_cast<std::size_t>(k)]);
  EXPECT_EQ(crc, cpo::crc32c(std::string_view(bytes).substr(0, bytes.size() - 4)));
}

TEST(Archive, RejectsWrongMagic) {
  std::string bytes = encode_archive(sample_archive());
  bytes[0] = 'X';
  EXPECT_EQ(message_of([&] { decode_archive(bytes, "ckpt.bin"); }),
            "ckpt.bin: expected a cpo tensor archive (it does not start with the magic bytes \"CPOTNSR\")");
  EXPECT_NE(message_of([&] { decode_archive("{}", "ckpt.bin"); }).find("magic"), std::string::npos);
}

TEST(Archive, RejectsAnotherVersion) {
  std::string bytes = encode_archive(sample_archive());
  bytes[8] = 7;
  EXPECT_EQ(message_of([&] { decode_archive(bytes, "ckpt.bin"); }),
            "ckpt.bin: format version: expected 2 (the file has version 7)");
}

/// `body` (an archive without its checksum) with a correct CRC-32C appended: what a buggy writer
/// (not a damaged file) would produce, so the checks behind the checksum are reached.
std::string sealed(std::string body) {
  const std::uint32_t crc = cpo::crc32c(body);
  for (int k = 0; k < 4; ++k) body.push_back(static_cast<char>((crc >> (8 * k)) & 0xFF));
  return body;
}

TEST(Archive, RejectsTruncatedAndOverlongFiles) {
  const std::string bytes = encode_archive(sample_archive());
  const std::string body = bytes.substr(0, bytes.size() - 4);
  EXPECT_NE(message_of([&] { decode_archive(bytes.substr(0, bytes.size() - 1), "ckpt.bin"); }).find("checksum"),
            std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(sealed(body.substr(0, body.size() - 1)), "ckpt.bin"); }).find("truncated"),
            std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(sealed(body.substr(0, 40)), "ckpt.bin"); }).find("truncated"), std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(bytes.substr(0, 10), "ckpt.bin"); }).find("magic"), std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(sealed(body + "x"), "ckpt.bin"); }).find("1 extra bytes"), std::string::npos)
      << message_of([&] { decode_archive(sealed(body + "x"), "ckpt.bin"); });
}

TEST(Archive, RejectsACorruptHeader) {
  std::string body = encode_archive(sample_archive());
  body.resize(body.size() - 4);
  body[20] = '#';  // the header's opening brace
  EXPECT_NE(message_of([&] { decode_archive(sealed(body), "ckpt.bin"); }).find("ckpt.bin (header): line 1, column 1: expected valid JSON"),
            std::string::npos);
}

TEST_F(ArchiveFile, ReportsAMissingFile) {
  EXPECT_NE(message_of([&] { load_archive(path); }).find(path.string()), std::string::npos);
}

TEST_F(ArchiveFile, RestoresParametersAndNamesWhatDiffers) {
  Rng rng(2);
  Parameter weight = make_param("policy/l0/weight", random_matrix(64, 4, rng));
  Parameter bias = make_param("policy/l0/bias", random_matrix(1, 64, rng));
  TensorArchive archive;
  store_parameters(archive, std::vector<Parameter*>{&weight, &bias});
  archive.tensors["adam/m/policy/l0/weight"] = Matrix::Zero(64, 4);  // extra tensors are fine
  save_archive(path, archive);
  const TensorArchive loaded = load_archive(path);

  Parameter weight2 = make_param("policy/l0/weight", Matrix::Zero(64, 4));
  Parameter bias2 = make_param("policy/l0/bias", Matrix::Zero(1, 64));
  restore_parameters(loaded, std::vector<Parameter*>{&weight2, &bias2}, path.string());
  EXPECT_TRUE(bit_equal(weight2.value, weight.value));
  EXPECT_TRUE(bit_equal(bias2.value, bias.value));

  Parameter wider = make_param("policy/l0/weight", Matrix::Zero(64, 8));
  Parameter fresh_bias = make_param("policy/l0/bias", Matrix::Zero(1, 64));
  EXPECT_EQ(message_of([&] { restore_parameters(loaded, std::vector<Parameter*>{&fresh_bias, &wider}, path.string()); }),
            path.string() + ": tensor policy/l0/weight: expected shape 64x8 (the file has 64x4)");
  EXPECT_EQ(fresh_bias.value, Matrix::Zero(1, 64)) << "a failed load must leave every parameter untouched";

  Parameter other = make_param("value/l0/weight", Matrix::Zero(64, 8));
  EXPECT_EQ(message_of([&] { restore_parameters(loaded, std::vector<Parameter*>{&other}, path.string()); }),
            path.string() + ": tensor value/l0/weight: expected a tensor of shape 64x8 (the file has none of that name)");
}

}  // namespace
}  // namespace cpo::nn

namespace cpo::nn {
namespace {

TensorArchive small_archive() {
  TensorArchive archive;
  archive.meta["step"] = 3;
  archive.tensors["actor/weight"] = Matrix::Constant(3, 2, 0.5);
  archive.tensors["critic/bias"] = Matrix::Constant(2, 1, -1.0);
  return archive;
}

std::string error_text(std::string_view bytes) {
  try {
    decode_archive(bytes, "ckpt.bin");
  } catch (const InputError& error) {
    return error.what();
  }
  return "(accepted)";
}

TEST(ArchiveIntegrity, EveryFlippedBitIsCaughtByTheChecksum) {
  const std::string bytes = encode_archive(small_archive());
  for (std::size_t byte = 0; byte < bytes.size(); ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::string flipped = bytes;
      flipped[byte] = static_cast<char>(flipped[byte] ^ (1 << bit));
      const std::string error = error_text(flipped);
      EXPECT_TRUE(error.rfind("ckpt.bin: checksum", 0) == 0 || error.rfind("ckpt.bin: format version", 0) == 0 ||
                  error.rfind("ckpt.bin: expected a cpo tensor archive", 0) == 0)
          << "byte " << byte << " bit " << bit << ": " << error;
    }
  }
  EXPECT_NE(error_text(bytes.substr(0, bytes.size() - 1)).find("checksum"), std::string::npos);
}

TEST(ArchiveIntegrity, NonFiniteOrHugeValuesAreRefusedNamingTheTensor) {
  for (const double poison : {std::nan(""), std::numeric_limits<double>::infinity(), -1e300}) {
    TensorArchive archive = small_archive();
    archive.tensors["critic/bias"](1, 0) = poison;
    const std::string error = error_text(encode_archive(archive));
    EXPECT_EQ(error.rfind("ckpt.bin: tensor critic/bias: expected finite values of magnitude at most 1e150, but "
                          "element (1, 0) is ", 0), 0u)
        << error;
  }
  TensorArchive large = small_archive();
  large.tensors["actor/weight"](2, 1) = 1e150;  // the bound itself is allowed
  EXPECT_NO_THROW(decode_archive(encode_archive(large), "ckpt.bin"));
}

TEST(ArchiveIntegrity, AVersionOneFileIsRefusedWithAClearMessage) {
  std::string bytes = encode_archive(small_archive());
  bytes[8] = 1;
  EXPECT_NE(error_text(bytes).find("the file has version 1, written by an older cpo without a checksum"),
            std::string::npos);
}

}  // namespace
}  // namespace cpo::nn
