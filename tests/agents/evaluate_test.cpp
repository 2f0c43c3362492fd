// LoopAwareRollout gives follow_policy's rollout bit for bit (return, steps, termination, the
// states it acts in), on Taxi with random policies (most of which loop) and on small tables whose
// rewards are not whole numbers (where adding a cycle's sum at once would round differently);
// evaluate_deterministic, which uses it, gives the step-by-step figures.
#include "smarttaxi/agents/evaluate.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "smarttaxi/assess.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {
namespace {

// follow_policy's states, each once, in the order first met.
std::vector<std::uint32_t> first_visits(const TabularMdp& m, const Policy& p, std::uint32_t s0, int max_steps) {
  std::vector<std::uint32_t> out;
  std::vector<bool> seen(m.num_states, false);
  follow_policy(m, p, s0, max_steps, [&](std::uint32_t s) {
    if (!seen[s]) out.push_back(s);
    seen[s] = true;
  });
  return out;
}

void expect_same_rollouts(const TabularMdp& m, const Policy& p, LoopAwareRollout& fast, int max_steps,
                          int& loops) {
  for (std::uint32_t s0 = 0; s0 < m.num_states; ++s0) {
    if (!(m.initial[s0] > 0)) continue;
    const PolicyRollout want = follow_policy(m, p, s0, max_steps, [](std::uint32_t) {});
    std::vector<std::uint32_t> visited;
    const PolicyRollout got = fast.run(m, p, s0, max_steps, [&](std::uint32_t s) { visited.push_back(s); });
    ASSERT_EQ(got.ret, want.ret) << "start " << s0 << " max_steps " << max_steps;  // exact, not near
    ASSERT_EQ(got.steps, want.steps) << "start " << s0;
    ASSERT_EQ(got.terminated, want.terminated) << "start " << s0;
    ASSERT_EQ(visited, first_visits(m, p, s0, max_steps)) << "start " << s0;
    if (!want.terminated && want.steps == max_steps && visited.size() < static_cast<std::size_t>(max_steps)) ++loops;
  }
}

TEST(LoopAwareRollout, IsFollowPolicyOnTaxiWithRandomPolicies) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  FastRng rng(7);
  LoopAwareRollout fast;  // one scratch for every rollout, as its users keep it
  int loops = 0;
  for (int round = 0; round < 20; ++round) {
    Policy p(m.num_states);
    // Mostly random actions; every few rounds a policy that mostly drives south (long loops).
    for (auto& a : p) a = static_cast<std::uint32_t>(round % 4 == 0 && rng.below(4) != 0 ? 0 : rng.below(6));
    for (int max_steps : {0, 1, 5, 200, 1000}) expect_same_rollouts(m, p, fast, max_steps, loops);
  }
  EXPECT_GT(loops, 1000);  // the loop path was taken, not only terminations and cut-offs
}

// A ring of three states (s -> s+1 mod 3) with the given rewards, started in state 0; with
// `lead`, state 3 leads into the ring with reward `lead_reward` and is the start.
TabularMdp ring(double r0, double r1, double r2, bool lead, double lead_reward) {
  MdpBuilder b(4, 1);
  const double r[3] = {r0, r1, r2};
  for (std::uint32_t s = 0; s < 3; ++s) {
    b.next_pair();
    b.add(1.0, (s + 1) % 3, r[s], false);
  }
  b.next_pair();
  b.add(1.0, 0, lead_reward, false);
  return b.finish(lead ? std::vector<double>{0, 0, 0, 1} : std::vector<double>{1, 0, 0, 0});
}

TEST(LoopAwareRollout, IsFollowPolicyBitForBitWithRewardsThatAreNotWholeNumbers) {
  LoopAwareRollout fast;
  const Policy p(4, 0);
  int loops = 0;
  // A cycle of fractions; a cycle of whole numbers after a fractional lead (the return is then
  // not whole: repeating the cycle's sum at once would round differently from step by step);
  // whole numbers throughout (the sum at once).
  for (const TabularMdp& m : {ring(0.1, 0.2, -0.35, false, 0), ring(-1, 20, -10, true, 1.0 / 3), ring(-1, 20, -10, true, -1)}) {
    for (int max_steps : {2, 3, 4, 199, 200, 100000}) expect_same_rollouts(m, p, fast, max_steps, loops);
  }
  EXPECT_EQ(loops, 10);  // the first ring loops from 4 steps on, the others (a lead first) from 5
}

TEST(EvaluateDeterministic, GivesTheStepByStepReturnsOfEveryStart) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  const std::vector<double>& v = optimum_for(RunConfig{}, m).v;
  FastRng rng(3);
  for (int round = 0; round < 5; ++round) {
    Policy p(m.num_states);
    for (auto& a : p) a = static_cast<std::uint32_t>(rng.below(6));
    for (std::uint32_t s = 0; s < m.num_states; s += 3) p[s] = 0;  // some starts never get there
    const GreedyEvaluation e = evaluate_deterministic(m, p, v, 200);
    double mean = 0, w = 0;
    std::uint32_t optimal = 0;
    std::size_t k = 0;
    for (std::uint32_t s = 0; s < m.num_states; ++s) {
      if (!(m.initial[s] > 0)) continue;
      const double ret = follow_policy(m, p, s, 200, [](std::uint32_t) {}).ret;
      ASSERT_LT(k, e.returns.size());
      EXPECT_EQ(e.returns[k++], ret) << "start " << s;
      optimal += ret == v[s] ? 1 : 0;
      mean += ret;  // Taxi's starts are equally likely: the plain mean
      w += 1;
    }
    EXPECT_EQ(k, e.returns.size());
    EXPECT_EQ(e.num_optimal, optimal);
    EXPECT_EQ(e.mean_return, mean / w);
  }
}

// Taxi's 300 starts are equally likely (each 1/300 as one rounded double): the means over them
// are the sum over the count, so whole-number returns give the double nearest their exact mean.
// (Weighted by the rounded 1/300, Taxi-v3's optimum was 7.93000000000003 and a looping policy's
// mean -200.00000000000009.)
TEST(EvaluateDeterministic, EqualStartsGiveThePlainMeanAndOthersTheWeightedOne) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  ASSERT_TRUE(equal_start_probabilities(m));
  const std::vector<double>& v = optimum_for(RunConfig{}, m).v;
  EXPECT_EQ(initial_mean(m, v), 7.93);
  const Policy stay(m.num_states, 0);  // south from every start: loops at the wall until the limit
  const GreedyEvaluation looping = evaluate_deterministic(m, stay, v, 200);
  EXPECT_EQ(looping.mean_return, -200.0);
  EXPECT_EQ(looping.optimal_mean, 7.93);

  // Unequal weights: the weighted mean, normalised by the total weight.
  TabularMdp w = m;
  const std::vector<std::uint32_t> starts = w.start_states();
  w.initial[starts[0]] *= 4;
  ASSERT_FALSE(equal_start_probabilities(w));
  double sum = 0, total = 0;
  for (std::uint32_t s : starts) {
    sum += w.initial[s] * v[s];
    total += w.initial[s];
  }
  EXPECT_EQ(initial_mean(w, v), sum / total);
  EXPECT_NE(initial_mean(w, v), initial_mean(m, v));
}

// A policy of the wrong size or with an action out of range, or a start out of range, is one
// smarttaxi::Error from every evaluation function (they read past the table: a segfault, a
// division by zero in assess_policy, or -200 from other states' entries).
TEST(EvaluateDeterministic, APolicyThatDoesNotFitIsAnError) {
  TaxiEnv env;
  const TabularMdp& m = env.mdp();
  const std::vector<double>& v = optimum_for(RunConfig{}, m).v;
  EXPECT_THROW(evaluate_deterministic(m, Policy(10, 0), v, 200), Error);
  EXPECT_THROW(evaluate_deterministic(m, Policy(500, 9), v, 200), Error);
  EXPECT_THROW(is_exactly_optimal(m, Policy(500, 6), v, m.start_states(), 200), Error);
  EXPECT_THROW(rollout_return(m, Policy(500, 0), 999), Error);
  EXPECT_THROW(expected_return(m, Policy(499, 0)), Error);
  EXPECT_THROW(sample_return(env, Policy(10, 0), 5, Seed(0)), Error);
  EXPECT_THROW(assess_policy(RunConfig{}, m, Policy{}, 0), Error);
  EXPECT_THROW(assess_policy(RunConfig{}, m, Policy(10, 0), 0), Error);
  EXPECT_NO_THROW(evaluate_deterministic(m, Policy(500, 5), v, 200));
}

// Where the time limit binds on a deterministic table (a start's optimal tour is longer), the
// optimum is the one within the limit, the horizon the policies are evaluated with. On Taxi a
// start's optimum within H steps is V* where its optimal tour has at most H steps, else -H (no
// tour fits; H moves cost -1 each and none is a penalty): an oracle apart from value iteration.
TEST(OptimumFor, IsTheOptimumWithinTheTimeLimitWhereTheLimitBinds) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  const Optimum& full = optimum_for(RunConfig{}, m);  // 200 steps: every tour fits
  EXPECT_FALSE(full.within_limit);
  EXPECT_EQ(full.mean, 7.93);
  RunConfig c;
  c.taxi.max_episode_steps = 12;
  const Optimum& cut = optimum_for(c, m);
  EXPECT_TRUE(cut.within_limit);
  int longer = 0;
  for (std::uint32_t s : m.start_states()) {
    const PolicyRollout r = follow_policy(m, full.policy, s, 200, [](std::uint32_t) {});
    ASSERT_TRUE(r.terminated);
    const double want = r.steps <= 12 ? full.v[s] : -12.0;
    longer += r.steps > 12 ? 1 : 0;
    EXPECT_EQ(cut.v[s], want) << "start " << s;
  }
  EXPECT_GT(longer, 0);
  // The infinite horizon's optimal policy is optimal within the limit too: every start counts.
  EXPECT_TRUE(is_exactly_optimal(m, full.policy, cut.v, m.start_states(), 12));
  EXPECT_FALSE(is_exactly_optimal(m, full.policy, full.v, m.start_states(), 12));
}

}  // namespace
}  // namespace smarttaxi
