// The tensor archive: bit-exact round trips and clear rejection of damaged or mismatched files.
#include <gtest/gtest.h>

#include <bit>
#include <cstring>
#include <filesystem>
#include <limits>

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
  special << 0.0, -0.0, std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::infinity(),
      std::numeric_limits<double>::max(), -1.0 / 3.0;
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
  EXPECT_EQ(bytes[8], 1);  // version 1, little-endian
  EXPECT_EQ(bytes[9], 0);
  std::uint64_t header_size = 0;
  for (int k = 7; k >= 0; --k) header_size = (header_size << 8) | static_cast<unsigned char>(bytes[12 + static_cast<std::size_t>(k)]);
  const auto header = nlohmann::json::parse(bytes.substr(20, header_size));
  EXPECT_EQ(header["tensors"][0], (nlohmann::json{{"name", "x"}, {"rows", 2}, {"cols", 1}}));
  ASSERT_EQ(bytes.size(), 20 + header_size + 16);
  std::uint64_t bits = 0;
  for (int k = 7; k >= 0; --k) bits = (bits << 8) | static_cast<unsigned char>(bytes[20 + header_size + 8 + static_cast<std::size_t>(k)]);
  EXPECT_EQ(std::bit_cast<double>(bits), -2.0);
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
            "ckpt.bin: format version: expected 1 (the file has version 7)");
}

TEST(Archive, RejectsTruncatedAndOverlongFiles) {
  const std::string bytes = encode_archive(sample_archive());
  EXPECT_NE(message_of([&] { decode_archive(bytes.substr(0, bytes.size() - 1), "ckpt.bin"); }).find("truncated"),
            std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(bytes.substr(0, 40), "ckpt.bin"); }).find("truncated"), std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(bytes.substr(0, 10), "ckpt.bin"); }).find("magic"), std::string::npos);
  EXPECT_NE(message_of([&] { decode_archive(bytes + "x", "ckpt.bin"); }).find("1 extra bytes"), std::string::npos);
}

TEST(Archive, RejectsACorruptHeader) {
  std::string bytes = encode_archive(sample_archive());
  bytes[20] = '#';  // the header's opening brace
  EXPECT_NE(message_of([&] { decode_archive(bytes, "ckpt.bin"); }).find("ckpt.bin: header: expected a JSON header"),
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
