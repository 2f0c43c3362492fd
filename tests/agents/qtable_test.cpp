#include "smarttaxi/agents/qtable.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "smarttaxi/agents/explore.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/schedule.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "support/csv.hpp"

namespace smarttaxi {
namespace {

TEST(QTable, ArgmaxTakesLowestIndexOnTies) {
  QTable q(1, 6);
  q(0, 2) = 3;
  q(0, 4) = 3;
  EXPECT_EQ(q.argmax(0), 2U);
  EXPECT_EQ(q.argmax(0, 0b110000), 4U);  // mask {4, 5}
  EXPECT_EQ(q.argmax(0, 0b000001), 0U);  // only action 0 allowed
  q(0, 5) = 3.5;
  EXPECT_EQ(q.argmax(0), 5U);
  EXPECT_DOUBLE_EQ(q.max(0, 0b011111), 3.0);
}

TEST(QTable, ArgmaxAllEqualIsZero) {
  QTable q(2, 6, 1.5);
  EXPECT_EQ(q.argmax(1), 0U);
  EXPECT_EQ(q.argmax(1, 0b101000), 3U);
}

TEST(QTable, RandomTieBreakPicksOnlyAmongTies) {
  QTable q(1, 6);
  q(0, 1) = 2;
  q(0, 3) = 2;
  q(0, 5) = 2;
  FastRng rng(5);
  int count[6] = {};
  for (int i = 0; i < 3000; ++i) ++count[q.argmax_random(0, 0x3F, rng)];
  EXPECT_EQ(count[0] + count[2] + count[4], 0);
  for (int a : {1, 3, 5}) EXPECT_GT(count[a], 800);
  // Action 5 masked out: only 1 and 3 tie.
  for (int i = 0; i < 50; ++i) {
    const std::uint32_t a = q.argmax_random(0, 0b001010, rng);
    EXPECT_TRUE(a == 1 || a == 3);
  }
  // A single best action: no draw at all.
  const FastRng::State before = rng.get_state();
  q(0, 3) = 9;
  EXPECT_EQ(q.argmax_random(0, 0x3F, rng), 3U);
  EXPECT_EQ(rng.get_state(), before);
}

TEST(QTable, GreedyPolicyAndHash) {
  QTable q(2, 3);
  q(0, 2) = 1;
  q(1, 1) = -1;
  EXPECT_EQ(greedy_policy(q), (Policy{2, 0}));
  EXPECT_EQ(greedy_policy(q, {0b011, 0b010}), (Policy{0, 1}));
  const std::uint64_t h = fnv1a_hash(q);
  q(1, 1) = -1.0000000000000002;
  EXPECT_NE(fnv1a_hash(q), h);
  EXPECT_EQ(fnv1a_hash(QTable(0, 1)), 0xcbf29ce484222325ULL);  // FNV offset basis: no bytes
}

TEST(Masks, NthBitAndUniform) {
  EXPECT_EQ(nth_set_bit(0b101100, 0), 2U);
  EXPECT_EQ(nth_set_bit(0b101100, 1), 3U);
  EXPECT_EQ(nth_set_bit(0b101100, 2), 5U);
  FastRng rng(1);
  for (int i = 0; i < 200; ++i) {
    const std::uint32_t a = uniform_action(0b100100, rng);
    EXPECT_TRUE(a == 2 || a == 5);
  }
}

TEST(Masks, GymAndStudyMasks) {
  const TaxiModel model(TaxiConfig{});
  const ActionMasks gym = gym_masks(model);
  const ActionMasks study = study_allowed_masks(model);
  ASSERT_EQ(gym.size(), 500U);
  // Gymnasium's info["action_mask"] of every state its recorded default-variant trajectories
  // visit (tests/data/gymnasium/trajectories.csv: "110000" is action 0 first).
  const test::CsvFile traj(test::gymnasium_data("trajectories.csv"), test::kTrajectoryHeader);
  std::size_t checked = 0;
  for (const test::CsvRow& r : traj) {
    if (r[0] != "default") continue;
    std::uint8_t want = 0;
    for (std::size_t a = 0; a < 6; ++a) want |= static_cast<std::uint8_t>((r[11][a] == '1' ? 1U : 0U) << a);
    EXPECT_EQ(gym[static_cast<std::uint32_t>(r.integer(6))], want) << r.line;
    ++checked;
  }
  EXPECT_GT(checked, 1000U);
  // Taxi on R with the passenger waiting at R, destination G: only Pickup.
  EXPECT_EQ(study[model.encode({0, 0, 0, 1})], 1U << kPickup);
  // Passenger aboard on its destination G (0,4): only Dropoff.
  EXPECT_EQ(study[model.encode({0, 4, 4, 1})], 1U << kDropoff);
  // Aboard on a wrong letter (Y): the four moves (Dropoff is not allowed by the study).
  EXPECT_EQ(study[model.encode({4, 0, 4, 1})], 0x0FU);
  EXPECT_EQ(gym[model.encode({4, 0, 4, 1})] & (1U << kDropoff), 1U << kDropoff);
  // Elsewhere: the four moves.
  EXPECT_EQ(study[model.encode({2, 2, 0, 1})], 0x0FU);
}

TEST(Masks, ResolveChecks) {
  EXPECT_EQ(resolve_masks({}, 3, 6), (ActionMasks{0x3F, 0x3F, 0x3F}));
  EXPECT_THROW(resolve_masks({1, 2}, 3, 6), Error);
  EXPECT_THROW(resolve_masks({1, 0, 2}, 3, 6), Error);
  EXPECT_THROW(resolve_masks({1, 0x40, 2}, 3, 6), Error);
}

TEST(Schedule, Values) {
  EXPECT_DOUBLE_EQ(Schedule::constant(0.3).at(1000), 0.3);
  const Schedule e = Schedule::exponential(0.1, 0.99, 0.05);
  EXPECT_DOUBLE_EQ(e.at(0), 0.1);
  EXPECT_DOUBLE_EQ(e.at(2), 0.1 * 0.99 * 0.99);
  EXPECT_DOUBLE_EQ(e.at(100), 0.05);  // 0.1 · 0.99^100 ≈ 0.0366 is below the floor
  const Schedule l = Schedule::linear(1.0, 0.2, 4);
  EXPECT_DOUBLE_EQ(l.at(0), 1.0);
  EXPECT_DOUBLE_EQ(l.at(1), 0.8);
  EXPECT_DOUBLE_EQ(l.at(2), 0.6);
  EXPECT_DOUBLE_EQ(l.at(4), 0.2);
  EXPECT_DOUBLE_EQ(l.at(40), 0.2);
}

TEST(Schedule, Validate) {
  EXPECT_NO_THROW(Schedule::exponential(0.1, 0.99).validate("epsilon", 0, 1, false));
  EXPECT_THROW(Schedule::constant(1.5).validate("epsilon", 0, 1, false), Error);
  EXPECT_THROW(Schedule::constant(0.0).validate("alpha", 0, 1, true), Error);
  EXPECT_THROW(Schedule::exponential(0.1, 0.0).validate("epsilon", 0, 1, false), Error);
  EXPECT_THROW(Schedule::exponential(0.1, 1.01).validate("epsilon", 0, 1, false), Error);
  EXPECT_THROW(Schedule::linear(0.5, 0.1, 0).validate("epsilon", 0, 1, false), Error);
  // A constant schedule's floor is unused, but out of range it is still refused.
  Schedule c = Schedule::constant(0.1);
  c.floor = 2;
  EXPECT_THROW(c.validate("epsilon", 0, 1, false), Error);
  // An exponential floor above the start would hold the value at the floor from episode 0.
  EXPECT_THROW(Schedule::exponential(0.5, 0.99, 0.7).validate("epsilon", 0, 1, false), Error);
  EXPECT_NO_THROW(Schedule::exponential(0.5, 0.99, 0.5).validate("epsilon", 0, 1, false));
  EXPECT_NO_THROW(Schedule::linear(0.1, 0.5, 10).validate("epsilon", 0, 1, false));  // linear may rise
  EXPECT_EQ(parse_schedule_kind("linear"), Schedule::Kind::linear);
  EXPECT_THROW(parse_schedule_kind("cosine"), Error);
}


TEST(Argmax, UnrolledSixMatchesTheGenericScan) {
  // Rows with ties, signed zeros and random masks: the unrolled 6-action argmax (whose
  // entries outside the mask are copies of its lowest action) and max agree with a plain
  // lowest-index scan.
  FastRng rng(7);
  const double vals[] = {-1.0, 0.0, -0.0, 2.0, 2.0, -10.0};
  for (int trial = 0; trial < 2000; ++trial) {
    double q[6];
    for (double& x : q) x = vals[rng.below(6)];
    const auto mask = static_cast<std::uint8_t>(1 + rng.below(63));
    std::uint32_t want = 99;
    for (std::uint32_t a = 0; a < 6; ++a) {
      if (((mask >> a) & 1U) != 0 && (want == 99 || q[a] > q[want])) want = a;
    }
    ASSERT_EQ(argmax_masked(q, 6, mask), want);
    const ArgmaxEntry e = argmax_masked6(q, mask);  // value and index, the tournament's
    ASSERT_EQ(e.i, want);
    ASSERT_EQ(std::signbit(e.v), std::signbit(q[want]));
    ASSERT_EQ(std::signbit(max_masked_n<6>(q, mask)), std::signbit(q[want]));
    ASSERT_EQ(max_masked_n<6>(q, mask), q[want]);
  }
}

TEST(EpsilonGreedy, IntegerCoinEqualsUniformCompare) {
  // The precomputed threshold gives exactly `uniform() < ε` for the same draw, at the edges too.
  for (double eps : {0.0, 1e-300, 0.1, 0.5, 0.3333333333333333, 0.999999999, 1.0}) {
    EpsilonGreedy p;
    p.set_epsilon(eps);
    FastRng a(11);
    FastRng b(11);
    for (int i = 0; i < 20000; ++i) ASSERT_EQ(p.explores(a), b.uniform() < eps) << eps;
  }
  // Draws on the boundary: k·2^-53 < ε with ε = 3·2^-53 holds for k = 2, not for k = 3.
  EXPECT_EQ(EpsilonGreedy::coin_threshold(0x3p-53), 3U);
  EXPECT_EQ(EpsilonGreedy::coin_threshold(0x2.8p-53), 3U);
  EXPECT_EQ(EpsilonGreedy::coin_threshold(1.0), std::uint64_t{1} << 53);
}

}  // namespace
}  // namespace smarttaxi
