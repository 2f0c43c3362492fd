// Update rules of the model-free agents on hand-made numbers.
#include "smarttaxi/agents/tabular.hpp"

#include <gtest/gtest.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

AgentConfig config(double alpha, double gamma, double epsilon) {
  AgentConfig c;
  c.alpha = Schedule::constant(alpha);
  c.gamma = gamma;
  c.epsilon = Schedule::constant(epsilon);
  return c;
}

TEST(Sarsa, OneUpdateWithKnownNumbers) {
  SarsaAgent ag(2, 2, config(0.5, 0.9, 0.0));
  ag.q()(1, 0) = 2.0;
  ag.q()(1, 1) = 1.0;
  // Greedy next action a' = 0; target = -1 + 0.9·2 = 0.8; Q(0,1) = 0 + 0.5·0.8 = 0.4.
  EXPECT_EQ(ag.step(0, 1, -1.0, 1, false, false), 0U);
  EXPECT_DOUBLE_EQ(ag.q()(0, 1), 0.4);
  // Terminal: target = r = 3; Q(0,1) = 0.4 + 0.5·(3 − 0.4) = 1.7.
  ag.step(0, 1, 3.0, 1, true, false);
  EXPECT_DOUBLE_EQ(ag.q()(0, 1), 1.7);
}

TEST(Sarsa, UsesTheExploratoryNextAction) {
  // ε = 1: a' is uniform; the update uses Q(s', a') of the action actually returned.
  SarsaAgent ag(2, 2, config(1.0, 1.0, 1.0), {}, {}, 3);
  ag.q()(1, 0) = 10.0;
  ag.q()(1, 1) = -10.0;
  for (int i = 0; i < 20; ++i) {
    const std::uint32_t a2 = ag.step(0, 0, 0.0, 1, false, false);
    EXPECT_DOUBLE_EQ(ag.q()(0, 0), a2 == 0 ? 10.0 : -10.0);
  }
}

TEST(Sarsa, RandomTiesPickAmongTheTiedGreedyActions) {
  // ε = 0, random ties: a' is 1 or 2 (tied at 3), never 0; the target uses the returned action's
  // value, so Q(0,0) = -1 + 3 after every step; both tied actions turn up.
  AgentConfig c = config(1.0, 1.0, 0.0);
  c.random_ties = true;
  SarsaAgent ag(2, 3, c, {}, {}, 5);
  ag.q()(1, 0) = 1.0;
  ag.q()(1, 1) = 3.0;
  ag.q()(1, 2) = 3.0;
  int seen[3] = {0, 0, 0};
  for (int i = 0; i < 40; ++i) {
    const std::uint32_t a2 = ag.step(0, 0, -1.0, 1, false, false);
    ASSERT_LT(a2, 3U);
    ++seen[a2];
    EXPECT_DOUBLE_EQ(ag.q()(0, 0), 2.0);
  }
  EXPECT_EQ(seen[0], 0);
  EXPECT_GT(seen[1], 0);
  EXPECT_GT(seen[2], 0);
  // Lowest-index ties (the default) always return action 1.
  SarsaAgent plain(2, 3, config(1.0, 1.0, 0.0));
  plain.q() = ag.q();
  for (int i = 0; i < 5; ++i) EXPECT_EQ(plain.step(0, 0, -1.0, 1, false, false), 1U);
}

TEST(SarsaLambda, TracesSpreadTheError) {
  AgentConfig c = config(0.5, 1.0, 0.0);
  c.lambda = 0.5;
  SarsaAgent ag(3, 1, c);
  ag.step(0, 0, 0.0, 1, false, false);  // δ = 0
  ag.step(1, 0, 2.0, 2, true, false);   // δ = 2: Q(1) += 0.5·2·1, Q(0) += 0.5·2·(γλ = 0.5)
  EXPECT_DOUBLE_EQ(ag.q()(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.5);
  ag.end_episode();
  ag.step(2, 0, 1.0, 2, true, false);  // traces were cleared: only Q(2) moves
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.5);
  EXPECT_DOUBLE_EQ(ag.q()(2, 0), 0.5);
}

TEST(SarsaLambda, TracesDecayByGammaLambdaOnAChain) {
  // Chain s0 → s1 → s2 → terminal (one action, reward 1 on the last step), α = 0.5, γ = 0.5,
  // λ = 0.8, replacing traces: γλ = 0.4. By hand: the first two steps have δ = 0 and leave
  // e(s0) = 0.4² = 0.16, e(s1) = 0.4; the last step has δ = 1 with e(s2) = 1, so
  // Q(s2) = 0.5·1 = 0.5, Q(s1) = 0.5·0.4 = 0.2, Q(s0) = 0.5·0.16 = 0.08.
  // (A trace decaying by λ alone would give Q(s1) = 0.4, Q(s0) = 0.32.)
  AgentConfig c = config(0.5, 0.5, 0.0);
  c.lambda = 0.8;
  SarsaAgent ag(4, 1, c);
  ag.step(0, 0, 0.0, 1, false, false);
  ag.step(1, 0, 0.0, 2, false, false);
  ag.step(2, 0, 1.0, 3, true, false);
  EXPECT_DOUBLE_EQ(ag.q()(2, 0), 0.5);
  EXPECT_DOUBLE_EQ(ag.q()(1, 0), 0.2);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.08);
  ag.end_episode();
  // Second episode, first step: δ = 0 + 0.5·Q(s1) − Q(s0) = 0.1 − 0.08 = 0.02 on s0 alone
  // (traces cleared): Q(s0) = 0.08 + 0.5·0.02 = 0.09.
  ag.step(0, 0, 0.0, 1, false, false);
  EXPECT_NEAR(ag.q()(0, 0), 0.09, 1e-15);
  EXPECT_DOUBLE_EQ(ag.q()(1, 0), 0.2);
  // Second step: δ = 0 + 0.5·0.5 − 0.2 = 0.05; e(s1) = 1, e(s0) = 0.4:
  // Q(s1) = 0.2 + 0.025 = 0.225, Q(s0) = 0.09 + 0.5·0.05·0.4 = 0.1.
  ag.step(1, 0, 0.0, 2, false, false);
  EXPECT_NEAR(ag.q()(1, 0), 0.225, 1e-15);
  EXPECT_NEAR(ag.q()(0, 0), 0.1, 1e-15);
}

TEST(ExpectedSarsa, ExpectationUnderEpsilonGreedyWithTies) {
  ExpectedSarsaAgent ag(2, 3, config(1.0, 1.0, 0.3));
  ag.q()(1, 0) = 1.0;
  ag.q()(1, 1) = 3.0;
  ag.q()(1, 2) = 3.0;  // tied with action 1
  // E = ε·mean(1,3,3) + (1−ε)·3 = 0.3·7/3 + 0.7·3 = 2.8.
  EXPECT_NEAR(ag.policy().expected_value(ag.q(), 1), 2.8, 1e-15);
  ag.step(0, 0, 0.0, 1, false, false);
  EXPECT_NEAR(ag.q()(0, 0), 2.8, 1e-15);
}

TEST(ExpectedSarsa, MasksShapeTheExpectation) {
  // Explore over {0, 1}, exploit over {0}: E = 0.5·mean(1, 3) + 0.5·1 = 1.5.
  ExpectedSarsaAgent ag(2, 3, config(1.0, 1.0, 0.5), {0b111, 0b011}, {0b111, 0b001});
  ag.q()(1, 0) = 1.0;
  ag.q()(1, 1) = 3.0;
  ag.q()(1, 2) = 100.0;
  EXPECT_DOUBLE_EQ(ag.policy().expected_value(ag.q(), 1), 1.5);
}

TEST(QLearning, MaxOverExploitMask) {
  QLearningAgent ag(2, 3, config(0.5, 0.5, 0.0), {}, {0b111, 0b011});
  ag.q()(1, 0) = 4.0;
  ag.q()(1, 1) = 2.0;
  ag.q()(1, 2) = 50.0;  // masked out: not in the max
  // target = 1 + 0.5·4 = 3; Q = 0.5·3 = 1.5; next action = greedy over {0,1} = 0.
  EXPECT_EQ(ag.step(0, 2, 1.0, 1, false, false), 0U);
  EXPECT_DOUBLE_EQ(ag.q()(0, 2), 1.5);
}

TEST(QLearning, SelfLoopPicksActionAfterUpdate) {
  QLearningAgent ag(1, 2, config(1.0, 0.0, 0.0));
  ag.q()(0, 0) = 1.0;
  ag.q()(0, 1) = 0.5;
  // Q(0,0) ← −5: the next action in the same state must see the new value.
  EXPECT_EQ(ag.step(0, 0, -5.0, 0, false, false), 1U);
}

TEST(DoubleQ, CoinPicksTheTable) {
  const std::uint64_t seed = 11;
  DoubleQAgent ag(2, 2, config(1.0, 1.0, 0.0), {}, {}, seed);
  QTable q1(2, 2), q2(2, 2);
  q1(1, 0) = 5.0;  // argmax Q1(s') = 0
  q2(1, 0) = 1.0;
  q2(1, 1) = 7.0;  // argmax Q2(s') = 1
  ag.set_tables(q1, q2);
  FastRng coin(seed);
  const bool heads = (coin.next_u64() >> 63) != 0;
  coin.uniform();  // the ε draw of the next action
  ag.step(0, 0, 0.0, 1, false, false);
  if (heads) {
    EXPECT_DOUBLE_EQ(ag.q1()(0, 0), 1.0);  // Q2(s', argmax Q1) = Q2(1, 0)
    EXPECT_DOUBLE_EQ(ag.q2()(0, 0), 0.0);
  } else {
    EXPECT_DOUBLE_EQ(ag.q2()(0, 0), 0.0);  // Q1(s', argmax Q2) = Q1(1, 1) = 0
    EXPECT_DOUBLE_EQ(ag.q1()(0, 0), 0.0);
  }
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), ag.q1()(0, 0) + ag.q2()(0, 0));
  // Over many steps both tables get updated, each by its own coin.
  int h = 0;
  int t = 0;
  for (int i = 0; i < 64; ++i) {
    QTable a(2, 2), b(2, 2);
    a(1, 0) = 5.0;
    b(1, 1) = 7.0;
    ag.set_tables(a, b);
    const bool hd = (coin.next_u64() >> 63) != 0;
    coin.uniform();  // the ε draw of the next action
    ag.step(0, 0, 1.0, 1, false, false);
    if (hd) {
      ++h;
      EXPECT_DOUBLE_EQ(ag.q1()(0, 0), 1.0);  // 1 + Q2(1, 0) = 1
      EXPECT_DOUBLE_EQ(ag.q2()(0, 0), 0.0);
    } else {
      ++t;
      EXPECT_DOUBLE_EQ(ag.q2()(0, 0), 1.0);  // 1 + Q1(1, 1) = 1
      EXPECT_DOUBLE_EQ(ag.q1()(0, 0), 0.0);
    }
  }
  EXPECT_GT(h, 10);
  EXPECT_GT(t, 10);
}

TEST(RandomAgent, StaysInMask) {
  RandomAgent ag(1, 6, config(0.1, 0.9, 1.0), {0b100010}, {});
  for (int i = 0; i < 100; ++i) {
    const std::uint32_t a = ag.step(0, 0, 0.0, 0, false, false);
    EXPECT_TRUE(a == 1 || a == 5);
  }
}

TEST(AgentConfig, ValidateRejectsOutOfRange) {
  AgentConfig c;
  EXPECT_NO_THROW(c.validate());
  c.gamma = 1.5;
  EXPECT_THROW(c.validate(), Error);
  c = {};
  c.alpha = Schedule::constant(0.0);
  EXPECT_THROW(c.validate(), Error);
  c = {};
  c.epsilon = Schedule::exponential(0.1, 1.5);
  EXPECT_THROW(c.validate(), Error);
  c = {};
  c.planning_steps = -1;
  EXPECT_THROW(c.validate(), Error);
  c = {};
  c.lambda = 1.0;
  EXPECT_THROW(c.validate(), Error);
  EXPECT_THROW(SarsaAgent(2, 2, c), Error);
}

}  // namespace
}  // namespace smarttaxi
