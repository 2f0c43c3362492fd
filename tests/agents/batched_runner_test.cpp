// Batched collection (runner.hpp's train_batched): N envs in lockstep give each env the episodes
// a single-env run on an env seeded alike gives, step for step, so no env's steps are mixed
// with another's or carried across a reset; the episode budget and the stop are kept.
#include <gtest/gtest.h>

#include <map>
#include <optional>
#include <tuple>
#include <vector>

#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/env.hpp"

namespace smarttaxi {
namespace {

using Step = std::tuple<std::uint32_t, std::uint32_t, double, std::uint32_t, bool, bool>;

// Acts by a fixed rule of the observation and the step within the episode (so the episodes of
// one env do not depend on what the other envs do), and logs every step it is shown.
std::uint32_t rule(std::uint32_t s, int t) { return (s * 31U + static_cast<std::uint32_t>(t) * 7U) % kNumActions; }

struct ScriptedBatchAgent {
  explicit ScriptedBatchAgent(std::uint32_t n) : t(n, 0), log(n) {}
  std::vector<int> t;
  std::vector<std::vector<Step>> log;     // per env
  std::map<std::int64_t, std::uint32_t> env_of;  // episode -> env
  int ended = 0;
  void seed(std::uint64_t) {}
  void begin_episode_of(std::uint32_t i, std::int64_t ep) {
    env_of[ep] = i;
    t[i] = 0;
  }
  void act_batch(std::span<const std::uint32_t> envs, std::span<const std::uint32_t> states, std::span<std::uint32_t> actions) {
    for (std::size_t k = 0; k < envs.size(); ++k) actions[k] = rule(states[k], t[envs[k]]);
  }
  void step_of(std::uint32_t i, std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool te, bool tr) {
    log[i].emplace_back(s, a, r, s2, te, tr);
    ++t[i];
  }
  void end_episode() { ++ended; }
  std::uint32_t num_envs() const { return static_cast<std::uint32_t>(t.size()); }
  double epsilon_of(std::uint32_t) const { return 0; }
  double alpha() const { return 0; }
};

struct ScriptedAgent {
  int t = 0;
  std::vector<Step> log;
  void seed(std::uint64_t) {}
  void begin_episode(std::int64_t) { t = 0; }
  std::uint32_t begin(std::uint32_t s) { return rule(s, 0); }
  std::uint32_t step(std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool te, bool tr) {
    log.emplace_back(s, a, r, s2, te, tr);
    ++t;
    return rule(s2, t);
  }
  void end_episode() {}
  double epsilon() const { return 0; }
  double alpha() const { return 0; }
};

TEST(BatchedRunner, EachEnvGetsTheEpisodesOfASingleEnvRun) {
  const TaxiModelPtr model = make_taxi_model(TaxiConfig{});
  constexpr std::uint32_t kEnvs = 4;
  TaxiEnv first(model);
  std::vector<TaxiEnv> rest(kEnvs - 1, TaxiEnv(model));
  std::vector<std::optional<Seed>> seeds(kEnvs);
  for (std::uint32_t i = 0; i < kEnvs; ++i) seeds[i] = batch_env_seed(Seed(11), 0, i);
  ScriptedBatchAgent batch(kEnvs);
  TrainOptions o;
  o.episodes = 41;
  std::vector<EpisodeRecord> records;
  const TrainSummary sum = train_batched(EnvBatch<TaxiEnv, TaxiEnv>{&first, std::span<TaxiEnv>(rest)},
                                         std::span<const std::optional<Seed>>(seeds), batch, o,
                                         [&](const EpisodeRecord& r) { records.push_back(r); });
  EXPECT_EQ(sum.episodes, 41);
  EXPECT_EQ(batch.ended, 41);
  ASSERT_EQ(records.size(), 41U);
  ASSERT_EQ(batch.env_of.size(), 41U);  // episodes 0..40, each started once
  std::int64_t steps = 0;
  for (const EpisodeRecord& r : records) steps += r.steps;
  EXPECT_EQ(sum.steps, steps);
  for (std::uint32_t i = 0; i < kEnvs; ++i) {
    SCOPED_TRACE(i);
    // The episodes env i ran, in order, against a single-env run on an env seeded alike.
    std::vector<EpisodeRecord> mine;
    for (const EpisodeRecord& r : records) {
      if (batch.env_of.at(r.episode) == i) mine.push_back(r);
    }
    ASSERT_GE(mine.size(), 2U);
    TaxiEnv env(model);
    ScriptedAgent single;
    TrainOptions so;
    so.episodes = static_cast<std::int64_t>(mine.size());
    so.env_seed = seeds[i];
    std::vector<EpisodeRecord> alone;
    train(env, single, so, [&](const EpisodeRecord& r) { alone.push_back(r); });
    EXPECT_EQ(single.log, batch.log[i]);
    for (std::size_t k = 0; k < mine.size(); ++k) {
      EXPECT_EQ(mine[k].start, alone[k].start);
      EXPECT_EQ(mine[k].steps, alone[k].steps);
      EXPECT_EQ(mine[k].ret, alone[k].ret);
      EXPECT_EQ(mine[k].success, alone[k].success);
    }
  }
  // Another env's seed gives other episodes (the envs are not copies of one another).
  EXPECT_NE(batch.log[0], batch.log[1]);
}

TEST(BatchedRunner, AStopStartsNoNewEpisodeAndShuffledIsRefused) {
  const TaxiModelPtr model = make_taxi_model(TaxiConfig{});
  TaxiEnv first(model);
  std::vector<TaxiEnv> rest(2, TaxiEnv(model));
  std::vector<std::optional<Seed>> seeds = {Seed(1), Seed(2), Seed(3)};
  ScriptedBatchAgent batch(3);
  TrainOptions o;
  o.episodes = 100;
  int calls = 0;
  const TrainSummary sum = train_batched(EnvBatch<TaxiEnv, TaxiEnv>{&first, std::span<TaxiEnv>(rest)},
                                         std::span<const std::optional<Seed>>(seeds), batch, o,
                                         [&](const EpisodeRecord&) { return ++calls < 5; });
  EXPECT_TRUE(sum.stopped);
  // The 5th episode stopped it; the episodes under way then still end, none starts.
  EXPECT_EQ(sum.episodes, calls);
  EXPECT_LE(static_cast<int>(batch.env_of.size()), 5 + 2);
  EXPECT_EQ(static_cast<int>(batch.env_of.size()), calls);
  o.start_order = StartOrder::shuffled;
  EXPECT_THROW(train_batched(EnvBatch<TaxiEnv, TaxiEnv>{&first, std::span<TaxiEnv>(rest)},
                             std::span<const std::optional<Seed>>(seeds), batch, o, [](const EpisodeRecord&) {}),
               Error);
}

}  // namespace
}  // namespace smarttaxi
