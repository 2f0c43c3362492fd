// The weather study (weather_study.hpp, `smart-taxi bench weather`): exact evaluation against
// value iteration, identities and the recorded figures; the sampled meter check against the
// exact income; the blind policy search's bounds; the study trains through TrainingSession.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/weather.hpp"
#include "smarttaxi/weather_study.hpp"

namespace smarttaxi {
namespace {

// Fixed sunny weather without bonus and fickleness: Gymnasium's Taxi-v3 in the sunny block.
WeatherConfig plain(Weather w) {
  WeatherConfig c;
  c.fixed = w;
  c.dropoff_bonus = {0, 0, 0};
  c.fickle = {0, 0, 0};
  return c;
}

Policy optimal_policy(const WeatherModel& m) {
  const PlanningResult vi = value_iteration(m.mdp());
  EXPECT_TRUE(vi.converged);
  return vi.policy;
}

// The sunny block of a 1,500-state policy, read as a blind policy.
Policy block(const Policy& p, Weather w) {
  const auto off = static_cast<std::ptrdiff_t>(weather_index(w)) * 500;
  return Policy(p.begin() + off, p.begin() + off + 500);
}

TEST(WeatherStudy, CountingTables) {
  const WeatherModel m{WeatherConfig{}};
  const TabularMdp trips = trips_table(m.mdp());
  const TabularMdp steps = steps_table(m.mdp());
  ASSERT_EQ(trips.outcomes.size(), m.mdp().outcomes.size());
  for (std::size_t i = 0; i < trips.outcomes.size(); ++i) {
    const Outcome& o = m.mdp().outcomes[i];
    ASSERT_EQ(trips.outcomes[i].reward, o.terminated ? 1.0 : 0.0);
    ASSERT_EQ(steps.outcomes[i].reward, 1.0);
    ASSERT_EQ(trips.outcomes[i].next, o.next);
    ASSERT_EQ(trips.outcomes[i].prob, o.prob);
  }
}

// Deterministic Taxi in the sunny block: every optimal episode is one trip, every step but the
// drop-off pays -1 and the drop-off +20, so return + steps = 21; the return is value iteration's.
TEST(WeatherStudy, ExactFiguresOfTheOptimumOnDeterministicTaxi) {
  const WeatherModel m(plain(Weather::sunny));
  const PlanningResult vi = value_iteration(m.mdp());
  const WeatherEvaluator eval(m, 200);
  const PolicyFigures f = eval.evaluate(vi.policy);
  EXPECT_NEAR(f.ret, initial_mean(m.mdp(), vi.v), 1e-9);
  EXPECT_NEAR(f.ret, 7.93, 1e-9);  // Taxi-v3's optimum over its 300 starts
  EXPECT_NEAR(f.trips, 1.0, 1e-12);
  EXPECT_NEAR(f.ret + f.steps, 21.0, 1e-9);
  EXPECT_NEAR(f.ret_by_weather[0], f.ret, 1e-12);
  EXPECT_NEAR(f.income_per_trip[0], f.income / f.trips, 1e-12);
  EXPECT_NEAR(f.net_per_100_steps(), 100.0 * f.income / f.steps, 1e-12);
  EXPECT_THROW(WeatherEvaluator(m, 0), Error);
  EXPECT_THROW((void)eval.evaluate(Policy(500, 0)), Error);
}

// The recorded figures: the optimum of the default weather MDP over 200 steps is 5.8106 (issue 4's
// table, `bench weather`); on the open map (no closure) it is 6.3092, and fixed rain's optimal
// policy used weather-blind gets 6.3071 (docs/fares-and-weather.md).
TEST(WeatherStudy, RecordedFigures) {
  const WeatherModel m{WeatherConfig{}};
  const PolicyFigures opt = WeatherEvaluator(m, 200).evaluate(optimal_policy(m));
  EXPECT_NEAR(opt.ret, 5.8106, 5e-5);
  WeatherConfig open;
  open.closed = {};
  const WeatherModel mo(open);
  const WeatherEvaluator eo(mo, 200);
  EXPECT_NEAR(eo.evaluate(optimal_policy(mo)).ret, 6.3092, 5e-5);
  WeatherConfig rain = open;
  rain.fixed = Weather::rainy;
  const Policy rain_blind = block(optimal_policy(WeatherModel(rain)), Weather::rainy);
  EXPECT_NEAR(eo.evaluate(lift_blind_policy(rain_blind, mo)).ret, 6.3071, 5e-5);
}

// By starting weather: the returns by weather average to the return with the initial weather
// distribution; a weather the episode never starts in gets the base start distribution, which in
// a fixed-weather model (the weather never changes) is the model fixed to that weather.
TEST(WeatherStudy, ReturnsByStartingWeather) {
  const WeatherModel m{WeatherConfig{}};
  const PolicyFigures f = WeatherEvaluator(m, 200).evaluate(optimal_policy(m));
  const PerWeather<double> w0 = m.config().initial_distribution();
  EXPECT_NEAR(w0[0] * f.ret_by_weather[0] + w0[1] * f.ret_by_weather[1] + w0[2] * f.ret_by_weather[2], f.ret, 1e-9);
  EXPECT_GT(f.ret_by_weather[0], f.ret_by_weather[1]);  // bad weather costs (slips, the closure)
  EXPECT_GT(f.ret_by_weather[1], f.ret_by_weather[2]);

  const WeatherModel snow(plain(Weather::snowy)), sun(plain(Weather::sunny));
  const Policy pi = optimal_policy(snow);  // any policy: its sunny block is what sun sees
  const PolicyFigures fs = WeatherEvaluator(snow, 200).evaluate(pi);
  const PolicyFigures fu = WeatherEvaluator(sun, 200).evaluate(pi);
  EXPECT_NEAR(fs.ret_by_weather[2], fs.ret, 1e-12);
  EXPECT_NEAR(fs.ret_by_weather[0], fu.ret, 1e-9);
  EXPECT_NEAR(fs.income_per_trip[0], fu.income_per_trip[0], 1e-9);
}

// The exact income is the meter's expected net: a sampled estimate agrees within its interval.
TEST(WeatherStudy, SampledIncomeAgreesWithTheExactIncome) {
  const WeatherModelPtr m = make_weather_model(WeatherConfig{});
  const Policy opt = optimal_policy(*m);
  const WeatherEvaluator eval(*m, 200);
  for (const Policy& pi : {opt, lift_blind_policy(block(opt, Weather::sunny), *m)}) {
    const PolicyFigures exact = eval.evaluate(pi);
    const SampledIncome s = sample_income(m, pi, 20000, 3);
    EXPECT_EQ(s.episodes, 20000);
    ASSERT_GT(s.income_per_episode_se, 0.0);
    EXPECT_NEAR(s.income_per_episode, exact.income, 4.0 * s.income_per_episode_se);
    EXPECT_NEAR(s.trips_per_episode, exact.trips, 0.01);
    EXPECT_NEAR(s.steps_per_episode, exact.steps, 0.05 * exact.steps);
    EXPECT_NEAR(static_cast<double>(s.trips[0] + s.trips[1] + s.trips[2]), s.trips_per_episode * 20000, 1e-6);
    EXPECT_NEAR(s.income_per_trip, s.income_per_episode / s.trips_per_episode, 1e-9);
  }
  EXPECT_THROW(sample_income(m, Policy(500, 0), 10, 1), Error);
  EXPECT_THROW(sample_income(m, Policy(1500, 6), 10, 1), Error);
}

// A lifted blind policy sampled on the weather env is the blind env's run: same draws, same money.
TEST(WeatherStudy, SampledLiftedPolicyIsTheBlindEnvsRun) {
  const WeatherModelPtr m = make_weather_model(WeatherConfig{});
  const Policy blind = block(optimal_policy(*m), Weather::snowy);
  const SampledIncome s = sample_income(m, lift_blind_policy(blind, *m), 500, 9);
  WeatherBlindEnv env(m);
  FareMeter meter(m->geometry(), m->config().tariff);
  for (int i = 0; i < 500; ++i) {
    std::uint32_t obs = i == 0 ? env.reset(Seed(9)).obs : env.reset().obs;
    meter.begin_episode();
    for (;;) {
      const std::uint32_t s0 = env.inner().state();
      const Weather w = env.inner().weather();
      const StepResult x = env.step_unchecked(blind[obs]);
      meter.observe(s0 % 500, blind[obs], env.inner().state() % 500, x.terminated, w, env.inner().elapsed_steps());
      obs = x.obs;
      if (x.terminated || x.truncated) break;
    }
    meter.end_episode();
  }
  const IncomeTotals& c = meter.cumulative();
  EXPECT_NEAR(s.income_per_episode * 500, static_cast<double>(c.net()) / 100.0, 1e-6);
  EXPECT_EQ(s.trips[0] + s.trips[1] + s.trips[2], c.trips);
  EXPECT_NEAR(s.steps_per_episode * 500, static_cast<double>(c.steps), 1e-6);
}

// The search never returns worse than its start nor better than the full MDP's optimum, and its
// return is the exact return of the policy it returns.
TEST(WeatherStudy, BlindPolicySearchBounds) {
  const WeatherModel m{WeatherConfig{}};
  const Policy opt = optimal_policy(m);
  const double best = WeatherEvaluator(m, 200).evaluate(opt).ret;
  PolicyEvalOptions o;
  o.horizon = 200;
  for (Weather w : {Weather::sunny, Weather::rainy, Weather::snowy}) {
    const Policy start = block(opt, w);
    const double r0 = expected_return(m.mdp(), lift_blind_policy(start, m), o);
    const BlindSearch r = search_blind_policy(m, start, 200);
    EXPECT_GE(r.ret, r0);
    EXPECT_LE(r.ret, best + 1e-9);
    EXPECT_NEAR(r.ret, expected_return(m.mdp(), lift_blind_policy(r.policy, m), o), 1e-12);
    EXPECT_EQ(r.rounds == 0, r.policy == start);
  }
  // The recorded figure: from snow's optimal block one round reaches 3.7680, the bound `bench
  // weather` reports with the defaults (the sunny and rainy blocks do not improve).
  const BlindSearch snow = search_blind_policy(m, block(opt, Weather::snowy), 200);
  EXPECT_EQ(snow.rounds, 1);
  EXPECT_NEAR(snow.ret, 3.7680, 5e-5);
  // All South never ends an episode: 200 steps of -1. Every action of its visited states looks
  // the same from there (nothing ends within the horizon), so the local search keeps it.
  const BlindSearch south = search_blind_policy(m, Policy(500, 0), 200);
  EXPECT_NEAR(south.ret, -200.0, 1e-9);
  EXPECT_EQ(south.rounds, 0);
  EXPECT_EQ(search_blind_policy(m, Policy(500, 0), 200, 0).rounds, 0);
  EXPECT_THROW(search_blind_policy(m, Policy(1500, 0), 200), Error);
}

// With the weather fixed, blindness costs nothing: from that weather's optimal block the search
// keeps the optimum.
TEST(WeatherStudy, BlindPolicySearchOnAFixedWeatherKeepsTheOptimum) {
  const WeatherModel m(plain(Weather::rainy));
  const Policy opt = optimal_policy(m);
  const double best = WeatherEvaluator(m, 200).evaluate(opt).ret;
  const BlindSearch r = search_blind_policy(m, block(opt, Weather::rainy), 200);
  EXPECT_NEAR(r.ret, best, 1e-9);
}

TEST(WeatherStudy, SmallStatistics) {
  EXPECT_DOUBLE_EQ(fraction_of_optimum(5, 10), 0.5);
  EXPECT_DOUBLE_EQ(fraction_of_optimum(10, 10), 1.0);
  EXPECT_DOUBLE_EQ(fraction_of_optimum(-12, -10), 0.8);  // 2 below a negative optimum of 10
  EXPECT_DOUBLE_EQ(fraction_of_optimum(0, 0), 1.0);
  EXPECT_DOUBLE_EQ(fraction_of_optimum(-0.5, 0), 0.5);
  EXPECT_DOUBLE_EQ(median({3, 1, 2}), 2.0);
  EXPECT_DOUBLE_EQ(median({4, 1, 3, 2}), 2.5);
  EXPECT_EQ(median_index({3, 1, 2}), 2U);
  EXPECT_EQ(median_index({4, 1, 3, 2}), 3U);  // the lower of the two middle values (2)
  EXPECT_EQ(median_index({5, 5, 5}), 1U);     // ties keep their order
  EXPECT_EQ(median_index({7}), 0U);
}

WeatherStudyConfig small_study() {
  WeatherStudyConfig sc;
  sc.weather.max_episode_steps = 200;
  sc.agent.explore = MaskKind::gym;  // Q-learning (the default algorithm) with gym masks
  sc.agent.exploit = MaskKind::gym;
  sc.agent.alpha = Schedule::constant(0.5);
  sc.agent.epsilon = Schedule::linear(1.0, 0.1, 300);
  sc.agent.gamma = 1.0;
  sc.train.episodes = 300;
  sc.seeds = 2;
  sc.sample_episodes = 300;
  sc.threads = 2;
  return sc;
}

// The study's runs are TrainingSession runs of study_run_config, its figures the evaluator's, and
// its bounds hold (that the number of threads changes nothing: tests/fare/fare_cli_test.cpp).
TEST(WeatherStudy, TheStudyTrainsThroughTheSession) {
  const WeatherStudyConfig sc = small_study();
  const WeatherStudy st = run_weather_study(sc);
  ASSERT_EQ(st.aware.size(), 2U);
  ASSERT_EQ(st.blind.size(), 2U);
  const WeatherEvaluator eval(*st.model, 200);
  for (int i = 0; i < 2; ++i) {
    for (EnvKind view : {EnvKind::weather, EnvKind::weather_blind}) {
      const StudyRun& run = (view == EnvKind::weather ? st.aware : st.blind)[static_cast<std::size_t>(i)];
      TrainingSession s(study_run_config(sc, view, i));
      s.run(sc.train.episodes);
      EXPECT_EQ(run.policy, s.greedy());
      EXPECT_EQ(run.steps, s.meter().cumulative().steps);
      const Policy lifted = view == EnvKind::weather ? run.policy : lift_blind_policy(run.policy, *st.model);
      EXPECT_EQ(run.exact.ret, eval.evaluate(lifted).ret);
      EXPECT_LE(run.exact.ret, st.optimum.ret + 1e-9);
    }
  }
  EXPECT_EQ(study_run_config(sc, EnvKind::weather_blind, 3).train.env_seed, 3U);
  EXPECT_EQ(study_run_config(sc, EnvKind::weather_blind, 3).train.agent_seed, 1003U);
  EXPECT_NEAR(st.optimum.ret, 5.8106, 5e-5);
  EXPECT_LE(st.best_blind.ret, st.optimum.ret + 1e-9);
  const std::vector<double> blind = st.returns(EnvKind::weather_blind);
  EXPECT_GE(st.best_blind.ret, *std::max_element(blind.begin(), blind.end()));
  EXPECT_EQ(st.best_blind_exact.ret, st.best_blind.ret);
  EXPECT_TRUE(st.sampled);
  EXPECT_EQ(st.sampled_optimal.episodes, 300);

}

// With the weather fixed the blind view loses nothing: its observations are the fixed weather's
// states one to one, and with the same masks (the one rule: the union over the possible weathers is
// that weather's map) it is the same agent, draw for draw. (With the sunny masks it used to get in
// snow, it trained differently.)
TEST(WeatherStudy, WithTheWeatherFixedTheBlindAgentIsTheAwareOne) {
  WeatherStudyConfig sc = small_study();
  sc.weather.fixed = Weather::snowy;
  sc.sample_episodes = 0;
  const WeatherStudy st = run_weather_study(sc);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(block(st.aware[i].policy, Weather::snowy), st.blind[i].policy);
    EXPECT_EQ(st.aware[i].steps, st.blind[i].steps);
    EXPECT_EQ(st.aware[i].exact.ret, st.blind[i].exact.ret);
  }
  EXPECT_FALSE(st.sampled);
}

TEST(WeatherStudy, BadSettingsAreRefused) {
  WeatherStudyConfig sc = small_study();
  sc.seeds = 0;
  EXPECT_THROW(run_weather_study(sc), Error);
  sc = small_study();
  sc.weather.max_episode_steps = 0;
  EXPECT_THROW(run_weather_study(sc), Error);
  sc = small_study();
  sc.threads = -1;
  EXPECT_THROW(run_weather_study(sc), Error);
  sc = small_study();
  sc.sample_episodes = -1;
  EXPECT_THROW(run_weather_study(sc), Error);
  sc = small_study();
  sc.train.episodes = 0;
  EXPECT_THROW(run_weather_study(sc), Error);
}

}  // namespace
}  // namespace smarttaxi
