// The core's CRC-32 (smarttaxi/crc32.hpp) is zlib's: the standard check value, and zlib's crc32
// on random buffers of every length up to 300 and a few large ones, whole and in pieces, at
// every alignment, by the folding paths and by the tables alone, so binary files written while
// the library used zlib still read.
#include <gtest/gtest.h>

#include <zlib.h>

#include <cstdint>
#include <string>
#include <string_view>

#include "smarttaxi/crc32.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {
namespace {

std::uint32_t zlib_crc(std::string_view bytes, std::uint32_t crc = 0) {
  return static_cast<std::uint32_t>(
      ::crc32(crc, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
}

TEST(Crc32, StandardCheckValue) {
  EXPECT_EQ(crc32("123456789"), 0xCBF43926U);
  EXPECT_EQ(crc32(""), 0U);
  EXPECT_EQ(crc32(std::string_view("\0", 1)), 0xD202EF8DU);
  EXPECT_EQ(crc32("The quick brown fox jumps over the lazy dog"), 0x414FA339U);
}

TEST(Crc32, MatchesZlibOnRandomBuffers) {
  FastRng rng(20261218);
  std::string bytes;
  auto check = [&](std::size_t n) {
    bytes.resize(n);
    for (char& c : bytes) c = static_cast<char>(rng.next_u64() & 0xFF);
    ASSERT_EQ(crc32(bytes), zlib_crc(bytes)) << "length " << n;
    const std::size_t cut = n == 0 ? 0 : static_cast<std::size_t>(rng.next_u64() % n);
    const std::string_view all(bytes);
    // Continuing from the CRC of a prefix, as zlib's first argument does.
    EXPECT_EQ(crc32(all.substr(cut), crc32(all.substr(0, cut))), zlib_crc(bytes)) << "length " << n << " cut " << cut;
    EXPECT_EQ(crc32(all, 0x12345678U), zlib_crc(bytes, 0x12345678U)) << "length " << n;
    EXPECT_EQ(detail::crc32_portable(bytes), zlib_crc(bytes)) << "length " << n;
    EXPECT_EQ(detail::crc32_portable(all.substr(cut), detail::crc32_portable(all.substr(0, cut))), zlib_crc(bytes))
        << "length " << n << " cut " << cut;
  };
  for (std::size_t n = 0; n <= 300; ++n) check(n);
  for (std::size_t n : {1023U, 4096U, 27121U, 65537U, 1000003U}) check(n);
}

TEST(Crc32, MatchesZlibAtEveryAlignment) {
  FastRng rng(7);
  std::string bytes(2000, '\0');
  for (char& c : bytes) c = static_cast<char>(rng.next_u64() & 0xFF);
  const std::string_view all(bytes);
  for (std::size_t off = 0; off < 16; ++off) {
    // 255..767: the 512-bit folding path (from 256 bytes), then 64- and 16-byte blocks and single bytes.
    for (std::size_t n : {0U, 1U, 15U, 63U, 64U, 65U, 79U, 80U, 127U, 128U, 129U, 255U, 256U, 257U, 271U, 303U, 319U,
                          511U, 512U, 527U, 767U, 1000U, 1983U}) {
      const std::string_view b = all.substr(off, n);
      ASSERT_EQ(crc32(b), zlib_crc(b)) << "offset " << off << " length " << n;
      ASSERT_EQ(detail::crc32_portable(b), zlib_crc(b)) << "offset " << off << " length " << n;
      ASSERT_EQ(crc32(b, 0xFFFFFFFFU), zlib_crc(b, 0xFFFFFFFFU)) << "offset " << off << " length " << n;
    }
  }
}

}  // namespace
}  // namespace smarttaxi
