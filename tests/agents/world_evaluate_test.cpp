// The greedy evaluation through the model of worlds without a table (world_evaluate.hpp): where
// M covers every start it is the exact evaluation on the table (evaluate_deterministic), for the
// optimal policy and for policies that loop; sampled, it is reproducible and its interval holds
// the exact figure.
#include "smarttaxi/agents/world_evaluate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {
namespace {

// A policy drawn at random (most such policies loop: their rollouts hit the time limit).
Policy random_policy(std::uint32_t states, std::uint64_t seed) {
  FastRng rng(seed);
  Policy p(states);
  for (auto& a : p) a = rng.below(kNumActions);
  return p;
}

TEST(WorldEvaluate, EveryStartOnceIsTheExactEvaluationOnTheTable) {
  for (const TaxiMap* map : {&TaxiMap::gymnasium(), &TaxiMap::taxi10x10()}) {
    const TaxiModel table(TaxiConfig{}, *map, 1, true);
    const TaxiModel fly(TaxiConfig{}, *map, 1, false);
    const PlanningResult vi = value_iteration(table.mdp());
    // The optimal policy, a random one and one that is optimal but for Pickup everywhere a
    // passenger waits on a stand other than the taxi's (so some starts loop, others do not).
    Policy half = vi.policy;
    for (std::uint32_t s = 0; s < table.num_states(); s += 7) half[s] = kPickup;
    for (const Policy& pi : {vi.policy, random_policy(table.num_states(), 1), half}) {
      const GreedyEvaluation exact = evaluate_deterministic(table.mdp(), pi, vi.v);
      WorldEvalOptions o;
      o.samples = fly.num_start_states();  // covers every start: exact
      const WorldEvaluation e = evaluate_world_greedy(
          fly, [&](std::uint32_t s) { return pi[s]; }, [&](std::uint32_t s) { return vi.v[s]; }, o);
      EXPECT_TRUE(e.exact);
      EXPECT_EQ(e.starts, exact.num_starts);
      // evaluate_deterministic weights the starts by the table's initial distribution (1/n each),
      // here the sum is divided by n: equal to rounding.
      EXPECT_NEAR(e.mean_return, exact.mean_return, 1e-9 * std::abs(exact.mean_return));
      EXPECT_NEAR(e.optimal_mean, exact.optimal_mean, 1e-9 * std::abs(exact.optimal_mean));
      EXPECT_EQ(e.optimal_starts, exact.num_optimal);
      EXPECT_EQ(e.half_width, 0.0);
      EXPECT_NEAR(e.fraction, fraction_of_optimum(exact.mean_return, exact.optimal_mean), 1e-9 * std::abs(e.fraction));
      EXPECT_EQ(e.fraction_lo, e.fraction);
      // 1 for the optimum and below it for a worse policy, whatever the optimum's sign:
      // taxi10x10's is negative (−1.64), where mean / optimum would read above 1.
      if (exact.num_optimal == exact.num_starts) {
        EXPECT_NEAR(e.fraction, 1.0, 1e-12);
      } else {
        EXPECT_LT(e.fraction, 1.0);
      }
    }
  }
}

TEST(WorldEvaluate, SampledIsReproducibleAndItsIntervalHoldsTheExactFigure) {
  const TaxiModel table(TaxiConfig{}, TaxiMap::taxi10x10(), 1, true);
  const TaxiModel fly(TaxiConfig{}, TaxiMap::taxi10x10(), 1, false);
  const PlanningResult vi = value_iteration(table.mdp());
  Policy half = vi.policy;
  for (std::uint32_t s = 0; s < table.num_states(); s += 3) half[s] = kNorth;
  const GreedyEvaluation exact = evaluate_deterministic(table.mdp(), half, vi.v);
  ASSERT_LT(exact.num_optimal, exact.num_starts);  // a policy with a spread of returns
  WorldEvalOptions o;
  o.samples = 2000;  // of 5,600 starts
  o.seed = 7;
  auto greedy = [&](std::uint32_t s) { return half[s]; };
  auto v = [&](std::uint32_t s) { return vi.v[s]; };
  const WorldEvaluation a = evaluate_world_greedy(fly, greedy, v, o);
  const WorldEvaluation b = evaluate_world_greedy(fly, greedy, v, o);
  EXPECT_FALSE(a.exact);
  EXPECT_EQ(a.starts, 2000U);
  EXPECT_EQ(a.mean_return, b.mean_return);
  EXPECT_GT(a.half_width, 0.0);
  EXPECT_NEAR(a.mean_return, exact.mean_return, a.half_width * 1.5);
  // The sampled mean of V* within four standard errors of the mean over every start.
  double sum = 0, sq = 0, n = 0;
  for (std::uint32_t s = 0; s < table.num_states(); ++s) {
    if (table.mdp().initial[s] > 0) {
      sum += vi.v[s];
      sq += vi.v[s] * vi.v[s];
      ++n;
    }
  }
  const double sd = std::sqrt(sq / n - (sum / n) * (sum / n));
  EXPECT_NEAR(a.optimal_mean, exact.optimal_mean, 4 * sd / std::sqrt(2000.0));
  EXPECT_LE(a.fraction_lo, a.fraction);
  EXPECT_GE(a.fraction_hi, a.fraction);
  EXPECT_GT(a.fraction_hi - a.fraction_lo, 0.0);
  o.seed = 8;
  EXPECT_NE(evaluate_world_greedy(fly, greedy, v, o).mean_return, a.mean_return);
}

TEST(WorldEvaluate, RefusesRainyWorldsAndNoTimeLimit) {
  TaxiConfig rainy;
  rainy.is_rainy = true;
  const TaxiModel m(rainy, TaxiMap::gymnasium(), 1, false);
  auto greedy = [](std::uint32_t) { return 0U; };
  auto v = [](std::uint32_t) { return 0.0; };
  EXPECT_THROW(evaluate_world_greedy(m, greedy, v), Error);
  TaxiConfig nolimit;
  nolimit.max_episode_steps = 0;
  EXPECT_THROW(evaluate_world_greedy(TaxiModel(nolimit, TaxiMap::gymnasium(), 1, false), greedy, v), Error);
  WorldEvalOptions o;
  o.samples = 0;
  EXPECT_THROW(evaluate_world_greedy(TaxiModel(TaxiConfig{}, TaxiMap::gymnasium(), 1, false), greedy, v, o), Error);
}

// The masks per state equal the mask tables where the world has them.
TEST(WorldMask, EqualsTheMaskTables) {
  const TaxiModel m(TaxiConfig{});
  const ActionMasks gym = gym_masks(m);
  for (std::uint32_t s = 0; s < m.num_states(); ++s) {
    EXPECT_EQ(world_mask(m, MaskKind::gym, s), gym[s]);
    EXPECT_EQ(world_mask(m, MaskKind::all, s), 0x3F);
  }
  const TaxiModel three(TaxiConfig{}, TaxiMap::taxi10x10(), 3, false);
  EXPECT_EQ(world_mask(three, MaskKind::gym, 12345), three.compute_mask(12345));
  EXPECT_THROW(world_mask(three, MaskKind::study, 0), Error);
}

}  // namespace
}  // namespace smarttaxi
