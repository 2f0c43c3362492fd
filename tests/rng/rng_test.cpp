// Seeds of any size, NumPy's SeedSequence/PCG64 edge cases, the buffered 32-bit path and the
// agents' FastRng. (The NumPy test vectors are in tests/conformance/rng_vectors_test.cpp.)
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <vector>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {
namespace {

using Words = std::vector<std::uint32_t>;

TEST(Seed, WordsAreLittleEndian32BitLimbs) {
  EXPECT_EQ(Seed().words(), (Words{0}));
  EXPECT_EQ(Seed(0).words(), (Words{0}));
  EXPECT_EQ(Seed(4294967295ULL).words(), (Words{0xFFFFFFFFU}));
  EXPECT_EQ(Seed(4294967296ULL).words(), (Words{0, 1}));
  EXPECT_EQ(Seed(0xFFFFFFFFFFFFFFFFULL).words(), (Words{0xFFFFFFFFU, 0xFFFFFFFFU}));
  EXPECT_EQ(Seed::parse("0").words(), (Words{0}));
  EXPECT_EQ(Seed::parse("4294967295").words(), (Words{0xFFFFFFFFU}));
  EXPECT_EQ(Seed::parse("4294967296").words(), (Words{0, 1}));
  EXPECT_EQ(Seed::parse("18446744073709551616").words(), (Words{0, 0, 1}));  // 2^64
  EXPECT_EQ(Seed::parse("340282366920938463463374607431768211456").words(), (Words{0, 0, 0, 0, 1}));  // 2^128
  EXPECT_EQ(Seed::parse("340282366920938463463374607431768211457").words(), (Words{1, 0, 0, 0, 1}));
  EXPECT_EQ(Seed::parse("1606938044258990275541962092341162602522202993782792835313721").words(),
            (Words{0x3039, 0, 0, 0, 0, 0, 0x100}));  // 2^200 + 12345
  EXPECT_EQ(Seed::parse("10000000000000000000000000000000000000000").words(),
            (Words{0, 0xb9f56100U, 0x5ca4bfabU, 0x6329f1c3U, 0x1d}));  // 10^40
}

TEST(Seed, ParseAndToStringRoundTrip) {
  for (const char* text : {"0", "1", "42", "4294967295", "4294967296", "18446744073709551615", "18446744073709551616",
                           "340282366920938463463374607431768211455", "340282366920938463463374607431768211456",
                           "1606938044258990275541962092341162602522202993782792835313721"}) {
    EXPECT_EQ(Seed::parse(text).to_string(), text);
  }
  for (std::uint64_t v : {0ULL, 1ULL, 999ULL, 4294967295ULL, 4294967296ULL, 0xFFFFFFFFFFFFFFFFULL}) {
    EXPECT_EQ(Seed(v), Seed::parse(Seed(v).to_string()));
    EXPECT_EQ(Seed(v).to_string(), std::to_string(v));
  }
  // Leading zeros do not change the number (Python's int("007") == 7).
  EXPECT_EQ(Seed::parse("007"), Seed(7));
  EXPECT_EQ(Seed::parse("000"), Seed(0));
  EXPECT_EQ(Seed::parse("00004294967296"), Seed(4294967296ULL));
}

TEST(Seed, NegativeMalformedOrEmptySeedsAreErrors) {
  for (const char* bad : {"", "-1", "-0", "-18446744073709551616", "abc", "1.5", "1e3", "+5", " 5", "5 ", "0x10", "1_000",
                          "12a", "\t"}) {
    EXPECT_THROW(Seed::parse(bad), Error) << "'" << bad << "'";
  }
  EXPECT_THROW(Seed::parse(std::string(5000, '9')), Error) << "absurdly long";
  EXPECT_NO_THROW(Seed::parse(std::string(300, '9')));
}

TEST(SeedSequence, HighWordsMatterIncludingTheExtraPassAbove2To128) {
  const auto zero = seed_sequence_state(Seed(0), 4);
  std::set<std::vector<std::uint64_t>> states{zero};
  for (const char* text : {"4294967296", "18446744073709551616", "340282366920938463463374607431768211456",
                           "340282366920938463463374607431768211457", "680564733841876926926749214863536422912"}) {
    const auto st = seed_sequence_state(Seed::parse(text), 4);
    EXPECT_TRUE(states.insert(st).second) << text << " collides";
  }
  // Prefix property of generate_state: asking for more words extends the same stream.
  const auto eight = seed_sequence_state(Seed(42), 8);
  const auto four = seed_sequence_state(Seed(42), 4);
  EXPECT_TRUE(std::equal(four.begin(), four.end(), eight.begin()));
}

TEST(Pcg64, SeedEdgeCasesGiveDistinctStreams) {
  std::set<std::uint64_t> firsts;
  for (const char* text : {"0", "4294967295", "4294967296", "18446744073709551616",
                           "340282366920938463463374607431768211456", "340282366920938463463374607431768211457",
                           "1606938044258990275541962092341162602522202993782792835313721"}) {
    Pcg64 rng(Seed::parse(text));
    EXPECT_TRUE(firsts.insert(rng.next_u64()).second) << text;
    Pcg64 again(Seed::parse(text));
    Pcg64 copy = again;
    EXPECT_EQ(again.next_u64(), copy.next_u64());
  }
}

TEST(Pcg64, RandomUsesTheTop53Bits) {
  Pcg64 a(Seed(123)), b(Seed(123));
  for (int i = 0; i < 100; ++i) {
    const std::uint64_t raw = b.next_u64();
    const double u = a.random();
    EXPECT_EQ(u, static_cast<double>(raw >> 11) / 9007199254740992.0);
    EXPECT_GE(u, 0.0);
    EXPECT_LT(u, 1.0);
  }
}

TEST(Pcg64, Next32IsBufferedHalvesOfA64BitWord) {
  Pcg64 a(Seed(5)), b(Seed(5));
  for (int i = 0; i < 20; ++i) {
    const std::uint64_t w = b.next_u64();
    EXPECT_EQ(a.next_u32(), static_cast<std::uint32_t>(w));
    EXPECT_TRUE(a.get_state().has_u32);
    EXPECT_EQ(a.next_u32(), static_cast<std::uint32_t>(w >> 32));
    EXPECT_FALSE(a.get_state().has_u32);
  }
}

TEST(Pcg64, RandomNeitherUsesNorClearsTheBufferedHalf) {
  Pcg64 a(Seed(8)), b(Seed(8));
  const std::uint64_t w0 = b.next_u64();
  const std::uint64_t w1 = b.next_u64();
  EXPECT_EQ(a.next_u32(), static_cast<std::uint32_t>(w0));
  EXPECT_EQ(a.random(), static_cast<double>(w1 >> 11) * 0x1.0p-53);
  EXPECT_EQ(a.next_u32(), static_cast<std::uint32_t>(w0 >> 32));
}

TEST(Pcg64, IntegersOneDrawsNothing) {
  Pcg64 rng(Seed(77));
  rng.next_u32();  // with and without a buffered half
  for (int i = 0; i < 3; ++i) {
    const Pcg64::State before = rng.get_state();
    EXPECT_EQ(rng.integers_u32(1), 0U);
    EXPECT_EQ(rng.get_state(), before);
    rng.next_u32();
  }
}

TEST(Pcg64, IntegersIsLemireOnThe32BitStream) {
  for (std::uint32_t n : {2U, 3U, 5U, 1000U, 0x80000001U}) {
    Pcg64 rng{Seed(n)}, ref{Seed(n)};
    const auto n64 = static_cast<std::uint64_t>(n);
    const auto threshold = static_cast<std::uint32_t>((0x100000000ULL - n64) % n64);
    for (int i = 0; i < 500; ++i) {
      std::uint64_t m = static_cast<std::uint64_t>(ref.next_u32()) * n64;
      while (static_cast<std::uint32_t>(m) < threshold) m = static_cast<std::uint64_t>(ref.next_u32()) * n64;
      const std::uint32_t got = rng.integers_u32(n);
      EXPECT_EQ(got, static_cast<std::uint32_t>(m >> 32)) << "n=" << n << " i=" << i;
      EXPECT_LT(got, n);
      EXPECT_EQ(rng.get_state(), ref.get_state());
    }
  }
}

TEST(Pcg64, StateRoundTrip) {
  Pcg64 a(Seed(31));
  a.next_u32();
  Pcg64 b;
  b.set_state(a.get_state());
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(a.next_u32(), b.next_u32());
    EXPECT_EQ(a.random(), b.random());
  }
  // The (state, inc) constructor continues the same stream (no buffered half).
  const Pcg64::State st = a.get_state();
  Pcg64 e(st.state, st.inc);
  if (st.has_u32) a.next_u32();
  EXPECT_EQ(e.next_u64(), a.next_u64());
}

TEST(Pcg64, SkippedDrawsLeaveTheStreamOfDrawing) {
  // n skips then a draw is the (n+1)-th draw, across the jump table's edge (255, 256) and
  // beyond it; the state read after skips is the state after drawing.
  for (std::uint64_t n : {0ULL, 1ULL, 2ULL, 254ULL, 255ULL, 256ULL, 257ULL, 511ULL, 1000ULL, 123457ULL}) {
    Pcg64 drawn(Seed(20261216));
    Pcg64 skipped(Seed(20261216));
    for (std::uint64_t i = 0; i < n; ++i) {
      drawn.random();
      skipped.skip();
    }
    EXPECT_EQ(skipped.get_state(), drawn.get_state()) << n;
    EXPECT_EQ(skipped.next_u64(), drawn.next_u64()) << n;
    EXPECT_EQ(skipped.get_state(), drawn.get_state()) << n;
  }
}

TEST(Pcg64, SkipKeepsTheBufferedHalfAsRandomDoes) {
  Pcg64 drawn(Seed(5));
  Pcg64 skipped(Seed(5));
  EXPECT_EQ(drawn.next_u32(), skipped.next_u32());
  drawn.random();
  skipped.skip();
  EXPECT_EQ(drawn.next_u32(), skipped.next_u32());  // the stored high half
  EXPECT_EQ(drawn.next_u32(), skipped.next_u32());  // then a new word
  EXPECT_EQ(drawn.integers_u32(6), skipped.integers_u32(6));
}

TEST(Pcg64, SetStateDropsPendingSkips) {
  Pcg64 a(Seed(9));
  const Pcg64::State st = a.get_state();
  a.skip();
  a.skip();
  a.set_state(st);
  Pcg64 b(Seed(9));
  EXPECT_EQ(a.next_u64(), b.next_u64());
}

TEST(Pcg64, DeterministicStepsSkipTheirDrawAndTheEnvStreamIsUnchanged) {
  // Every step of the default table has one outcome: the env skips the draw Gymnasium makes
  // and discards. After a reset and 7 steps the generator is where 8 draws leave it.
  TaxiEnv env;
  env.reset(Seed(3));
  for (int i = 0; i < 7; ++i) env.step(i % 4);
  Pcg64 ref(Seed(3));
  for (int i = 0; i < 8; ++i) ref.random();
  EXPECT_EQ(env.rng().get_state(), ref.get_state());
}

TEST(Pcg64, BufferedHalfSurvivesUnseededResetAndSeededResetDiscardsIt) {
  TaxiEnv env;
  env.reset(Seed(1));
  const std::uint32_t low = env.rng().next_u32();
  ASSERT_TRUE(env.rng().get_state().has_u32);
  const Pcg64::State buffered = env.rng().get_state();
  env.reset();  // the generator continues, with its stored half
  EXPECT_TRUE(env.rng().get_state().has_u32);
  EXPECT_EQ(env.rng().get_state().buffered_u32, buffered.buffered_u32);
  Pcg64 continued = env.rng();
  EXPECT_EQ(continued.next_u32(), buffered.buffered_u32);
  env.reset(Seed(1));  // a new generator: nothing stored
  EXPECT_FALSE(env.rng().get_state().has_u32);
  Pcg64 fresh(Seed(1));
  fresh.random();  // the reset's draw
  EXPECT_EQ(env.rng().get_state(), fresh.get_state());
  // The next 32-bit draw is the low half of a new word, not the stale stored half.
  const std::uint32_t next = env.rng().next_u32();
  EXPECT_EQ(next, fresh.next_u32());
  EXPECT_NE(next, buffered.buffered_u32);
  EXPECT_NE(buffered.buffered_u32, low);  // (the two halves of the first word differ for seed 1)
}

TEST(FastRng, DeterministicPerSeedAndInRange) {
  FastRng a(1), b(1), c(2);
  bool differs = false;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t x = a.next_u64();
    EXPECT_EQ(x, b.next_u64());
    differs |= x != c.next_u64();
  }
  EXPECT_TRUE(differs);
  FastRng r(3);
  std::set<std::uint32_t> seen;
  for (int i = 0; i < 10000; ++i) {
    const double u = r.uniform();
    EXPECT_GE(u, 0.0);
    EXPECT_LT(u, 1.0);
    const std::uint32_t k = r.below(6);
    EXPECT_LT(k, 6U);
    seen.insert(k);
  }
  EXPECT_EQ(seen.size(), 6U);
  FastRng s(4);
  s.next_u64();
  FastRng t(0);
  t.set_state(s.get_state());
  EXPECT_EQ(s.next_u64(), t.next_u64());
}

// The stream computed one draw ahead is the generator's own: the same draws (64-bit and below),
// and its state after them is the generator's after the same draws (not one further).
TEST(FastRngAhead, SameDrawsAndStateAsTheGenerator) {
  for (const std::uint64_t seed : {0ULL, 7ULL, 0xFFFFFFFFFFFFFFFFULL}) {
    FastRng plain(seed);
    FastRngAhead ahead(plain);
    for (int i = 0; i < 100; ++i) {
      if (i % 3 == 0) {
        EXPECT_EQ(ahead.below(5), plain.below(5));
      } else {
        EXPECT_EQ(ahead.next_u64(), plain.next_u64());
      }
      EXPECT_EQ(ahead.get_state(), plain.get_state());
    }
    FastRng back(0);
    back.set_state(ahead.get_state());
    EXPECT_EQ(back.next_u64(), plain.next_u64());
  }
}

}  // namespace
}  // namespace smarttaxi
