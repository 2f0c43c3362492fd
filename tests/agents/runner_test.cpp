// The episode runner, determinism, presets and training any registered algorithm by name.
#include "smarttaxi/agents/runner.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "smarttaxi/agents.hpp"
#include "smarttaxi/session.hpp"
#include "test_mdps.hpp"

namespace smarttaxi {
namespace {

TEST(Runner, RecordsReturnStepsPenaltiesAndStops) {
  TaxiEnv env;
  AgentConfig c;
  c.epsilon = Schedule::exponential(0.5, 0.9);
  RandomAgent ag(env.num_states(), env.num_actions(), c, {}, {}, 1);
  TrainOptions o;
  o.episodes = 50;
  o.max_steps = 30;
  std::vector<EpisodeRecord> recs;
  const TrainSummary sum = train(env, ag, o, [&](const EpisodeRecord& r) {
    recs.push_back(r);
    return recs.size() < 20;
  });
  EXPECT_TRUE(sum.stopped);
  ASSERT_EQ(recs.size(), 20U);
  std::int64_t total = 0;
  for (const EpisodeRecord& r : recs) {
    total += r.steps;
    EXPECT_LE(r.steps, 30);
    EXPECT_TRUE(r.success || (r.truncated && r.steps == 30));
    EXPECT_LE(r.ret, 20.0 - (r.steps - 1) - 9.0 * r.penalties);
    EXPECT_EQ(r.total_steps, total);
  }
  EXPECT_EQ(sum.steps, total);
  EXPECT_DOUBLE_EQ(recs[2].epsilon, 0.5 * 0.9 * 0.9);
}

TEST(Runner, PenaltiesCountEveryMinusTenReward) {
  // Taxi's rewards are −1 a step, −10 for an illegal pickup / dropoff and +20 for the delivery
  // (TAXI_SEMANTICS.md), so an episode's return is 20·success − (steps − penalties − success)
  // − 10·penalties: penalties = (21·success − steps − return) / 9 exactly. A random walk makes
  // many illegal moves, so the count cannot be a constant.
  TaxiEnv env;
  AgentConfig c;
  c.epsilon = Schedule::constant(1.0);
  RandomAgent ag(env.num_states(), env.num_actions(), c, {}, {}, 3);
  TrainOptions o;
  o.episodes = 40;
  o.max_steps = 60;
  std::int64_t total = 0;
  std::int64_t with = 0;
  train(env, ag, o, [&](const EpisodeRecord& r) {
    const double from_return = (21.0 * (r.success ? 1 : 0) - r.steps - r.ret) / 9.0;
    EXPECT_DOUBLE_EQ(from_return, static_cast<double>(r.penalties)) << "episode " << r.episode;
    total += r.penalties;
    with += r.penalties > 0 ? 1 : 0;
  });
  EXPECT_GT(total, 40);
  EXPECT_GT(with, 20);
}

TEST(Runner, ShuffledStartsVisitEveryStartOncePerCycle) {
  TaxiEnv env;
  const std::vector<std::uint32_t> starts = env.mdp().start_states();
  ASSERT_EQ(starts.size(), 300U);
  AgentConfig c;
  RandomAgent ag(env.num_states(), env.num_actions(), c, {}, {}, 1);
  TrainOptions o;
  o.episodes = 900;
  o.max_steps = 5;
  o.start_order = StartOrder::shuffled;
  o.start_seed = 7;
  std::vector<std::uint32_t> seen;
  train(env, ag, o, [&](const EpisodeRecord& r) { seen.push_back(r.start); });
  ASSERT_EQ(seen.size(), 900U);
  for (int cyc = 0; cyc < 3; ++cyc) {
    std::vector<std::uint32_t> block(seen.begin() + cyc * 300, seen.begin() + (cyc + 1) * 300);
    std::sort(block.begin(), block.end());
    EXPECT_EQ(block, starts) << "cycle " << cyc;  // each start exactly once
  }
  // Cycles are shuffled differently, and not in table order.
  EXPECT_FALSE(std::equal(seen.begin(), seen.begin() + 300, seen.begin() + 300));
  EXPECT_FALSE(std::equal(seen.begin(), seen.begin() + 300, starts.begin()));

  // A resumed run (first_episode = 450) continues the same order; another seed gives another.
  TaxiEnv env2;
  RandomAgent ag2(env2.num_states(), env2.num_actions(), c, {}, {}, 1);
  o.episodes = 450;
  o.first_episode = 450;
  std::vector<std::uint32_t> tail;
  train(env2, ag2, o, [&](const EpisodeRecord& r) { tail.push_back(r.start); });
  EXPECT_TRUE(std::equal(tail.begin(), tail.end(), seen.begin() + 450));
  o.first_episode = 0;
  o.start_seed = 8;
  std::vector<std::uint32_t> other;
  train(env2, ag2, o, [&](const EpisodeRecord& r) { other.push_back(r.start); });
  EXPECT_FALSE(std::equal(other.begin(), other.end(), seen.begin()));
}

// Each cycle of the shuffled order is a uniformly random permutation (a Fisher-Yates shuffle):
// over 2,000 cycles of 10 starts every start lands on every position about 200 times, and a
// cycle leaves about one start in its own place (the expected number of fixed points of a
// uniform permutation is 1; a shuffle that never leaves one, Sattolo's, is not uniform). The
// seed is fixed: the counts are the same on every run, and far inside the bounds (6 sigma).
TEST(Runner, ShuffledCyclesAreUniformPermutations) {
  std::vector<std::uint32_t> starts(10);
  for (std::uint32_t i = 0; i < 10; ++i) starts[i] = 100 + i;
  std::vector<std::uint32_t> cycle;
  std::int64_t cached = -1;
  std::vector<std::vector<int>> at(10, std::vector<int>(10, 0));
  int fixed = 0;
  for (std::int64_t e = 0; e < 2000 * 10; ++e) {
    const std::uint32_t s = shuffled_start(starts, 11, e, cycle, cached);
    const auto pos = static_cast<std::size_t>(e % 10);
    ++at[s - 100][pos];
    fixed += s == starts[pos] ? 1 : 0;
  }
  for (std::size_t k = 0; k < 10; ++k) {
    for (std::size_t pos = 0; pos < 10; ++pos) {
      EXPECT_GT(at[k][pos], 120) << "start " << k << " at position " << pos;
      EXPECT_LT(at[k][pos], 280) << "start " << k << " at position " << pos;
    }
  }
  EXPECT_GT(fixed, 1730);
  EXPECT_LT(fixed, 2270);
}

TEST(Runner, EnvStartOrderRecordsTheResetState) {
  // The default order is the env's reset: the recorded start is what reset(seed) returns.
  TaxiEnv env;
  AgentConfig c;
  RandomAgent ag(env.num_states(), env.num_actions(), c, {}, {}, 1);
  TrainOptions o;
  o.episodes = 1;
  o.env_seed = Seed(42);
  std::uint32_t start = 999;
  train(env, ag, o, [&](const EpisodeRecord& r) { start = r.start; });
  TaxiEnv ref;
  EXPECT_EQ(start, ref.reset(Seed(42)).obs);
}

TEST(TaxiEnv, SetStartMovesTheResetEpisode) {
  TaxiEnv env;
  EXPECT_THROW(env.set_start(0), Error);  // before any reset
  env.reset(Seed(3));
  const TaxiEnv::Snapshot before = env.snapshot();
  const std::uint32_t s = env.model().encode(TaxiState{4, 1, 0, 2});
  const ResetResult r = env.set_start(s);
  EXPECT_EQ(r.obs, s);
  EXPECT_EQ(r.action_mask, env.model().action_mask(s));
  EXPECT_EQ(env.state(), s);
  EXPECT_EQ(env.snapshot().rng, before.rng);  // the generator is untouched
  EXPECT_EQ(env.step(1).obs, env.model().encode(TaxiState{3, 1, 0, 2}));  // north from (4,1)
  EXPECT_THROW(env.set_start(500), Error);
}

TEST(Runner, TabularEnvChain) {
  const TabularMdp m = testing::chain_mdp(4);
  TabularEnv env(m, 0);
  AgentConfig c;
  c.alpha = Schedule::constant(1.0);
  c.gamma = 1.0;
  c.epsilon = Schedule::constant(0.0);
  QLearningAgent ag(m.num_states, 1, c);
  TrainOptions o;
  o.episodes = 4;
  std::vector<EpisodeRecord> recs;
  train(env, ag, o, [&](const EpisodeRecord& r) { recs.push_back(r); });
  for (const EpisodeRecord& r : recs) {
    EXPECT_EQ(r.steps, 4);
    EXPECT_DOUBLE_EQ(r.ret, 1.0);
    EXPECT_TRUE(r.success);
  }
  // One backup per episode travels one state back: after 4 episodes Q(0) = 1.
  EXPECT_DOUBLE_EQ(ag.q()(0, 0), 1.0);
}

// A tuned preset of `algo` on Taxi-v3 as `smart-taxi train` runs it: a TrainingSession.
RunConfig taxi_run(const std::string& algo, std::int64_t episodes, std::uint64_t env_seed, std::uint64_t agent_seed) {
  const Preset p = tuned_preset(algo);
  RunConfig c;
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = episodes;
  c.train.env_seed = env_seed;
  c.train.agent_seed = agent_seed;
  return c;
}

QTable trained_q(const RunConfig& c) {
  TrainingSession s(c);
  s.run(c.train.episodes);
  return s.q();
}

QTable short_run(const std::string& algo) { return trained_q(taxi_run(algo, algo == "dyna-q" ? 30 : 200, 7, 8)); }

TEST(Determinism, SameSeedSameTable) {
  for (const std::string a : {"sarsa", "q-learning", "expected-sarsa", "double-q", "dyna-q", "prioritized-sweeping"}) {
    const QTable q1 = short_run(a);
    const QTable q2 = short_run(a);
    EXPECT_EQ(fnv1a_hash(q1), fnv1a_hash(q2)) << a;
    EXPECT_EQ(q1, q2) << a;
  }
}

TEST(Determinism, AgentGeneratorIsTheReferenceSplitMix64) {
  // The published SplitMix64 sequence for seed 1234567 (Vigna's splitmix64.c, as listed on
  // Rosetta Code): the agents' generator is that generator, not something like it.
  FastRng rng(1234567);
  for (std::uint64_t want : {0x599ED017FB08FC85ULL, 0x2C73F08458540FA5ULL, 0x883EBCE5A3F27C77ULL,
                             0x3FBEF740E9177B3FULL, 0xE3B8346708CB5ECDULL}) {
    EXPECT_EQ(rng.next_u64(), want);
  }
  // Different seeds, different tables; a reseed restarts the stream.
  EXPECT_NE(trained_q(taxi_run("q-learning", 200, 7, 8)), trained_q(taxi_run("q-learning", 200, 7, 9)));
}

TEST(Determinism, FastRngFillIsTheStreamOfNextU64) {
  // fill(out, n) gives the next n draws and leaves the generator where n next_u64() calls leave
  // it, for every n around the vector width (8) and in a row of fills and single draws.
  FastRng filled(99);
  FastRng alone(99);
  std::vector<std::uint64_t> out(70);
  for (std::size_t n = 0; n <= 70; ++n) {
    filled.fill(out.data(), n);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(out[i], alone.next_u64()) << n << " " << i;
    ASSERT_EQ(filled.get_state(), alone.get_state()) << n;
    ASSERT_EQ(filled.next_u64(), alone.next_u64());
  }
  FastRng ref(1234567);  // the published sequence, through fill
  std::uint64_t first[2];
  ref.fill(first, 2);
  EXPECT_EQ(first[0], 0x599ED017FB08FC85ULL);
  EXPECT_EQ(first[1], 0x2C73F08458540FA5ULL);
}

TEST(Presets, ParseAndValidate) {
  for (const AlgorithmInfo* a : algorithms()) {
    EXPECT_EQ(&find_algorithm(a->name), a);
    EXPECT_EQ(tuned_preset(a->name).agent.algo, a->name);
    EXPECT_NO_THROW(tuned_preset(a->name).agent.validate());
    EXPECT_NO_THROW(tuned_preset(a->name, true).agent.validate());
  }
  try {
    tuned_preset("monte-carlo");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("prioritized-sweeping"), std::string::npos);
  }
  EXPECT_THROW(make_preset("best", "sarsa"), Error);
  const Preset p = paper_preset();
  EXPECT_EQ(p.agent.algo, "sarsa");
  EXPECT_DOUBLE_EQ(p.agent.gamma, 0.95);
  EXPECT_DOUBLE_EQ(p.agent.epsilon.at(1), 0.1 * 0.99);
  EXPECT_EQ(p.agent.explore, MaskKind::study);
  EXPECT_EQ(p.agent.exploit, MaskKind::all);
  EXPECT_EQ(p.train.episodes, 1000);
  EXPECT_EQ(p.train.step_cap, 30);
  EXPECT_EQ(parse_mask_kind("gym"), MaskKind::gym);
  EXPECT_THROW(parse_mask_kind("none"), Error);
  EXPECT_THROW(parse_model_kind("neural"), Error);
  TrainConfig t;
  t.episodes = 0;
  EXPECT_THROW(t.validate(), Error);
}

TEST(Presets, EveryAlgorithmTrainsByName) {
  // Learning agents through the session, planners and the heuristic through their solve.
  TaxiEnv env;
  const PlanningResult vi = value_iteration(env.mdp());
  for (const AlgorithmInfo* a : algorithms()) {
    Preset p = tuned_preset(a->name);
    if (a->kind == AlgoKind::learning) {
      RunConfig c;
      c.agent = p.agent;
      c.train = p.train;
      // At most 20: an algorithm another test registered in this process may have fewer.
      const std::int64_t episodes = std::min<std::int64_t>(p.train.episodes, 20);
      c.train.episodes = episodes;
      TrainingSession s(c);
      EXPECT_EQ(s.run(100), episodes) << a->name;
      EXPECT_EQ(s.greedy().size(), 500U) << a->name;
      EXPECT_EQ(s.episodes_done(), episodes);
    } else {
      const PlanningResult r = a->solve(SolveArgs{env.mdp(), p.agent, &env.model()});
      EXPECT_EQ(r.policy.size(), 500U) << a->name;
      EXPECT_TRUE(evaluate_deterministic(env.mdp(), r.policy, vi.v).optimal()) << a->name;
    }
  }
}

TEST(Presets, DynaQReachesTheOptimum) {
  TaxiEnv env;
  const PlanningResult vi = value_iteration(env.mdp());
  const Preset p = tuned_preset("dyna-q");
  RunConfig c;
  c.agent = p.agent;
  c.train = p.train;
  TrainingSession s(c);
  s.run(c.train.episodes);
  EXPECT_TRUE(evaluate_deterministic(env.mdp(), s.greedy(), vi.v).optimal());
}

}  // namespace
}  // namespace smarttaxi
