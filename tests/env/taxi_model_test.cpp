// The constant Taxi model: encoding, walls, masks, rewards, initial distribution, rainy quirks
// and config validation (TAXI_SEMANTICS.md).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <utility>

#include "smarttaxi/error.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {
namespace {

const TaxiModel& default_model() {
  static const TaxiModel m(TaxiConfig{});
  return m;
}

// The only outcome of (s, a) in a deterministic table.
const Outcome& only(const TaxiModel& m, std::uint32_t s, std::uint32_t a) {
  const auto outs = m.mdp().at(s, a);
  EXPECT_EQ(outs.size(), 1U);
  return outs[0];
}

// The six interior walls, as (row, col) of the cell whose east side is a wall.
const std::set<std::pair<int, int>> kWalls = {{0, 1}, {1, 1}, {3, 0}, {3, 2}, {4, 0}, {4, 2}};
const std::pair<int, int> kLocs[4] = {{0, 0}, {0, 4}, {4, 0}, {4, 3}};

TEST(TaxiModel, EncodeDecodeRoundTripForAll500States) {
  const TaxiModel& m = default_model();
  ASSERT_EQ(m.num_states(), 500U);
  std::set<std::uint32_t> seen;
  for (int r = 0; r < 5; ++r) {
    for (int c = 0; c < 5; ++c) {
      for (int p = 0; p < 5; ++p) {
        for (int d = 0; d < 4; ++d) {
          const std::uint32_t s = m.encode({r, c, p, d});
          EXPECT_EQ(s, static_cast<std::uint32_t>(((r * 5 + c) * 5 + p) * 4 + d));
          EXPECT_EQ(m.decode(s), (TaxiState{r, c, p, d}));
          seen.insert(s);
        }
      }
    }
  }
  EXPECT_EQ(seen.size(), 500U);
  for (std::uint32_t s = 0; s < 500; ++s) {
    EXPECT_EQ(m.encode(m.decode(s)), s);
    EXPECT_EQ(m.dest(s), m.decode(s).dest);
    EXPECT_EQ(m.on_board(s), m.decode(s).pass == 4);
    EXPECT_EQ(m.cell(s), m.decode(s).row * 5 + m.decode(s).col);
  }
}

TEST(TaxiModel, MapLettersAndWalls) {
  const TaxiMap& map = TaxiMap::gymnasium();
  EXPECT_EQ(map.rows(), 5);
  EXPECT_EQ(map.cols(), 5);
  ASSERT_EQ(map.num_locs(), 4);
  const char letters[4] = {'R', 'G', 'Y', 'B'};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(map.loc(i), kLocs[i]);
    EXPECT_EQ(map.loc_letter(i), letters[i]);
    EXPECT_EQ(map.loc_at(kLocs[i].first, kLocs[i].second), i);
  }
  EXPECT_EQ(map.loc_at(2, 2), -1);
  for (int r = 0; r < 5; ++r) {
    EXPECT_FALSE(map.open_west(r, 0));
    EXPECT_FALSE(map.open_east(r, 4));
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(map.open_east(r, c), kWalls.count({r, c}) == 0) << r << "," << c;
      EXPECT_EQ(map.open_west(r, c + 1), map.open_east(r, c));
    }
  }
}

TEST(TaxiModel, EachInteriorWallBlocksEastAndWest) {
  const TaxiModel& m = default_model();
  for (const auto& [r, c] : kWalls) {
    for (int p = 0; p < 5; ++p) {
      for (int d = 0; d < 4; ++d) {
        const std::uint32_t west_cell = m.encode({r, c, p, d});
        const std::uint32_t east_cell = m.encode({r, c + 1, p, d});
        EXPECT_EQ(only(m, west_cell, kEast).next, west_cell) << "wall east of " << r << "," << c;
        EXPECT_EQ(only(m, west_cell, kEast).reward, -1);  // bumping a wall costs -1, not -10
        EXPECT_EQ(only(m, east_cell, kWest).next, east_cell);
        EXPECT_EQ(only(m, east_cell, kWest).reward, -1);
      }
    }
  }
}

TEST(TaxiModel, MovesClampAtEdgesAndThereAreNoHorizontalWalls) {
  const TaxiModel& m = default_model();
  for (std::uint32_t s = 0; s < 500; ++s) {
    const TaxiState t = m.decode(s);
    auto with = [&](int r, int c) { return m.encode({r, c, t.pass, t.dest}); };
    EXPECT_EQ(only(m, s, kSouth).next, with(std::min(t.row + 1, 4), t.col)) << s;
    EXPECT_EQ(only(m, s, kNorth).next, with(std::max(t.row - 1, 0), t.col)) << s;
    const bool east_open = t.col < 4 && kWalls.count({t.row, t.col}) == 0;
    const bool west_open = t.col > 0 && kWalls.count({t.row, t.col - 1}) == 0;
    EXPECT_EQ(only(m, s, kEast).next, with(t.row, east_open ? t.col + 1 : t.col)) << s;
    EXPECT_EQ(only(m, s, kWest).next, with(t.row, west_open ? t.col - 1 : t.col)) << s;
    for (std::uint32_t a = 0; a < 4; ++a) {
      EXPECT_EQ(only(m, s, a).reward, -1);
      EXPECT_FALSE(only(m, s, a).terminated);
      EXPECT_EQ(only(m, s, a).prob, 1.0);
    }
  }
}

TEST(TaxiModel, PickupAndDropoffRewards) {
  const TaxiModel& m = default_model();
  for (std::uint32_t s = 0; s < 500; ++s) {
    const TaxiState t = m.decode(s);
    const std::pair<int, int> here{t.row, t.col};
    const Outcome& pick = only(m, s, kPickup);
    if (t.pass < 4 && kLocs[t.pass] == here) {
      EXPECT_EQ(pick.next, m.encode({t.row, t.col, 4, t.dest}));
      EXPECT_EQ(pick.reward, -1);
    } else {
      EXPECT_EQ(pick.next, s);
      EXPECT_EQ(pick.reward, -10);  // also when the passenger is already aboard
    }
    EXPECT_FALSE(pick.terminated);
    const Outcome& drop = only(m, s, kDropoff);
    const int letter = m.map().loc_at(t.row, t.col);
    if (t.pass == 4 && letter == t.dest) {
      EXPECT_EQ(drop.next, m.encode({t.row, t.col, t.dest, t.dest}));
      EXPECT_EQ(drop.reward, 20);
      EXPECT_TRUE(drop.terminated);
    } else if (t.pass == 4 && letter >= 0) {
      EXPECT_EQ(drop.next, m.encode({t.row, t.col, letter, t.dest}));  // left at another letter
      EXPECT_EQ(drop.reward, -1);
      EXPECT_FALSE(drop.terminated);
    } else {
      EXPECT_EQ(drop.next, s);
      EXPECT_EQ(drop.reward, -10);
      EXPECT_FALSE(drop.terminated);
    }
  }
}

TEST(TaxiModel, ActionMaskFollowsGeometry) {
  const TaxiModel& m = default_model();
  for (std::uint32_t s = 0; s < 500; ++s) {
    const TaxiState t = m.decode(s);
    std::uint8_t expected = 0;
    if (t.row < 4) expected |= 1U << 0;
    if (t.row > 0) expected |= 1U << 1;
    if (t.col < 4 && kWalls.count({t.row, t.col}) == 0) expected |= 1U << 2;
    if (t.col > 0 && kWalls.count({t.row, t.col - 1}) == 0) expected |= 1U << 3;
    if (t.pass < 4 && kLocs[t.pass] == std::pair{t.row, t.col}) expected |= 1U << 4;
    if (t.pass == 4 && m.map().loc_at(t.row, t.col) >= 0) expected |= 1U << 5;
    EXPECT_EQ(m.action_mask(s), expected) << s;
    // A 1 means "changes the state" in the deterministic table.
    for (std::uint32_t a = 0; a < 6; ++a) {
      EXPECT_EQ(((m.action_mask(s) >> a) & 1U) != 0, only(m, s, a).next != s) << s << " a=" << a;
    }
  }
}

TEST(TaxiModel, MaskIsTheSameInEveryVariant) {
  for (TaxiVersion v : {TaxiVersion::v3, TaxiVersion::v4}) {
    TaxiConfig c;
    c.version = v;
    c.is_rainy = true;
    c.fickle_passenger = true;
    const TaxiModel m(c);
    for (std::uint32_t s = 0; s < 500; ++s) EXPECT_EQ(m.action_mask(s), default_model().action_mask(s));
  }
}

TEST(TaxiModel, InitialDistributionIs300EqualStates) {
  const TabularMdp& mdp = default_model().mdp();
  int starts = 0;
  for (std::uint32_t s = 0; s < 500; ++s) {
    const TaxiState t = default_model().decode(s);
    if (t.pass < 4 && t.pass != t.dest) {
      EXPECT_EQ(mdp.initial[s], 1.0 / 300.0);
      ++starts;
    } else {
      EXPECT_EQ(mdp.initial[s], 0.0);
    }
  }
  EXPECT_EQ(starts, 300);
  EXPECT_EQ(mdp.start_states().size(), 300U);
  // Sequential sums, as NumPy's cumsum: the last value is not 1.0.
  EXPECT_EQ(mdp.initial_cum.back(), 0.9999999999999961);
}

TEST(TaxiModel, V3RainyDocumentedExampleAndQuirks) {
  TaxiConfig c;
  c.is_rainy = true;
  const TaxiModel m(c);
  auto s_at = [&](int r, int col) { return m.encode({r, col, 1, 2}); };
  // Taxi at (2,4), West: (2,3) 0.8, (2,4) 0.1 [south drift refused], (1,4) 0.1.
  auto outs = m.mdp().at(s_at(2, 4), kWest);
  ASSERT_EQ(outs.size(), 3U);
  EXPECT_EQ(outs[0].next, s_at(2, 3));
  EXPECT_EQ(outs[0].prob, 0.8);
  EXPECT_EQ(outs[1].next, s_at(2, 4));
  EXPECT_EQ(outs[1].prob, 0.1);
  EXPECT_EQ(outs[2].next, s_at(1, 4));
  EXPECT_EQ(outs[2].prob, 0.1);
  EXPECT_EQ(outs[2].cum, 1.0);
  // South on row 4 is "allowed" in v3: forward stays, the west drift to (4,1) still applies;
  // the east drift to (4,3) is refused (wall between (4,2) and (4,3)).
  outs = m.mdp().at(s_at(4, 2), kSouth);
  ASSERT_EQ(outs.size(), 3U);
  EXPECT_EQ(outs[0].next, s_at(4, 2));
  EXPECT_EQ(outs[1].next, s_at(4, 1));
  EXPECT_EQ(outs[2].next, s_at(4, 2));
  // North on row 0 at (0,2): forward stays; west drift to (0,1) refused by the wall (0,1)|(0,2),
  // east drift to (0,3) taken.
  outs = m.mdp().at(s_at(0, 2), kNorth);
  EXPECT_EQ(outs[0].next, s_at(0, 2));
  EXPECT_EQ(outs[1].next, s_at(0, 2));
  EXPECT_EQ(outs[2].next, s_at(0, 3));
  // East into a wall: all three entries stay.
  outs = m.mdp().at(s_at(0, 1), kEast);
  ASSERT_EQ(outs.size(), 3U);
  for (const Outcome& o : outs) EXPECT_EQ(o.next, s_at(0, 1));
  // Pickup/Dropoff keep one entry.
  EXPECT_EQ(m.mdp().at(s_at(2, 2), kPickup).size(), 1U);
  EXPECT_EQ(m.mdp().at(s_at(2, 2), kDropoff).size(), 1U);
}

TEST(TaxiModel, V4RainyHasNoDriftAgainstTheEdgeAndCustomProbability) {
  TaxiConfig c;
  c.version = TaxiVersion::v4;
  c.is_rainy = true;
  const TaxiModel m(c);
  auto s_at = [&](int r, int col) { return m.encode({r, col, 1, 2}); };
  auto outs = m.mdp().at(s_at(4, 2), kSouth);
  ASSERT_EQ(outs.size(), 3U);
  for (const Outcome& o : outs) EXPECT_EQ(o.next, s_at(4, 2));
  EXPECT_EQ(outs[1].prob, 0.09999999999999998);
  EXPECT_EQ(outs[2].prob, 0.09999999999999998);
  // West at (2,4): forward (2,3), then south (3,4), then north (1,4): correct drifts.
  outs = m.mdp().at(s_at(2, 4), kWest);
  EXPECT_EQ(outs[0].next, s_at(2, 3));
  EXPECT_EQ(outs[1].next, s_at(3, 4));
  EXPECT_EQ(outs[2].next, s_at(1, 4));

  c.rainy_probability = 0.6;
  const TaxiModel m6(c);
  outs = m6.mdp().at(s_at(2, 2), kNorth);
  ASSERT_EQ(outs.size(), 3U);
  EXPECT_EQ(outs[0].prob, 0.6);
  EXPECT_EQ(outs[1].prob, (1.0 - 0.6) / 2.0);
  EXPECT_EQ(outs[2].prob, (1.0 - 0.6) / 2.0);
  c.rainy_probability = 1.0;
  const TaxiModel m1(c);
  outs = m1.mdp().at(s_at(2, 2), kNorth);
  EXPECT_EQ(outs[0].prob, 1.0);
  EXPECT_EQ(outs[1].prob, 0.0);
}

TEST(TaxiConfig, DefaultsAreGymnasiums) {
  const TaxiConfig c;
  EXPECT_EQ(c.version, TaxiVersion::v3);
  EXPECT_FALSE(c.is_rainy);
  EXPECT_FALSE(c.fickle_passenger);
  EXPECT_EQ(c.rainy_probability, 0.8);
  EXPECT_EQ(c.fickle_probability, 0.3);
  EXPECT_EQ(c.max_episode_steps, 200);
  EXPECT_NO_THROW(c.validate());
}

TEST(TaxiConfig, ProbabilityOutsideUnitIntervalIsAnError) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  for (double p : {-0.1, 1.5, -1e-300, 1.0000000000000002, nan, inf, -inf}) {
    TaxiConfig c;
    c.version = TaxiVersion::v4;
    c.rainy_probability = p;
    EXPECT_THROW(c.validate(), Error) << "rainy " << p;
    EXPECT_THROW(TaxiModel{c}, Error) << "rainy " << p;
    c.rainy_probability = 0.8;
    c.fickle_probability = p;
    EXPECT_THROW(c.validate(), Error) << "fickle " << p;
    EXPECT_THROW(TaxiModel{c}, Error) << "fickle " << p;
  }
  for (double p : {0.0, 1.0, 0.5}) {
    TaxiConfig c;
    c.version = TaxiVersion::v4;
    c.rainy_probability = p;
    c.fickle_probability = p;
    EXPECT_NO_THROW(c.validate()) << p;
  }
}

TEST(TaxiConfig, NegativeMaxStepsIsAnError) {
  TaxiConfig c;
  c.max_episode_steps = -1;
  EXPECT_THROW(c.validate(), Error);
  EXPECT_THROW(TaxiModel{c}, Error);
  c.max_episode_steps = 0;  // no limit
  EXPECT_NO_THROW(c.validate());
}

TEST(TaxiConfig, V4OnlyProbabilitiesGivenToV3AreAnError) {
  TaxiConfig c;
  c.rainy_probability = 0.7;
  EXPECT_THROW(c.validate(), Error);
  c.rainy_probability = 0.8;
  c.fickle_probability = 0.5;
  EXPECT_THROW(c.validate(), Error);
  c.version = TaxiVersion::v4;
  EXPECT_NO_THROW(c.validate());
}

TEST(TaxiModel, CheckStateRejectsIdsOutside0To499) {
  const TaxiModel& m = default_model();
  EXPECT_NO_THROW(m.check_state(0));
  EXPECT_NO_THROW(m.check_state(499));
  EXPECT_THROW(m.check_state(500), Error);
  EXPECT_THROW(m.check_state(std::numeric_limits<std::uint64_t>::max()), Error);
  try {
    m.check_state(500);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("500"), std::string::npos) << e.what();
  }
}

TEST(TaxiModel, ParseVersionAndAction) {
  EXPECT_EQ(parse_version("v3"), TaxiVersion::v3);
  EXPECT_EQ(parse_version("v4"), TaxiVersion::v4);
  EXPECT_STREQ(version_name(TaxiVersion::v3), "v3");
  EXPECT_STREQ(version_name(TaxiVersion::v4), "v4");
  for (const char* bad : {"", "v5", "V3", "3", "v3 "}) EXPECT_THROW(parse_version(bad), Error) << bad;
  for (int a = 0; a < 6; ++a) EXPECT_EQ(parse_action(std::to_string(a)), a);
  for (const char* bad : {"", "-1", "6", "7", "100", "1.0", "a", "1a", " 1", "+1", "0x1"}) {
    EXPECT_THROW(parse_action(bad), Error) << bad;
  }
}

}  // namespace
}  // namespace smarttaxi
