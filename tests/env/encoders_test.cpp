// Observation encoders: one-hot puts one 1 at the id; factored puts one 1 per factor at the
// value TaxiModel::decode (and the weather model) give; sizes, errors.
#include "smarttaxi/encoders.hpp"

#include <gtest/gtest.h>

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
