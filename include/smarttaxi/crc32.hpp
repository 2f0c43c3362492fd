/// @file crc32.hpp
/// CRC-32 as zlib's crc32() computes it (the reflected polynomial 0xEDB88320, initial value and
/// final XOR 0xFFFFFFFF; the check value of "123456789" is 0xCBF43926), so the checksums of
/// Smart Taxi's binary files are the ones zlib wrote before the core stopped linking zlib.
#pragma once

#include <cstdint>
#include <string_view>

namespace smarttaxi {

/// The CRC-32 of `bytes`, continuing from `crc` (the value for the bytes before; 0 to start),
/// like zlib's `crc32(crc, bytes, size)`: crc32(b, crc32(a)) == crc32(a + b).
/// Uses carry-less multiplication where the CPU has it (x86-64 PCLMULQDQ), else tables.
std::uint32_t crc32(std::string_view bytes, std::uint32_t crc = 0) noexcept;

namespace detail {
/// crc32 by the tables alone, whatever the CPU (for the tests: both give the same value).
std::uint32_t crc32_portable(std::string_view bytes, std::uint32_t crc = 0) noexcept;
}  // namespace detail

}  // namespace smarttaxi
