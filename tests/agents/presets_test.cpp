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

// The presets that need them train with shuffled starts on the deterministic table only (the
// weather env cannot shuffle its starts; the noisy presets are judged on Gymnasium's reset), and
// say what they reach in the registry's help.
TEST(Presets, SarsaAndQLearningShuffleTheirStartsOnTheDeterministicTableOnly) {
  for (const char* a : {"sarsa", "q-learning"}) {
    EXPECT_EQ(tuned_preset(a, false).train.start_order, StartOrder::shuffled) << a;
    EXPECT_EQ(tuned_preset(a, true).train.start_order, StartOrder::env) << a;
  }
  for (const char* a : {"expected-sarsa", "double-q", "dyna-q", "prioritized-sweeping"}) {
    EXPECT_EQ(tuned_preset(a, false).train.start_order, StartOrder::env) << a;
  }
}

// What the registry's help says SARSA's tuned preset reaches ("29/30 seeds exactly optimal
// within its 1000 episodes, with shuffled starts (Gymnasium's reset: 8/30)"), trained here as
// `bench learning --seeds 30 --algos sarsa` trains it (env seed i, agent seed 1000 + i, the
// greedy policy checked after every episode).
TEST(Presets, SarsaReachesWhatItsHelpSays) {
  const std::string help = algorithm_help(AlgoKind::learning);
  ASSERT_NE(help.find("Taxi-v3: 29/30 seeds exactly optimal within its 1000 episodes, with shuffled starts "
                      "(Gymnasium's reset: 8/30)"),
            std::string::npos)
      << help;
  for (const StartOrder order : {StartOrder::shuffled, StartOrder::env}) {
    int optimal = 0;
    for (std::uint64_t seed = 0; seed < 30; ++seed) {
      const Preset p = tuned_preset("sarsa");
      RunConfig c;
      c.agent = p.agent;
      c.train = p.train;
      c.train.start_order = order;
      c.train.env_seed = seed;
      c.train.agent_seed = seed + 1000;
      TrainingSession s(c);
      s.track_first_optimal(1);
      s.run(c.train.episodes);
      optimal += s.first_optimal_episode() >= 0 ? 1 : 0;
    }
    EXPECT_EQ(optimal, order == StartOrder::shuffled ? 29 : 8) << (order == StartOrder::shuffled ? "shuffled" : "env");
  }
}

}  // namespace
}  // namespace smarttaxi
