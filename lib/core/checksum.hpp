#pragma once
/// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), the checksum of cpo's binary files:
/// any single flipped bit, and any burst of up to 32 bits, changes it.
#include <cstdint>
#include <string_view>

namespace cpo {

/// The CRC-32C of `bytes`, continuing from `crc` (the value of the bytes before; 0 to start).
/// crc32c("123456789") == 0xE3069283.
std::uint32_t crc32c(std::string_view bytes, std::uint32_t crc = 0);

}  // namespace cpo
