// [fare] and [weather] from TOML.
#include <gtest/gtest.h>

#include <string>

#include "smarttaxi/error.hpp"
#include "smarttaxi/fare_config.hpp"

namespace smarttaxi {
namespace {

std::string message_of(const std::string& toml) {
  Tariff t;
  WeatherConfig w;
  try {
    apply_fare_weather_toml(toml, "test.toml", t, w);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(FareConfig, ReadsEveryKey) {
  Tariff t;
  WeatherConfig w;
  apply_fare_weather_toml(R"([fare]
flag_drop = 2.5
per_cell = 0.5
per_idle_step = 1
weather_surcharge = { rainy = 0.75 }
tip_share = 0.1
cost_per_move = 0.04
illegal_fine = 5
[weather]
change = "episode"
fixed = "snowy"
transition = [[0.9, 0.1, 0], [0.1, 0.8, 0.1], [0, 0.5, 0.5]]
forward = { snowy = 0.5 }
fickle = { sunny = 0.01, rainy = 0.02, snowy = 0.03 }
dropoff_bonus = { snowy = 7 }
)",
                          "test.toml", t, w);
  EXPECT_EQ(t.flag_drop, 250);
  EXPECT_EQ(t.per_cell, 50);
  EXPECT_EQ(t.per_idle_step, 100);
  EXPECT_EQ(t.weather_surcharge[1], 75);
  EXPECT_EQ(t.weather_surcharge[2], 250);  // untouched default
  EXPECT_DOUBLE_EQ(t.tip_share, 0.1);
  EXPECT_EQ(t.cost_per_move, 4);
  EXPECT_EQ(t.illegal_fine, 500);
  EXPECT_EQ(w.change, WeatherChange::per_episode);
  ASSERT_TRUE(w.fixed.has_value());
  EXPECT_EQ(*w.fixed, Weather::snowy);
  EXPECT_EQ(w.transition[2][1], 0.5);
  EXPECT_EQ(w.forward[2], 0.5);
  EXPECT_EQ(w.forward[1], 0.8);
  EXPECT_EQ(w.fickle[0], 0.01);
  EXPECT_EQ(w.dropoff_bonus[2], 7.0);
}

// A UTF-8 byte order mark first (what some editors save) was refused as a non-ASCII character.
TEST(FareConfig, AByteOrderMarkFirstIsDropped) {
  Tariff t;
  WeatherConfig w;
  apply_fare_weather_toml("\xEF\xBB\xBF[fare]\nflag_drop = 2.5\n", "bom.toml", t, w);
  EXPECT_EQ(t.flag_drop, 250);
  EXPECT_FALSE(message_of("[fare]\n\xEF\xBB\xBF\nflag_drop = 2.5\n").empty());  // elsewhere it is still refused
}

TEST(FareConfig, RoundTrips) {
  Tariff t;
  t.tip_share = 0.125;
  t.weather_surcharge = {10, 20, 30};
  WeatherConfig w;
  w.fixed = Weather::rainy;
  w.forward = {1.0, 0.7, 0.1};
  Tariff t2;
  WeatherConfig w2;
  apply_fare_weather_toml(fare_weather_toml(t, w), "round", t2, w2);
  EXPECT_EQ(t, t2);
  EXPECT_EQ(w2.fixed, w.fixed);
  EXPECT_EQ(w2.forward, w.forward);
  EXPECT_EQ(w2.transition, w.transition);
  EXPECT_EQ(w2.fickle, w.fickle);
}

TEST(FareConfig, RefusesBadInputWithOneClearLine) {
  auto has = [](const std::string& msg, const std::string& part) {
    return msg.find(part) != std::string::npos && msg.find('\n') == std::string::npos;
  };
  EXPECT_TRUE(has(message_of("[fare]\nper_cell = -0.7\n"), "per_cell must be >= 0"));
  EXPECT_TRUE(has(message_of("[fare]\nper_cell = 0.701\n"), "whole number of cents"));
  EXPECT_TRUE(has(message_of("[fare]\nper_mile = 1\n"), "unknown key 'per_mile'"));
  EXPECT_TRUE(has(message_of("[fare]\nper_cell = \"a\"\n"), "must be a number"));
  EXPECT_TRUE(has(message_of("[weather]\nfixed = \"foggy\"\n"), "unknown weather 'foggy'"));
  EXPECT_TRUE(has(message_of("[weather]\nforward = { foggy = 0.5 }\n"), "unknown weather 'foggy'"));
  EXPECT_TRUE(has(message_of("[weather]\ntransition = [[0.5, 0.5, 0.5], [0, 1, 0], [0, 0, 1]]\n"),
                  "row 'sunny' sums to"));
  EXPECT_TRUE(has(message_of("[weather]\ntransition = [[1, 0], [0, 1, 0], [0, 0, 1]]\n"), "3 rows of 3"));
  EXPECT_TRUE(has(message_of("[weather]\nforward = { snowy = 1.5 }\n"), "forward.snowy must be in [0, 1]"));
  EXPECT_TRUE(has(message_of("[wether]\n"), "unknown top-level key 'wether'"));
  EXPECT_TRUE(has(message_of("[fare\nper_cell = 1\n"), "test.toml:1:"));
  Tariff t;
  WeatherConfig w;
  EXPECT_THROW(load_fare_weather_toml("/nonexistent/smart-taxi.toml", t, w), Error);
  // Other tables are allowed when the caller owns them.
  EXPECT_NO_THROW(apply_fare_weather_toml("[train]\nepisodes = 5\n", "x", t, w, true));
  // A run's config.toml is read for its [fare] and [weather] (fare, rollout, table --config): its
  // preset, [env], [agent] and [train] are passed over, anything else is still refused.
  apply_fare_weather_toml("preset = \"tuned\"\n[env]\nversion = \"v3\"\n[agent]\nalgo = \"sarsa\"\n[train]\n"
                          "episodes = 5\n[fare]\nflag_drop = 4.25\n",
                          "config.toml", t, w);
  EXPECT_EQ(t.flag_drop, 425);
  EXPECT_TRUE(has(message_of("[fare]\nflag_drop = 3.0\n[extra]\nx = 1\n"), "unknown top-level key 'extra'"));
  // A refused file changes nothing.
  const Tariff before = t;
  EXPECT_THROW(apply_fare_weather_toml("[fare]\nflag_drop = 9\nper_cell = -1\n", "x", t, w), Error);
  EXPECT_EQ(t, before);
}

TEST(FareConfig, ReadsClosuresAndPassengerStart) {
  Tariff t;
  WeatherConfig w;
  apply_fare_weather_toml(R"([weather]
closed = { rainy = [[3, 1]], snowy = [] }
passenger_start = { snowy = [2, 1, 1, 0] }
)",
                          "test.toml", t, w);
  EXPECT_TRUE(w.closed[0].empty());
  ASSERT_EQ(w.closed[1].size(), 1U);
  EXPECT_EQ(w.closed[1][0], (ClosedSegment{3, 1}));
  EXPECT_TRUE(w.closed[2].empty());  // the default closure of snow removed
  EXPECT_EQ(w.passenger_start[2], (std::array<double, 4>{2, 1, 1, 0}));
  EXPECT_EQ(w.passenger_start[0], (std::array<double, 4>{1, 1, 1, 1}));
  // Unwritten keys keep the default: snow closes row 2 between columns 1 and 2.
  WeatherConfig d;
  apply_fare_weather_toml("[weather]\nchange = \"step\"\n", "test.toml", t, d);
  ASSERT_EQ(d.closed[2].size(), 1U);
  EXPECT_EQ(d.closed[2][0], (ClosedSegment{2, 1}));
}

TEST(FareConfig, ClosuresAndPassengerStartRoundTrip) {
  Tariff t;
  WeatherConfig w;
  w.closed = {Closures{}, Closures{{3, 3}, {0, 0}}, Closures{{2, 1}}};
  w.passenger_start[1] = {0.5, 0.25, 0.125, 0.125};
  Tariff t2;
  WeatherConfig w2;
  w2.closed = {};
  apply_fare_weather_toml(fare_weather_toml(t, w), "round", t2, w2);
  EXPECT_EQ(w2.closed, w.closed);
  EXPECT_EQ(w2.passenger_start, w.passenger_start);
}

TEST(FareConfig, RefusesBadClosuresAndStartWeights) {
  auto has = [](const std::string& msg, const std::string& part) {
    return msg.find(part) != std::string::npos && msg.find('\n') == std::string::npos;
  };
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { snowy = [[2]] }\n"), "[row, col] integer pairs"));
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { snowy = [[2, 1.5]] }\n"), "[row, col] integer pairs"));
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { snowy = 3 }\n"), "closed.snowy must be an array"));
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { foggy = [] }\n"), "unknown weather 'foggy'"));
  // (0, 1) is a wall on Gymnasium's map already; (5, 0) is off the grid.
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { snowy = [[0, 1]] }\n"), "closed.snowy"));
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { snowy = [[0, 1]] }\n"), "already a wall"));
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { rainy = [[5, 0]] }\n"), "outside the map"));
  EXPECT_TRUE(has(message_of("[weather]\nclosed = { snowy = [[2, 1], [3, 1], [4, 1]] }\n"), "cut the map in two"));
  EXPECT_TRUE(has(message_of("[weather]\npassenger_start = { snowy = [1, 1, 1] }\n"), "must be 4 weights"));
  EXPECT_TRUE(has(message_of("[weather]\npassenger_start = { snowy = [1, -1, 1, 1] }\n"), "weights must be finite"));
  EXPECT_TRUE(has(message_of("[weather]\npassenger_start = { snowy = [0, 0, 0, 0] }\n"), "must not all be 0"));
}

TEST(FareConfig, MissingFileIsOneClearLine) {
  Tariff t;
  WeatherConfig w;
  try {
    load_fare_weather_toml("/nonexistent/smart-taxi.toml", t, w);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "config file '/nonexistent/smart-taxi.toml' does not exist");
  }
  EXPECT_THROW(load_fare_weather_toml("/", t, w), Error);  // a directory
}

}  // namespace
}  // namespace smarttaxi
