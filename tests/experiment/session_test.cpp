// A run trained in pieces through checkpoints ends bit-identical to one trained at once.
#include "smarttaxi/session.hpp"

#include <gtest/gtest.h>
#include <zlib.h>

#include <string>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/binfile.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

RunConfig config_for(Algo algo, EnvKind kind = EnvKind::taxi, bool rainy = false) {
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

// Trains `c` at once, and in three pieces with a checkpoint and a fresh session in between.
void expect_resume_identical(const RunConfig& c) {
  TrainingSession whole(c);
  whole.run(c.train.episodes);
  ASSERT_TRUE(whole.finished());

  TrainingSession first(c);
  first.run(17);
  const std::string ck1 = first.checkpoint();
  TrainingSession second = TrainingSession::resume(c, ck1, "checkpoint");
  EXPECT_EQ(second.episodes_done(), 17);
  second.run(25);
  const std::string ck2 = second.checkpoint();
  TrainingSession third = TrainingSession::resume(c, ck2, "checkpoint");
  third.run(1000);
  ASSERT_TRUE(third.finished());

  EXPECT_EQ(third.q(), whole.q()) << algo_name(c.agent.algo);
  ASSERT_EQ(third.episodes().size(), whole.episodes().size());
  for (std::size_t i = 0; i < whole.episodes().size(); ++i) {
    EXPECT_EQ(third.episodes()[i].rec.ret, whole.episodes()[i].rec.ret) << "episode " << i;
    EXPECT_EQ(third.episodes()[i].rec.steps, whole.episodes()[i].rec.steps) << "episode " << i;
    EXPECT_EQ(third.episodes()[i].fare, whole.episodes()[i].fare) << "episode " << i;
  }
  EXPECT_EQ(third.meter().cumulative(), whole.meter().cumulative());
  EXPECT_EQ(third.meter().ledger().size(), whole.meter().ledger().size());
}

TEST(Session, ResumeIsBitIdenticalForEveryLearningAgent) {
  for (Algo a : {Algo::sarsa, Algo::expected_sarsa, Algo::q_learning, Algo::double_q, Algo::dyna_q,
                 Algo::prioritized_sweeping, Algo::random}) {
    RunConfig c = config_for(a);
    if (a == Algo::dyna_q || a == Algo::prioritized_sweeping) c.agent.planning_steps = 5;
    expect_resume_identical(c);
  }
}

TEST(Session, ShuffledStartsResumeBitIdenticalAndChangeTheRun) {
  RunConfig c = config_for(Algo::sarsa);
  c.train.start_order = StartOrder::shuffled;
  expect_resume_identical(c);
  TrainingSession shuffled(c);
  shuffled.run(c.train.episodes);
  c.train.start_order = StartOrder::env;
  TrainingSession plain(c);
  plain.run(c.train.episodes);
  ASSERT_EQ(shuffled.episodes().size(), plain.episodes().size());
  std::size_t other = 0;
  for (std::size_t i = 0; i < plain.episodes().size(); ++i) {
    other += shuffled.episodes()[i].rec.start != plain.episodes()[i].rec.start ? 1 : 0;
  }
  EXPECT_GT(other, plain.episodes().size() / 2);  // the starts are not the env's draws
}

TEST(Session, ResumeIsBitIdenticalOnStochasticEnvs) {
  RunConfig rainy = config_for(Algo::dyna_q, EnvKind::taxi, true);
  rainy.agent.planning_steps = 5;
  expect_resume_identical(rainy);
  RunConfig weather = config_for(Algo::q_learning, EnvKind::weather);
  expect_resume_identical(weather);
  RunConfig blind = config_for(Algo::prioritized_sweeping, EnvKind::weather_blind);
  blind.agent.planning_steps = 5;
  expect_resume_identical(blind);
}

TEST(Session, CheckpointOfAnotherRunIsRefused) {
  const RunConfig a = config_for(Algo::sarsa);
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
  c.agent.algo = Algo::value_iteration;
  EXPECT_THROW(TrainingSession{c}, Error);
}

TEST(Session, EpisodeMoneyMatchesTheMeter) {
  RunConfig c = config_for(Algo::q_learning, EnvKind::weather);
  TrainingSession s(c);
  s.run(40);
  Cents fare = 0, cost = 0;
  for (const auto& e : s.episodes()) {
    fare += e.fare;
    cost += e.cost;
    EXPECT_GE(e.weather, 0);
  }
  EXPECT_EQ(fare, s.meter().cumulative().fare);
  EXPECT_EQ(cost, s.meter().cumulative().cost);
  Cents ledger = 0;
  for (const auto& t : s.meter().ledger()) ledger += t.fare.total();
  EXPECT_EQ(ledger, fare);
}

TEST(Checkpoint, OfAnOlderFormatIsRefusedSayingSo) {
  // A version-1 checkpoint holds another agent generator's state: resuming it could not be
  // bit-identical, so it is refused (with a valid checksum, so only the version speaks), while a
  // version-1 Q-table, whose layout did not change, is still read.
  const RunConfig c = config_for(Algo::q_learning);
  TrainingSession s(c);
  s.run(3);
  std::string bytes = s.checkpoint();
  ASSERT_EQ(static_cast<unsigned char>(bytes[8]), kBinFormatVersion);
  bytes[8] = 1;
  const auto crc = static_cast<std::uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size() - 4)));
  for (int i = 0; i < 4; ++i) bytes[bytes.size() - 4 + i] = static_cast<char>((crc >> (8 * i)) & 0xFFU);
  try {
    (void)TrainingSession::resume(c, bytes, "old.bin");
    FAIL() << "a version-1 checkpoint was resumed";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("older smart-taxi"), std::string::npos) << e.what();
  }
  std::string q = encode_qtable_binary("taxi-v3", 500, 6, s.q().values());
  q[8] = 1;
  const auto qcrc = static_cast<std::uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(q.data()), static_cast<uInt>(q.size() - 4)));
  for (int i = 0; i < 4; ++i) q[q.size() - 4 + i] = static_cast<char>((qcrc >> (8 * i)) & 0xFFU);
  EXPECT_EQ(decode_qtable_binary(q, "q.bin", "taxi-v3", 500, 6), s.q().values());
}

}  // namespace
}  // namespace smarttaxi
