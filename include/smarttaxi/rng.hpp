/// @file rng.hpp
/// Random number generators.
///
/// * `Pcg64` is bit-exact with NumPy's `Generator(PCG64(SeedSequence(seed)))` for every call
///   Gymnasium's Taxi makes: `random()` and `choice()` of a small list through NumPy's buffered
///   32-bit Lemire path (NumPy 1.24, `numpy/random/_pcg64.pyx`, `distributions.c`).
/// * `FastRng` (SplitMix64) is the agents' own generator: not
///   NumPy-compatible, much cheaper, and independent of the env's stream.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace smarttaxi {

/// A non-negative integer seed of any size, as NumPy's SeedSequence sees it: little-endian
/// 32-bit words (0 is one word, 0).
class Seed {
 public:
  Seed() : words_{0} {}
  Seed(std::uint64_t value);  // NOLINT(google-explicit-constructor): a seed is a number
  /// A signed number: throws smarttaxi::Error if it is negative (as NumPy's SeedSequence does;
  /// converted to unsigned, env.reset(-1) seeded with 2^64 - 1).
  template <class T>
    requires std::is_integral_v<T> && std::is_signed_v<T>
  Seed(T value)  // NOLINT(google-explicit-constructor)
      : Seed(checked_unsigned(static_cast<long long>(value))) {}
  /// Parses a decimal seed of any size. Throws smarttaxi::Error for a negative or malformed seed.
  static Seed parse(std::string_view text);
  /// 128 bits from the OS's entropy, as NumPy's SeedSequence(None) takes (Gymnasium's generator
  /// when an env's reset() or np_random comes before any seed).
  static Seed from_entropy();
  const std::vector<std::uint32_t>& words() const { return words_; }
  /// Decimal form.
  std::string to_string() const;
  bool operator==(const Seed&) const = default;

 private:
  static std::uint64_t checked_unsigned(long long value);
  std::vector<std::uint32_t> words_;
};

/// NumPy's `SeedSequence(seed).generate_state(n, uint64)` (no spawn key, pool size 4).
std::vector<std::uint64_t> seed_sequence_state(const Seed& seed, std::size_t n_words64);

namespace detail {
__extension__ using pcg_u128 = unsigned __int128;
inline constexpr pcg_u128 kPcgMultiplier =
    (static_cast<pcg_u128>(0x2360ED051FC65DA4ULL) << 64) | 0x4385DF649FCCF645ULL;
/// Jump-ahead coefficients of PCG64's LCG: n advances take s to mult·s + sum·inc, with
/// mult = M^n and sum = M^0 + ... + M^(n−1) (mod 2^128).
struct PcgJump {
  pcg_u128 mult;
  pcg_u128 sum;
};
inline constexpr std::size_t kPcgJumpTable = 256;
constexpr std::array<PcgJump, kPcgJumpTable> make_pcg_jumps() {
  std::array<PcgJump, kPcgJumpTable> t{};
  t[0] = {1, 0};
  for (std::size_t n = 1; n < kPcgJumpTable; ++n) {
    t[n] = {t[n - 1].mult * kPcgMultiplier, t[n - 1].sum * kPcgMultiplier + 1};
  }
  return t;
}
/// One entry for each n below kPcgJumpTable.
inline constexpr std::array<PcgJump, kPcgJumpTable> kPcgJumps = make_pcg_jumps();
}  // namespace detail

/// NumPy's PCG64 bit generator plus the `Generator` methods Taxi needs.
class Pcg64 {
 public:
  __extension__ using u128 = unsigned __int128;
  /// State 0, as a placeholder; seed before use.
  Pcg64() = default;
  /// `Generator(PCG64(SeedSequence(seed)))`.
  explicit Pcg64(const Seed& seed);
  /// PCG64 with an explicit 128-bit state and increment (as NumPy's `state` dict).
  Pcg64(u128 state, u128 inc) : state_(state), inc_(inc) {}

  /// Next 64-bit output (advance, then XSL-RR).
  std::uint64_t next_u64() {
    if (skipped_ != 0) {
      advance_skipped();  // the owed advances and this one, in one jump
    } else {
      state_ = state_ * kMultiplier + inc_;
    }
    const auto hi = static_cast<std::uint64_t>(state_ >> 64);
    const auto lo = static_cast<std::uint64_t>(state_);
    const unsigned rot = static_cast<unsigned>(state_ >> 122);
    const std::uint64_t x = hi ^ lo;
    return (x >> rot) | (x << ((64U - rot) & 63U));
  }
  /// Buffered 32-bit output: low half of a fresh 64-bit word, then its stored high half.
  std::uint32_t next_u32() {
    if (has_u32_) {
      has_u32_ = false;
      return buffered_u32_;
    }
    const std::uint64_t v = next_u64();
    has_u32_ = true;
    buffered_u32_ = static_cast<std::uint32_t>(v >> 32);
    return static_cast<std::uint32_t>(v);
  }
  /// `Generator.random()`: a double in [0, 1) with 53 random bits.
  double random() { return static_cast<double>(random53()) * 0x1.0p-53; }
  /// The 53 bits of `random()`: random() = random53()·2⁻⁵³, the same draw.
  std::uint64_t random53() { return next_u64() >> 11; }
  /// `Generator.integers(0, n)` for 1 <= n <= 2^32 through the buffered 32-bit Lemire method,
  /// which is what `Generator.choice(list_of_n)` draws.
  std::uint32_t integers_u32(std::uint32_t n);

  /// Skips one 64-bit output (one `random()` whose value is not needed) without computing it:
  /// the skipped advances are applied together, by jumping ahead, before the next draw or state
  /// read, so the stream is exactly the one of drawing. The env calls this for the draw
  /// Gymnasium makes on a step with a single outcome (every step of the deterministic table).
  void skip() { ++skipped_; }
  /// Skips n outputs at once (n `skip()` calls).
  void skip(std::uint64_t n) { skipped_ += n; }

  /// Raw state, for checkpoints.
  struct State {
    u128 state = 0;
    u128 inc = 0;
    bool has_u32 = false;
    std::uint32_t buffered_u32 = 0;
    bool operator==(const State&) const = default;
  };
  State get_state() const { return {jumped(state_, skipped_), inc_, has_u32_, buffered_u32_}; }
  void set_state(const State& s) {
    skipped_ = 0;
    state_ = s.state;
    inc_ = s.inc;
    has_u32_ = s.has_u32;
    buffered_u32_ = s.buffered_u32;
  }

  static constexpr u128 kMultiplier = detail::kPcgMultiplier;

 private:
  /// The state after n more advances (table steps of at most kPcgJumpTable − 1).
  u128 jumped(u128 s, std::uint64_t n) const {
    constexpr std::size_t kLast = detail::kPcgJumpTable - 1;
    for (; n > kLast; n -= kLast) s = detail::kPcgJumps[kLast].mult * s + detail::kPcgJumps[kLast].sum * inc_;
    const detail::PcgJump& j = detail::kPcgJumps[n];
    return j.mult * s + j.sum * inc_;
  }
  /// The owed advances, then one more.
  void advance_skipped() {
    state_ = jumped(state_, skipped_ + 1);
    skipped_ = 0;
  }

  u128 state_ = 0;
  u128 inc_ = 1;
  std::uint64_t skipped_ = 0;  ///< advances owed (skip), applied before the state is used
  bool has_u32_ = false;
  std::uint32_t buffered_u32_ = 0;
};

class ByteWriter;
class ByteReader;
/// Writes a Pcg64 state to a checkpoint payload (fixed layout, no padding).
void save_pcg64(ByteWriter& w, const Pcg64::State& s);
/// Reads what save_pcg64 wrote.
Pcg64::State load_pcg64(ByteReader& r);

/// SplitMix64's increment γ: the state after k draws is the state plus k·γ.
inline constexpr std::uint64_t kSplitMixGamma = 0x9E3779B97F4A7C15ULL;

/// SplitMix64's output for the state z (after its increment).
inline std::uint64_t splitmix64_mix(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/// SplitMix64 step (used to expand one 64-bit seed into generator state).
inline std::uint64_t splitmix64(std::uint64_t& x) { return splitmix64_mix(x += kSplitMixGamma); }

/// SplitMix64 (Steele, Lea & Flood 2014; Java's SplittableRandom): the agents' fast generator.
/// One 64-bit word of state, so a draw is one load, one store and a few multiplies in the
/// training loop (xoshiro256++, used before, loads and stores four words a draw).
/// Period 2⁶⁴, passes BigCrush; deterministic for a seed.
class FastRng {
 public:
  explicit FastRng(std::uint64_t seed = 0) { seed_with(seed); }
  void seed_with(std::uint64_t seed) { s_[0] = seed; }
  std::uint64_t next_u64() { return splitmix64(s_[0]); }
  /// Uniform double in [0, 1).
  double uniform() { return static_cast<double>(next_u64() >> 11) * 0x1.0p-53; }
  /// Uniform integer in [0, n), n >= 1 (Lemire's multiply-shift; bias below 2^-32 for small n).
  std::uint32_t below(std::uint32_t n) { return below_of(next_u64(), n); }
  /// What `below(n)` gives for the draw x (for a loop that took its draws with `fill`).
  static std::uint32_t below_of(std::uint64_t x, std::uint32_t n) {
    return static_cast<std::uint32_t>(((x >> 32) * static_cast<std::uint64_t>(n)) >> 32);
  }
  /// The next n draws into out (the same as n `next_u64()` calls, and the same state after):
  /// SplitMix64's state after k draws is the state plus k·γ, so the draws are independent
  /// lanes, eight at a time where the CPU has AVX-512 (else one by one). A loop that takes many
  /// draws, as Dyna-Q's planning does, then reads each with one load.
  void fill(std::uint64_t* out, std::size_t n);
  using State = std::array<std::uint64_t, 1>;
  const State& get_state() const { return s_; }
  void set_state(const State& s) { s_ = s; }

 private:
  State s_{};
};

/// A FastRng's stream with each draw computed one draw ahead, for a loop that branches on a
/// draw (the training loop's exploration coin): the value the branch compares is ready when it
/// is reached, so a misprediction is found at once instead of after the mixing's multiplies.
/// The same draws as the FastRng it was made from; `get_state()` is that generator's state after
/// them (the draw computed ahead is not taken).
class FastRngAhead {
 public:
  explicit FastRngAhead(const FastRng& rng)
      : state_(rng.get_state()[0]), ahead_(splitmix64_mix(state_ + kSplitMixGamma)) {}
  std::uint64_t next_u64() {
    const std::uint64_t x = ahead_;
    state_ += kSplitMixGamma;
    ahead_ = splitmix64_mix(state_ + kSplitMixGamma);
    return x;
  }
  /// FastRng::below.
  std::uint32_t below(std::uint32_t n) { return FastRng::below_of(next_u64(), n); }
  FastRng::State get_state() const { return {state_}; }

 private:
  std::uint64_t state_;
  std::uint64_t ahead_;
};

}  // namespace smarttaxi
