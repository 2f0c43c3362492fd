// The flat table and Gymnasium's categorical_sample rule (first running sum > u, else 0).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "smarttaxi/error.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {
namespace {

TEST(SampleCumulative, FirstRunningSumStrictlyGreaterThanU) {
  const std::vector<double> cum = {0.25, 0.5, 0.9};
  EXPECT_EQ(sample_cumulative(cum, 0.0), 0U);
  EXPECT_EQ(sample_cumulative(cum, 0.2499), 0U);
  EXPECT_EQ(sample_cumulative(cum, 0.25), 1U);  // equal is not greater
  EXPECT_EQ(sample_cumulative(cum, 0.5), 2U);
  EXPECT_EQ(sample_cumulative(cum, 0.8999), 2U);
}

TEST(SampleCumulative, FallsBackToIndexZeroWhenUIsAtOrAboveTheLastSum) {
  const std::vector<double> cum = {0.25, 0.5, 0.9};
  EXPECT_EQ(sample_cumulative(cum, 0.9), 0U);
  EXPECT_EQ(sample_cumulative(cum, 0.95), 0U);
  EXPECT_EQ(sample_cumulative(cum, 0.9999999999999999), 0U);
  // Taxi's initial distribution sums to 0.9999999999999961: a draw at or above gives state 0,
  // a draw just below gives the last start state (494: taxi (4,4), passenger at B, dest Y).
  const TaxiModel m(TaxiConfig{});
  const std::vector<double>& init = m.mdp().initial_cum;
  const double last = init.back();
  ASSERT_EQ(last, 0.9999999999999961);
  EXPECT_EQ(sample_cumulative(init, last), 0U);
  EXPECT_EQ(sample_cumulative(init, 0.9999999999999999), 0U);
  EXPECT_EQ(sample_cumulative(init, std::nextafter(last, 0.0)), 494U);
  EXPECT_EQ(m.encode({4, 4, 3, 2}), 494U);
  EXPECT_EQ(sample_cumulative(init, 0.0), 1U);  // state 0 has probability 0; state 1 is first
}

TEST(SampleCumulative, BucketIndexGivesTheBinarySearchAnswerForEveryDraw) {
  // The indexed answer must agree with the binary search for every draw u = m·2^-53: random
  // draws, every bucket edge and its neighbours, the running sums themselves and the draws just
  // below and above them, and the fallback above the last sum. Taxi's table (zero-probability
  // runs, sum below 1), a skewed table with several sums inside one bucket (the scan) and empty
  // buckets, and one whose sums are far apart (few buckets).
  const TaxiModel m(TaxiConfig{});
  std::vector<double> skewed;
  double run = 0;
  for (int i = 0; i < 40; ++i) {
    run += i < 30 ? 1e-5 : (1.0 - 3e-4) / 10;
    skewed.push_back(run);
  }
  const std::vector<double> halves{0.0, 0.5, 0.5, 1.0};
  constexpr std::uint64_t kEnd = std::uint64_t{1} << 53;
  for (const std::vector<double>* cum :
       std::vector<const std::vector<double>*>{&m.mdp().initial_cum, &skewed, &halves}) {
    const CumulativeIndex index(*cum);
    std::vector<std::uint64_t> ms;
    const auto around = [&](double u) {
      // The draws next to u (u·2^53 is exact): floor − 1, floor, floor + 1, ceil.
      const double x = std::ldexp(u, 53);
      const auto f = static_cast<std::uint64_t>(std::floor(x));
      for (std::uint64_t d : {f - 1, f, f + 1, static_cast<std::uint64_t>(std::ceil(x))}) {
        if (d < kEnd) ms.push_back(d);
      }
    };
    for (std::uint32_t b = 0; b <= (1U << index.bits()); ++b) around(std::ldexp(static_cast<double>(b), -index.bits()));
    for (double c : *cum) around(c);
    Pcg64 rng(Seed(3));
    for (int i = 0; i < 100000; ++i) ms.push_back(rng.random53());
    ms.push_back(kEnd - 1);
    for (std::uint64_t d : ms) {
      const double u = static_cast<double>(d) * 0x1p-53;
      ASSERT_EQ(index.sample53(*cum, d), sample_cumulative(*cum, u)) << d;
    }
  }
  // Taxi's 300 equal starts: buckets narrower than 1/300 (one change point each at most).
  EXPECT_EQ(CumulativeIndex(m.mdp().initial_cum).bits(), 9);
  EXPECT_EQ(CumulativeIndex(skewed).bits(), 12);  // sums 1e-5 apart: the cap, with scans
  EXPECT_EQ(CumulativeIndex(halves).bits(), 1);
  EXPECT_EQ(m.mdp().initial_index, CumulativeIndex(m.mdp().initial_cum));
}

TEST(SampleOutcome, SameRuleOverOutcomes) {
  MdpBuilder b(2, 1);
  b.next_pair();
  b.add(0.8, 0, -1, false);
  b.add(0.1, 1, -1, false);
  b.add(0.1, 1, -1, false);
  b.next_pair();
  b.add(1.0, 1, 0, true);
  const TabularMdp m = b.finish({0.5, 0.5});
  const auto outs = m.at(0, 0);
  ASSERT_EQ(outs.size(), 3U);
  EXPECT_EQ(outs[0].cum, 0.8);
  EXPECT_EQ(outs[1].cum, 0.8 + 0.1);
  EXPECT_EQ(outs[2].cum, 0.8 + 0.1 + 0.1);
  EXPECT_EQ(sample_outcome(outs.data(), 3, 0.0), 0U);
  EXPECT_EQ(sample_outcome(outs.data(), 3, 0.8), 1U);
  EXPECT_EQ(sample_outcome(outs.data(), 3, 0.85), 1U);
  EXPECT_EQ(sample_outcome(outs.data(), 3, 0.9), 2U);
  EXPECT_EQ(sample_outcome(outs.data(), 3, 0.99), 2U);
  EXPECT_EQ(sample_outcome(outs.data(), 3, 1.0), 0U);  // no sum > u: index 0
  EXPECT_EQ(m.at(1, 0).size(), 1U);
  EXPECT_EQ(m.initial_cum, (std::vector<double>{0.5, 1.0}));
  EXPECT_EQ(m.start_states(), (std::vector<std::uint32_t>{0, 1}));
}

TEST(MdpBuilder, ProbabilityOutsideUnitIntervalIsAnError) {
  for (double p : {-0.5, 1.5, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    MdpBuilder b(1, 1);
    b.next_pair();
    EXPECT_THROW(b.add(p, 0, 0, false), Error) << p;
  }
}

}  // namespace
}  // namespace smarttaxi
