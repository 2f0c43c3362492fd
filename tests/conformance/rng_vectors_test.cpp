// NumPy test vectors: SeedSequence(seed).generate_state(4, uint64), the first raw PCG64 outputs,
// and an interleaving of Generator.random() and choice([0, 1, 2]) on fresh generators, for
// seeds from 0 to beyond 2^200.
#include <gtest/gtest.h>

#include <map>
#include <string>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/rng.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

TEST(RngVectors, SeedSequenceStateAndRawOutputs) {
  const CsvFile file(gymnasium_data("rng_pcg64_seed_vectors.csv"),
                     {"seed", "ss_u64_0", "ss_u64_1", "ss_u64_2", "ss_u64_3", "raw_0", "raw_1", "raw_2", "raw_3",
                      "raw_4", "raw_5"});
  ASSERT_EQ(file.size(), 20U);
  for (const CsvRow& r : file) {
    SCOPED_TRACE("seed " + r.str(0));
    const Seed seed = Seed::parse(r[0]);
    EXPECT_EQ(seed.to_string(), r[0]);
    const std::vector<std::uint64_t> words = seed_sequence_state(seed, 4);
    ASSERT_EQ(words.size(), 4U);
    for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(words[i], parse_hex_u64(r[1 + i])) << "ss_u64_" << i;
    Pcg64 rng(seed);
    for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(rng.next_u64(), parse_hex_u64(r[5 + i])) << "raw_" << i;
  }
}

TEST(RngVectors, RandomAndChoiceCallSequence) {
  const CsvFile file(gymnasium_data("rng_call_sequence.csv"), {"seed", "i", "call", "value"});
  ASSERT_EQ(file.size(), 320U);
  std::map<std::string, Pcg64> gens;
  std::map<std::string, long long> next_index;
  int randoms = 0, choices = 0;
  for (const CsvRow& r : file) {
    SCOPED_TRACE("line " + std::to_string(r.line_no) + ": " + std::string(r.line));
    const std::string seed = r.str(0);
    auto it = gens.find(seed);
    if (it == gens.end()) it = gens.emplace(seed, Pcg64(Seed::parse(seed))).first;
    ASSERT_EQ(r.integer(1), next_index[seed]++) << "calls are numbered from 0 per seed";
    Pcg64& rng = it->second;
    if (r[2] == "random") {
      const double u = rng.random();
      EXPECT_EQ(python_float_repr(u), r[3]);
      EXPECT_EQ(u, r.number(3));
      ++randoms;
    } else {
      ASSERT_EQ(r[2], "choice3");
      EXPECT_EQ(static_cast<long long>(rng.integers_u32(3)), r.integer(3));
      ++choices;
    }
  }
  EXPECT_EQ(gens.size(), 20U);
  EXPECT_EQ(randoms, 160);
  EXPECT_EQ(choices, 160);
}

}  // namespace
// A negative seed is refused in C++ as NumPy's SeedSequence refuses it (and Seed::parse): an int
// -1 converted to 2^64 - 1 and seeded with it silently.
TEST(RngVectors, ANegativeSeedIsAnError) {
  EXPECT_THROW(Seed(-1), Error);
  EXPECT_THROW(Seed(static_cast<short>(-3)), Error);
  EXPECT_EQ(Seed(5), Seed(std::uint64_t{5}));
  EXPECT_EQ(Seed(0).to_string(), "0");
  EXPECT_EQ(Seed(~std::uint64_t{0}).to_string(), "18446744073709551615");  // unsigned: as it is
  TaxiEnv env;
  EXPECT_THROW(env.reset(-1), Error);
}

}  // namespace smarttaxi::test
