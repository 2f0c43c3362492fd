// The weather environment: its table, its equivalence with the base env, value iteration on it.
#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {
namespace {

WeatherConfig sunny_plain() {
  WeatherConfig c;
  c.fixed = Weather::sunny;
  c.dropoff_bonus = {0, 0, 0};
  c.fickle = {0, 0, 0};
  return c;
}

void expect_rows_sum_to_one(const TabularMdp& m) {
  for (std::uint32_t s = 0; s < m.num_states; ++s) {
    for (std::uint32_t a = 0; a < m.num_actions; ++a) {
      double sum = 0;
      for (const Outcome& o : m.at(s, a)) {
        sum += o.prob;
        ASSERT_GT(o.prob, 0.0);
      }
      ASSERT_NEAR(sum, 1.0, 1e-12) << "s=" << s << " a=" << a;
      ASSERT_NEAR(m.at(s, a).back().cum, 1.0, 1e-12);
    }
  }
  double init = 0;
  for (double p : m.initial) init += p;
  EXPECT_NEAR(init, 1.0, 1e-12);
}

TEST(WeatherModel, TableRowsSumToOne) {
  WeatherConfig per_step;
  expect_rows_sum_to_one(WeatherModel(per_step).mdp());
  WeatherConfig per_episode;
  per_episode.change = WeatherChange::per_episode;
  per_episode.fickle = {0.1, 0.3, 0.5};
  expect_rows_sum_to_one(WeatherModel(per_episode).mdp());
  expect_rows_sum_to_one(WeatherModel(per_episode).metered_mdp());
  WeatherConfig income;
  income.reward = RewardMode::income;
  expect_rows_sum_to_one(WeatherModel(income).mdp());
  EXPECT_EQ(WeatherModel(per_step).num_states(), 1500U);
}

TEST(WeatherModel, OutcomeListsStaySmall) {
  const WeatherModel m{WeatherConfig{}};
  std::size_t most = 0;
  for (std::uint32_t k = 0; k + 1 < m.mdp().begin.size(); ++k) {
    most = std::max<std::size_t>(most, m.mdp().begin[k + 1] - m.mdp().begin[k]);
  }
  EXPECT_LE(most, 36U);  // 3 road outcomes x 4 destination variants x 3 weathers
}

TEST(WeatherConfig, Validation) {
  WeatherConfig c;
  c.transition[1] = {0.5, 0.5, 0.1};
  EXPECT_THROW(c.validate(), Error);
  c = WeatherConfig{};
  c.transition[0] = {0.98, 0.015, 0.005 + 1e-11};
  EXPECT_THROW(c.validate(), Error);
  c = WeatherConfig{};
  c.forward[2] = 1.2;
  EXPECT_THROW(c.validate(), Error);
  c = WeatherConfig{};
  c.tariff.per_cell = -70;
  EXPECT_THROW(c.validate(), Error);
  c = WeatherConfig{};
  c.dropoff_bonus[1] = -1;
  EXPECT_THROW(c.validate(), Error);
  EXPECT_THROW(parse_weather("foggy"), Error);
  EXPECT_NO_THROW(WeatherConfig{}.validate());
}

TEST(WeatherConfig, StationaryDistribution) {
  const WeatherConfig c;
  const PerWeather<double> pi = c.initial_distribution();
  for (std::size_t j = 0; j < 3; ++j) {
    double next = 0;
    for (std::size_t i = 0; i < 3; ++i) next += pi[i] * c.transition[i][j];
    EXPECT_NEAR(next, pi[j], 1e-14);
  }
  EXPECT_NEAR(pi[0] + pi[1] + pi[2], 1.0, 1e-15);
  WeatherConfig f;
  f.fixed = Weather::snowy;
  EXPECT_EQ(f.initial_distribution()[2], 1.0);
}

TEST(WeatherEnv, SunnyFixedNoBonusIsTheBaseEnvStepForStep) {
  WeatherEnv w(sunny_plain());
  TaxiEnv base(TaxiConfig{});
  FastRng rng(11);
  int terminations = 0;
  for (int ep = 0; ep < 2000; ++ep) {
    const ResetResult a = ep % 500 == 0 ? w.reset(Seed(static_cast<std::uint64_t>(ep))) : w.reset();
    const ResetResult b = ep % 500 == 0 ? base.reset(Seed(static_cast<std::uint64_t>(ep))) : base.reset();
    ASSERT_EQ(a.obs, b.obs);
    ASSERT_EQ(a.action_mask, b.action_mask);
    for (;;) {
      const std::uint32_t act = rng.below(6);
      const StepResult x = w.step_unchecked(act);
      const StepResult y = base.step_unchecked(act);
      ASSERT_EQ(x.obs, y.obs);
      ASSERT_EQ(x.reward, y.reward);
      ASSERT_EQ(x.terminated, y.terminated);
      ASSERT_EQ(x.truncated, y.truncated);
      ASSERT_EQ(x.prob, y.prob);
      ASSERT_EQ(x.action_mask, y.action_mask);
      if (x.terminated) ++terminations;
      if (x.terminated || x.truncated) break;
    }
  }
  EXPECT_EQ(w.rng().get_state(), base.rng().get_state());
  EXPECT_GT(terminations, 10);
}

TEST(WeatherEnv, RainyFixedIsTaxiV4RainyStepForStep) {
  WeatherConfig c = sunny_plain();
  c.fixed = Weather::rainy;
  WeatherEnv w(c);
  TaxiConfig tc;
  tc.version = TaxiVersion::v4;
  tc.is_rainy = true;
  TaxiEnv base(tc);
  FastRng rng(5);
  w.reset(Seed(42));
  base.reset(Seed(42));
  for (int i = 0; i < 100000; ++i) {
    const std::uint32_t act = rng.below(6);
    const StepResult x = w.step_unchecked(act);
    const StepResult y = base.step_unchecked(act);
    ASSERT_EQ(x.obs, y.obs + 500);
    ASSERT_EQ(x.reward, y.reward);
    ASSERT_EQ(x.prob, y.prob);
    ASSERT_EQ(x.terminated, y.terminated);
    if (x.terminated || x.truncated) {
      ASSERT_EQ(w.reset().obs, base.reset().obs + 500);
    }
  }
}

TEST(WeatherEnv, SeededAndDeterministicWithWeatherChanges) {
  WeatherConfig c;
  c.transition = {{{0.5, 0.3, 0.2}, {0.2, 0.5, 0.3}, {0.3, 0.2, 0.5}}};
  WeatherEnv a(c), b(c);
  a.reset(Seed(9));
  b.reset(Seed(9));
  PerWeather<int> seen{};
  FastRng rng(1);
  for (int i = 0; i < 5000; ++i) {
    const std::uint32_t act = rng.below(6);
    const StepResult x = a.step(static_cast<int>(act));
    const StepResult y = b.step(static_cast<int>(act));
    ASSERT_EQ(x.obs, y.obs);
    ++seen[static_cast<std::size_t>(weather_index(a.weather()))];
    if (x.terminated || x.truncated) {
      a.reset();
      b.reset();
    }
  }
  for (int n : seen) EXPECT_GT(n, 500);
  EXPECT_THROW(a.step(6), Error);
  WeatherEnv fresh(c);
  EXPECT_THROW(fresh.step(0), Error);
}

TEST(WeatherEnv, PerEpisodeWeatherNeverChangesWithinAnEpisode) {
  WeatherConfig c;
  c.change = WeatherChange::per_episode;
  WeatherEnv env(c);
  FastRng rng(3);
  PerWeather<int> starts{};
  for (int ep = 0; ep < 3000; ++ep) {
    ep == 0 ? env.reset(Seed(1)) : env.reset();
    const Weather w = env.weather();
    ++starts[static_cast<std::size_t>(weather_index(w))];
    for (;;) {
      const StepResult x = env.step_unchecked(rng.below(6));
      ASSERT_EQ(env.weather(), w);
      if (x.terminated || x.truncated) break;
    }
  }
  const PerWeather<double> pi = c.initial_distribution();
  for (std::size_t i = 0; i < 3; ++i) EXPECT_NEAR(starts[i] / 3000.0, pi[i], 0.03);
}

TEST(WeatherEnv, BlindViewSharesDynamics) {
  WeatherEnv full{WeatherConfig{}};
  WeatherBlindEnv blind{WeatherConfig{}};
  EXPECT_EQ(blind.num_states(), 500U);
  EXPECT_EQ(full.reset(Seed(4)).obs % 500, blind.reset(Seed(4)).obs);
  FastRng rng(2);
  for (int i = 0; i < 2000; ++i) {
    const std::uint32_t act = rng.below(6);
    const StepResult x = full.step_unchecked(act);
    const StepResult y = blind.step_unchecked(act);
    ASSERT_EQ(x.obs % 500, y.obs);
    ASSERT_LT(y.obs, 500U);
    ASSERT_EQ(x.reward, y.reward);
    if (x.terminated || x.truncated) {
      ASSERT_EQ(full.reset().obs % 500, blind.reset().obs);
    }
  }
  std::vector<std::uint32_t> pol(500, 3);
  pol[7] = 1;
  const std::vector<std::uint32_t> lifted = lift_blind_policy(pol, full.model());
  EXPECT_EQ(lifted.size(), 1500U);
  EXPECT_EQ(lifted[1007], 1U);
  EXPECT_EQ(lifted[1008], 3U);
}

double mean_start_value(const TabularMdp& m, const std::vector<double>& v) {
  double total = 0;
  for (std::uint32_t s = 0; s < m.num_states; ++s) total += m.initial[s] * v[s];
  return total;
}

TEST(WeatherPlanning, SunnyFixedValueIterationIsBaseValueIteration) {
  const WeatherModel wm(sunny_plain());
  const TaxiModel base(TaxiConfig{});
  const PlanningResult a = value_iteration(wm.mdp());
  const PlanningResult b = value_iteration(base.mdp());
  ASSERT_TRUE(a.converged);
  for (std::uint32_t s = 0; s < 500; ++s) EXPECT_EQ(a.v[s], b.v[s]) << s;
  EXPECT_NEAR(mean_start_value(wm.mdp(), a.v), 7.93, 1e-9);
}

TEST(WeatherPlanning, IncomeOptimumOfTheDeterministicEnvIsTheShortestRouteFare) {
  WeatherConfig c = sunny_plain();
  c.reward = RewardMode::income;
  const WeatherModel wm(c);
  const PlanningResult r = value_iteration(wm.mdp());
  ASSERT_TRUE(r.converged);
  const TaxiModel& g = wm.geometry();
  const IncomeRewards ir(g, c.tariff);
  const std::vector<std::uint16_t> road = road_distances(g.map());
  for (std::uint32_t s : wm.mdp().start_states()) {
    const TaxiState t = g.decode(s);
    const auto [pr, pc] = g.map().loc(t.pass);
    const int to_passenger = road[static_cast<std::size_t>(g.cell(s)) * 25 + static_cast<std::size_t>(pr * 5 + pc)];
    const int trip = ir.distance_to_go(s);
    const double expect = 3.00 + 0.70 * trip - 0.05 * (to_passenger + trip);
    EXPECT_NEAR(r.v[s], expect, 1e-9) << s;
  }
}

TEST(WeatherPlanning, FullWeatherMdpConvergesAndBadWeatherPaysMore) {
  const WeatherModel wm{WeatherConfig{}};
  const PlanningResult r = value_iteration(wm.mdp());
  ASSERT_TRUE(r.converged);
  // Aboard on G with destination G: the drop-off pays 20 plus the weather's bonus (0, 2, 5).
  const std::uint32_t ts = wm.geometry().encode({0, 4, 4, 1});
  EXPECT_NEAR(r.v[ts], 20.0, 1e-9);
  EXPECT_NEAR(r.v[1000 + ts], 25.0, 1e-9);
  EXPECT_NEAR(r.v[500 + ts], 22.0, 1e-9);
  // Metered table: values are finite for the optimal (proper) policy.
  EXPECT_TRUE(std::isfinite(mean_start_value(wm.mdp(), r.v)));
}

// ---------------------------------------------------------------------------------------------
// Road closures and the passenger start by weather.

// A config with every weather deterministic and no fickleness or bonus: hand-computable.
WeatherConfig plain(Weather fixed) {
  WeatherConfig c;
  c.fixed = fixed;
  c.forward = {1.0, 1.0, 1.0};
  c.fickle = {0, 0, 0};
  c.dropoff_bonus = {0, 0, 0};
  return c;
}

TEST(WeatherClosures, CloseSegmentsTurnsOneSeparatorIntoAWall) {
  const TaxiMap& g = TaxiMap::gymnasium();
  const TaxiMap m = close_segments(g, {{2, 1}});
  EXPECT_EQ(m.lines()[3], "| : | : : |");  // row 2 was "| : : : : |"
  EXPECT_FALSE(m.open_east(2, 1));
  EXPECT_FALSE(m.open_west(2, 2));
  for (int r = 0; r < 7; ++r) {
    if (r != 3) {
      EXPECT_EQ(m.lines()[static_cast<std::size_t>(r)], g.lines()[static_cast<std::size_t>(r)]);
    }
  }
  // (2,1) -> (2,2) now detours: south, east, north.
  const std::vector<std::uint16_t> d = road_distances(m);
  EXPECT_EQ(d[static_cast<std::size_t>(2 * 5 + 1) * 25 + (2 * 5 + 2)], 3);
  EXPECT_EQ(road_distances(g)[static_cast<std::size_t>(2 * 5 + 1) * 25 + (2 * 5 + 2)], 1);
  EXPECT_THROW(close_segments(g, {{0, 1}}), Error);   // already a wall
  EXPECT_THROW(close_segments(g, {{2, 4}}), Error);   // the outer edge
  EXPECT_THROW(close_segments(g, {{-1, 0}}), Error);  // outside
  EXPECT_THROW(close_segments(g, {{2, 1}, {3, 1}, {4, 1}}), Error);  // no way left from column 1 to 2
  EXPECT_NO_THROW(close_segments(g, {{2, 1}, {3, 1}}));
}

TEST(WeatherClosures, ParseAndPrint) {
  EXPECT_EQ(parse_closures("2,1 3,3"), (Closures{{2, 1}, {3, 3}}));
  EXPECT_EQ(parse_closures(" 2,1;0,0 "), (Closures{{2, 1}, {0, 0}}));
  EXPECT_TRUE(parse_closures("").empty());
  EXPECT_EQ(closures_string({{2, 1}, {3, 3}}), "2,1 3,3");
  EXPECT_EQ(parse_closures(closures_string({{4, 2}, {0, 3}})), (Closures{{4, 2}, {0, 3}}));
  for (const char* bad : {"2", "2,", ",1", "a,1", "2,1x", "2;1"}) EXPECT_THROW(parse_closures(bad), Error) << bad;
}

TEST(WeatherClosures, DefaultSnowClosesTheMiddleCrossingOnly) {
  const WeatherModel m{WeatherConfig{}};
  EXPECT_EQ(m.taxi(Weather::sunny).map().lines(), TaxiMap::gymnasium().lines());
  EXPECT_EQ(m.taxi(Weather::rainy).map().lines(), TaxiMap::gymnasium().lines());
  EXPECT_FALSE(m.taxi(Weather::snowy).map().open_east(2, 1));
  EXPECT_TRUE(TaxiMap::gymnasium().open_east(2, 1));
}

TEST(WeatherClosures, SnowBlocksTheMoveAndItsMask) {
  const WeatherModel snow(plain(Weather::snowy));
  const WeatherModel sun(plain(Weather::sunny));
  const TaxiModel& g = snow.geometry();
  const std::uint32_t ts = g.encode({2, 1, 4, 1});  // aboard at (2,1), destination G
  // Snow: East bumps into the closure (state unchanged, -1); the mask drops East.
  const std::uint32_t s = snow.encode(Weather::snowy, ts);
  ASSERT_EQ(snow.mdp().at(s, kEast).size(), 1U);
  EXPECT_EQ(snow.mdp().at(s, kEast)[0].next, s);
  EXPECT_EQ(snow.mdp().at(s, kEast)[0].reward, -1.0);
  EXPECT_EQ(snow.action_mask(s) & (1U << kEast), 0U);
  EXPECT_NE(snow.action_mask(s) & (1U << kSouth), 0U);
  // Sun: East goes to (2,2).
  const std::uint32_t s0 = sun.encode(Weather::sunny, ts);
  EXPECT_EQ(sun.mdp().at(s0, kEast)[0].next, sun.encode(Weather::sunny, g.encode({2, 2, 4, 1})));
  EXPECT_NE(sun.action_mask(s0) & (1U << kEast), 0U);
  // The env reports the weather's own mask.
  WeatherEnv env(plain(Weather::snowy));
  env.reset(Seed(0));
  EXPECT_EQ(env.model().action_mask(s), snow.action_mask(s));
}

TEST(WeatherClosures, SnowyMovesAtTheClosure) {
  WeatherConfig c = plain(Weather::snowy);
  c.forward[2] = 0.6;
  const WeatherModel m(c);
  const TaxiModel& g = m.geometry();
  const std::uint32_t s = m.encode(Weather::snowy, g.encode({2, 1, 4, 1}));
  // East is blocked: as at any wall in Taxi-v4's rainy model, the three entries (0.6 forward,
  // 0.2 and 0.2 lateral) all stay put, so no slip gets the taxi across or around.
  const auto east = m.mdp().at(s, kEast);
  ASSERT_EQ(east.size(), 3U);
  for (const Outcome& o : east) EXPECT_EQ(o.next, s);
  EXPECT_NEAR(east[0].prob, 0.6, 1e-15);
  // West is open: forward to (2,0) 0.6, slips south to (3,1) and north to (1,1), 0.2 each.
  std::map<std::uint32_t, double> p;
  for (const Outcome& o : m.mdp().at(s, kWest)) p[o.next] += o.prob;
  ASSERT_EQ(p.size(), 3U);
  EXPECT_NEAR(p[m.encode(Weather::snowy, g.encode({2, 0, 4, 1}))], 0.6, 1e-15);
  EXPECT_NEAR(p[m.encode(Weather::snowy, g.encode({1, 1, 4, 1}))], 0.2, 1e-15);
  EXPECT_NEAR(p[m.encode(Weather::snowy, g.encode({3, 1, 4, 1}))], 0.2, 1e-15);
  // In the open map the same East move goes forward to (2,2).
  WeatherConfig open = c;
  open.closed = {};
  const WeatherModel o(open);
  EXPECT_EQ(o.mdp().at(s, kEast)[0].next, o.encode(Weather::snowy, g.encode({2, 2, 4, 1})));
}

TEST(WeatherClosures, ValueIterationTakesTheDetourInSnow) {
  // Aboard at (2,1) for G (0,4). Sun: east 3, north 2, drop off: 20 - 5 = 15. Snow: south, east,
  // north to (2,2), east 2, north 2, drop off: 20 - 7 = 13.
  const WeatherModel sun(plain(Weather::sunny));
  const WeatherModel snow(plain(Weather::snowy));
  const std::uint32_t ts = sun.geometry().encode({2, 1, 4, 1});
  const PlanningResult a = value_iteration(sun.mdp());
  const PlanningResult b = value_iteration(snow.mdp());
  ASSERT_TRUE(a.converged && b.converged);
  EXPECT_NEAR(a.v[sun.encode(Weather::sunny, ts)], 15.0, 1e-9);
  EXPECT_NEAR(b.v[snow.encode(Weather::snowy, ts)], 13.0, 1e-9);
  EXPECT_EQ(a.policy[sun.encode(Weather::sunny, ts)], kEast);
  EXPECT_EQ(b.policy[snow.encode(Weather::snowy, ts)], kSouth);
}

TEST(WeatherClosures, ValidateNamesTheWeather) {
  WeatherConfig c;
  c.closed[1] = {{0, 1}};
  try {
    c.validate();
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("closed.rainy"), std::string::npos) << e.what();
  }
}

TEST(WeatherStart, EqualWeightsAreGymnasiumsStartExactly) {
  const WeatherModel m{WeatherConfig{}};
  for (const Weather w : {Weather::sunny, Weather::rainy, Weather::snowy}) {
    EXPECT_EQ(m.start_cum(w), m.geometry().mdp().initial_cum);
  }
}

TEST(WeatherStart, WeightsByLetter) {
  // Snow: R twice as likely as G or Y, never B. P(taxi cell, R, dest) = 2/4 / (25 * 3) = 1/150.
  WeatherConfig c = plain(Weather::snowy);
  c.passenger_start[2] = {2, 1, 1, 0};
  const WeatherModel m(c);
  const TaxiModel& g = m.geometry();
  EXPECT_NEAR(m.mdp().initial[m.encode(Weather::snowy, g.encode({3, 3, 0, 1}))], 1.0 / 150, 1e-15);
  EXPECT_NEAR(m.mdp().initial[m.encode(Weather::snowy, g.encode({3, 3, 1, 0}))], 1.0 / 300, 1e-15);
  EXPECT_EQ(m.mdp().initial[m.encode(Weather::snowy, g.encode({3, 3, 3, 0}))], 0.0);
  EXPECT_EQ(m.mdp().initial[m.encode(Weather::snowy, g.encode({3, 3, 0, 0}))], 0.0);  // dest = origin
  double total = 0;
  for (double p : m.mdp().initial) total += p;
  EXPECT_NEAR(total, 1.0, 1e-12);
  EXPECT_NEAR(m.start_cum(Weather::snowy).back(), 1.0, 1e-12);
  // Sampled resets follow it.
  WeatherEnv env(c);
  int at_r = 0, at_b = 0;
  const int n = 6000;
  for (int i = 0; i < n; ++i) {
    const TaxiState t = g.decode((i == 0 ? env.reset(Seed(3)) : env.reset()).obs % 500);
    at_r += t.pass == 0;
    at_b += t.pass == 3;
    ASSERT_NE(t.pass, t.dest);
  }
  EXPECT_EQ(at_b, 0);
  EXPECT_NEAR(at_r / static_cast<double>(n), 0.5, 0.03);
  // Validation.
  WeatherConfig bad;
  bad.passenger_start[0] = {0, 0, 0, 0};
  EXPECT_THROW(bad.validate(), Error);
  bad.passenger_start[0] = {1, 1, -0.5, 1};
  EXPECT_THROW(bad.validate(), Error);
}

}  // namespace
}  // namespace smarttaxi
