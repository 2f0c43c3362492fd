// The incremental first-optimal check gives the answers of the full check
// (is_exactly_optimal over every start): on random Q-tables changed a few rows at a time, and
// on real runs of every learning algorithm (first optimal episode and its steps).
#include "smarttaxi/agents/greedy_tracker.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/agents/tabular.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi {
namespace {

// Q* of a deterministic table from V* (undiscounted): r + V*(s') unless terminal.
QTable q_star(const TabularMdp& m, const std::vector<double>& v) {
  QTable q(m.num_states, m.num_actions);
  for (std::uint32_t s = 0; s < m.num_states; ++s) {
    for (std::uint32_t a = 0; a < m.num_actions; ++a) {
      const Outcome& o = m.outcomes[m.begin[s * m.num_actions + a]];
      q(s, a) = o.terminated ? o.reward : o.reward + v[o.next];
    }
  }
  return q;
}

void random_tables_agree(const ActionMasks& exploit_in, std::uint64_t seed,
                         PathIndex::Layout layout = PathIndex::Layout::automatic) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  RunConfig config;
  const std::vector<double> v = optimum_for(config, m).v;
  const std::vector<std::uint32_t> starts = m.start_states();
  const ActionMasks exploit = resolve_masks(exploit_in, m.num_states, m.num_actions);
  const QTable star = q_star(m, v);
  QTable q = star;
  GreedyOptimalityTracker tracker(m, v, starts, 200, layout);
  FastRng rng(seed);
  int yes = 0, no = 0;
  for (int round = 0; round < 4000; ++round) {
    // A few rows change: back to Q*, or a random row (ties now and then), or a small nudge.
    const int rows = 1 + static_cast<int>(rng.below(4));
    for (int k = 0; k < rows; ++k) {
      const auto s = static_cast<std::uint32_t>(rng.below(m.num_states));
      const std::uint64_t kind = rng.below(10);
      for (std::uint32_t a = 0; a < m.num_actions; ++a) {
        if (kind < 6) q(s, a) = star(s, a);
        else if (kind < 8) q(s, a) = static_cast<double>(rng.below(3));  // ties
        else q(s, a) = star(s, a) + (rng.below(5) == 0 ? 1.5 : 0.0);
      }
      tracker.touch(s);
    }
    if (rng.below(50) == 0) {  // a row changed back unchanged, a touch with no change
      tracker.touch(static_cast<std::uint32_t>(rng.below(m.num_states)));
    }
    const bool want = is_exactly_optimal(m, greedy_policy(q, exploit), v, starts, 200);
    ASSERT_EQ(tracker.check(q, exploit), want) << "round " << round;
    (want ? yes : no) += 1;
    // Now and then, everything back to Q* (optimal), so both answers come often.
    if (rng.below(20) == 0) {
      q = star;
      tracker.touch_all();
    }
  }
  EXPECT_GT(yes, 100);
  EXPECT_GT(no, 100);
  EXPECT_LT(tracker.rollouts(), 4000LL * static_cast<std::int64_t>(starts.size()) / 4);  // incremental
}

TEST(GreedyTracker, AgreesWithTheFullCheckOnRandomTables) {
  random_tables_agree({}, 1);
  random_tables_agree(gym_masks(TaxiEnv().model()), 2);
}

// The per-state lists (PathIndex's layout for big worlds, where the bitmap of states x starts
// bits grows with their product: 8.5 GB on 278,528 states) give the same answers.
TEST(GreedyTracker, AgreesWithTheFullCheckWithThePathIndexAsLists) {
  random_tables_agree({}, 3, PathIndex::Layout::lists);
  random_tables_agree(gym_masks(TaxiEnv().model()), 4, PathIndex::Layout::lists);
}

TEST(GreedyTracker, ThePathIndexIsABitmapOnlyWhileThatIsSmall) {
  PathIndex index;
  index.init(500, 300, PathIndex::Layout::automatic);  // Taxi-v3: 20 KB
  EXPECT_FALSE(index.lists());
  index.init(7200, 5600, PathIndex::Layout::automatic);  // taxi10x10: 5 MB
  EXPECT_FALSE(index.lists());
  index.init(278528, 245760, PathIndex::Layout::automatic);  // a 32x32 city with 16 stands: 8.6 GB as bits
  EXPECT_TRUE(index.lists());
  // Lists: a start's paths replace each other; only the current path's states name it.
  index.init(10, 3, PathIndex::Layout::lists);
  index.add(1, {2, 3, 4});
  index.add(2, {4, 5});
  index.remove(1, {2, 3, 4});
  index.add(1, {4, 7});
  const auto at = [&](std::uint32_t s) {
    std::vector<std::uint32_t> v;
    index.for_each(s, [&](std::uint32_t i) { v.push_back(i); });
    std::sort(v.begin(), v.end());
    return v;
  };
  EXPECT_EQ(at(3), std::vector<std::uint32_t>{});
  EXPECT_EQ(at(4), (std::vector<std::uint32_t>{1, 2}));
  EXPECT_EQ(at(7), std::vector<std::uint32_t>{1});
  for (int k = 0; k < 1000; ++k) {  // many rollouts of one start: the stale entries are dropped
    index.remove(1, {4, 7});
    index.add(1, {4, 7});
  }
  EXPECT_EQ(at(4), (std::vector<std::uint32_t>{1, 2}));
  EXPECT_EQ(at(9), std::vector<std::uint32_t>{});
}

TEST(GreedyTracker, ResetStartsAfresh) {
  const TaxiEnv env;
  const TabularMdp& m = env.mdp();
  const std::vector<double> v = optimum_for(RunConfig{}, m).v;
  const ActionMasks all = resolve_masks({}, m.num_states, m.num_actions);
  GreedyOptimalityTracker tracker(m, v, m.start_states(), 200);
  QTable q = q_star(m, v);
  EXPECT_TRUE(tracker.check(q, all));
  q = QTable(m.num_states, m.num_actions, 0.0);  // changed without a touch, then reset
  tracker.reset();
  EXPECT_FALSE(tracker.check(q, all));
}

// With the agent's greedy bytes (GreedyTable::best instead of a search of each row) the answers
// and the exact mean return are the full check's; a table that is no longer in step with Q
// (Q changed outside the direct path) is not read.
TEST(GreedyTracker, ReadsTheAgentsGreedyBytesOnlyWhileInStep) {
  TaxiEnv env;
  const TabularMdp& m = env.mdp();
  const std::vector<double> v = optimum_for(RunConfig{}, m).v;
  const std::vector<std::uint32_t> starts = m.start_states();
  const ActionMasks masks = gym_masks(env.model());
  AgentConfig c = tuned_preset("q-learning").agent;
  QLearningAgent agent(m.num_states, m.num_actions, c, masks, masks, 3);
  const QLearningAgent& reader = agent;  // (the non-const q() would put the table out of step)
  const ActionMasks& exploit = agent.policy().exploit;
  GreedyOptimalityTracker with(m, v, starts, 200), without(m, v, starts, 200);
  int yes = 0;
  for (int round = 0; round < 100 && yes < 3; ++round) {
    TrainOptions o;
    o.episodes = 100;
    o.first_episode = round * 100;  // the schedules go on
    if (round == 0) o.env_seed = Seed(3);
    o.start_order = StartOrder::shuffled;  // every start met (the tuned preset's order)
    train(env, agent, o);  // the direct path: the table is in step afterwards
    const GreedyTable* t = agent.greedy_bytes();
    ASSERT_NE(t, nullptr);
    with.touch_all();
    without.touch_all();
    const bool want = is_exactly_optimal(m, agent.greedy(), v, starts, 200);
    ASSERT_EQ(with.check_all(reader.q(), exploit, t), want) << "round " << round;
    ASSERT_EQ(without.check_all(reader.q(), exploit), want) << "round " << round;
    ASSERT_EQ(with.mean_return(), without.mean_return()) << "round " << round;
    yes += want ? 1 : 0;
  }
  ASSERT_EQ(yes, 3);  // trained to the optimum: the last rounds answer yes
  ASSERT_TRUE(with.check(reader.q(), exploit, reader.greedy_bytes()));
  // Q changed behind the table's back (a suboptimal action made every start's greedy one): the
  // stale table must be ignored, or the tracker would still answer yes.
  const GreedyTable* stale = reader.greedy_bytes();
  ASSERT_NE(stale, nullptr);
  const QTable star = q_star(m, v);
  QTable& q = agent.q();
  for (std::uint32_t s : starts) {
    for (std::uint32_t a = 0; a < m.num_actions; ++a) {
      if (((exploit[s] >> a) & 1U) != 0 && star(s, a) < v[s]) q(s, a) = 1e6;
    }
  }
  EXPECT_EQ(agent.greedy_bytes(), nullptr);
  with.touch_all();
  EXPECT_FALSE(is_exactly_optimal(m, agent.greedy(), v, starts, 200));
  EXPECT_FALSE(with.check(reader.q(), exploit, stale));
}

// The first optimal episode as the full check finds it, checking after every `every`-th episode.
struct FullCheck {
  std::int64_t first = -1, steps = -1;
};
FullCheck full_check(const RunConfig& c, int every) {
  TrainingSession s(c);
  const std::vector<double>& v = optimum_for(c, s.mdp()).v;
  const std::vector<std::uint32_t> starts = s.mdp().start_states();
  FullCheck r;
  std::int64_t steps = 0;
  s.run(c.train.episodes, [&](const EpisodeMetrics& m) {
    steps += m.rec.steps;
    if (r.first < 0 && (m.rec.episode + 1) % every == 0 &&
        is_exactly_optimal(s.mdp(), s.greedy(), v, starts, c.taxi.max_episode_steps)) {
      r.first = m.rec.episode;
      r.steps = steps;
    }
  });
  return r;
}

TEST(GreedyTracker, RealRunsFindTheFirstOptimalEpisodeOfTheFullCheck) {
  int found = 0;
  for (const std::string algo : {"sarsa", "expected-sarsa", "q-learning", "double-q", "dyna-q",
                    "prioritized-sweeping", "random"}) {
    for (std::uint64_t seed : {1, 2}) {
      RunConfig c;
      const Preset p = tuned_preset(algo, false);
      c.agent = p.agent;
      c.train = p.train;
      c.train.episodes = algo == "dyna-q" || algo == "prioritized-sweeping" ? 150 : 1500;
      if (algo == "dyna-q" || algo == "prioritized-sweeping") c.agent.planning_steps = 10;
      c.train.env_seed = seed;
      c.train.agent_seed = seed + 10;
      for (int every : {1, 7}) {
        const FullCheck want = full_check(c, every);
        TrainingSession s(c);
        s.track_first_optimal(every);
        // In pieces through checkpoints: the tracker starts afresh after each resume.
        s.run(c.train.episodes / 3);
        TrainingSession rest = TrainingSession::resume(c, s.checkpoint(), "ck");
        rest.track_first_optimal(every);
        rest.run(c.train.episodes);
        EXPECT_EQ(rest.first_optimal_episode(), want.first) << algo << " seed " << seed << " every " << every;
        EXPECT_EQ(rest.steps_to_optimal(), want.steps) << algo << " seed " << seed << " every " << every;
        TrainingSession whole(c);
        whole.track_first_optimal(every);
        whole.run(c.train.episodes);
        EXPECT_EQ(whole.first_optimal_episode(), want.first) << algo << " seed " << seed;
        EXPECT_EQ(whole.steps_to_optimal(), want.steps) << algo << " seed " << seed;
        found += want.first >= 0 ? 1 : 0;
      }
    }
  }
  EXPECT_GE(found, 10);  // most runs get there: the comparison is not only of -1s
}

}  // namespace
}  // namespace smarttaxi
