// Dyna-Q model replay and prioritized sweeping's queue order on hand-made chains.
#include "smarttaxi/agents/dyna.hpp"

#include <gtest/gtest.h>

#include <set>

#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/env.hpp"

namespace smarttaxi {
namespace {

AgentConfig config(int n) {
  AgentConfig c;
  c.alpha = Schedule::constant(1.0);
  c.gamma = 1.0;
  c.epsilon = Schedule::constant(0.0);
  c.planning_steps = n;
  return c;
}

TEST(LearnedModel, DeterministicAndCounts) {
  LearnedModel det(3, 1, ModelKind::deterministic);
  QTable q(3, 1);
  q(1, 0) = 2.0;
  const ActionMasks all(3, 1);
  EXPECT_TRUE(det.observe(0, -1.0, 1, false));
  EXPECT_FALSE(det.observe(0, -1.0, 1, false));
  EXPECT_DOUBLE_EQ(det.target(0, q, all, 0.5), -1.0 + 0.5 * 2.0);
  EXPECT_TRUE(det.observe(0, 3.0, 2, true));  // the last outcome replaces the old one
  EXPECT_DOUBLE_EQ(det.target(0, q, all, 0.5), 3.0);

  LearnedModel cnt(3, 1, ModelKind::counts);
  cnt.observe(0, -1.0, 1, false);
  cnt.observe(0, -1.0, 1, false);
  cnt.observe(0, 3.0, 2, true);
  // 2/3 · (−1 + 1·2) + 1/3 · 3 = 2/3 + 1 = 5/3.
  EXPECT_NEAR(cnt.target(0, q, all, 1.0), 5.0 / 3.0, 1e-15);
  EXPECT_EQ(cnt.seen_pairs(), (std::vector<std::uint32_t>{0}));
}

TEST(DynaQ, PlanningReplaysTheModel) {
  // Chain 0 → 1 → 2 (terminal, reward 1), one action. After the second real step only
  // planning can carry the reward back to Q(0).
  DynaQAgent ag(3, 1, config(20), {}, {}, 4);
  ag.step(0, 0, 0.0, 1, false, false);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.0);
  ag.step(1, 0, 1.0, 2, true, false);
  EXPECT_DOUBLE_EQ(ag.q()(1, 0), 1.0);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 1.0);  // 20 uniform draws over 2 pairs hit pair 0 (fixed seed)
  EXPECT_EQ(ag.model().seen_pairs(), (std::vector<std::uint32_t>{0, 1}));

  DynaQAgent none(3, 1, config(0));
  none.step(0, 0, 0.0, 1, false, false);
  none.step(1, 0, 1.0, 2, true, false);
  EXPECT_DOUBLE_EQ(none.q()(0, 0), 0.0);  // no planning: plain Q-learning
}

TEST(DynaQ, PlusBonus) {
  // One pair, tried at time 1; after real steps of another pair the bonus κ·sqrt(τ) enters.
  AgentConfig c = config(1);
  c.kappa = 0.5;
  c.alpha = Schedule::constant(1.0);
  // Pair 1 seen at time 2; planning draws from {0, 1}: pair 0 gets 0 + 0.5·sqrt(1) if drawn.
  // Over 32 agent seeds both happen, and nothing else.
  std::set<double> seen;
  for (std::uint64_t seed = 0; seed < 32; ++seed) {
    DynaQAgent ag(2, 1, c, {}, {}, seed);
    ag.step(0, 0, 0.0, 1, true, false);  // time 1: planning on pair 0 with τ = 0
    EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.0);
    ag.step(1, 0, 0.0, 0, true, false);
    seen.insert(ag.q()(0, 0));
  }
  EXPECT_EQ(seen, (std::set<double>{0.0, 0.5}));
}

TEST(DynaQ, PlusBonusGrowsWithTheTimeSinceTried) {
  // Pair 0 (state 0 → terminal, reward 0) is tried once at time 1; then pair 1 (state 1 →
  // terminal, reward 0) at times 2..5. α = 1 and 200 planning draws over the two seen pairs
  // (fixed seed) replay pair 0 each time, so after the real step at time t its value is the
  // bonus alone, κ·sqrt(t − 1): 0.5·1 = 0.5 at t = 2 and 0.5·2 = 1 at t = 5. Pair 1 was tried
  // at the same time it is planned (τ = 0): it stays 0. Without the bonus everything stays 0.
  AgentConfig c = config(200);
  c.kappa = 0.5;
  DynaQAgent ag(3, 1, c, {}, {}, 9);
  ag.step(0, 0, 0.0, 2, true, false);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.0);
  ag.step(1, 0, 0.0, 2, true, false);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 0.5);
  EXPECT_DOUBLE_EQ(ag.q()(1, 0), 0.0);
  for (int t = 3; t <= 5; ++t) ag.step(1, 0, 0.0, 2, true, false);
  EXPECT_EQ(ag.time(), 5U);
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 1.0);
  EXPECT_DOUBLE_EQ(ag.q()(1, 0), 0.0);
}

TEST(PrioritizedSweeping, QueueOrderFollowsPredecessors) {
  // Chain 0 → 1 → 2 → 3 (terminal, reward 1). The first two real steps have priority 0.
  PrioritizedSweepingAgent ag(4, 1, config(10));
  ag.step(0, 0, 0.0, 1, false, false);
  ag.step(1, 0, 0.0, 2, false, false);
  EXPECT_TRUE(ag.last_updates().empty());
  ag.step(2, 0, 1.0, 3, true, false);
  // Pair 2 (priority 1), then its predecessor 1, then 0.
  EXPECT_EQ(ag.last_updates(), (std::vector<std::uint32_t>{2, 1, 0}));
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 1.0);
  EXPECT_EQ(ag.queue_size(), 0U);
}

TEST(PrioritizedSweeping, HigherPriorityFirst) {
  // Two terminal pairs with rewards 1 and 5, then one planning step each: the larger error
  // (pair 1, |5 − 0|) is swept first when both are queued.
  AgentConfig c = config(1);
  PrioritizedSweepingAgent ag(3, 2, c);
  // Real step: (0, 0) → terminal reward 1: queued and swept.
  ag.step(0, 0, 1.0, 2, true, false);
  EXPECT_EQ(ag.last_updates(), (std::vector<std::uint32_t>{0}));
  // (1, 0) → state 0 reward 0: priority |0 + max Q(0) − 0| = 1; (0, 1) → terminal 5.
  ag.step(1, 0, 0.0, 0, false, false);
  EXPECT_EQ(ag.last_updates(), (std::vector<std::uint32_t>{2}));  // pair index 1·2 + 0
  ag.step(0, 1, 5.0, 2, true, false);
  EXPECT_EQ(ag.last_updates(), (std::vector<std::uint32_t>{1}));
  // Q(0, 1) = 5 changed V(0): its predecessor (1, 0) is queued with priority 4.
  EXPECT_EQ(ag.queue_size(), 1U);
}

// On a noisy table every raised priority left a stale entry in the queue: after ~1,400 rainy
// episodes the checkpoint held more entries than its reader allowed, so a run that SIGTERM told
// to --resume could not be. The queue keeps at most twice the pairs (stale ones dropped), the
// checkpoint its live entries, and a run continued from it is the uninterrupted run.
TEST(PrioritizedSweeping, QueueStaysBoundedAndACheckpointContinuesTheRun) {
  TaxiConfig tc;
  tc.is_rainy = true;
  TaxiEnv e1(tc), e2(tc);
  AgentConfig c;
  c.alpha = Schedule::constant(0.5);
  c.gamma = 0.99;
  c.epsilon = Schedule::constant(0.1);
  c.planning_steps = 20;
  c.model = ModelKind::counts;
  const ActionMasks masks = gym_masks(e1.model());
  PrioritizedSweepingAgent a1(500, 6, c, masks, masks, 3), a2(500, 6, c, masks, masks, 3);
  TrainOptions o;
  o.episodes = 1500;
  o.env_seed = Seed(5);
  train(e1, a1, o);
  train(e2, a2, o);
  EXPECT_LE(a1.queue_size(), 2U * 3000U + 16U);
  ByteWriter w;
  a1.save_state(w);
  PrioritizedSweepingAgent back(500, 6, c, masks, masks, 0);
  ByteReader r(w.bytes(), "test");
  back.load_state(r);  // threw "checkpoint holds a damaged queue"
  EXPECT_TRUE(r.at_end());
  o.episodes = 300;
  o.env_seed.reset();
  train(e1, back, o);
  train(e2, a2, o);
  EXPECT_TRUE(std::as_const(back).q() == std::as_const(a2).q());
}

}  // namespace
}  // namespace smarttaxi
