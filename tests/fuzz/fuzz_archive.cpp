// Tensor archive reader (checkpoints): the bytes as they are (the checksum must catch almost
// everything), then with a correct CRC-32C appended, so the fuzzer reaches the header and tensor
// parsing behind the checksum.
#include <string>

#include "fuzz_target.hpp"
#include "core/checksum.hpp"
#include "nn/archive.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes = cpo::fuzz::as_text(data, size);
  cpo::fuzz::run_one([&] { cpo::nn::decode_archive(bytes, "fuzz.bin"); });
  return cpo::fuzz::run_one([&] {
    std::string sealed(bytes);
    const std::uint32_t crc = cpo::crc32c(sealed);
    for (int k = 0; k < 4; ++k) sealed.push_back(static_cast<char>((crc >> (8 * k)) & 0xFF));
    const cpo::nn::TensorArchive archive = cpo::nn::decode_archive(sealed, "fuzz.bin");
    (void)cpo::nn::encode_archive(archive);
  });
}
