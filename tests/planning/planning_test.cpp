// Value iteration against Gymnasium's optimal table, the rainy optima, policy iteration, and
// exact evaluation.
#include "smarttaxi/agents/planning.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include "../agents/test_mdps.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/agents/shortest_path.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/format.hpp"

namespace smarttaxi {
namespace {

TEST(ValueIteration, ReproducesOptimalDefaultCsv) {
  TaxiEnv env;
  const TabularMdp& mdp = env.mdp();
  ValueIterationOptions o;
  o.tolerance = 0;  // exact fixed point
  const PlanningResult r = value_iteration(mdp, o);
  ASSERT_TRUE(r.converged);
  std::ifstream in(std::string(SMARTTAXI_TEST_DATA) + "/gymnasium/optimal_default.csv");
  ASSERT_TRUE(in) << "missing optimal_default.csv";
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "s,v_star,steps,greedy_action,optimal_actions");
  int rows = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string f[5];
    for (auto& x : f) std::getline(ss, x, ',');
    const auto s = static_cast<std::uint32_t>(std::stoul(f[0]));
    EXPECT_EQ(r.v[s], std::stod(f[1])) << "state " << s;
    EXPECT_EQ(r.policy[s], std::stoul(f[3])) << "state " << s;
    EXPECT_EQ(mask_string(r.optimal_actions[s]), f[4]) << "state " << s;
    int steps = 0;
    rollout_return(mdp, r.policy, s, 1000, &steps);
    EXPECT_EQ(steps, std::stoi(f[2])) << "state " << s;
    ++rows;
  }
  EXPECT_EQ(rows, 500);
  EXPECT_NEAR(initial_mean(mdp, r.v), 7.93, 1e-12);
}

double rainy_optimum(TaxiVersion v, int horizon) {
  TaxiConfig c;
  c.version = v;
  c.is_rainy = true;
  const TaxiModel m(c);
  ValueIterationOptions o;
  o.horizon = horizon;
  return initial_mean(m.mdp(), value_iteration(m.mdp(), o).v);
}

TEST(ValueIteration, RainyOptima) {
  // The figures are the infinite-horizon undiscounted optima; the 200-step horizon
  // agrees to well below their rounding.
  EXPECT_NEAR(rainy_optimum(TaxiVersion::v3, 0), 4.4349, 5e-5);
  EXPECT_NEAR(rainy_optimum(TaxiVersion::v4, 0), 3.9546, 5e-5);
  EXPECT_NEAR(rainy_optimum(TaxiVersion::v3, 200), rainy_optimum(TaxiVersion::v3, 0), 1e-6);
  EXPECT_NEAR(rainy_optimum(TaxiVersion::v4, 200), rainy_optimum(TaxiVersion::v4, 0), 1e-6);
}

TEST(ValueIteration, HandMadeGamble) {
  // V(0) = max(1, 0.5·4 + 0.5·(−1 + γV(0))). With γ = 1: V = 1.5 + 0.5V → V = 3 (action 1).
  const TabularMdp m = testing::gamble_mdp();
  const PlanningResult r = value_iteration(m);
  EXPECT_NEAR(r.v[0], 3.0, 1e-11);
  EXPECT_EQ(r.policy[0], 1U);
  // γ = 0.5: V = 1.5 + 0.25V → V = 2 (still action 1); γ = 0: V = max(1, 1.5) = 1.5.
  ValueIterationOptions o;
  o.gamma = 0.5;
  EXPECT_NEAR(value_iteration(m, o).v[0], 2.0, 1e-11);
  o.gamma = 0.0;
  EXPECT_DOUBLE_EQ(value_iteration(m, o).v[0], 1.5);
  // Horizon 1: one step only, max(1, 0.5·4 − 0.5) = 1.5.
  ValueIterationOptions h;
  h.horizon = 1;
  EXPECT_DOUBLE_EQ(value_iteration(m, h).v[0], 1.5);
}

TEST(PolicyIteration, AgreesWithValueIteration) {
  TaxiEnv env;
  const PlanningResult vi = value_iteration(env.mdp());
  const PlanningResult pi = policy_iteration(env.mdp());
  ASSERT_TRUE(pi.converged);
  EXPECT_EQ(pi.v, vi.v);
  EXPECT_EQ(pi.policy, vi.policy);
  PolicyIterationOptions po;
  po.gamma = 0.95;
  ValueIterationOptions vo;
  vo.gamma = 0.95;
  const PlanningResult vi95 = value_iteration(env.mdp(), vo);
  const PlanningResult pi95 = policy_iteration(env.mdp(), po);
  EXPECT_EQ(pi95.policy, vi95.policy);
  for (std::uint32_t s = 0; s < 500; ++s) EXPECT_NEAR(pi95.v[s], vi95.v[s], 1e-9);
  const TabularMdp g = testing::gamble_mdp();
  EXPECT_NEAR(policy_iteration(g).v[0], 3.0, 1e-11);
}

TEST(Evaluate, OptimalPolicyEvaluatesToVStar) {
  TaxiEnv env;
  const TabularMdp& mdp = env.mdp();
  const PlanningResult vi = value_iteration(mdp);
  const GreedyEvaluation e = evaluate_deterministic(mdp, vi.policy, vi.v);
  EXPECT_TRUE(e.optimal());
  EXPECT_EQ(e.num_starts, 300U);
  EXPECT_NEAR(e.mean_return, 7.93, 1e-12);
  EXPECT_NEAR(e.gap, 0.0, 1e-12);
  EXPECT_TRUE(is_exactly_optimal(mdp, vi.policy, vi.v, mdp.start_states()));
  EXPECT_NEAR(expected_return(mdp, vi.policy), 7.93, 1e-12);
  // The BFS heuristic is optimal too.
  EXPECT_TRUE(evaluate_deterministic(mdp, shortest_path_policy(env.model()), vi.v).optimal());
}

TEST(Evaluate, WorsePolicyHasKnownValue) {
  TaxiEnv env;
  const TabularMdp& mdp = env.mdp();
  const PlanningResult vi = value_iteration(mdp);
  // Always South: never terminates; every start returns −200 within the TimeLimit.
  const Policy south(500, kSouth);
  const GreedyEvaluation e = evaluate_deterministic(mdp, south, vi.v);
  EXPECT_EQ(e.num_optimal, 0U);
  EXPECT_DOUBLE_EQ(e.mean_return, -200.0);
  EXPECT_NEAR(e.gap, 207.93, 1e-9);
  // The optimal policy except North on the top edge in one start: that start loops in place
  // and returns −200 (the TimeLimit), exactly.
  const std::uint32_t s0 = env.model().encode({0, 2, 1, 0});
  Policy p = vi.policy;
  ASSERT_NE(p[s0], static_cast<std::uint32_t>(kNorth));
  p[s0] = kNorth;
  EXPECT_DOUBLE_EQ(rollout_return(mdp, p, s0), -200.0);
  const GreedyEvaluation e2 = evaluate_deterministic(mdp, p, vi.v);
  EXPECT_LT(e2.num_optimal, 300U);
  EXPECT_FALSE(e2.optimal());
  EXPECT_GE(e2.gap, (vi.v[s0] + 200.0) / 300.0 - 1e-12);
}

// The assessment a run's summary reports: always South never delivers, so its exact return is
// -200 (the TimeLimit's 200 steps of -1) from every start, on Taxi-v3 and on the rainy v4, and
// its gap is the optimum minus that (7.93 + 200 on v3): positive, not optimal.
TEST(AssessPolicy, GapIsTheOptimumMinusThePolicysReturn) {
  const Policy south(500, kSouth);
  for (const bool rainy : {false, true}) {
    SCOPED_TRACE(rainy ? "v4 rainy" : "v3");
    RunConfig c;
    if (rainy) {
      c.taxi.version = TaxiVersion::v4;
      c.taxi.is_rainy = true;
    }
    const TaxiEnv env(c.taxi);
    const Assessment a = assess_policy(c, env.mdp(), south, 0);
    EXPECT_EQ(a.deterministic, !rainy);
    EXPECT_NEAR(a.exact_return, -200.0, 1e-9);
    if (!rainy) {
      EXPECT_NEAR(a.optimum, 7.93, 1e-9);
    }
    EXPECT_GT(a.optimum, -200.0);
    EXPECT_NEAR(a.gap, a.optimum + 200.0, 1e-9);
    EXPECT_FALSE(a.optimal());
  }
}

// The fickle env: Gymnasium's P has no fickle outcomes, so an evaluation on it gave the
// non-fickle 7.93 as "exact" and the env "deterministic", while the env returns more (a redrawn
// destination is nearer on average). The exact return on the assessed table (settled and pending
// states) must agree with episodes sampled on the real env (TaxiEnv, whose fickle steps the
// conformance trajectories check against Gymnasium's), for v3 and for v4 with a change of mind
// every episode (fickle_probability 1) on the rainy roads.
TEST(AssessPolicy, FickleEnvIsEvaluatedWithItsChangeOfMind) {
  for (const bool v4 : {false, true}) {
    SCOPED_TRACE(v4 ? "v4 rainy, fickle_probability 1" : "v3");
    RunConfig c;
    c.taxi.fickle_passenger = true;
    if (v4) {
      c.taxi.version = TaxiVersion::v4;
      c.taxi.is_rainy = true;
      c.taxi.fickle_probability = 1.0;
    }
    const TaxiEnv env(c.taxi);
    EXPECT_EQ(assessed_table(c, env.mdp()).num_states, 1000U);
    // The plain env's optimal policy, and one that drives North first wherever it can (longer tours).
    const Policy opt = value_iteration(env.mdp()).policy;
    Policy detour = opt;
    for (std::uint32_t s = 0; s < 500; s += 7) detour[s] = kNorth;
    for (const Policy* p : {&opt, static_cast<const Policy*>(&detour)}) {
      const Assessment a = assess_policy(c, env.mdp(), *p, 40000, 11);
      EXPECT_FALSE(a.deterministic);
      EXPECT_EQ(a.num_starts, 300U);
      EXPECT_NEAR(a.sampled.mean, a.exact_return, 4 * a.sampled.half_width / 1.96) << "exact " << a.exact_return;
      EXPECT_GE(a.optimum, a.exact_return - 1e-9);
    }
    if (v4) {
      // The optimum is cached per change-of-mind probability (its key had none: a second
      // probability got the first's optimum).
      RunConfig c2 = c;
      c2.taxi.fickle_probability = 0.0;
      const TaxiEnv env2(c2.taxi);
      EXPECT_NE(optimum_for(c2, env2.mdp()).mean, optimum_for(c, env.mdp()).mean);
      RunConfig plain = c2;
      plain.taxi.fickle_passenger = false;
      EXPECT_NEAR(optimum_for(c2, env2.mdp()).mean, optimum_for(plain, env2.mdp()).mean, 1e-9);  // never fickle
    }
    if (!v4) {
      // The redraw helps on average: above the plain optimum, and the plain optimal policy
      // reaches the fickle optimum (docs/agents.md).
      const Assessment a = assess_policy(c, env.mdp(), opt, 0);
      EXPECT_GT(a.exact_return, 7.93 + 0.1);
      EXPECT_TRUE(a.optimal()) << a.exact_return << " against " << a.optimum;
    }
  }
}

TEST(Evaluate, StochasticPolicyExactAndSampled) {
  const TabularMdp m = testing::gamble_mdp();
  // Always action 1: V = 3 exactly (see HandMadeGamble); always action 0: 1.
  EXPECT_NEAR(expected_return(m, {1, 0}), 3.0, 1e-11);
  EXPECT_DOUBLE_EQ(expected_return(m, {0, 0}), 1.0);
  // Horizon 2: 0.5·4 + 0.5·(−1 + 0.5·4 + 0.5·(−1)) = 2 + 0.25 = 2.25.
  PolicyEvalOptions o;
  o.horizon = 2;
  EXPECT_DOUBLE_EQ(expected_return(m, {1, 0}, o), 2.25);
  // Sampled estimate on the real simulator: the CI covers the exact value.
  TabularEnv env(m, 0);
  const SampledEstimate est = sample_return(env, {1, 0}, 20000, Seed(3));
  EXPECT_NEAR(est.mean, 3.0, 4 * est.half_width);
  EXPECT_GT(est.half_width, 0.0);
}

}  // namespace
}  // namespace smarttaxi
