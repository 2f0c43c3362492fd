// Factored R-max (agents/factored_rmax.hpp): its learnt model equals the true model wherever it
// has learnt it (against TaxiModel's table on taxi5x5 and taxi10x10 with one passenger, and
// against TaxiModel::outcomes with two), the sharing across passenger configurations, the tuned
// preset's promise on Taxi-v3 through the session, the checkpoint, and its errors.
#include <gtest/gtest.h>

#include <memory>

#include "smarttaxi/agents.hpp"
#include "smarttaxi/agents/factored_rmax.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/world_env.hpp"
#include "smarttaxi/world_vi.hpp"
#include "support/error_of.hpp"

namespace smarttaxi {
namespace {

using test::error_of;

AgentConfig tuned_config() {
  AgentConfig c = tuned_preset("factored-rmax").agent;
  return c;
}

// Every pair the learnt model predicts, against the true outcomes. Returns the pairs compared.
std::uint64_t expect_model_matches(const FactoredTaxiModel& learnt, const TaxiModel& truth) {
  std::uint64_t compared = 0;
  Outcome p[FactoredTaxiModel::kMaxOutcomes];
  Outcome t[TaxiModel::kMaxOutcomes];
  for (std::uint32_t s = 0; s < truth.num_states(); ++s) {
    for (std::uint32_t a = 0; a < kNumActions; ++a) {
      const std::uint32_t n = learnt.predict(s, a, p);
      if (n == 0) continue;
      const std::uint32_t m = truth.outcomes(s, a, t);
      ++compared;
      EXPECT_EQ(n, m) << "state " << s << " action " << a;
      if (n != m) return compared;
      for (std::uint32_t k = 0; k < n; ++k) {
        EXPECT_EQ(p[k].next, t[k].next) << "state " << s << " action " << a;
        EXPECT_EQ(p[k].reward, t[k].reward) << "state " << s << " action " << a;
        EXPECT_EQ(p[k].terminated, t[k].terminated) << "state " << s << " action " << a;
        EXPECT_EQ(p[k].prob, t[k].prob);
        if (p[k].next != t[k].next || p[k].reward != t[k].reward) return compared;
      }
    }
  }
  return compared;
}

// Trains the agent directly on an env for `episodes` episodes (runner.hpp's loop).
template <class Env>
FactoredRmaxAgent trained(Env& env, const TaxiModel& world, std::int64_t episodes, std::uint64_t seed) {
  FactoredRmaxAgent agent(world, tuned_config(), seed);
  TrainOptions o;
  o.episodes = episodes;
  o.env_seed = Seed(seed);
  o.agent_seed = seed;
  train(env, agent, o, [](const EpisodeRecord&) {});
  return agent;
}

TEST(FactoredRmax, LearntModelEqualsTheTableWhereLearntOnTaxi5x5) {
  TaxiEnv env;
  // Early (partly learnt) and late: whatever it predicts is the truth.
  for (std::int64_t episodes : {1, 3, 20}) {
    const FactoredRmaxAgent agent = trained(env, env.model(), episodes, 7);
    const std::uint64_t compared = expect_model_matches(agent.model(), env.model());
    EXPECT_GT(compared, 0U);
    if (episodes == 20) {
      // By then every move factor is known, so every move pair of all 500 states is predicted.
      EXPECT_EQ(agent.model().known_moves(), 25U * 4U);
      EXPECT_GE(compared, 500U * 4U);
    }
  }
}

TEST(FactoredRmax, LearntModelEqualsTheTableWhereLearntOnTaxi10x10) {
  TaxiConfig c;
  TaxiEnv env(std::make_shared<const TaxiModel>(c, TaxiMap::taxi10x10(), 1, true));
  const FactoredRmaxAgent agent = trained(env, env.model(), 30, 3);
  EXPECT_EQ(agent.model().known_moves(), 100U * 4U);
  EXPECT_GE(expect_model_matches(agent.model(), env.model()), 7200U * 4U);
}

TEST(FactoredRmax, SharesContextsAcrossPassengersOnTwoPassengerWorlds) {
  // Two passengers on taxi5x5 (20,000 states): trained on the on-the-fly env, the model predicts
  // the pickups and dropoffs of configurations it never saw, and each prediction is the truth.
  TaxiConfig c;
  const auto world = std::make_shared<const TaxiModel>(c, TaxiMap::gymnasium(), 2, false);
  WorldEnv env(world);
  const FactoredRmaxAgent agent = trained(env, *world, 30, 5);
  EXPECT_GT(expect_model_matches(agent.model(), *world), 0U);
  // Pickup and Dropoff predicted in far more states than the at most 30 x 200 it stepped from.
  std::uint64_t predicted = 0;
  Outcome o[FactoredTaxiModel::kMaxOutcomes];
  for (std::uint32_t s = 0; s < world->num_states(); ++s) {
    predicted += agent.model().predict(s, kPickup, o) > 0 ? 1 : 0;
    predicted += agent.model().predict(s, kDropoff, o) > 0 ? 1 : 0;
  }
  EXPECT_GT(predicted, 2U * 30U * 200U * 2U);
}

TEST(FactoredRmax, WorldAgentExploresThenPlansTheOptimumOnTwoPassengers) {
  // The agent for worlds without a Q table, on taxi5x5 with 2 passengers stepped on the fly:
  // it explores until nothing unknown is reachable from a start, plans, and its values are V* (exact
  // value iteration on the true model) at every start; its greedy actions then follow V*.
  TaxiConfig c;
  const auto world = std::make_shared<const TaxiModel>(c, TaxiMap::gymnasium(), 2, false);
  WorldEnv env(world);
  FactoredRmaxWorldAgent agent(*world, tuned_config(), 9, 1U << 16);
  std::int64_t steps = 0;
  bool planned_at_start = false;
  for (int ep = 0; ep < 200 && !planned_at_start; ++ep) {
    std::uint32_t s = ep == 0 ? env.reset(Seed(9)).obs : env.reset().obs;
    std::uint32_t a = agent.begin(s);
    planned_at_start = agent.planned();
    for (; !planned_at_start;) {
      const StepResult x = env.step_unchecked(a);
      ++steps;
      a = agent.step(s, a, x.reward, x.obs, x.terminated, x.truncated);
      if (x.terminated || x.truncated) break;
      s = x.obs;
    }
  }
  ASSERT_TRUE(planned_at_start) << steps << " steps";
  const WorldSolveResult vi = solve_world(*world);
  Outcome o[TaxiModel::kMaxOutcomes];
  for (std::uint32_t s = 0; s < world->num_states(); ++s) {
    if (!world->is_start(s)) continue;
    ASSERT_EQ(static_cast<double>(agent.values()[s]), vi.value(s)) << "start " << s;
    const std::uint32_t a = agent.greedy_action(s);
    ASSERT_EQ(world->outcomes(s, a, o), 1U);
    ASSERT_EQ(o[0].reward + (o[0].terminated ? 0.0 : vi.value(o[0].next)), vi.value(s)) << "start " << s;
  }
}

TEST(FactoredRmax, TunedPresetIsExactlyOptimalOnTaxiV3ThroughTheSession) {
  TaxiEnv env;
  const PlanningResult vi = value_iteration(env.mdp());
  const Preset p = tuned_preset("factored-rmax");
  RunConfig c;
  c.agent = p.agent;
  c.train = p.train;
  TrainingSession s(c);
  s.track_first_optimal();
  s.run(c.train.episodes);
  const GreedyEvaluation ev = evaluate_deterministic(env.mdp(), s.greedy(), vi.v);
  EXPECT_TRUE(ev.optimal()) << ev.num_optimal << "/300 starts, mean " << ev.mean_return;
  EXPECT_GE(s.first_optimal_episode(), 0);
}

TEST(FactoredRmax, CheckpointResumesBitIdentically) {
  RunConfig c;
  const Preset p = tuned_preset("factored-rmax");
  c.agent = p.agent;
  c.train = p.train;
  TrainingSession whole(c);
  whole.run(6);
  TrainingSession first(c);
  first.run(2);
  TrainingSession second = TrainingSession::resume(c, first.checkpoint(), "checkpoint.bin");
  second.run(4);
  EXPECT_EQ(whole.q(), second.q());
}

TEST(FactoredRmax, BadInputIsOneError) {
  RunConfig c;
  c.agent = tuned_config();
  c.agent.params["known"] = 0;
  EXPECT_NE(error_of([&] { c.agent.validate(); }).find("known"), std::string::npos);
  TaxiConfig t;
  const TaxiModel big(t, TaxiMap::taxi10x10(), 3, false);
  EXPECT_EQ(error_of([&] { FactoredRmaxAgent a(big, tuned_config(), 1); }),
            "factored-rmax plans on a table of 2097152 states at most; this world has 51200000");
  TaxiConfig fickle;
  fickle.fickle_passenger = true;
  const TaxiModel fm(fickle);
  EXPECT_EQ(error_of([&] { FactoredRmaxAgent a(fm, tuned_config(), 1); }),
            "factored-rmax does not model a fickle passenger");
  RunConfig w;
  w.agent = tuned_config();
  w.env_kind = EnvKind::weather;
  EXPECT_EQ(error_of([&] { TrainingSession s(w); }),
            "factored-rmax learns the Taxi world's factors: it needs the taxi env (not a weather env)");
  // A damaged checkpoint payload.
  TaxiEnv env;
  FactoredRmaxAgent agent(env.model(), tuned_config(), 1);
  ByteWriter bw;
  agent.save_state(bw);
  std::string bytes = bw.bytes();
  bytes[8] = static_cast<char>(0x7f);  // the first move count no longer sums to its total
  ByteReader br(bytes, "checkpoint");
  EXPECT_NE(error_of([&] { agent.load_state(br); }).find("damaged factored model"), std::string::npos);
}

}  // namespace
}  // namespace smarttaxi
