// The DQN agents through the one training path (TrainingSession): refused inputs, determinism on
// one thread, checkpoints that resume bit-identically, and the greedy network policy's exact
// evaluation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/deep.hpp"
#include "smarttaxi/encoders.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/world_env.hpp"

namespace smarttaxi {
namespace {

RunConfig dqn_config(const std::string& algo, std::int64_t episodes) {
  register_deep_algorithms();
  RunConfig c;
  const Preset p = tuned_preset(algo);
  c.agent = p.agent;
  c.train = p.train;
  c.train.episodes = episodes;
  c.train.env_seed = 3;
  c.train.agent_seed = 5;
  c.agent.params["learning_starts"] = 200;  // updates from the first episode on
  c.agent.params["buffer"] = 5000;
  return c;
}

std::string error_of(const RunConfig& c) {
  try {
    TrainingSession s(c);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Dqn, RegistersBothAlgorithmsOnce) {
  register_deep_algorithms();
  register_deep_algorithms();  // a second call does nothing
  EXPECT_TRUE(is_learning_algo("dqn"));
  EXPECT_TRUE(is_learning_algo("double-dqn"));
  EXPECT_NE(torch_version().find('.'), std::string::npos);
}

TEST(Dqn, RefusesTheIndexAsOneScalar) {
  RunConfig c = dqn_config("dqn", 5);
  c.agent.params["encoding"] = 0;
  EXPECT_NE(error_of(c).find("one scalar"), std::string::npos) << error_of(c);
  c.agent.params["encoding"] = 1.5;
  EXPECT_NE(error_of(c).find("whole number"), std::string::npos) << error_of(c);
  c.agent.params["encoding"] = 1;
  c.agent.params["target_every"] = 0;
  c.agent.params["tau"] = 0;
  EXPECT_NE(error_of(c).find("tau"), std::string::npos) << error_of(c);
}

// Bit-identical runs from the same seeds on one thread; another agent seed gives another net.
TEST(Dqn, DeterministicOnOneThread) {
  for (const char* algo : {"dqn", "double-dqn"}) {
    SCOPED_TRACE(algo);
    RunConfig c = dqn_config(algo, 25);
    c.agent.params["dueling"] = 1;
    c.agent.params["n_step"] = 3;
    c.agent.params["prioritized"] = 1;
    TrainingSession a(c), b(c);
    a.run(c.train.episodes);
    b.run(c.train.episodes);
    EXPECT_EQ(a.stats().steps(), b.stats().steps());
    EXPECT_EQ(a.q().values(), b.q().values());
    c.train.agent_seed = 6;
    TrainingSession other(c);
    other.run(c.train.episodes);
    EXPECT_NE(a.q().values(), other.q().values());
  }
}

// Killed and resumed from a checkpoint (network, target, Adam, replay, generators), a run ends
// as the uninterrupted one, bit for bit.
TEST(Dqn, CheckpointResumesBitIdentical) {
  std::vector<double> without_schedules;
  for (int variant : {0, 1, 2}) {
    const bool polyak = variant == 1;
    SCOPED_TRACE(variant);
    RunConfig c = dqn_config("double-dqn", 30);
    c.agent.params["n_step"] = 2;
    if (polyak) c.agent.params["target_every"] = 0;
    if (variant == 2) {
      // The discount and rate schedules: read from the env steps, which the checkpoint holds.
      c.agent.params["gamma_steps"] = 3000;
      c.agent.params["gamma_final"] = 0.999;
      c.agent.params["lr_steps"] = 3000;
      c.agent.params["lr_final"] = 1e-5;
    }
    TrainingSession whole(c);
    whole.run(c.train.episodes);
    TrainingSession first(c);
    first.run(13);
    const std::string ck = first.checkpoint();
    TrainingSession second = TrainingSession::resume(c, ck, "checkpoint.bin");
    second.run(c.train.episodes);
    ASSERT_TRUE(second.finished());
    EXPECT_EQ(whole.stats().steps(), second.stats().steps());
    EXPECT_EQ(whole.q().values(), second.q().values());
    EXPECT_EQ(whole.learner_files(), second.learner_files());
    if (variant == 0) without_schedules = whole.q().values();
    if (variant == 2) {
      EXPECT_NE(whole.q().values(), without_schedules);  // the schedules are read
    }
  }
}

// The update is hand-written (forward and backward passes, Huber, clipping, Adam; src/deep/dqn.cpp):
// a wrong gradient in any branch of it (linear or dueling head, a second hidden layer, the Double
// DQN target, the prioritized weights) would keep the greedy policy far from Taxi-v3's optimum.
// The tuned preset reached it in 10 of 10 seeds within 35,156 env steps (docs/deep.md); the
// variants get the done-when's budget of 300,000.
TEST(Dqn, EveryBranchOfTheUpdateLearnsTaxiV3ToTheExactOptimum) {
  struct Variant {
    const char* algo;
    std::vector<std::pair<std::string, double>> params;
  };
  const std::vector<Variant> variants = {
      {"dqn", {}},
      {"double-dqn", {{"dueling", 1}, {"layers", 2}, {"n_step", 3}, {"prioritized", 1}}},
  };
  for (const Variant& v : variants) {
    SCOPED_TRACE(v.algo);
    register_deep_algorithms();
    RunConfig c;
    const Preset p = tuned_preset(v.algo);
    c.agent = p.agent;
    c.train = p.train;
    c.train.episodes = 100'000;
    c.train.env_seed = 1;
    c.train.agent_seed = 1;
    for (const auto& [name, value] : v.params) c.agent.params[name] = value;
    TrainingSession s(c);
    s.track_first_optimal(1);
    s.run_while(c.train.episodes, [&](const EpisodeMetrics&) { return s.first_optimal_episode() < 0 && s.stats().steps() < 300'000; });
    EXPECT_GE(s.first_optimal_episode(), 0) << "not exactly optimal within " << s.stats().steps() << " env steps";
  }
}

TEST(Dqn, DamagedCheckpointIsOneError) {
  RunConfig c = dqn_config("dqn", 5);
  TrainingSession s(c);
  s.run(5);
  const std::string ck = s.checkpoint();
  for (std::size_t cut : {ck.size() / 3, ck.size() - 100, ck.size() - 1}) {
    EXPECT_THROW(TrainingSession::resume(c, ck.substr(0, cut), "checkpoint.bin"), Error) << cut;
  }
  std::string flipped = ck;
  flipped[flipped.size() - 200] ^= 0x5a;
  EXPECT_THROW(TrainingSession::resume(c, flipped, "checkpoint.bin"), Error);
}

// The network file is torch's own archive (a zip) of the online net. Read back and run by
// libtorch's forward pass, it gives the Q table the agent acts on and the session judges (its own
// C++ forward pass over the same weights), to float rounding; for each architecture option.
TEST(Dqn, NetworkFileGivesTheAgentsQTable) {
  for (int variant = 0; variant < 3; ++variant) {
    SCOPED_TRACE(variant);
    RunConfig c = dqn_config("dqn", 8);
    if (variant == 1) c.agent.params["dueling"] = 1;
    if (variant == 2) {
      c.agent.params["layers"] = 2;
      c.agent.params["encoding"] = 2;  // factored
    }
    TrainingSession s(c);
    s.run(c.train.episodes);
    const auto files = s.learner_files();
    ASSERT_EQ(files.size(), 1u);
    EXPECT_EQ(files[0].first, "network.pt");
    EXPECT_EQ(files[0].second.substr(0, 2), "PK");
    const ObservationEncoder enc =
        ObservationEncoder::taxi(TaxiEnv(c.taxi).model(), variant == 2 ? Encoding::factored : Encoding::one_hot);
    const QTable q = network_q_table(files[0].second, c.agent, enc, 6, "network.pt");
    ASSERT_EQ(q.values().size(), s.q().values().size());
    double worst = 0, spread = 0;
    for (std::size_t i = 0; i < q.values().size(); ++i) {
      worst = std::max(worst, std::abs(q.values()[i] - s.q().values()[i]));
      spread = std::max(spread, std::abs(q.values()[i]));
    }
    EXPECT_LT(worst, 1e-5 * std::max(1.0, spread));
    EXPECT_GT(spread, 0.1);  // a trained net, not zeros

    // Another architecture, a cut file, flipped bytes: one smarttaxi::Error each.
    AgentConfig wider = c.agent;
    wider.params["hidden"] = 32;
    EXPECT_THROW(network_q_table(files[0].second, wider, enc, 6, "network.pt"), Error);
    EXPECT_THROW(network_q_table(files[0].second.substr(0, files[0].second.size() / 2), c.agent, enc, 6, "network.pt"),
                 Error);
    EXPECT_THROW(network_q_table("not a zip", c.agent, enc, 6, "network.pt"), Error);
  }
}

// The greedy policy and the table the session judges are the network's: after training, the
// greedy action of each state is the argmax of its Q row over the exploit mask, and the exact
// evaluation runs on it from every start.
TEST(Dqn, GreedyPolicyIsTheNetworksArgmax) {
  RunConfig c = dqn_config("dqn", 20);
  TrainingSession s(c);
  s.run(c.train.episodes);
  const QTable& q = s.q();
  const Policy p = s.greedy();
  const ActionMasks& m = s.exploit_masks();
  ASSERT_EQ(m.size(), q.num_states());
  std::uint32_t differs_from_unmasked = 0;
  for (std::uint32_t st = 0; st < q.num_states(); ++st) {
    EXPECT_EQ(p[st], q.argmax(st, m[st])) << st;
    EXPECT_NE((m[st] >> p[st]) & 1U, 0U) << st;
    differs_from_unmasked += p[st] != q.argmax(st) ? 1 : 0;
  }
  EXPECT_GT(differs_from_unmasked, 0u);  // the mask matters: not the plain argmax
}

}  // namespace
}  // namespace smarttaxi

namespace smarttaxi {
namespace {

// The DQN of `c` on a WorldEnv of `model` (features from the world encoder, no masks, no
// table), trained with c's episodes and seeds.
struct WorldDqn {
  std::unique_ptr<Learner> learner;
  TrainSummary summary;
};
WorldDqn train_world_dqn(const RunConfig& c, const std::shared_ptr<const TaxiModel>& model) {
  const ActionMasks none;
  auto encoder = [model](Encoding e) { return ObservationEncoder::world(model, e); };
  WorldDqn out;
  out.learner = find_algorithm("dqn").make(
      LearnerArgs{model->num_states(), kNumActions, c.agent, none, none, c.train.agent_seed, model.get(), encoder});
  WorldEnv env(model);
  TrainOptions o;
  o.episodes = c.train.episodes;
  o.env_seed = Seed(c.train.env_seed);
  o.agent_seed = c.train.agent_seed;
  out.summary = out.learner->train(env, o, {});
  return out;
}

// The DQN on a world without a table (features and masks computed per state from the model, no
// per-state table) learns what it learns through the session on the table: WorldEnv steps as
// TaxiEnv with one passenger, so the same seeds give the same network, and its greedy actions
// (read one state at a time) are the session's greedy policy from every state.
TEST(Dqn, TrainsOnAWorldWithoutATableAsOnTheTable) {
  RunConfig c = dqn_config("dqn", 30);
  const auto model = std::make_shared<const TaxiModel>(TaxiConfig{}, TaxiMap::gymnasium(), 1, false);
  std::vector<Policy> policies;
  for (const double encoding : {2.0, 3.0}) {  // factored, relative
    SCOPED_TRACE(encoding);
    c.agent.params["encoding"] = encoding;
    TrainingSession session(c);
    session.run(c.train.episodes);
    const WorldDqn w = train_world_dqn(c, model);
    const std::unique_ptr<Learner>& learner = w.learner;
    EXPECT_EQ(w.summary.steps, session.stats().steps());
    const Policy greedy = session.greedy();
    std::uint32_t differ = 0;
    for (std::uint32_t s = 0; s < model->num_states(); ++s) differ += learner->greedy_action(s) != greedy[s] ? 1 : 0;
    EXPECT_EQ(differ, 0U);
    // It builds no Q table over the world's observations.
    EXPECT_THROW(learner->q(), Error);
    policies.push_back(greedy);
  }
  EXPECT_NE(policies[0], policies[1]);  // the relative features are another input, so another net
  // The relative encoding is refused on the weather env with one line.
  RunConfig weather_run = c;
  weather_run.env_kind = EnvKind::weather;
  EXPECT_NE(error_of(weather_run).find("relative encoding"), std::string::npos) << error_of(weather_run);
  // One-hot features over a world without a table are refused with one line.
  c.agent.params["encoding"] = 1;
  const ActionMasks none;
  auto encoder = [model](Encoding e) { return ObservationEncoder::world(model, e); };
  EXPECT_THROW(find_algorithm("dqn").make(LearnerArgs{model->num_states(), kNumActions, c.agent, none, none, 1,
                                                       model.get(), encoder}),
               Error);
}

// Batched collection (3 envs in lockstep on a world without a table, taxi5x5 built without
// one): the run has its episodes and is the same for the same seeds, and it is not the one-env
// run (the other envs' episodes go into the replay too). The session refuses it with one line.
TEST(Dqn, BatchedCollectionIsDeterministic) {
  RunConfig c = dqn_config("dqn", 30);
  c.agent.params["encoding"] = 2;
  const auto model = std::make_shared<const TaxiModel>(TaxiConfig{}, TaxiMap::gymnasium(), 1, false);
  auto run = [&](double envs) {
    c.agent.params["envs"] = envs;
    const WorldDqn w = train_world_dqn(c, model);
    EXPECT_EQ(w.summary.episodes, c.train.episodes);
    std::vector<std::uint32_t> greedy(model->num_states());
    for (std::uint32_t s = 0; s < model->num_states(); ++s) greedy[s] = w.learner->greedy_action(s);
    return std::make_pair(w.summary.steps, greedy);
  };
  const auto a = run(3), b = run(3), one = run(1);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, one);
  c.agent.params["envs"] = 3;
  try {
    TrainingSession s(c);
    s.run(2);
    ADD_FAILURE() << "the session ran envs = 3";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("envs > 1"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace smarttaxi
