// Fares of hand-computed trips, the meter's rules and the ledger's reconciliation.
#include <gtest/gtest.h>

#include <charconv>
#include <string_view>
#include <vector>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {
namespace {

const TaxiModel& base_model() {
  static const TaxiModel m(TaxiConfig{});
  return m;
}

std::uint32_t st(int r, int c, int p, int d) { return base_model().encode({r, c, p, d}); }

// Drives a deterministic base env from `start` through `actions`, feeding the meter.
struct Drive {
  TaxiEnv env{TaxiConfig{}};
  FareMeter meter{base_model(), Tariff{}};
  Drive(std::uint32_t start, const std::vector<int>& actions, Weather w = Weather::sunny, bool end = true) {
    TaxiEnv::Snapshot snap = env.snapshot();
    snap.state = start;
    snap.has_reset = true;
    snap.has_rng = true;
    env.restore(snap);
    meter.begin_episode();
    for (int a : actions) {
      const std::uint32_t s = env.state();
      const StepResult r = env.step(a);
      meter.observe(s, static_cast<std::uint32_t>(a), r.obs, r.terminated, w, env.elapsed_steps());
    }
    if (end) meter.end_episode();
  }
};

TEST(Tariff, DefaultsAreNycAndValid) {
  const Tariff t;
  EXPECT_EQ(t.flag_drop, 300);
  EXPECT_EQ(t.per_cell, 70);
  EXPECT_EQ(t.per_idle_step, 70);
  EXPECT_NO_THROW(t.validate());
}

TEST(Tariff, RefusesNegativeRatesAndBadTip) {
  Tariff t;
  t.per_cell = -1;
  EXPECT_THROW(t.validate(), Error);
  t = Tariff{};
  t.weather_surcharge[2] = -5;
  EXPECT_THROW(t.validate(), Error);
  t = Tariff{};
  t.tip_share = 1.5;
  EXPECT_THROW(t.validate(), Error);
  t = Tariff{};
  t.cost_per_move = -5;
  EXPECT_THROW(t.validate(), Error);
}

TEST(Fare, PriceTripEachWeather) {
  const Tariff t;
  // 6 cells, 2 idle minutes: 3.00 + 4.20 + 1.40 = 8.60 metered.
  EXPECT_EQ(price_trip(t, 6, 2, Weather::sunny).total(), 860);
  EXPECT_EQ(price_trip(t, 6, 2, Weather::rainy).total(), 960);
  EXPECT_EQ(price_trip(t, 6, 2, Weather::snowy).total(), 1110);
  Tariff tip = t;
  tip.tip_share = 0.15;  // 15% of 8.60 = 1.29
  const FareBreakdown f = price_trip(tip, 6, 2, Weather::rainy);
  EXPECT_EQ(f.tip, 129);
  EXPECT_EQ(f.total(), 860 + 100 + 129);
  EXPECT_THROW(price_trip(t, -1, 0, Weather::sunny), Error);
}

TEST(Fare, TipIsRoundedToTheCentHalvesUp) {
  // tip = round(share × metered), halves up (docs/fares-and-weather.md). Shares that are exact in
  // binary, so the halves are exact halves: 0.5·861 = 430.5 → 431 (rounding to even would give
  // 430, truncating too), 0.25·862 = 215.5 → 216, 0.25·861 = 215.25 → 215,
  // 0.75·863 = 647.25 → 647, 0.125·860 = 107.5 → 108, 0.375·861 = 322.875 → 323; and
  // 0.15·860 = 129 exactly in cents.
  struct Case {
    double share;
    Cents metered, tip;
  };
  for (const Case& c : {Case{0.5, 861, 431}, Case{0.25, 862, 216}, Case{0.25, 861, 215}, Case{0.75, 863, 647},
                        Case{0.125, 860, 108}, Case{0.375, 861, 323}, Case{0.15, 860, 129}, Case{0.5, 1, 1},
                        Case{0.0, 999, 0}, Case{1.0, 861, 861}}) {
    Tariff t;
    t.tip_share = c.share;
    EXPECT_EQ(t.tip_on(c.metered), c.tip) << c.share << " of " << c.metered;
  }
  // Through price_trip: 1 cell, no idle minute, flag 3.01: metered 3.71; half of it is 185.5 → 186.
  Tariff t;
  t.flag_drop = 301;
  t.tip_share = 0.5;
  const FareBreakdown f = price_trip(t, 1, 0, Weather::sunny);
  EXPECT_EQ(f.metered(), 371);
  EXPECT_EQ(f.tip, 186);
  EXPECT_EQ(f.total(), 371 + 186);
}

TEST(FareMeter, SurchargeGoesByTheWeatherOfTheDropOffStep) {
  // The trip of FickleChangeIsOneTripEachWeather without the change (R → Y, 4 cells), with the
  // weather changing on the way: the surcharge (tariff table: sunny 0, rainy 1.00, snowy 2.50) is
  // that of the drop-off step, whatever the pickup's weather or the steps between; the trip's
  // fare counts in that weather's totals.
  const TaxiModel& m = base_model();
  struct Case {
    Weather pickup, between, dropoff;
    Cents surcharge;
  };
  for (const Case& c : {Case{Weather::sunny, Weather::sunny, Weather::snowy, 250},
                        Case{Weather::snowy, Weather::snowy, Weather::sunny, 0},
                        Case{Weather::snowy, Weather::sunny, Weather::rainy, 100},
                        Case{Weather::rainy, Weather::snowy, Weather::sunny, 0}}) {
    FareMeter meter(m, Tariff{});
    meter.begin_episode();
    meter.observe(st(0, 0, 0, 2), 4, st(0, 0, 4, 2), false, c.pickup, 1);
    meter.observe(st(0, 0, 4, 2), 0, st(1, 0, 4, 2), false, c.between, 2);
    meter.observe(st(1, 0, 4, 2), 0, st(2, 0, 4, 2), false, c.between, 3);
    meter.observe(st(2, 0, 4, 2), 0, st(3, 0, 4, 2), false, c.between, 4);
    meter.observe(st(3, 0, 4, 2), 0, st(4, 0, 4, 2), false, c.between, 5);
    meter.observe(st(4, 0, 4, 2), 5, st(4, 0, 2, 2), true, c.dropoff, 6);
    meter.end_episode();
    ASSERT_EQ(meter.ledger().size(), 1U);
    const TripRecord& r = meter.ledger()[0];
    EXPECT_EQ(r.pickup_weather, c.pickup);
    EXPECT_EQ(r.dropoff_weather, c.dropoff);
    EXPECT_EQ(r.fare.surcharge, c.surcharge);
    EXPECT_EQ(r.fare.total(), 300 + 4 * 70 + c.surcharge);
    const auto di = static_cast<std::size_t>(weather_index(c.dropoff));
    EXPECT_EQ(meter.by_weather()[di].fare, r.fare.total());
    EXPECT_EQ(meter.by_weather()[di].trips, 1);
  }
}

TEST(Money, DollarsAndCents) {
  EXPECT_EQ(format_dollars(370), "3.70");
  EXPECT_EQ(format_dollars(-5), "-0.05");
  EXPECT_EQ(format_money(370), "$3.70");
  EXPECT_EQ(format_money(-24210), "-$242.10");
  EXPECT_EQ(format_money(0), "$0.00");
  EXPECT_EQ(dollars_to_cents(0.7, "x"), 70);
  EXPECT_EQ(dollars_to_cents(3, "x"), 300);
  EXPECT_THROW(dollars_to_cents(0.701, "x"), Error);
}

// The logs' fast number writers give std::to_chars's and format_dollars's text.
TEST(Money, FastWritersMatchToCharsAndFormatDollars) {
  std::vector<long long> values;
  for (long long v = -20100; v <= 20100; ++v) values.push_back(v);
  for (long long v : {99999LL, 100000LL, 123456789LL, 9223372036854775807LL, -9223372036854775807LL - 1}) {
    values.push_back(v);
  }
  // Each side of every power of ten (where the writer changes its number of 3-digit groups), and
  // numbers whose inner groups have leading zeros (1,000,001 -> "1000001", not "11").
  long long p = 1;
  for (int k = 1; k <= 18; ++k) {  // 10 .. 10^18 (10^19 would overflow)
    p *= 10;
    for (long long v : {p - 1, p, p + 1, p + 10, p + 100}) {
      values.push_back(v);
      values.push_back(-v);
    }
  }
  for (long long v : {1000001LL, 1001000LL, 1010101LL, 20000300LL, 100000007LL, 999000999LL, 1000000001LL}) {
    values.push_back(v);
  }
  for (long long v : values) {
    char a[32], b[32];
    const std::string_view fast(a, static_cast<std::size_t>(write_int(a, v) - a));
    const std::string_view ref(b, static_cast<std::size_t>(std::to_chars(b, b + sizeof b, v).ptr - b));
    ASSERT_EQ(fast, ref) << v;
    if (v > -9223372036854775807LL) {
      ASSERT_EQ(std::string_view(a, static_cast<std::size_t>(write_dollars(a, v) - a)), format_dollars(v)) << v;
    }
  }
}

// DecimalCounter writes write_int's text, counting up one at a time across every carry (9 ->
// 10, 999 -> 1000, 1999999 -> 2000000), after jumps forward and back, for negative values and
// at the largest value.
TEST(Money, DecimalCounterWritesWriteIntsText) {
  DecimalCounter c;
  std::vector<long long> values;
  for (long long v = 0; v < 1100; ++v) values.push_back(v);
  for (long long v = 1999990; v < 2000010; ++v) values.push_back(v);
  for (long long v : {5LL, 4LL, -3LL, -2LL, 99999999LL, 100000000LL, 0LL, 1LL, 9223372036854775806LL,
                      9223372036854775807LL, 0LL, 1LL}) {
    values.push_back(v);
  }
  for (long long v : values) {
    char a[32], b[32];
    const std::string_view got(a, static_cast<std::size_t>(c.write(a, v) - a));
    const std::string_view want(b, static_cast<std::size_t>(write_int(b, v) - b));
    ASSERT_EQ(got, want) << v;
  }
}

// LedgerRowWriter keeps the text of recent rows' last twelve fields: its rows are
// write_ledger_csv_row's, for repeated trips (kept text reused), trips that differ from a kept one
// in one field only (the whole key compared), and trips whose text is too long to keep.
TEST(Money, LedgerRowWriterWritesTheRowsOfWriteLedgerCsvRow) {
  LedgerRowWriter w;
  FastRng rng(7);
  std::vector<TripRecord> trips;
  for (int i = 0; i < 4000; ++i) {
    TripRecord r;
    r.episode = i;
    r.pickup_step = static_cast<int>(rng.below(200));
    r.dropoff_step = r.pickup_step + static_cast<int>(rng.below(20));
    r.origin = "RGYB"[rng.below(4)];
    r.destination = "RGYB"[rng.below(4)];
    r.original_destination = rng.below(8) == 0 ? 'R' : r.destination;
    r.cells_driven = static_cast<int>(rng.below(6));
    r.idle_steps = static_cast<int>(rng.below(2));
    r.interruptions = static_cast<int>(rng.below(2));
    r.steps_on_board = r.cells_driven + r.idle_steps + static_cast<int>(rng.below(2));
    r.pickup_weather = weather_from_index(static_cast<int>(rng.below(3)));
    r.dropoff_weather = weather_from_index(static_cast<int>(rng.below(3)));
    r.fare = price_trip(Tariff{}, r.cells_driven, r.idle_steps, r.dropoff_weather);
    if (rng.below(16) == 0) r.fare.tip = static_cast<Cents>(rng.below(1000));  // a field alone differs
    if (rng.below(64) == 0) {
      // Too long to keep: a trip of huge counts and fares.
      r.cells_driven = 2147483647;  // the largest int: the writer's table index must not overflow
      r.fare.distance = 9000000000000000000LL;
      r.fare.flag_drop = -9000000000000000000LL;
    }
    trips.push_back(r);
  }
  for (int pass = 0; pass < 2; ++pass) {
    for (const TripRecord& r : trips) {
      char a[kLedgerCsvRowRoom], b[kLedgerCsvRowRoom];
      const std::string_view fast(a, static_cast<std::size_t>(w.write(a, r) - a));
      const std::string_view ref(b, static_cast<std::size_t>(write_ledger_csv_row(b, r) - b));
      ASSERT_EQ(fast, ref) << r.episode;
    }
  }
}

TEST(FareMeter, TripWithWallBump) {
  // Taxi on R with the passenger, destination G. Pickup, West into the wall (an idle minute),
  // then the 8-cell road: S S E E E E N N, Dropoff.
  const Drive d(st(0, 0, 0, 1), {4, 3, 0, 0, 2, 2, 2, 2, 1, 1, 5});
  ASSERT_EQ(d.meter.ledger().size(), 1U);
  const TripRecord& r = d.meter.ledger()[0];
  EXPECT_EQ(r.pickup_step, 1);
  EXPECT_EQ(r.dropoff_step, 11);
  EXPECT_EQ(r.origin, 'R');
  EXPECT_EQ(r.destination, 'G');
  EXPECT_FALSE(r.destination_changed());
  EXPECT_EQ(r.cells_driven, 8);
  EXPECT_EQ(r.idle_steps, 1);
  EXPECT_EQ(r.steps_on_board, 10);
  EXPECT_EQ(r.fare.flag_drop, 300);
  EXPECT_EQ(r.fare.distance, 560);
  EXPECT_EQ(r.fare.time, 70);
  EXPECT_EQ(r.fare.total(), 930);
  const IncomeTotals& e = d.meter.episodes().at(0).totals;
  EXPECT_EQ(e.fare, 930);
  EXPECT_EQ(e.cost, 9 * 5);  // nine move actions, the bump included
  EXPECT_EQ(e.net(), 885);
  EXPECT_EQ(e.steps, 11);
  EXPECT_EQ(e.trips, 1);
}

TEST(FareMeter, IllegalActionsAboardAreIdleMinutesAndDrivingBeforePickupIsUnpaid) {
  // Taxi at (0,1), passenger at R, destination G: West to R (empty cab), Pickup, Pickup again
  // (illegal, -10: an idle minute), Dropoff on a non-letter cell? R is a letter, so use the route.
  const Drive d(st(0, 1, 0, 1), {3, 4, 4, 0, 0, 2, 2, 2, 2, 1, 1, 5});
  ASSERT_EQ(d.meter.ledger().size(), 1U);
  const TripRecord& r = d.meter.ledger()[0];
  EXPECT_EQ(r.pickup_step, 2);
  EXPECT_EQ(r.cells_driven, 8);
  EXPECT_EQ(r.idle_steps, 1);
  EXPECT_EQ(r.fare.total(), 300 + 8 * 70 + 70);
  EXPECT_EQ(d.meter.episode().cost, 9 * 5);
}

TEST(FareMeter, WrongLetterPausesTheTrip) {
  // R -> G requested; the taxi drives to Y (S S S S), drops the passenger there (wrong letter),
  // picks them up again and delivers: Y(4,0) -> N N E E E E N N -> G.
  const Drive d(st(0, 0, 0, 1), {4, 0, 0, 0, 0, 5, 4, 1, 1, 2, 2, 2, 2, 1, 1, 5});
  ASSERT_EQ(d.meter.ledger().size(), 1U);
  const TripRecord& r = d.meter.ledger()[0];
  EXPECT_EQ(r.origin, 'R');
  EXPECT_EQ(r.interruptions, 1);
  EXPECT_EQ(r.pickup_step, 1);
  EXPECT_EQ(r.dropoff_step, 16);
  EXPECT_EQ(r.cells_driven, 4 + 8);
  EXPECT_EQ(r.idle_steps, 0);
  EXPECT_EQ(r.steps_on_board, 5 + 9);
  EXPECT_EQ(r.fare.total(), 300 + 12 * 70);
}

TEST(FareMeter, UnfinishedTripIsUnpaid) {
  const Drive d(st(0, 0, 0, 1), {4, 0, 0});
  EXPECT_TRUE(d.meter.ledger().empty());
  EXPECT_EQ(d.meter.cumulative().unpaid_trips, 1);
  EXPECT_EQ(d.meter.cumulative().fare, 0);
  EXPECT_EQ(d.meter.cumulative().cost, 10);
}

TEST(FareMeter, FickleChangeIsOneTripEachWeather) {
  // Hand-fed transitions: pickup at R for G; the first move south, the passenger now wants Y
  // (destination 2); S S S more, Dropoff at Y. 4 cells, no idle minute.
  const TaxiModel& m = base_model();
  for (int wi = 0; wi < kNumWeathers; ++wi) {
    const Weather w = weather_from_index(wi);
    FareMeter meter(m, Tariff{});
    meter.begin_episode();
    meter.observe(st(0, 0, 0, 1), 4, st(0, 0, 4, 1), false, w, 1);
    meter.observe(st(0, 0, 4, 1), 0, st(1, 0, 4, 2), false, w, 2);  // destination changed
    meter.observe(st(1, 0, 4, 2), 0, st(2, 0, 4, 2), false, w, 3);
    meter.observe(st(2, 0, 4, 2), 0, st(3, 0, 4, 2), false, w, 4);
    meter.observe(st(3, 0, 4, 2), 0, st(4, 0, 4, 2), false, w, 5);
    meter.observe(st(4, 0, 4, 2), 5, st(4, 0, 2, 2), true, w, 6);
    meter.end_episode();
    ASSERT_EQ(meter.ledger().size(), 1U);
    const TripRecord& r = meter.ledger()[0];
    EXPECT_EQ(r.original_destination, 'G');
    EXPECT_EQ(r.destination, 'Y');
    EXPECT_TRUE(r.destination_changed());
    EXPECT_EQ(r.cells_driven, 4);
    EXPECT_EQ(r.dropoff_weather, w);
    const Cents surcharge[3] = {0, 100, 250};
    EXPECT_EQ(r.fare.total(), 300 + 4 * 70 + surcharge[wi]);
    EXPECT_EQ(meter.last_fare(), r.fare.total());
    EXPECT_EQ(meter.by_weather()[static_cast<std::size_t>(wi)].fare, r.fare.total());
  }
}

// Random driving on the weather env: the ledger, the episodes, the weathers and the cumulative
// totals all reconcile to the cent.
TEST(FareMeter, LedgerReconcilesExactly) {
  WeatherConfig c;
  c.fickle = {0.1, 0.2, 0.3};
  Tariff t;
  t.tip_share = 0.13;
  c.tariff = t;
  WeatherEnv env(c);
  FareMeter meter(env.model().geometry(), t);
  FastRng rng(7);
  std::uint64_t changed = 0;
  for (int ep = 0; ep < 3000; ++ep) {
    ResetResult r0 = ep == 0 ? env.reset(Seed(3)) : env.reset();
    (void)r0;
    meter.begin_episode();
    for (;;) {
      const std::uint32_t s = env.state();
      const Weather w = env.weather();
      // Mostly sensible: masked random actions.
      const std::uint8_t mask = env.model().geometry().action_mask(env.taxi_state());
      std::uint32_t a = rng.below(6);
      if (rng.uniform() < 0.7 && mask != 0) {
        do a = rng.below(6);
        while (((mask >> a) & 1U) == 0);
      }
      const StepResult x = env.step_unchecked(a);
      meter.observe(s % 500, a, x.obs % 500, x.terminated, w, env.elapsed_steps());
      if (x.terminated || x.truncated) break;
    }
    meter.end_episode();
  }
  for (const TripRecord& r : meter.ledger()) changed += r.destination_changed() ? 1U : 0U;
  ASSERT_GT(meter.ledger().size(), 100U);
  EXPECT_GT(changed, 0U);
  IncomeTotals sum_ep;
  for (const EpisodeIncome& e : meter.episodes()) sum_ep += e.totals;
  IncomeTotals sum_w;
  for (const IncomeTotals& w : meter.by_weather()) sum_w += w;
  EXPECT_EQ(sum_ep, meter.cumulative());
  EXPECT_EQ(sum_w, meter.cumulative());
  EXPECT_EQ(meter.ledger_fare_total(), meter.cumulative().fare);
  EXPECT_EQ(static_cast<long long>(meter.ledger().size()), meter.cumulative().trips);
  // Per episode: the rows of that episode sum to its fare.
  std::vector<Cents> per_ep(meter.episodes().size(), 0);
  for (const TripRecord& r : meter.ledger()) per_ep[static_cast<std::size_t>(r.episode)] += r.fare.total();
  for (const EpisodeIncome& e : meter.episodes()) EXPECT_EQ(per_ep[static_cast<std::size_t>(e.episode)], e.totals.fare);
  // Components add up row by row.
  for (const TripRecord& r : meter.ledger()) {
    EXPECT_EQ(r.fare.distance, 70 * r.cells_driven);
    EXPECT_EQ(r.fare.time, 70 * r.idle_steps);
    EXPECT_LE(r.cells_driven + r.idle_steps, r.steps_on_board);
  }
}

TEST(IncomeRewards, PotentialTermTelescopesToTheShortestRoute) {
  const TaxiModel& m = base_model();
  const IncomeRewards ir(m, Tariff{});
  EXPECT_EQ(ir.distance_to_go(st(0, 0, 0, 1)), 8);  // R -> G round the wall
  EXPECT_EQ(ir.distance_to_go(st(2, 2, 4, 3)), 3);  // aboard at (2,2), to B (4,3)
  // The wall-bump trip above earns 3.00 + 8 * 0.70 - 9 * 0.05 in income rewards.
  TaxiEnv env{TaxiConfig{}};
  TaxiEnv::Snapshot snap = env.snapshot();
  snap.state = st(0, 0, 0, 1);
  snap.has_reset = snap.has_rng = true;
  env.restore(snap);
  double total = 0;
  for (int a : {4, 3, 0, 0, 2, 2, 2, 2, 1, 1, 5}) {
    const std::uint32_t s = env.state();
    const StepResult r = env.step(a);
    total += ir.income(s, static_cast<std::uint32_t>(a), r.obs, r.terminated, Weather::sunny);
  }
  EXPECT_NEAR(total, 3.00 + 8 * 0.70 - 9 * 0.05, 1e-12);
  // Illegal pickup costs the fine.
  EXPECT_DOUBLE_EQ(ir.income(st(2, 2, 0, 1), 4, st(2, 2, 0, 1), false, Weather::sunny), -10.0);
}

// With a tip and in rain, the income rewards of the trip above add up to the trip's upfront fare
// by the tariff's own price_trip (flag drop, 8 cells of the shortest route, the rainy surcharge,
// the tip on the metered part), less the 9 moves' operating cost: the tip is on the flag drop too.
TEST(IncomeRewards, ATippedRainyTripEarnsItsUpfrontFareLessTheMoves) {
  const TaxiModel& m = base_model();
  Tariff t;
  t.tip_share = 0.2;
  const IncomeRewards ir(m, t);
  TaxiEnv env{TaxiConfig{}};
  TaxiEnv::Snapshot snap = env.snapshot();
  snap.state = st(0, 0, 0, 1);
  snap.has_reset = snap.has_rng = true;
  env.restore(snap);
  double total = 0;
  for (int a : {4, 3, 0, 0, 2, 2, 2, 2, 1, 1, 5}) {
    const std::uint32_t s = env.state();
    const StepResult r = env.step(a);
    total += ir.income(s, static_cast<std::uint32_t>(a), r.obs, r.terminated, Weather::rainy);
  }
  const FareBreakdown upfront = price_trip(t, 8, 0, Weather::rainy);
  EXPECT_EQ(upfront.total(), 300 + 8 * 70 + 100 + 172);  // 20% of 8.60 = 1.72
  EXPECT_NEAR(total, static_cast<double>(upfront.total()) / 100.0 - 9 * 0.05, 1e-9);
}

}  // namespace
}  // namespace smarttaxi
