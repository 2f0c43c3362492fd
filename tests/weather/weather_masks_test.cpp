// The one definition of the action masks (weather_masks.hpp): each weather's own map on the
// weather env, the union over the possible weathers on the blind view, and the masks every
// training path uses (TrainingSession: train, compare, sweep, bench weather) are exactly these.
#include <gtest/gtest.h>

#include <array>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/weather_masks.hpp"
#include "smarttaxi/weather_study.hpp"

namespace smarttaxi {
namespace {

constexpr std::array<MaskKind, 3> kKinds = {MaskKind::all, MaskKind::gym, MaskKind::study};
constexpr std::array<EnvKind, 3> kEnvs = {EnvKind::taxi, EnvKind::weather, EnvKind::weather_blind};
constexpr std::uint8_t kEastBit = 1U << 2;  // South 0, North 1, East 2, West 3

// A taxi state at (2, 1) with the passenger aboard for G (the cross-town trip the snow closure cuts).
std::uint32_t at_closure(const TaxiModel& geo) { return geo.encode({2, 1, 4, 1}); }

// The default closure: snow closes the street east of (2, 1). Every other move is unchanged.
TEST(WeatherMasks, EachWeatherUsesItsOwnMap) {
  const WeatherModel m{WeatherConfig{}};
  const ActionMasks gym = weather_masks(m, MaskKind::gym);
  ASSERT_EQ(gym.size(), 1500U);
  const std::uint32_t x = at_closure(m.geometry());
  EXPECT_NE(gym[m.encode(Weather::sunny, x)] & kEastBit, 0);
  EXPECT_NE(gym[m.encode(Weather::rainy, x)] & kEastBit, 0);
  EXPECT_EQ(gym[m.encode(Weather::snowy, x)] & kEastBit, 0);
  EXPECT_EQ(gym[m.encode(Weather::snowy, x)], gym[m.encode(Weather::sunny, x)] & ~kEastBit);
  // Only the two cells beside the closure lose a move in snow (East at (2,1), West at (2,2)),
  // for each of the 20 passenger/destination combinations.
  int differ = 0;
  for (std::uint32_t s = 0; s < 500; ++s) differ += gym[1000 + s] != gym[s];
  EXPECT_EQ(differ, 2 * 20);
}

// For gym, the masks are the env's own info["action_mask"], state by state.
TEST(WeatherMasks, GymIsTheEnvsInfoMask) {
  WeatherConfig c;
  c.closed = {Closures{{0, 0}}, Closures{{3, 3}}, Closures{{2, 1}, {2, 3}}};
  const WeatherModel m(c);
  const ActionMasks gym = weather_masks(m, MaskKind::gym);
  for (std::uint32_t s = 0; s < m.num_states(); ++s) ASSERT_EQ(gym[s], m.action_mask(s)) << s;
  WeatherEnv env(c);
  const std::uint8_t first = env.reset(Seed(4)).action_mask;
  EXPECT_EQ(first, gym[env.state()]);
  for (int t = 0; t < 300; ++t) {
    const auto step = env.step(t % 6);
    EXPECT_EQ(step.action_mask, gym[step.obs]);
    if (step.terminated || step.truncated) env.reset();
  }
}

// The study's allowed set does not depend on walls: the same in every weather and view.
TEST(WeatherMasks, StudyMasksAreTheSameInEveryWeather) {
  const WeatherModel m{WeatherConfig{}};
  const ActionMasks study = study_allowed_masks(m.geometry());
  const ActionMasks aware = weather_masks(m, MaskKind::study);
  for (std::uint32_t s = 0; s < 1500; ++s) ASSERT_EQ(aware[s], study[s % 500]) << s;
  EXPECT_EQ(weather_blind_masks(m, MaskKind::study), study);
  EXPECT_TRUE(weather_masks(m, MaskKind::all).empty());
  EXPECT_TRUE(weather_blind_masks(m, MaskKind::all).empty());
}

TEST(WeatherMasks, PossibleWeathers) {
  WeatherConfig c;
  EXPECT_EQ(possible_weathers(c), (PerWeather<bool>{true, true, true}));
  c.fixed = Weather::rainy;
  EXPECT_EQ(possible_weathers(c), (PerWeather<bool>{false, true, false}));
  // Snow is transient: nothing leads into it, so its stationary probability is 0.
  c = WeatherConfig{};
  c.transition = {{{0.9, 0.1, 0.0}, {0.1, 0.9, 0.0}, {0.5, 0.5, 0.0}}};
  EXPECT_EQ(possible_weathers(c), (PerWeather<bool>{true, true, false}));
  c.change = WeatherChange::per_episode;
  EXPECT_EQ(possible_weathers(c), (PerWeather<bool>{true, true, false}));
}

// Blind: an action is allowed if it changes the state in some weather the env can be in.
TEST(WeatherMasks, BlindIsTheUnionOverThePossibleWeathers) {
  WeatherConfig c;  // snow closes (2,1) east; sun and rain do not
  const std::uint32_t x = at_closure(WeatherModel(c).geometry());
  EXPECT_NE(weather_blind_masks(WeatherModel(c), MaskKind::gym)[x] & kEastBit, 0);
  EXPECT_EQ(weather_blind_masks(WeatherModel(c), MaskKind::gym), gym_masks(WeatherModel(c).geometry()));
  c.fixed = Weather::snowy;  // the blind view of fixed snow is the snow map
  const WeatherModel snow(c);
  EXPECT_EQ(weather_blind_masks(snow, MaskKind::gym)[x] & kEastBit, 0);
  const ActionMasks aware = weather_masks(snow, MaskKind::gym);
  EXPECT_EQ(weather_blind_masks(snow, MaskKind::gym), ActionMasks(aware.begin() + 1000, aware.end()));
  // Closed in sun and rain, open in a snow that never comes: masked for the blind agent.
  c = WeatherConfig{};
  c.closed = {Closures{{2, 1}}, Closures{{2, 1}}, Closures{}};
  c.transition = {{{0.9, 0.1, 0.0}, {0.1, 0.9, 0.0}, {0.5, 0.5, 0.0}}};
  EXPECT_EQ(weather_blind_masks(WeatherModel(c), MaskKind::gym)[x] & kEastBit, 0);
  c.transition = WeatherConfig{}.transition;  // now snow comes
  EXPECT_NE(weather_blind_masks(WeatherModel(c), MaskKind::gym)[x] & kEastBit, 0);
}

TEST(WeatherMasks, EnvMasksOfEachEnv) {
  const WeatherConfig c;
  const TaxiEnv taxi{TaxiConfig{}};
  const WeatherEnv aware(c);
  const WeatherBlindEnv blind(c);
  for (MaskKind k : kKinds) {
    EXPECT_EQ(env_masks(taxi, k), taxi_masks(taxi.model(), k));
    EXPECT_EQ(env_masks(aware, k), weather_masks(aware.model(), k));
    EXPECT_EQ(env_masks(blind, k), weather_blind_masks(blind.inner().model(), k));
  }
}

// The masks a config's env gets by the one rule, computed from the models directly.
ActionMasks expected_masks(const RunConfig& c, MaskKind k) {
  if (c.env_kind == EnvKind::taxi) return taxi_masks(TaxiModel(c.taxi), k);
  WeatherConfig w = c.weather;
  w.tariff = c.tariff;
  w.reward = c.reward;
  const WeatherModel m(w);
  return c.env_kind == EnvKind::weather ? weather_masks(m, k) : weather_blind_masks(m, k);
}

// train, compare and sweep all train through TrainingSession: its masks, for every env and mask
// kind (explore and exploit set independently), are the one rule's.
TEST(WeatherMasks, TheSessionTrainsWithTheseMasks) {
  for (EnvKind e : kEnvs) {
    for (MaskKind explore : kKinds) {
      for (MaskKind exploit : kKinds) {
        RunConfig c;
        c.env_kind = e;
        c.agent.explore = explore;
        c.agent.exploit = exploit;
        const TrainingSession s(c);
        EXPECT_EQ(s.explore_masks(), expected_masks(c, explore)) << env_kind_name(e) << " " << mask_kind_name(explore);
        EXPECT_EQ(s.exploit_masks(), expected_masks(c, exploit)) << env_kind_name(e) << " " << mask_kind_name(exploit);
      }
    }
  }
  // And in snow the session masks the closed street (it used to repeat the sunny masks).
  RunConfig c;
  c.env_kind = EnvKind::weather;
  c.agent.exploit = MaskKind::gym;
  const TrainingSession s(c);
  const WeatherModel m(c.weather);
  EXPECT_EQ(s.exploit_masks()[m.encode(Weather::snowy, at_closure(m.geometry()))] & kEastBit, 0);
}

// bench weather trains each (seed, view) through a session of study_run_config: the masks it
// trains with equal those of train on the same env, for every mask kind and both views, and are
// the masks of the model the study evaluates on.
TEST(WeatherMasks, BenchWeatherAndTrainUseTheSameMasks) {
  for (const bool fixed_snow : {false, true}) {
    for (MaskKind k : kKinds) {
      WeatherStudyConfig sc;
      sc.weather.max_episode_steps = 50;
      if (fixed_snow) sc.weather.fixed = Weather::snowy;
      sc.agent.explore = k;
      sc.agent.exploit = k;
      const WeatherModel study_model(sc.weather);
      for (EnvKind view : {EnvKind::weather, EnvKind::weather_blind}) {
        const RunConfig bench = study_run_config(sc, view, 1);
        // train's config of the same env: the study's weather, agent and budget.
        RunConfig train;
        train.env_kind = view;
        train.weather = sc.weather;
        train.tariff = sc.weather.tariff;
        train.reward = sc.weather.reward;
        train.agent = sc.agent;
        const TrainingSession a(bench), b(train);
        EXPECT_EQ(a.explore_masks(), b.explore_masks());
        EXPECT_EQ(a.exploit_masks(), b.exploit_masks());
        const ActionMasks want =
            view == EnvKind::weather ? weather_masks(study_model, k) : weather_blind_masks(study_model, k);
        EXPECT_EQ(a.exploit_masks(), want) << env_kind_name(view) << " " << mask_kind_name(k) << " " << fixed_snow;
      }
    }
  }
}

}  // namespace
}  // namespace smarttaxi
