// The on-the-fly world env (world_env.hpp): step for step equal to the table env where a table
// exists (same seed, same reset stream), Gymnasium's categorical_sample for the starts on worlds
// without a table, and its errors.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <vector>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_env.hpp"
#include "support/error_of.hpp"

namespace smarttaxi {
namespace {

using test::error_of;

TaxiModelPtr model_of(const TaxiConfig& c, const TaxiMap& map, int passengers, bool table) {
  return std::make_shared<const TaxiModel>(c, map, passengers, table);
}

// Steps both envs with the same pseudo-random actions (its own generator) over many episodes,
// seeded reset first, then unseeded ones: every observation, reward, flag, prob and mask equal.
void expect_lockstep(const TaxiConfig& c, const TaxiMap& map, int passengers, std::uint64_t seed) {
  TaxiEnv table(model_of(c, map, passengers, true));
  WorldEnv fly(model_of(c, map, passengers, false));
  FastRng actions(seed * 7 + 1);
  for (int ep = 0; ep < 60; ++ep) {
    const ResetResult a = ep == 0 ? table.reset(Seed(seed)) : table.reset();
    const ResetResult b = ep == 0 ? fly.reset(Seed(seed)) : fly.reset();
    ASSERT_EQ(a.obs, b.obs) << "episode " << ep;
    ASSERT_EQ(a.action_mask, b.action_mask);
    for (;;) {
      const std::uint32_t act = actions.below(6);
      const StepResult x = table.step(static_cast<int>(act));
      const StepResult y = fly.step(static_cast<int>(act));
      ASSERT_EQ(x.obs, y.obs) << "episode " << ep << " step " << table.elapsed_steps();
      ASSERT_EQ(x.reward, y.reward);
      ASSERT_EQ(x.terminated, y.terminated);
      ASSERT_EQ(x.truncated, y.truncated);
      ASSERT_EQ(x.prob, y.prob);
      ASSERT_EQ(x.action_mask, y.action_mask);
      if (x.terminated || x.truncated) break;
    }
  }
  // The generators have drawn the same stream.
  EXPECT_EQ(table.rng().random(), fly.rng().random());
}

TEST(WorldEnv, EqualsTheTableEnvStepForStepOnOnePassengerWorlds) {
  TaxiConfig c;
  c.max_episode_steps = 60;
  expect_lockstep(c, TaxiMap::gymnasium(), 1, 3);
  expect_lockstep(c, TaxiMap::taxi10x10(), 1, 11);
  TaxiConfig rainy = c;
  rainy.is_rainy = true;
  expect_lockstep(rainy, TaxiMap::gymnasium(), 1, 5);
  rainy.version = TaxiVersion::v4;
  expect_lockstep(rainy, TaxiMap::taxi10x10(), 1, 8);
}

TEST(WorldEnv, EqualsTheTableEnvOnTwoPassengers) {
  TaxiConfig c;
  c.max_episode_steps = 80;
  expect_lockstep(c, TaxiMap::gymnasium(), 2, 21);
}

TEST(WorldEnv, StartsFollowGymnasiumsCategoricalSample) {
  // Against Gymnasium's rule written out plainly: weight 1/n on each start, running sums by
  // sequential addition over all states in id order, the first state whose sum exceeds u, state 0
  // if none. On taxi10x10 with 2 passengers (313,600 starts, many chunks of stored sums), at
  // draws on both sides of chunk edges, and the end of the sums.
  TaxiConfig c;
  const auto model = model_of(c, TaxiMap::taxi10x10(), 2, false);
  const WorldEnv fly(model);
  const double w = 1.0 / static_cast<double>(model->num_start_states());
  auto gymnasium = [&](double u) -> std::uint32_t {
    double run = 0;
    for (std::uint32_t s = 0; s < model->num_states(); ++s) {
      if (!model->is_start(s)) continue;
      run += w;
      if (run > u) return s;
    }
    return 0;
  };
  double last = 0;
  for (std::uint64_t k = 0; k < model->num_start_states(); ++k) last += w;
  std::vector<double> us = {0.0, 1e-9, 0.25, 0.5, 0.75, 0.999999, last, std::nextafter(last, 0.0)};
  for (std::uint64_t k : {4095ULL, 4096ULL, 4097ULL, 8191ULL, 8192ULL, 300000ULL, 313599ULL}) {
    us.push_back(static_cast<double>(k) * w);
    us.push_back(std::nextafter(static_cast<double>(k) * w, 0.0));
  }
  for (double u : us) EXPECT_EQ(fly.start_for(u), gymnasium(u)) << u;
  if (last < 1.0) {
    EXPECT_EQ(fly.start_for(last), 0U);  // Gymnasium's fallback
  }
}

TEST(WorldEnv, RunsAWorldWithoutATable) {
  TaxiConfig c;
  WorldEnv env(model_of(c, TaxiMap::taxi10x10(), 3, false));
  EXPECT_EQ(env.num_states(), 51200000U);
  EXPECT_TRUE(env.mdp().begin.empty());
  const std::uint32_t s = env.reset(Seed(4)).obs;
  EXPECT_TRUE(env.model().is_start(s));
  int steps = 0;
  for (; steps < 500; ++steps) {
    const StepResult r = env.step(steps % 4);
    if (r.truncated) break;
  }
  EXPECT_EQ(steps + 1, 200);  // the time limit
}

TEST(WorldEnv, BadInputIsOneError) {
  TaxiConfig c;
  WorldEnv env(model_of(c, TaxiMap::gymnasium(), 1, false));
  EXPECT_EQ(error_of([&] { (void)env.reset(); }),
            "reset() without a seed before any seeded reset: the world env has no hidden seed; reset(seed) first");
  EXPECT_EQ(error_of([&] { (void)env.step(0); }), "step() called before reset(): reset the environment first");
  (void)env.reset(Seed(1));
  EXPECT_EQ(error_of([&] { (void)env.step(6); }),
            "invalid action 6: actions are 0..5 (South, North, East, West, Pickup, Dropoff)");
  EXPECT_EQ(error_of([&] { (void)env.step(-1); }),
            "invalid action -1: actions are 0..5 (South, North, East, West, Pickup, Dropoff)");
  TaxiConfig fickle;
  fickle.fickle_passenger = true;
  EXPECT_EQ(error_of([&] { WorldEnv e(model_of(fickle, TaxiMap::gymnasium(), 1, false)); }),
            "the on-the-fly world env does not simulate a fickle passenger");
}

}  // namespace
}  // namespace smarttaxi
