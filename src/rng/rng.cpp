// NumPy-exact SeedSequence and PCG64 (numpy/random/bit_generator.pyx, _pcg64.pyx,
// src/distributions/distributions.c of NumPy 1.24).
#include "smarttaxi/rng.hpp"

#include <algorithm>
#include <random>

#include <fmt/format.h>

#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

std::uint64_t Seed::checked_unsigned(long long value) {
  if (value < 0) throw Error(fmt::format("seed {} is negative: seeds are integers >= 0", value));
  return static_cast<std::uint64_t>(value);
}

Seed::Seed(std::uint64_t value) {
  words_.push_back(static_cast<std::uint32_t>(value));
  if (value >> 32) words_.push_back(static_cast<std::uint32_t>(value >> 32));
}

Seed Seed::from_entropy() {
  std::random_device rd;
  Seed s;
  s.words_ = {rd(), rd(), rd(), rd()};
  return s;
}

Seed Seed::parse(std::string_view text) {
  // The text as an error shows it: at most 40 bytes of it (a line of a megabyte was echoed whole).
  const std::string shown = text.size() <= 40 ? std::string(text) : fmt::format("{}... ({} bytes)", text.substr(0, 40), text.size());
  if (text.empty()) throw Error("seed is empty: expected a non-negative integer");
  if (text.size() > 4096) throw Error(fmt::format("seed '{}' is too long (more than 4096 digits)", shown));
  if (text.front() == '-') throw Error(fmt::format("seed '{}' is negative: seeds are integers >= 0", shown));
  Seed seed;
  seed.words_.assign(1, 0);
  for (char ch : text) {
    if (ch < '0' || ch > '9') {
      throw Error(fmt::format("seed {:?} is not a non-negative decimal integer", shown));
    }
    // words = words * 10 + digit, little-endian base 2^32.
    std::uint64_t carry = static_cast<std::uint64_t>(ch - '0');
    for (auto& w : seed.words_) {
      const std::uint64_t v = static_cast<std::uint64_t>(w) * 10U + carry;
      w = static_cast<std::uint32_t>(v);
      carry = v >> 32;
    }
    if (carry) seed.words_.push_back(static_cast<std::uint32_t>(carry));
  }
  return seed;
}

std::string Seed::to_string() const {
  std::vector<std::uint32_t> w = words_;
  std::string digits;
  auto is_zero = [&] { return std::all_of(w.begin(), w.end(), [](std::uint32_t x) { return x == 0; }); };
  if (is_zero()) return "0";
  while (!is_zero()) {
    std::uint64_t rem = 0;
    for (auto it = w.rbegin(); it != w.rend(); ++it) {
      const std::uint64_t cur = (rem << 32) | *it;
      *it = static_cast<std::uint32_t>(cur / 10U);
      rem = cur % 10U;
    }
    digits.push_back(static_cast<char>('0' + rem));
  }
  std::reverse(digits.begin(), digits.end());
  return digits;
}

namespace {

constexpr std::uint32_t kInitA = 0x43b0d7e5;
constexpr std::uint32_t kMultA = 0x931e8875;
constexpr std::uint32_t kInitB = 0x8b51f9dd;
constexpr std::uint32_t kMultB = 0x58f38ded;
constexpr std::uint32_t kMixMultL = 0xca01f9dd;
constexpr std::uint32_t kMixMultR = 0x4973f715;
constexpr unsigned kXShift = 16;
constexpr std::size_t kPoolSize = 4;

std::uint32_t hashmix(std::uint32_t value, std::uint32_t& hash_const) {
  value ^= hash_const;
  hash_const *= kMultA;
  value *= hash_const;
  value ^= value >> kXShift;
  return value;
}

std::uint32_t mix(std::uint32_t x, std::uint32_t y) {
  std::uint32_t result = kMixMultL * x - kMixMultR * y;
  result ^= result >> kXShift;
  return result;
}

}  // namespace

std::vector<std::uint64_t> seed_sequence_state(const Seed& seed, std::size_t n_words64) {
  const auto& entropy = seed.words();
  // SeedSequence.mix_entropy
  std::array<std::uint32_t, kPoolSize> pool{};
  std::uint32_t hash_const = kInitA;
  for (std::size_t i = 0; i < kPoolSize; ++i) {
    pool[i] = hashmix(i < entropy.size() ? entropy[i] : 0U, hash_const);
  }
  for (std::size_t src = 0; src < kPoolSize; ++src) {
    for (std::size_t dst = 0; dst < kPoolSize; ++dst) {
      if (src != dst) pool[dst] = mix(pool[dst], hashmix(pool[src], hash_const));
    }
  }
  for (std::size_t src = kPoolSize; src < entropy.size(); ++src) {
    for (std::size_t dst = 0; dst < kPoolSize; ++dst) {
      pool[dst] = mix(pool[dst], hashmix(entropy[src], hash_const));
    }
  }
  // SeedSequence.generate_state(n, uint64): 2n 32-bit words, paired low word first.
  std::vector<std::uint64_t> out(n_words64);
  std::uint32_t hc = kInitB;
  for (std::size_t i = 0; i < 2 * n_words64; ++i) {
    std::uint32_t v = pool[i % kPoolSize];
    v ^= hc;
    hc *= kMultB;
    v *= hc;
    v ^= v >> kXShift;
    if (i % 2 == 0) {
      out[i / 2] = v;
    } else {
      out[i / 2] |= static_cast<std::uint64_t>(v) << 32;
    }
  }
  return out;
}

Pcg64::Pcg64(const Seed& seed) {
  const auto w = seed_sequence_state(seed, 4);
  const u128 initstate = (static_cast<u128>(w[0]) << 64) | w[1];
  const u128 initseq = (static_cast<u128>(w[2]) << 64) | w[3];
  // pcg_setseq_128_srandom_r
  state_ = 0;
  inc_ = (initseq << 1) | 1U;
  state_ = state_ * kMultiplier + inc_;
  state_ += initstate;
  state_ = state_ * kMultiplier + inc_;
}

std::uint32_t Pcg64::integers_u32(std::uint32_t n) {
  SMARTTAXI_CHECK(n >= 1);
  if (n == 1) return 0;  // NumPy returns `low` without drawing when the range is empty.
  const std::uint32_t rng = n - 1;
  if (rng == 0xFFFFFFFFU) return next_u32();
  // buffered_bounded_lemire_uint32
  const std::uint64_t rng_excl = static_cast<std::uint64_t>(rng) + 1U;
  std::uint64_t m = static_cast<std::uint64_t>(next_u32()) * rng_excl;
  auto leftover = static_cast<std::uint32_t>(m);
  if (leftover < rng_excl) {
    const auto threshold = static_cast<std::uint32_t>((0xFFFFFFFFU - rng) % rng_excl);
    while (leftover < threshold) {
      m = static_cast<std::uint64_t>(next_u32()) * rng_excl;
      leftover = static_cast<std::uint32_t>(m);
    }
  }
  return static_cast<std::uint32_t>(m >> 32);
}

void save_pcg64(ByteWriter& w, const Pcg64::State& s) {
  w.put(static_cast<std::uint64_t>(s.state >> 64));
  w.put(static_cast<std::uint64_t>(s.state));
  w.put(static_cast<std::uint64_t>(s.inc >> 64));
  w.put(static_cast<std::uint64_t>(s.inc));
  w.put(static_cast<std::uint8_t>(s.has_u32));
  w.put(s.buffered_u32);
}

Pcg64::State load_pcg64(ByteReader& r) {
  Pcg64::State s;
  const auto sh = r.get<std::uint64_t>();
  const auto sl = r.get<std::uint64_t>();
  const auto ih = r.get<std::uint64_t>();
  const auto il = r.get<std::uint64_t>();
  s.state = (static_cast<Pcg64::u128>(sh) << 64) | sl;
  s.inc = (static_cast<Pcg64::u128>(ih) << 64) | il;
  s.has_u32 = r.get<std::uint8_t>() != 0;
  s.buffered_u32 = r.get<std::uint32_t>();
  return s;
}

namespace {

// Eight lanes of SplitMix64 (rng.hpp) at a time with AVX-512's 64-bit vector multiplies (vector
// extensions, compiled for that target alone and called only where the CPU has it): draws
// 1..8·n8 after state s. Integer arithmetic modulo 2^64, so the same bits as the scalar loop.
__attribute__((target("avx512f,avx512dq"))) void splitmix_lanes(std::uint64_t s, std::uint64_t* out, std::size_t n8) {
  using V = std::uint64_t __attribute__((vector_size(64)));
  V z0;
  for (std::uint32_t i = 0; i < 8; ++i) z0[i] = s + (i + 1) * kSplitMixGamma;
  for (std::size_t k = 0; k < n8; k += 8) {
    V z = z0;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    __builtin_memcpy(out + k, &z, sizeof z);
    z0 += 8 * kSplitMixGamma;
  }
}

}  // namespace

void FastRng::fill(std::uint64_t* out, std::size_t n) {
  static const bool wide = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq");
  std::size_t k = 0;
  if (wide) {
    k = n - n % 8;
    splitmix_lanes(s_[0], out, k);
    s_[0] += k * kSplitMixGamma;
  }
  for (; k < n; ++k) out[k] = next_u64();
}

}  // namespace smarttaxi
