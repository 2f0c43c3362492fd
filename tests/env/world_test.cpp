// Bigger worlds (docs/worlds.md): maps from text, names and the city generator, every bad map
// and impossible world, several passengers step by step, the encoding, the generalised model
// against the table, and value iteration on the fly (float32 vs float64, threads, 7.93).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/world_evaluate.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_vi.hpp"
#include "support/error_of.hpp"

namespace smarttaxi {
namespace {

using test::error_of;

const std::string kGymText =
    "+---------+\n|R: | : :G|\n| : | : : |\n| : : : : |\n| | : | : |\n|Y| : |B: |\n+---------+\n";

TEST(WorldMap, ParsesGymnasiumTextAndTheBuiltIns) {
  const TaxiMap m = TaxiMap::parse(kGymText);
  EXPECT_EQ(m.lines(), TaxiMap::gymnasium().lines());
  EXPECT_EQ(TaxiMap::parse("+---+\r\n|A:B|\r\n+---+").lines(), (std::vector<std::string>{"+---+", "|A:B|", "+---+"}));
  EXPECT_EQ(load_map("taxi5x5").lines(), TaxiMap::gymnasium().lines());
  const TaxiMap& t = TaxiMap::taxi10x10();
  EXPECT_EQ(load_map("taxi10x10").lines(), t.lines());
  EXPECT_EQ(t.rows(), 10);
  EXPECT_EQ(t.cols(), 10);
  ASSERT_EQ(t.num_locs(), 8);
  std::string letters;
  for (int i = 0; i < t.num_locs(); ++i) letters += t.loc_letter(i);
  EXPECT_EQ(letters, "RGCWMYBP");  // reading order
  EXPECT_EQ(t.loc(7), (std::pair<int, int>{9, 9}));
  EXPECT_FALSE(t.open_east(0, 2));
  EXPECT_TRUE(t.open_east(0, 0));
  EXPECT_EQ(TaxiMap::parse(t.text()).lines(), t.lines());
}

TEST(WorldMap, EachMalformedMapIsOneErrorNamingLineAndColumn) {
  auto err = [](const std::string& text) { return error_of([&] { (void)TaxiMap::parse(text); }); };
  EXPECT_EQ(err(""), "map is empty");
  EXPECT_EQ(err("+---+\n+---+\n"), "map has 2 line(s): needs at least 3 (top border, a row, bottom border)");
  EXPECT_EQ(err("+--+\n|A:B|\n+--+\n"), "map line 1 has 4 characters: the width must be odd and >= 3 (\"+-+\")");
  EXPECT_EQ(err("+---+\n|A:B|\n+----+\n"), "map line 3, column 6: the line has 6 characters, expected 5 (the width of line 1)");
  EXPECT_EQ(err("+-x-+\n|A:B|\n+---+\n"), "map line 1, column 3: border: expected '-', got 'x'");
  EXPECT_EQ(err("+---+\n|A:B|\n----+\n"), "map line 3, column 1: border: expected '+', got '-'");
  EXPECT_EQ(err("+---+\n A:B|\n+---+\n"), "map line 2, column 1: expected the outer wall '|', got ' '");
  EXPECT_EQ(err("+---+\n|A:B:\n+---+\n"), "map line 2, column 5: expected the outer wall '|', got ':'");
  EXPECT_EQ(err("+---+\n|a:B|\n+---+\n"), "map line 2, column 2: cell (0, 0) is 'a': expected a space or a stand letter A-Z");
  EXPECT_EQ(err("+---+\n|A;B|\n+---+\n"),
            "map line 2, column 3: separator east of cell (0, 0) is ';': expected ':' (open) or '|' (wall)");
  EXPECT_EQ(err("+---+\n|A:\x01|\n+---+\n"),
            "map line 2, column 4: cell (0, 1) is byte 0x01: expected a space or a stand letter A-Z");
  EXPECT_EQ(err("+-----+\n|A: :A|\n+-----+\n"), "map line 2, column 6: stand letter 'A' appears twice (first at line 2, column 2)");
  // Impossible worlds.
  EXPECT_EQ(err("+---+\n| : |\n+---+\n"), "map has 0 stand(s) (letters A-Z): a world needs at least 2");
  EXPECT_EQ(err("+---+\n|A: |\n+---+\n"), "map has 1 stand(s) (letters A-Z): a world needs at least 2");
  std::string big = "+" + std::string(129, '-') + "+\n";
  std::string row = "|";
  for (int c = 0; c < 65; ++c) row += c == 0 ? "A" : c == 1 ? ":B" : ": ";
  row += "|\n";
  EXPECT_EQ(err(big + row + big), "map is 1x65: at most 64x64 is supported");
}

TEST(WorldMap, WalledOffStandsAndCellsAreRefused) {
  // A wall across every row cuts the map in two.
  const TaxiMap cut = TaxiMap::parse("+-----+\n|A| :B|\n| | : |\n+-----+\n");
  EXPECT_EQ(error_of([&] { cut.check_connected(); }), "stand 'B' at (0, 2) is walled off: no road leads there from stand 'A'");
  const TaxiMap corner = TaxiMap::parse("+-----+\n|A:B| |\n| : | |\n+-----+\n");
  EXPECT_EQ(error_of([&] { corner.check_connected(); }), "cell (0, 2) is walled off: a taxi starting there reaches no stand");
  EXPECT_EQ(error_of([] { TaxiMap::gymnasium().check_connected(); }), "");
  EXPECT_EQ(error_of([] { TaxiMap::taxi10x10().check_connected(); }), "");
  // load_map checks it for files.
  const std::string path = ::testing::TempDir() + "/walled.txt";
  {
    std::ofstream out(path);
    out << "+-----+\n|A| :B|\n| | : |\n+-----+\n";
  }
  EXPECT_EQ(error_of([&] { (void)load_map(path); }),
            path + ": stand 'B' at (0, 2) is walled off: no road leads there from stand 'A'");
  {
    std::ofstream out(path);
    out << "+-----+\n|A: :B|\n| : : |\n+---+\n";
  }
  EXPECT_EQ(error_of([&] { (void)load_map(path); }),
            path + ": map line 4, column 6: the line has 5 characters, expected 7 (the width of line 1)");
  std::remove(path.c_str());
}

TEST(WorldMap, NamesAndCitySpecsAreChecked) {
  EXPECT_EQ(error_of([] { (void)load_map("/no/such/map.txt"); }),
            "map '/no/such/map.txt': not a built-in map (taxi5x5, taxi10x10, city:ROWSxCOLS:STANDS:SEED) and no such file");
  EXPECT_EQ(error_of([] { (void)load_map("city:10x10:1:0"); }),
            "map 'city:10x10:1:0': STANDS '1' must be an integer 2..26 (city:ROWSxCOLS:STANDS:SEED)");
  EXPECT_EQ(error_of([] { (void)load_map("city:65x10:4:0"); }),
            "map 'city:65x10:4:0': ROWS '65' must be an integer 1..64 (city:ROWSxCOLS:STANDS:SEED)");
  EXPECT_EQ(error_of([] { (void)load_map("city:10x10:4"); }),
            "map 'city:10x10:4': expected city:ROWSxCOLS:STANDS:SEED, e.g. city:32x32:8:1");
  EXPECT_EQ(error_of([] { (void)load_map("city:10x10:4:-1"); }),
            "map 'city:10x10:4:-1': SEED '-1' must be an integer 0..2^64-1");
  EXPECT_EQ(error_of([] { (void)load_map("city:2x2:5:0"); }),
            "city with 5 stands: needs 2..26 stands and at most one per cell (4 cells)");
}

TEST(WorldMap, CityIsDeterministicConnectedAndAtItsDensity) {
  const TaxiMap a = load_map("city:32x32:8:1");
  EXPECT_EQ(a.lines(), city_map(32, 32, 8, 1).lines());
  EXPECT_NE(a.lines(), city_map(32, 32, 8, 2).lines());
  EXPECT_EQ(a.rows(), 32);
  EXPECT_EQ(a.cols(), 32);
  ASSERT_EQ(a.num_locs(), 8);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(a.loc_letter(i), 'A' + i);
  EXPECT_EQ(error_of([&] { a.check_connected(); }), "");
  int walls = 0;
  for (int r = 0; r < 32; ++r) {
    for (int c = 0; c + 1 < 32; ++c) walls += a.open_east(r, c) ? 0 : 1;
  }
  const double density = walls / (32.0 * 31.0);
  EXPECT_GT(density, 0.25);
  EXPECT_LT(density, 0.35);
  // Density 1: every separator column is opened on exactly one row, still connected.
  const TaxiMap maze = city_map(6, 6, 3, 7, 1.0);
  EXPECT_EQ(error_of([&] { maze.check_connected(); }), "");
  for (int c = 0; c + 1 < 6; ++c) {
    int open = 0;
    for (int r = 0; r < 6; ++r) open += maze.open_east(r, c) ? 1 : 0;
    EXPECT_EQ(open, 1) << "separator column " << c;
  }
}

TEST(WorldModel, StateCountsAndImpossibleWorlds) {
  const TaxiModel one(TaxiConfig{}, TaxiMap::taxi10x10());
  EXPECT_EQ(one.num_states(), 7200U);
  EXPECT_EQ(one.mdp().num_states, 7200U);
  EXPECT_EQ(one.mdp().start_states().size(), 5600U);
  EXPECT_EQ(TaxiModel(TaxiConfig{}, TaxiMap::taxi10x10(), 2, false).num_states(), 640000U);
  const TaxiModel three(TaxiConfig{}, TaxiMap::taxi10x10(), 3, false);
  EXPECT_EQ(three.num_states(), 51200000U);
  EXPECT_EQ(three.num_start_states(), 100ULL * 56 * 56 * 56);
  EXPECT_FALSE(three.has_table());
  EXPECT_EQ(error_of([] { TaxiModel(TaxiConfig{}, TaxiMap::gymnasium(), 5); }),
            "passengers = 5: a world has 1 to 4 passengers");
  EXPECT_EQ(error_of([] { TaxiModel(TaxiConfig{}, TaxiMap::gymnasium(), 0); }),
            "passengers = 0: a world has 1 to 4 passengers");
  EXPECT_EQ(error_of([] { TaxiModel(TaxiConfig{}, TaxiMap::taxi10x10(), 3); }),
            "this world has 51200000 states: more than the 1048576 a transition table holds (solve it with 'smart-taxi "
            "solve', which computes transitions on the fly)");
  EXPECT_EQ(error_of([] { TaxiModel(TaxiConfig{}, city_map(64, 64, 26, 0), 4, false); }),
            "a 64x64 map with 26 stands and 4 passengers has more than 2^32-1 states: not supported");
}

TEST(WorldModel, EncodingRoundTripsAndOnePassengerIsGymnasiums) {
  const TaxiModel g(TaxiConfig{});
  for (std::uint32_t s = 0; s < g.num_states(); ++s) {
    const TaxiState t = g.decode(s);
    const WorldState w = g.decode_world(s);
    EXPECT_EQ(w.row, t.row);
    EXPECT_EQ(w.col, t.col);
    EXPECT_EQ(w.loc[0], t.pass);
    EXPECT_EQ(w.dest[0], t.dest);
    EXPECT_EQ(g.encode_world(w), s);
  }
  const TaxiModel two(TaxiConfig{}, TaxiMap::gymnasium(), 2);
  EXPECT_EQ(two.num_states(), 25U * 24 * 24);  // loc 0..5 (4 stands, taxi, delivered) x dest 0..3, twice
  for (std::uint32_t s = 0; s < two.num_states(); ++s) EXPECT_EQ(two.encode_world(two.decode_world(s)), s);
  WorldState w;
  w.row = 1;
  w.col = 2;
  w.loc = {4, 5, 0, 0};
  w.dest = {3, 1, 0, 0};
  EXPECT_EQ(two.encode_world(w), (((1U * 5 + 2) * 6 + 4) * 4 + 3) * 24 + 5 * 4 + 1);
}

// A corridor A . B: 1x3, two stands, two passengers. Every rule by hand.
TEST(WorldModel, SeveralPassengersStepByStep) {
  const TaxiModel m(TaxiConfig{}, TaxiMap::parse("+-----+\n|A: :B|\n+-----+\n"), 2);
  EXPECT_EQ(m.num_states(), 3U * 8 * 8);
  auto state = [&](int col, int l0, int d0, int l1, int d1) {
    WorldState w;
    w.col = col;
    w.loc = {l0, l1, 0, 0};
    w.dest = {d0, d1, 0, 0};
    return m.encode_world(w);
  };
  constexpr int kTaxi = 2, kDone = 3;
  std::uint32_t s = state(0, 0, 1, 0, 1);  // both wait at A for B
  EXPECT_TRUE(m.is_start(s));
  auto step = [&](std::uint32_t a, double reward, bool terminated) {
    const auto outs = m.mdp().at(s, a);
    EXPECT_EQ(outs.size(), 1U);
    Outcome fly[3];
    EXPECT_EQ(m.outcomes(s, a, fly), 1U);
    EXPECT_EQ(fly[0].next, outs[0].next);
    EXPECT_EQ(outs[0].reward, reward) << "action " << a;
    EXPECT_EQ(outs[0].terminated, terminated) << "action " << a;
    s = outs[0].next;
  };
  EXPECT_EQ(m.action_mask(s), 0b010100);  // East, Pickup
  step(kPickup, -1, false);               // the lowest-numbered passenger
  EXPECT_EQ(s, state(0, kTaxi, 1, 0, 1));
  EXPECT_EQ(m.action_mask(s), 0b100100);  // East, Dropoff (on a stand)
  step(kPickup, -10, false);              // one at a time
  EXPECT_EQ(s, state(0, kTaxi, 1, 0, 1));
  step(kDropoff, -1, false);  // at another stand than its destination: left waiting there
  EXPECT_EQ(s, state(0, 0, 1, 0, 1));
  step(kPickup, -1, false);
  step(kEast, -1, false);
  EXPECT_EQ(m.action_mask(s), 0b001100);  // East, West; not Dropoff off a stand
  step(kDropoff, -10, false);             // not on a stand
  step(kPickup, -10, false);
  step(kEast, -1, false);
  step(kEast, -1, false);  // the edge: stays, -1
  EXPECT_EQ(s, state(2, kTaxi, 1, 0, 1));
  step(kDropoff, 20, false);  // delivered, one still waiting
  EXPECT_EQ(s, state(2, kDone, 1, 0, 1));
  EXPECT_EQ(m.action_mask(s), 0b001000);
  step(kPickup, -10, false);  // a delivered passenger is not taken again
  step(kWest, -1, false);
  step(kWest, -1, false);
  step(kPickup, -1, false);
  EXPECT_EQ(s, state(0, kDone, 1, kTaxi, 1));
  step(kEast, -1, false);
  step(kEast, -1, false);
  step(kDropoff, 20, true);  // the last one: the episode ends
  EXPECT_EQ(s, state(2, kDone, 1, kDone, 1));
  EXPECT_TRUE(m.all_delivered(s));
  // Starts: uniform over the taxi's cell and each passenger's (origin, destination != origin).
  const auto starts = m.mdp().start_states();
  EXPECT_EQ(starts.size(), 3U * 2 * 2);
  for (std::uint32_t x : starts) {
    EXPECT_TRUE(m.is_start(x));
    EXPECT_DOUBLE_EQ(m.mdp().initial[x], 1.0 / 12.0);
  }
  // Optimum from A with both aboard-able: pick, 2 east, drop (+20), 2 west, pick, 2 east, drop.
  const WorldSolveResult r = solve_world(m);
  EXPECT_EQ(r.value(state(0, 0, 1, 0, 1)), -1 - 2 + 20 - 2 - 1 - 2 + 20);
  EXPECT_EQ(r.value(state(2, kDone, 1, kDone, 1)), 0);
}

TEST(WorldModel, LowestNumberedWaitingPassengerAndOrderOfDigits) {
  const TaxiModel m(TaxiConfig{}, TaxiMap::gymnasium(), 3, false);
  WorldState w;
  w.row = 0;
  w.col = 0;           // on R
  w.loc = {1, 0, 0, 0};  // passenger 0 at G, 1 and 2 at R
  w.dest = {0, 2, 3, 0};
  Outcome o[3];
  ASSERT_EQ(m.outcomes(m.encode_world(w), kPickup, o), 1U);
  WorldState after = w;
  after.loc[1] = 4;
  EXPECT_EQ(m.decode_world(o[0].next), after);
  EXPECT_EQ(o[0].reward, -1);
  EXPECT_EQ(m.carried(o[0].next), 1);
  EXPECT_EQ(m.dest_of(o[0].next, 1), 2);
  EXPECT_EQ(m.decode_world(m.with_dest_of(o[0].next, 1, 3)).dest[1], 3);
  EXPECT_EQ(m.compute_mask(m.encode_world(w)), 0b010101);  // South, East, Pickup
}

// On-the-fly transitions equal the table, for every variant on small worlds.
TEST(WorldModel, OnTheFlyOutcomesEqualTheTable) {
  const TaxiMap tiny = city_map(3, 4, 3, 5);
  for (int k = 1; k <= 2; ++k) {
    for (int variant = 0; variant < 3; ++variant) {
      TaxiConfig c;
      c.is_rainy = variant > 0;
      c.version = variant == 2 ? TaxiVersion::v4 : TaxiVersion::v3;
      for (const TaxiMap* map : {&TaxiMap::gymnasium(), &tiny}) {
        const TaxiModel m(c, *map, k);
        for (std::uint32_t s = 0; s < m.num_states(); ++s) {
          EXPECT_EQ(m.compute_mask(s), m.action_mask(s));
          for (std::uint32_t a = 0; a < kNumActions; ++a) {
            Outcome fly[3];
            const std::uint32_t n = m.outcomes(s, a, fly);
            const auto tab = m.mdp().at(s, a);
            ASSERT_EQ(n, tab.size());
            for (std::uint32_t i = 0; i < n; ++i) {
              EXPECT_EQ(fly[i].prob, tab[i].prob);
              EXPECT_EQ(fly[i].cum, tab[i].cum);
              EXPECT_EQ(fly[i].next, tab[i].next);
              EXPECT_EQ(fly[i].reward, tab[i].reward);
              EXPECT_EQ(fly[i].terminated, tab[i].terminated);
            }
          }
        }
      }
    }
  }
}

std::vector<double> optimal_default_v() {
  std::ifstream in(std::string(SMARTTAXI_TEST_DATA) + "/gymnasium/optimal_default.csv");
  std::vector<double> v(500, 0.0);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string s, x;
    std::getline(ss, s, ',');
    std::getline(ss, x, ',');
    v[std::stoul(s)] = std::stod(x);
  }
  return v;
}

TEST(WorldSolve, Taxi5x5ThroughTheGeneralisedPathIsGymnasiumsOptimum) {
  const TaxiModel m(TaxiConfig{}, TaxiMap::gymnasium(), 1, false);
  for (ValuePrecision p : {ValuePrecision::f32, ValuePrecision::f64}) {
    WorldSolveOptions o;
    o.precision = p;
    const WorldSolveResult r = solve_world(m, o);
    ASSERT_TRUE(r.converged);
    EXPECT_EQ(r.float32, p == ValuePrecision::f32);
    EXPECT_EQ(r.start_states, 300U);
    EXPECT_NEAR(r.mean, 7.93, 1e-12);
    EXPECT_EQ(r.min, 3);
    EXPECT_EQ(r.max, 15);
    const std::vector<double> want = optimal_default_v();
    for (std::uint32_t s = 0; s < 500; ++s) EXPECT_EQ(r.value(s), want[s]) << "state " << s;
  }
}

// The number docs/worlds.md records, by both value iterations.
TEST(WorldSolve, Taxi10x10OnePassengerOptimum) {
  const TaxiModel m(TaxiConfig{}, TaxiMap::taxi10x10());
  const WorldSolveResult r = solve_world(m);
  ValueIterationOptions vo;
  vo.tolerance = 0;
  const PlanningResult t = value_iteration(m.mdp(), vo);
  ASSERT_TRUE(r.converged && t.converged);
  for (std::uint32_t s = 0; s < m.num_states(); ++s) ASSERT_EQ(r.value(s), t.v[s]) << s;
  EXPECT_EQ(r.start_states, 5600U);
  EXPECT_EQ(r.mean, -9162.0 / 5600);  // -1.636071..., the sum over the starts is -9162
  EXPECT_EQ(r.min, -22);
  EXPECT_EQ(r.max, 14);
  EXPECT_NEAR(initial_mean(m.mdp(), t.v), -9162.0 / 5600, 1e-12);
}

TEST(WorldSolve, Float32EqualsFloat64AndThreadsDoNotMatter) {
  const TaxiModel m(TaxiConfig{}, TaxiMap::taxi10x10(), 2, false);
  WorldSolveOptions o;
  o.precision = ValuePrecision::f32;
  o.threads = 1;
  const WorldSolveResult a = solve_world(m, o);
  o.threads = 3;
  const WorldSolveResult b = solve_world(m, o);
  o.precision = ValuePrecision::f64;
  o.threads = 2;
  const WorldSolveResult c = solve_world(m, o);
  ASSERT_TRUE(a.converged && b.converged && c.converged);
  EXPECT_EQ(a.v32, b.v32);
  EXPECT_EQ(a.sweeps, b.sweeps);
  for (std::uint32_t s = 0; s < m.num_states(); ++s) ASSERT_EQ(static_cast<double>(a.v32[s]), c.v64[s]) << s;
  EXPECT_EQ(a.mean, c.mean);
}

// Variant 0 deterministic, 1 v3 rainy, 2 v4 rainy.
TaxiConfig variant_config(int variant) {
  TaxiConfig c;
  c.is_rainy = variant > 0;
  c.version = variant == 2 ? TaxiVersion::v4 : TaxiVersion::v3;
  return c;
}

TEST(WorldSolve, AgreesWithTableValueIterationOnEveryVariant) {
  for (int variant = 0; variant < 3; ++variant) {
    const TaxiConfig c = variant_config(variant);
    for (int k = 1; k <= 2; ++k) {
      const TaxiModel m(c, TaxiMap::gymnasium(), k);
      WorldSolveOptions o;
      const WorldSolveResult r = solve_world(m, o);
      ASSERT_TRUE(r.converged);
      EXPECT_EQ(r.float32, variant == 0);
      ValueIterationOptions vo;
      vo.tolerance = variant == 0 ? 0 : 1e-12;
      // All-delivered states (k = 2) never end: the table VI leaves them diverging, so compare
      // the states from which the episode ends.
      vo.max_iterations = variant == 0 ? 200 : 2000;
      const PlanningResult t = value_iteration(m.mdp(), vo);
      double worst = 0;
      for (std::uint32_t s = 0; s < m.num_states(); ++s) {
        if (m.all_delivered(s)) continue;
        worst = std::max(worst, std::abs(r.value(s) - t.v[s]));
      }
      if (variant == 0) {
        EXPECT_EQ(worst, 0) << "k " << k;
      } else {
        EXPECT_LT(worst, 1e-6) << "variant " << variant << " k " << k;
      }
      EXPECT_NEAR(r.mean, initial_mean(m.mdp(), t.v), 1e-6);
      if (variant > 0 && k == 1) {
        // float32 on a stochastic world: close, not exact.
        o.precision = ValuePrecision::f32;
        const WorldSolveResult f = solve_world(m, o);
        EXPECT_NEAR(f.mean, r.mean, 1e-3);
      }
    }
  }
}

// Discounted: the same values as the table planner (γ 0.9) on every variant, and
// world_greedy_action is the planner's policy (lowest index within 1e-9) in every state.
TEST(WorldSolve, DiscountedAgreesWithTheTablePlannerAndItsPolicy) {
  for (int variant = 0; variant < 3; ++variant) {
    for (int k = 1; k <= 2; ++k) {
      const TaxiModel m(variant_config(variant), TaxiMap::gymnasium(), k);
      WorldSolveOptions o;
      o.gamma = 0.9;
      const WorldSolveResult r = solve_world(m, o);
      ASSERT_TRUE(r.converged);
      EXPECT_FALSE(r.float32);  // automatic: float64 below gamma 1
      ValueIterationOptions vo;
      vo.gamma = 0.9;
      vo.tolerance = 1e-13;
      vo.max_iterations = 5000;
      const PlanningResult t = value_iteration(m.mdp(), vo);
      ASSERT_TRUE(t.converged);
      for (std::uint32_t s = 0; s < m.num_states(); ++s) {
        if (m.all_delivered(s)) continue;  // 0 here, -1/(1-γ) in the table (never reached)
        ASSERT_NEAR(r.value(s), t.v[s], 1e-9) << "variant " << variant << " k " << k << " state " << s;
        ASSERT_EQ(world_greedy_action(m, r, s), t.policy[s]) << "variant " << variant << " k " << k << " state " << s;
      }
    }
  }
  WorldSolveOptions bad;
  bad.gamma = 1.5;
  EXPECT_THROW(solve_world(TaxiModel(TaxiConfig{}), bad), Error);
}

// What the discount costs the greedy policy, undiscounted. One passenger: the delivery ends the
// episode, so any γ > 0 prefers the shortest tour (exactly optimal from every start); γ = 0 sees
// only the next reward (every move -1: the lowest-index one, South) and loops. Two passengers:
// γ 0.99 prefers an early first delivery to the shortest tour from some starts.
TEST(WorldSolve, TheDiscountedGreedyPolicyAgainstTheUndiscountedOptimum) {
  const auto ceiling = [](const TaxiModel& m, double gamma, std::uint64_t samples) {
    WorldSolveOptions o;
    o.gamma = gamma;
    WorldEvalOptions eo;
    eo.samples = samples;
    return evaluate_solved_greedy(m, solve_world(m, o), solve_world(m), eo);
  };
  const TaxiModel one(TaxiConfig{}, TaxiMap::taxi10x10(), 1, false);
  const WorldEvaluation e99 = ceiling(one, 0.99, 5600);
  EXPECT_TRUE(e99.exact);
  EXPECT_EQ(e99.optimal_starts, 5600U);
  EXPECT_EQ(e99.mean_return, e99.optimal_mean);
  const WorldEvaluation e0 = ceiling(one, 0.0, 5600);
  EXPECT_EQ(e0.cut, 5600U);
  EXPECT_EQ(e0.mean_return, -200.0);
  const TaxiModel two(TaxiConfig{}, TaxiMap::taxi10x10(), 2, false);
  const WorldEvaluation e2 = ceiling(two, 0.99, 2000);
  EXPECT_FALSE(e2.exact);
  EXPECT_EQ(e2.cut, 0U);
  EXPECT_LT(e2.optimal_starts, e2.starts);
  EXPECT_LT(e2.mean_return, e2.optimal_mean);
  EXPECT_GT(e2.optimal_starts, e2.starts / 2);  // most tours stay the shortest
}

}  // namespace
}  // namespace smarttaxi
