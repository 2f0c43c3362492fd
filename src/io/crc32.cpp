// CRC-32 (zlib's): carry-less multiplication folding (PCLMULQDQ) on x86-64 CPUs that have it,
// about 0.1 cycle per byte (from 256 bytes on four times the lanes where AVX-512 has
// VPCLMULQDQ: a 29 KB checkpoint in 0.5 instead of 2.0 microseconds on the 2-core VM, 100,000
// crc32 calls in a loop), else slicing-by-8 tables, about 1 cycle per byte; all give the
// bytes' CRC exactly as the one-table loop (and zlib) does. A checkpoint is about 29 KB and is
// written every 100 episodes, so its checksum is part of the cost of every run.
#include "smarttaxi/crc32.hpp"

#include <array>
#include <bit>
#include <cstring>

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define SMARTTAXI_CRC32_CLMUL 1
#include <immintrin.h>
#endif

namespace smarttaxi {

namespace {

// kTables[0][n] is the CRC of the byte n alone (no initial value or final XOR); kTables[k][n]
// is that of n followed by k zero bytes, for the slicing-by-8 loop.
using Tables = std::array<std::array<std::uint32_t, 256>, 8>;

constexpr Tables make_tables() {
  Tables t{};
  for (std::uint32_t n = 0; n < 256; ++n) {
    std::uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1U) ? 0xEDB88320U ^ (c >> 1) : c >> 1;
    t[0][n] = c;
  }
  for (std::size_t k = 1; k < 8; ++k) {
    for (std::uint32_t n = 0; n < 256; ++n) t[k][n] = t[0][t[k - 1][n] & 0xFFU] ^ (t[k - 1][n] >> 8);
  }
  return t;
}

constexpr Tables kTables = make_tables();

// The running (inverted) CRC `c` continued over `n` bytes at `p`.
std::uint32_t crc_tables(const unsigned char* p, std::size_t n, std::uint32_t c) noexcept {
  for (; n > 0 && (reinterpret_cast<std::uintptr_t>(p) & 7U) != 0; --n) c = kTables[0][(c ^ *p++) & 0xFFU] ^ (c >> 8);
  for (; n >= 8; n -= 8, p += 8) {
    std::uint32_t lo = 0, hi = 0;
    std::memcpy(&lo, p, 4);
    std::memcpy(&hi, p + 4, 4);
    if constexpr (std::endian::native == std::endian::big) {
      lo = __builtin_bswap32(lo);
      hi = __builtin_bswap32(hi);
    }
    lo ^= c;
    c = kTables[7][lo & 0xFFU] ^ kTables[6][(lo >> 8) & 0xFFU] ^ kTables[5][(lo >> 16) & 0xFFU] ^ kTables[4][lo >> 24] ^
        kTables[3][hi & 0xFFU] ^ kTables[2][(hi >> 8) & 0xFFU] ^ kTables[1][(hi >> 16) & 0xFFU] ^ kTables[0][hi >> 24];
  }
  for (; n > 0; --n) c = kTables[0][(c ^ *p++) & 0xFFU] ^ (c >> 8);
  return c;
}

#ifdef SMARTTAXI_CRC32_CLMUL

#define SMARTTAXI_CLMUL __attribute__((target("pclmul,sse4.1")))

SMARTTAXI_CLMUL inline __m128i load(const unsigned char* q) {
  return _mm_loadu_si128(reinterpret_cast<const __m128i*>(q));
}

// x folded over 128 bits by the constants k and added to `next`.
SMARTTAXI_CLMUL inline __m128i fold(__m128i x, __m128i k, __m128i next) {
  const __m128i lo = _mm_clmulepi64_si128(x, k, 0x00);
  return _mm_xor_si128(_mm_xor_si128(_mm_clmulepi64_si128(x, k, 0x11), next), lo);
}

// The four lanes (x1..x4: the folded CRC state of the bytes so far, 64 bytes wide) folded on
// over `n` bytes at `p` (a multiple of 16), then reduced to the running CRC.
SMARTTAXI_CLMUL std::uint32_t crc_clmul_finish(__m128i x1, __m128i x2, __m128i x3, __m128i x4, const unsigned char* p,
                                               std::size_t n) noexcept {
  const __m128i k1k2 = _mm_set_epi64x(0x01c6e41596LL, 0x0154442bd4LL);
  const __m128i k3k4 = _mm_set_epi64x(0x00ccaa009eLL, 0x01751997d0LL);
  const __m128i k5k0 = _mm_set_epi64x(0, 0x0163cd6124LL);
  const __m128i poly = _mm_set_epi64x(0x01f7011641LL, 0x01db710641LL);
  while (n >= 64) {
    x1 = fold(x1, k1k2, load(p));
    x2 = fold(x2, k1k2, load(p + 16));
    x3 = fold(x3, k1k2, load(p + 32));
    x4 = fold(x4, k1k2, load(p + 48));
    p += 64;
    n -= 64;
  }
  // Four lanes into one, then the 16-byte blocks left.
  x1 = fold(x1, k3k4, x2);
  x1 = fold(x1, k3k4, x3);
  x1 = fold(x1, k3k4, x4);
  for (; n >= 16; n -= 16, p += 16) x1 = fold(x1, k3k4, load(p));
  // 128 bits to 64, then to 32 (Barrett).
  const __m128i mask32 = _mm_setr_epi32(~0, 0, ~0, 0);
  x2 = _mm_clmulepi64_si128(x1, k3k4, 0x10);
  x1 = _mm_xor_si128(_mm_srli_si128(x1, 8), x2);
  x2 = _mm_srli_si128(x1, 4);
  x1 = _mm_xor_si128(_mm_clmulepi64_si128(_mm_and_si128(x1, mask32), k5k0, 0x00), x2);
  x2 = _mm_clmulepi64_si128(_mm_and_si128(x1, mask32), poly, 0x10);
  x2 = _mm_clmulepi64_si128(_mm_and_si128(x2, mask32), poly, 0x00);
  x1 = _mm_xor_si128(x1, x2);
  return static_cast<std::uint32_t>(_mm_extract_epi32(x1, 1));
}

// The running (inverted) CRC `c` continued over `n` bytes at `p`, n >= 64 and a multiple of 16:
// four 128-bit lanes folded 64 bytes at a time, then into one lane, then Barrett-reduced to 32
// bits (Gopal et al., "Fast CRC Computation for Generic Polynomials Using PCLMULQDQ", Intel
// 2009; the bit-reflected constants of zlib's and Linux's crc32 folding code).
SMARTTAXI_CLMUL std::uint32_t crc_clmul(const unsigned char* p, std::size_t n, std::uint32_t c) noexcept {
  const __m128i x1 = _mm_xor_si128(load(p), _mm_cvtsi32_si128(static_cast<int>(c)));
  return crc_clmul_finish(x1, load(p + 16), load(p + 32), load(p + 48), p + 64, n - 64);
}

// The same with n >= 256: sixteen lanes in four 512-bit registers (VPCLMULQDQ) folded 256 bytes
// at a time, then the four registers into one (64 bytes apart, crc_clmul's constants): the
// four lanes crc_clmul would hold there, which it folds on and reduces. A fold over D bits
// multiplies the lane's halves by the bit-reflected x^(D+32) and x^(D-32) mod P, shifted left
// by one (the constants of crc_clmul are those of D = 512); here D = 2048.
#define SMARTTAXI_VCLMUL __attribute__((target("avx512f,vpclmulqdq,pclmul,sse4.1")))

SMARTTAXI_VCLMUL inline __m512i load512(const unsigned char* q) { return _mm512_loadu_si512(q); }

SMARTTAXI_VCLMUL inline __m512i fold512(__m512i x, __m512i k, __m512i next) {
  // x.hi * k.hi ^ x.lo * k.lo ^ next, in each 128-bit lane.
  return _mm512_ternarylogic_epi64(_mm512_clmulepi64_epi128(x, k, 0x11), _mm512_clmulepi64_epi128(x, k, 0x00), next,
                                   0x96);
}

SMARTTAXI_VCLMUL std::uint32_t crc_vclmul(const unsigned char* p, std::size_t n, std::uint32_t c) noexcept {
  const __m512i k2048 = _mm512_set_epi64(0x01322d1430LL, 0x011542778aLL, 0x01322d1430LL, 0x011542778aLL,
                                         0x01322d1430LL, 0x011542778aLL, 0x01322d1430LL, 0x011542778aLL);
  const __m512i k512 = _mm512_set_epi64(0x01c6e41596LL, 0x0154442bd4LL, 0x01c6e41596LL, 0x0154442bd4LL,
                                        0x01c6e41596LL, 0x0154442bd4LL, 0x01c6e41596LL, 0x0154442bd4LL);
  __m512i a0 = _mm512_xor_si512(load512(p), _mm512_zextsi128_si512(_mm_cvtsi32_si128(static_cast<int>(c))));
  __m512i a1 = load512(p + 64);
  __m512i a2 = load512(p + 128);
  __m512i a3 = load512(p + 192);
  p += 256;
  n -= 256;
  while (n >= 256) {
    a0 = fold512(a0, k2048, load512(p));
    a1 = fold512(a1, k2048, load512(p + 64));
    a2 = fold512(a2, k2048, load512(p + 128));
    a3 = fold512(a3, k2048, load512(p + 192));
    p += 256;
    n -= 256;
  }
  a0 = fold512(a0, k512, a1);
  a0 = fold512(a0, k512, a2);
  a0 = fold512(a0, k512, a3);
  alignas(64) unsigned char lanes[64];
  _mm512_store_si512(lanes, a0);
  return crc_clmul_finish(load(lanes), load(lanes + 16), load(lanes + 32), load(lanes + 48), p, n);
}

#undef SMARTTAXI_VCLMUL

#undef SMARTTAXI_CLMUL

bool have_clmul() noexcept {
  static const bool yes = __builtin_cpu_supports("pclmul") && __builtin_cpu_supports("sse4.1");
  return yes;
}

bool have_vclmul() noexcept {
  static const bool yes = have_clmul() && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("vpclmulqdq");
  return yes;
}

#endif

}  // namespace

std::uint32_t crc32(std::string_view bytes, std::uint32_t crc) noexcept {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  std::size_t n = bytes.size();
  std::uint32_t c = crc ^ 0xFFFFFFFFU;
#ifdef SMARTTAXI_CRC32_CLMUL
  if (n >= 64 && have_clmul()) {
    const std::size_t blocks = n & ~std::size_t{15};
    c = blocks >= 256 && have_vclmul() ? crc_vclmul(p, blocks, c) : crc_clmul(p, blocks, c);
    p += blocks;
    n -= blocks;
  }
#endif
  return crc_tables(p, n, c) ^ 0xFFFFFFFFU;
}

namespace detail {

std::uint32_t crc32_portable(std::string_view bytes, std::uint32_t crc) noexcept {
  return crc_tables(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), crc ^ 0xFFFFFFFFU) ^
         0xFFFFFFFFU;
}

}  // namespace detail

}  // namespace smarttaxi
