// Observation encoders: one-hot puts one 1 at the id; factored puts one 1 per factor at the
// value TaxiModel::decode (and the weather model) give; sizes, errors.
#include "smarttaxi/encoders.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <numeric>
#include <vector>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {
namespace {

TEST(Encoders, OneHotHasOneOneAtTheObservation) {
  const TaxiModel m(TaxiConfig{});
  const ObservationEncoder e = ObservationEncoder::taxi(m, Encoding::one_hot);
  ASSERT_EQ(e.size(), 500U);
  std::vector<float> x(e.size());
  for (std::uint32_t s : {0U, 328U, 499U}) {
    e.encode(s, x);
    EXPECT_EQ(std::accumulate(x.begin(), x.end(), 0.0F), 1.0F);
    EXPECT_EQ(x[s], 1.0F);
  }
}

TEST(Encoders, FactoredTaxiBlocksAreTheDecodedState) {
  const TaxiModel m(TaxiConfig{});
  const ObservationEncoder e = ObservationEncoder::taxi(m, Encoding::factored);
  ASSERT_EQ(e.factors().size(), 4U);
  EXPECT_EQ(e.factors()[0].name, "row");
  EXPECT_EQ(e.factors()[2].name, "passenger");
  EXPECT_EQ(e.size(), 5U + 5U + 5U + 4U);  // rows, cols, 4 stands + in the taxi, 4 destinations
  std::vector<float> x(e.size());
  for (std::uint32_t s = 0; s < 500; ++s) {
    e.encode(s, x);
    const TaxiState t = m.decode(s);
    // Gymnasium's encoding: ((row * 5 + col) * 5 + pass) * 4 + dest.
    ASSERT_EQ(static_cast<std::uint32_t>(((t.row * 5 + t.col) * 5 + t.pass) * 4 + t.dest), s);
    std::vector<float> want(e.size(), 0.0F);
    want[static_cast<std::size_t>(t.row)] = 1;
    want[5 + static_cast<std::size_t>(t.col)] = 1;
    want[10 + static_cast<std::size_t>(t.pass)] = 1;
    want[15 + static_cast<std::size_t>(t.dest)] = 1;
    ASSERT_EQ(x, want) << "state " << s;
  }
  // State 328 is row 3, col 1, passenger at Y (2), destination G (0): the README's render example.
  const auto v = e.values(328);
  EXPECT_EQ(std::vector<std::uint16_t>(v.begin(), v.end()), (std::vector<std::uint16_t>{3, 1, 2, 0}));
}

TEST(Encoders, WeatherAddsAWeatherBlockAndBlindDropsIt) {
  const WeatherModel w(WeatherConfig{});
  const ObservationEncoder e = ObservationEncoder::weather(w, Encoding::factored);
  ASSERT_EQ(e.num_observations(), 1500U);
  ASSERT_EQ(e.factors().back().name, "weather");
  EXPECT_EQ(e.size(), 19U + 3U);
  for (std::uint32_t s : {0U, 499U, 500U, 1000U, 1499U}) {
    const auto v = e.values(s);
    EXPECT_EQ(v[4], s / 500) << s;  // combined state = weather * 500 + taxi state
    const TaxiState t = w.geometry().decode(s % 500);
    EXPECT_EQ(v[0], t.row);
    EXPECT_EQ(v[3], t.dest);
  }
  const ObservationEncoder blind = ObservationEncoder::weather(w, Encoding::factored, true);
  EXPECT_EQ(blind.num_observations(), 500U);
  EXPECT_EQ(blind.size(), 19U);
}

TEST(Encoders, IndexAndBatch) {
  const TaxiModel m(TaxiConfig{});
  const ObservationEncoder idx = ObservationEncoder::taxi(m, Encoding::index);
  ASSERT_EQ(idx.size(), 1U);
  const ObservationEncoder f = ObservationEncoder::taxi(m, Encoding::factored);
  const std::vector<std::uint32_t> obs = {7, 328, 7};
  std::vector<float> batch(obs.size() * f.size());
  f.encode_batch(obs, batch);
  std::vector<float> one(f.size());
  for (std::size_t i = 0; i < obs.size(); ++i) {
    f.encode(obs[i], one);
    EXPECT_TRUE(std::equal(one.begin(), one.end(), batch.begin() + static_cast<std::ptrdiff_t>(i * f.size())));
  }
  std::vector<float> x(1);
  idx.encode(328, x);
  EXPECT_EQ(x[0], 328.0F);
}

TEST(Encoders, BadInputIsAnError) {
  const TaxiModel m(TaxiConfig{});
  const ObservationEncoder e = ObservationEncoder::taxi(m, Encoding::one_hot);
  std::vector<float> x(e.size());
  EXPECT_THROW(e.encode(500, x), Error);
  std::vector<float> small(3);
  EXPECT_THROW(e.encode(0, small), Error);
  const std::vector<std::uint32_t> bad = {1, 600};
  std::vector<float> batch(2 * e.size());
  EXPECT_THROW(e.encode_batch(bad, batch), Error);
  EXPECT_THROW(ObservationEncoder::tabular(10, Encoding::factored), Error);
  EXPECT_EQ(ObservationEncoder::tabular(10, Encoding::one_hot).size(), 10U);
  EXPECT_THROW(parse_encoding("onehot"), Error);
  EXPECT_EQ(parse_encoding("one-hot"), Encoding::one_hot);
}

}  // namespace
}  // namespace smarttaxi

namespace smarttaxi {
namespace {

// The on-the-fly world encoder (no table of factor values) against the table encoder: the same
// features for every observation of Gymnasium's Taxi and of the 10x10 Taxi with one passenger.
TEST(Encoders, WorldEncoderEqualsTheTableEncoderOnEveryObservation) {
  for (const TaxiMap* map : {&TaxiMap::gymnasium(), &TaxiMap::taxi10x10()}) {
    for (const Encoding enc : {Encoding::factored, Encoding::relative}) {
      SCOPED_TRACE(encoding_name(enc));
      const auto table_model = std::make_shared<const TaxiModel>(TaxiConfig{}, *map, 1, true);
      const auto fly_model = std::make_shared<const TaxiModel>(TaxiConfig{}, *map, 1, false);
      const ObservationEncoder t = ObservationEncoder::taxi(*table_model, enc);
      const ObservationEncoder w = ObservationEncoder::world(fly_model, enc);
      const std::uint32_t K = enc == Encoding::factored ? 4 : 6;
      ASSERT_EQ(w.size(), t.size());
      ASSERT_EQ(w.num_observations(), t.num_observations());
      ASSERT_EQ(w.num_active(), K);
      ASSERT_EQ(t.num_active(), K);
      for (std::size_t f = 0; f < t.factors().size(); ++f) {
        EXPECT_EQ(w.factors()[f].name, t.factors()[f].name);
        EXPECT_EQ(w.factors()[f].size, t.factors()[f].size);
      }
      std::vector<float> xt(t.size()), xw(w.size());
      std::int64_t at[6], aw[6];
      for (std::uint32_t s = 0; s < t.num_observations(); ++s) {
        t.encode(s, xt);
        w.encode(s, xw);
        ASSERT_EQ(xt, xw) << "observation " << s;
        ASSERT_EQ(std::accumulate(xt.begin(), xt.end(), 0.0F), static_cast<float>(K)) << "observation " << s;
        t.active_features(s, at);
        w.active_features(s, aw);
        for (std::uint32_t k = 0; k < K; ++k) {
          ASSERT_EQ(at[k], aw[k]) << "observation " << s;
          ASSERT_EQ(xt[static_cast<std::size_t>(at[k])], 1.0F);
        }
      }
    }
  }
}

// The stand of letter c on `map` (read from the map's text, not through the encoder).
int stand_of(const TaxiMap& map, char c) {
  for (int i = 0; i < map.num_locs(); ++i) {
    if (map.loc_letter(i) == c) return i;
  }
  ADD_FAILURE() << "no stand " << c;
  return 0;
}

// The relative blocks on hand-checked observations of Gymnasium's Taxi: the offset of the
// passenger's stand while it waits, of its destination while it rides.
TEST(Encoders, RelativeTaxiBlocksAreTheOffsetOfTheTarget) {
  const TaxiModel m(TaxiConfig{});
  const ObservationEncoder e = ObservationEncoder::taxi(m, Encoding::relative);
  ASSERT_EQ(e.factors().size(), 6U);
  EXPECT_EQ(e.factors()[4].name, "dx");
  EXPECT_EQ(e.factors()[5].name, "dy");
  EXPECT_EQ(e.factors()[4].size, 10U);  // dx in -4..4 and "no target"
  EXPECT_EQ(e.size(), 5U + 5U + 5U + 4U + 10U + 10U);
  const int Y = stand_of(m.map(), 'Y'), B = stand_of(m.map(), 'B');  // Y at (4, 0), B at (4, 3)
  // Taxi at (1, 1), waiting at Y, bound for B: Y is 3 rows down, 1 column left.
  const auto waiting = e.values(m.encode(TaxiState{1, 1, Y, B}));
  EXPECT_EQ(std::vector<std::uint16_t>(waiting.begin(), waiting.end()),
            (std::vector<std::uint16_t>{1, 1, static_cast<std::uint16_t>(Y), static_cast<std::uint16_t>(B), 4 - 1, 4 + 3}));
  // The same taxi cell with the passenger aboard: B is 3 rows down, 2 columns right.
  const auto riding = e.values(m.encode(TaxiState{1, 1, 4, B}));
  EXPECT_EQ(riding[4], 4 + 2);
  EXPECT_EQ(riding[5], 4 + 3);
  // Taxi at (4, 4), aboard, bound for R at (0, 0): the most negative offsets.
  const auto far = e.values(m.encode(TaxiState{4, 4, 4, stand_of(m.map(), 'R')}));
  EXPECT_EQ(far[4], 0);
  EXPECT_EQ(far[5], 0);
}

// With three passengers on taxi10x10: one waiting, one riding, one delivered (no target).
TEST(Encoders, RelativeWorldBlocksPerPassenger) {
  const auto m = std::make_shared<const TaxiModel>(TaxiConfig{}, TaxiMap::taxi10x10(), 3, false);
  const ObservationEncoder e = ObservationEncoder::world(m, Encoding::relative);
  ASSERT_EQ(e.factors().size(), 14U);
  EXPECT_EQ(e.factors()[8].name, "dx 1");
  EXPECT_EQ(e.factors()[13].name, "dy 3");
  EXPECT_EQ(e.num_active(), 14U);
  const std::uint32_t base = 10U + 10U + 3U * (10U + 8U);
  EXPECT_EQ(e.size(), base + 3U * (20U + 20U));
  const TaxiMap& map = m->map();
  const int R = stand_of(map, 'R'), G = stand_of(map, 'G'), P = stand_of(map, 'P'), Y = stand_of(map, 'Y');
  // R at (0, 0), G at (0, 5), P at (9, 9), Y at (8, 0) on the map's text.
  WorldState w;
  w.row = 2;
  w.col = 3;
  w.loc = {R, 8, 9, 0};  // passenger 1 waits at R, 2 rides (N = 8), 3 is delivered (N + 1)
  w.dest = {G, P, Y, 0};
  std::int64_t act[ObservationEncoder::kMaxActive];
  e.active_features(m->encode_world(w), act);
  const std::vector<std::int64_t> rel(act + 8, act + 14);
  const auto at = [&](std::uint32_t i, std::uint32_t v) { return static_cast<std::int64_t>(base + 20U * i + v); };
  EXPECT_EQ(rel, (std::vector<std::int64_t>{at(0, 9 - 3), at(1, 9 - 2),  // R: 3 columns left, 2 rows up
                                            at(2, 9 + 6), at(3, 9 + 7),  // P: 6 columns right, 7 rows down
                                            at(4, 19), at(5, 19)}));     // delivered: no target
  std::vector<float> x(e.size());
  e.encode(m->encode_world(w), x);
  EXPECT_EQ(std::accumulate(x.begin(), x.end(), 0.0F), 14.0F);
  for (std::int64_t a : rel) EXPECT_EQ(x[static_cast<std::size_t>(a)], 1.0F);
}

// Where the relative encoding is not defined, one smarttaxi::Error: the weather envs, a plain
// table; the world encoder still refuses one-hot.
TEST(Encoders, RelativeIsRefusedWhereItIsNotDefined) {
  EXPECT_EQ(parse_encoding("relative"), Encoding::relative);
  EXPECT_STREQ(encoding_name(Encoding::relative), "relative");
  const WeatherModel w(WeatherConfig{});
  EXPECT_THROW(ObservationEncoder::weather(w, Encoding::relative), Error);
  EXPECT_THROW(ObservationEncoder::weather(w, Encoding::relative, true), Error);
  EXPECT_THROW(ObservationEncoder::tabular(10, Encoding::relative), Error);
}

// With three passengers the features name the state: reading the factors back gives the state
// (encode_world), for states spread over the 51.2 million; one-hot is refused there.
TEST(Encoders, WorldEncoderOfThreePassengersNamesTheState) {
  const auto m = std::make_shared<const TaxiModel>(TaxiConfig{}, TaxiMap::taxi10x10(), 3, false);
  const ObservationEncoder e = ObservationEncoder::world(m, Encoding::factored);
  ASSERT_EQ(e.factors().size(), 8U);
  EXPECT_EQ(e.factors()[2].name, "passenger 1");
  EXPECT_EQ(e.factors()[7].name, "destination 3");
  EXPECT_EQ(e.size(), 10U + 10U + 3U * (10U + 8U));  // rows, cols, 3 x (8 stands + taxi + delivered, 8 destinations)
  std::vector<float> x(e.size());
  std::int64_t act[8];
  for (std::uint32_t s = 0; s < m->num_states(); s += 999'983) {
    e.encode(s, x);
    e.active_features(s, act);
    WorldState w;
    std::uint32_t base = 0;
    std::vector<int> v;
    for (std::size_t f = 0; f < 8; ++f) {
      ASSERT_EQ(std::accumulate(x.begin() + base, x.begin() + base + e.factors()[f].size, 0.0F), 1.0F);
      const auto one = std::find(x.begin() + base, x.begin() + base + e.factors()[f].size, 1.0F) - x.begin();
      ASSERT_EQ(act[f], one);
      v.push_back(static_cast<int>(one - base));
      base += e.factors()[f].size;
    }
    w.row = v[0];
    w.col = v[1];
    for (std::size_t i = 0; i < 3; ++i) {
      w.loc[i] = v[2 + 2 * i];
      w.dest[i] = v[3 + 2 * i];
    }
    EXPECT_EQ(m->encode_world(w), s);
  }
  EXPECT_THROW(ObservationEncoder::world(m, Encoding::one_hot), Error);
  EXPECT_THROW(e.values(0), Error);
}

}  // namespace
}  // namespace smarttaxi
