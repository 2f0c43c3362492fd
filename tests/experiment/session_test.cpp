// A run trained in pieces through checkpoints ends bit-identical to one trained at once.
#include "smarttaxi/session.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <zlib.h>

#include <chrono>
#include <cmath>
#include <thread>
#include <string>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

RunConfig config_for(const std::string& algo, EnvKind kind = EnvKind::taxi, bool rainy = false) {
  RunConfig c;
  c.env_kind = kind;
  c.taxi.is_rainy = rainy;
  const Preset p = tuned_preset(algo, rainy || kind != EnvKind::taxi);
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = 60;
  c.train.env_seed = 7;
  c.train.agent_seed = 11;
  return c;
}

// Every episode's record and trips, as a session hands them out.
struct Recorded {
  std::vector<EpisodeMetrics> episodes;
  std::vector<TripRecord> trips;
  void run(TrainingSession& s, std::int64_t n) {
    s.run(n, [&](const EpisodeMetrics& m) {
      episodes.push_back(m);
      for (const TripRecord& t : s.meter().episode_trips()) trips.push_back(t);
    });
  }
};

// Trains `c` at once, and in three pieces with a checkpoint and a fresh session in between.
void expect_resume_identical(const RunConfig& c) {
  TrainingSession whole(c);
  Recorded all;
  all.run(whole, c.train.episodes);
  ASSERT_TRUE(whole.finished());

  Recorded pieces;
  TrainingSession first(c);
  pieces.run(first, 17);
  const std::string ck1 = first.checkpoint();
  TrainingSession second = TrainingSession::resume(c, ck1, "checkpoint");
  EXPECT_EQ(second.episodes_done(), 17);
  pieces.run(second, 25);
  const std::string ck2 = second.checkpoint();
  TrainingSession third = TrainingSession::resume(c, ck2, "checkpoint");
  pieces.run(third, 1000);
  ASSERT_TRUE(third.finished());

  EXPECT_EQ(third.q(), whole.q()) << c.agent.algo;
  ASSERT_EQ(pieces.episodes.size(), all.episodes.size());
  for (std::size_t i = 0; i < all.episodes.size(); ++i) {
    EXPECT_EQ(pieces.episodes[i].rec.ret, all.episodes[i].rec.ret) << "episode " << i;
    EXPECT_EQ(pieces.episodes[i].rec.steps, all.episodes[i].rec.steps) << "episode " << i;
    EXPECT_EQ(pieces.episodes[i].fare, all.episodes[i].fare) << "episode " << i;
  }
  EXPECT_EQ(third.meter().cumulative(), whole.meter().cumulative());
  EXPECT_EQ(ledger_csv(pieces.trips), ledger_csv(all.trips));
  // The running sums are the sums of the records, added in order.
  double sum = 0, tail = 0;
  std::int64_t steps = 0;
  for (std::size_t i = 0; i < all.episodes.size(); ++i) {
    sum += all.episodes[i].rec.ret;
    steps += all.episodes[i].rec.steps;
    if (i + 100 >= all.episodes.size()) tail += all.episodes[i].rec.ret;
  }
  EXPECT_EQ(third.stats().return_sum(), sum);
  EXPECT_EQ(whole.stats().return_sum(), sum);
  EXPECT_EQ(third.stats().tail_sum(), tail);
  EXPECT_EQ(third.stats().steps(), steps);
}

TEST(Session, ResumeIsBitIdenticalForEveryLearningAgent) {
  for (const std::string a : {"sarsa", "expected-sarsa", "q-learning", "double-q", "dyna-q",
                 "prioritized-sweeping", "random"}) {
    RunConfig c = config_for(a);
    if (a == "dyna-q" || a == "prioritized-sweeping") c.agent.planning_steps = 5;
    expect_resume_identical(c);
  }
}

// A callback that throws stops the run after its episode and the session stays whole: a further
// run, or a resume from its checkpoint, continues as an uninterrupted run (it escaped the
// agent's loop: the session was left unseeded, a further run diverged at once and its
// checkpoint was refused as "the episodes do not match the fare meter").
TEST(Session, AThrowingCallbackStopsAtItsEpisodeAndLeavesTheSessionWhole) {
  for (const std::string a : {"q-learning", "dyna-q"}) {
    RunConfig c = config_for(a);
    if (a == "dyna-q") c.agent.planning_steps = 5;
    TrainingSession whole(c);
    std::vector<double> all;
    whole.run(200, [&](const EpisodeMetrics& m) { all.push_back(m.rec.ret); });
    TrainingSession s(c);
    std::vector<double> got;
    EXPECT_THROW(s.run(200, [&](const EpisodeMetrics& m) {
      got.push_back(m.rec.ret);
      if (m.rec.episode == 50) throw std::runtime_error("stop here");
    }), std::runtime_error);
    EXPECT_EQ(s.episodes_done(), 51) << a;
    TrainingSession resumed = TrainingSession::resume(c, s.checkpoint(), "checkpoint");
    std::vector<double> rest = got;
    s.run(200, [&](const EpisodeMetrics& m) { got.push_back(m.rec.ret); });
    resumed.run(200, [&](const EpisodeMetrics& m) { rest.push_back(m.rec.ret); });
    EXPECT_EQ(got, all) << a;
    EXPECT_EQ(rest, all) << a;
    EXPECT_EQ(s.q(), whole.q()) << a;
    EXPECT_EQ(resumed.q(), whole.q()) << a;
  }
}

TEST(Session, ShuffledStartsResumeBitIdenticalAndChangeTheRun) {
  RunConfig c = config_for("sarsa");
  c.train.start_order = StartOrder::shuffled;
  expect_resume_identical(c);
  TrainingSession shuffled(c);
  Recorded a;
  a.run(shuffled, c.train.episodes);
  c.train.start_order = StartOrder::env;
  TrainingSession plain(c);
  Recorded b;
  b.run(plain, c.train.episodes);
  ASSERT_EQ(a.episodes.size(), b.episodes.size());
  std::size_t other = 0;
  for (std::size_t i = 0; i < b.episodes.size(); ++i) {
    other += a.episodes[i].rec.start != b.episodes[i].rec.start ? 1 : 0;
  }
  EXPECT_GT(other, b.episodes.size() / 2);  // the starts are not the env's draws
}

TEST(Session, FirstOptimalEpisodeSurvivesAResume) {
  // Dyna-Q gets exactly optimal within a few dozen episodes; a run resumed after that point
  // reports the episode and steps of the uninterrupted run, not the first check after the resume.
  RunConfig c = config_for("dyna-q");
  c.agent.planning_steps = 20;
  c.train.episodes = 300;
  TrainingSession whole(c);
  whole.track_first_optimal(1);
  Recorded rec;
  rec.run(whole, c.train.episodes);
  const std::int64_t first = whole.first_optimal_episode();
  ASSERT_GE(first, 0);
  ASSERT_LT(first + 10, c.train.episodes);
  std::int64_t steps = 0;
  for (std::int64_t e = 0; e <= first; ++e) steps += rec.episodes[static_cast<std::size_t>(e)].rec.steps;
  EXPECT_EQ(whole.steps_to_optimal(), steps);

  TrainingSession part(c);
  part.track_first_optimal(1);
  part.run(first + 5);
  TrainingSession rest = TrainingSession::resume(c, part.checkpoint(), "ck");
  EXPECT_EQ(rest.first_optimal_episode(), first);
  rest.track_first_optimal(1);
  rest.run(c.train.episodes);
  EXPECT_EQ(rest.first_optimal_episode(), first);
  EXPECT_EQ(rest.steps_to_optimal(), whole.steps_to_optimal());

  // Checks every 7th episode only: the first multiple of 7 at or after it.
  TrainingSession sparse(c);
  sparse.track_first_optimal(7);
  sparse.run(c.train.episodes);
  EXPECT_GE(sparse.first_optimal_episode(), first);
  EXPECT_EQ((sparse.first_optimal_episode() + 1) % 7, 0);
  // Not tracked: -1.
  TrainingSession untracked(c);
  untracked.run(c.train.episodes);
  EXPECT_EQ(untracked.first_optimal_episode(), -1);
  EXPECT_EQ(untracked.steps_to_optimal(), -1);
}

// The exact learning curve (EpisodeMetrics::greedy_exact): where the session gives a value it is
// the greedy policy's exact mean return after that episode, as a full evaluation of the policy
// computes it independently of the incremental tracker (evaluate_deterministic); on the
// deterministic table after every episode until the first optimum, then every ceil(n/1000)-th.
TEST(Session, TheExactLearningCurveIsTheGreedyPolicysExactReturnAfterTheEpisode) {
  for (const std::string a : {"q-learning", "dyna-q"}) {
    RunConfig c = config_for(a);
    if (a == "dyna-q") c.agent.planning_steps = 5;
    c.train.episodes = 4000;  // K = 4
    TrainingSession s(c);
    s.track_first_optimal(1);
    s.track_exact_curve();
    const Optimum& opt = optimum_for(c, s.mdp());
    std::int64_t before = 0, after = 0;
    s.run(c.train.episodes, [&](const EpisodeMetrics& m) {
      const std::int64_t e = m.rec.episode;
      const bool searching = s.first_optimal_episode() < 0 || e <= s.first_optimal_episode();
      const bool expected = searching || (e + 1) % 4 == 0;
      ASSERT_EQ(!std::isnan(m.greedy_exact), expected) << a << " episode " << e;
      if (!expected) return;
      const GreedyEvaluation ev = evaluate_deterministic(s.mdp(), s.greedy(), opt.v, c.taxi.max_episode_steps);
      ASSERT_EQ(m.greedy_exact, ev.mean_return) << a << " episode " << e;
      ++(searching ? before : after);
    });
    ASSERT_GE(s.first_optimal_episode(), 0) << a;
    EXPECT_EQ(before, s.first_optimal_episode() + 1) << a;
    EXPECT_GT(after, 0) << a;  // it went on after the first optimum
  }
  // Rainy: the exact expected return every ceil(n/20) episodes; the weather env: never.
  RunConfig rainy = config_for("q-learning", EnvKind::taxi, true);
  rainy.train.episodes = 200;
  TrainingSession r(rainy);
  r.track_first_optimal(1);
  r.track_exact_curve();
  int values = 0;
  r.run(rainy.train.episodes, [&](const EpisodeMetrics& m) {
    ASSERT_EQ(!std::isnan(m.greedy_exact), (m.rec.episode + 1) % 10 == 0) << m.rec.episode;
    if (std::isnan(m.greedy_exact)) return;
    EXPECT_EQ(m.greedy_exact, assess_policy(rainy, r.mdp(), r.greedy(), 0).exact_return);
    ++values;
  });
  EXPECT_EQ(values, 20);
  RunConfig w = config_for("sarsa", EnvKind::weather);
  TrainingSession ws(w);
  ws.track_first_optimal(1);
  ws.track_exact_curve();
  ws.run(w.train.episodes, [&](const EpisodeMetrics& m) { EXPECT_TRUE(std::isnan(m.greedy_exact)); });
}

TEST(Session, ResumeIsBitIdenticalOnStochasticEnvs) {
  RunConfig rainy = config_for("dyna-q", EnvKind::taxi, true);
  rainy.agent.planning_steps = 5;
  expect_resume_identical(rainy);
  RunConfig weather = config_for("q-learning", EnvKind::weather);
  expect_resume_identical(weather);
  RunConfig blind = config_for("prioritized-sweeping", EnvKind::weather_blind);
  blind.agent.planning_steps = 5;
  expect_resume_identical(blind);
}

TEST(Session, CheckpointOfAnotherRunIsRefused) {
  const RunConfig a = config_for("sarsa");
  TrainingSession s(a);
  s.run(3);
  const std::string ck = s.checkpoint();
  RunConfig b = a;
  b.agent.gamma = 0.5;
  EXPECT_THROW(TrainingSession::resume(b, ck, "ck"), Error);
  RunConfig other_env = a;
  other_env.taxi.is_rainy = true;
  EXPECT_THROW(TrainingSession::resume(other_env, ck, "ck"), Error);
  // A flipped byte anywhere is caught by the checksum.
  std::string bad = ck;
  bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 0x01);
  EXPECT_THROW(TrainingSession::resume(a, bad, "ck"), Error);
  EXPECT_THROW(TrainingSession::resume(a, ck.substr(0, ck.size() - 9), "ck"), Error);
}

TEST(Session, PlannersAreNotSessions) {
  RunConfig c;
  c.agent.algo = "value-iteration";
  EXPECT_THROW(TrainingSession{c}, Error);
}

TEST(Session, EpisodeMoneyMatchesTheMeter) {
  RunConfig c = config_for("q-learning", EnvKind::weather);
  TrainingSession s(c);
  Recorded r;
  r.run(s, 40);
  Cents fare = 0, cost = 0;
  for (const auto& e : r.episodes) {
    fare += e.fare;
    cost += e.cost;
    EXPECT_GE(e.weather, 0);
  }
  EXPECT_EQ(fare, s.meter().cumulative().fare);
  EXPECT_EQ(cost, s.meter().cumulative().cost);
  Cents ledger = 0;
  for (const auto& t : r.trips) ledger += t.fare.total();
  EXPECT_EQ(ledger, fare);
  EXPECT_EQ(static_cast<long long>(r.trips.size()), s.meter().cumulative().trips);
  EXPECT_TRUE(s.meter().ledger().empty());  // the session's meter keeps no history
}

// Sets the format version byte of a binfile and recomputes its checksum, so only the version speaks.
std::string with_version(std::string b, unsigned char version) {
  b[8] = static_cast<char>(version);
  const auto crc = static_cast<std::uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size() - 4)));
  for (int i = 0; i < 4; ++i) b[b.size() - 4 + i] = static_cast<char>((crc >> (8 * i)) & 0xFFU);
  return b;
}

TEST(Checkpoint, OfAnOlderFormatIsRefusedSayingSo) {
  // Older checkpoints hold another layout (version 1: another agent generator's state; version
  // 2: episode records without the start state, no first optimal episode): resuming them could
  // not be bit-identical, so they are refused, while older Q-tables, whose layout did not
  // change, are still read.
  const RunConfig c = config_for("q-learning");
  TrainingSession s(c);
  s.run(3);
  const std::string bytes = s.checkpoint();
  ASSERT_EQ(static_cast<unsigned char>(bytes[8]), kBinFormatVersion);
  const std::string q = encode_qtable_binary("taxi-v3", 500, 6, s.q().values());
  for (unsigned char old = 1; old < kBinFormatVersion; ++old) {
    try {
      (void)TrainingSession::resume(c, with_version(bytes, old), "old.bin");
      ADD_FAILURE() << "a version-" << int{old} << " checkpoint was resumed";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("older smart-taxi"), std::string::npos) << e.what();
    }
    EXPECT_EQ(decode_qtable_binary(with_version(q, old), "q.bin", "taxi-v3", 500, 6), s.q().values());
  }
  EXPECT_THROW(decode_qtable_binary(with_version(q, kBinFormatVersion + 1), "q.bin", "taxi-v3", 500, 6), Error);
}

// train_seconds leaves the callbacks out by timing one in about 32 and letting it stand for the
// episodes since the last: one slow callback that is sampled makes the estimate exceed the wall
// time. The time was then clamped to 0 ("0 us" in `runs` for a compare run); now only what was
// measured is left out. A 20 ms callback on one episode k, for every k that can be the second
// timed one (the strides are 1..63): the time stays above 0 and within the wall time.
TEST(TrainingSession, OneSlowCallbackNeverMakesTheTrainingTimeZero) {
  RunConfig c;
  const Preset p = tuned_preset("q-learning");
  c.agent = p.agent;
  c.train = p.train;
  for (int k = 1; k <= 64; ++k) {
    TrainingSession s(c);
    const auto t0 = std::chrono::steady_clock::now();
    s.run(100, [k](const EpisodeMetrics& m) {
      if (m.rec.episode == k) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    });
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_GT(s.train_seconds(), 0.0) << "slow episode " << k;
    EXPECT_LE(s.train_seconds(), wall) << "slow episode " << k;
  }
}

}  // namespace
}  // namespace smarttaxi
