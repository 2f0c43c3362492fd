// What the tuned presets promise in docs/agents.md, checked on one seed each.
#include <gtest/gtest.h>

#include "smarttaxi/agents.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi {
namespace {

TEST(Presets, DoubleQReachesTheOptimumWithinItsBudget) {
  // Double Q-learning's greedy policy (on Q1 + Q2) is exactly optimal from all 300 starts at the
  // end of its budget, and stays so under its constant exploration (it is off-policy).
  TaxiEnv env;
  const PlanningResult vi = value_iteration(env.mdp());
  const Preset p = tuned_preset("double-q");
  RunConfig c;
  c.agent = p.agent;
  c.train = p.train;
  TrainingSession s(c);
  s.run(c.train.episodes);
  const GreedyEvaluation ev = evaluate_deterministic(env.mdp(), s.greedy(), vi.v);
  EXPECT_TRUE(ev.optimal()) << ev.num_optimal << "/300 starts, mean " << ev.mean_return;
}

}  // namespace
}  // namespace smarttaxi
