#include "smarttaxi/run_config_read.hpp"

#include <gtest/gtest.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

TEST(RunConfig, TomlRoundTripIsExact) {
  RunConfig c;
  c.agent = paper_preset("sarsa").agent;
  c.agent.gamma = 0.1 + 0.2;  // 0.30000000000000004: needs all 17 digits
  c.agent.alpha = Schedule::linear(0.5, 0.01, 300);
  c.taxi.version = TaxiVersion::v4;
  c.taxi.is_rainy = true;
  c.taxi.rainy_probability = 0.75;
  c.train.env_seed = 123456789012345ULL;
  c.checkpoint_every = 250;
  c.tariff.per_cell = 80;
  c.train.start_order = StartOrder::shuffled;
  const std::string text = to_toml(c);
  RunConfig back;
  apply_toml(back, text, "test.toml");
  EXPECT_EQ(to_toml(back), text);
  EXPECT_EQ(back.agent.gamma, c.agent.gamma);
  EXPECT_EQ(back.agent.alpha.kind, Schedule::Kind::linear);
  EXPECT_EQ(back.agent.alpha.episodes, 300);
  EXPECT_EQ(back.taxi.rainy_probability, 0.75);
  EXPECT_EQ(back.train.env_seed, 123456789012345ULL);
  EXPECT_EQ(back.tariff.per_cell, 80);
  EXPECT_EQ(back.agent.explore, MaskKind::study);
  EXPECT_EQ(back.train.start_order, StartOrder::shuffled);
  RunConfig plain;
  apply_toml(plain, "[train]\nepisodes = 5\n", "p.toml");
  EXPECT_EQ(plain.train.start_order, StartOrder::env);  // older files: Gymnasium's reset
}

TEST(RunConfig, PartialFileKeepsOtherValues) {
  RunConfig c;
  c.agent.gamma = 0.9;
  apply_toml(c, "[train]\nepisodes = 77\n", "p.toml");
  EXPECT_EQ(c.train.episodes, 77);
  EXPECT_EQ(c.agent.gamma, 0.9);
}

void expect_error(const std::string& text, const std::string& part) {
  RunConfig c;
  try {
    apply_toml(c, text, "bad.toml");
    ADD_FAILURE() << "no error for: " << text;
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(part), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one line: " << msg;
  }
}

TEST(RunConfig, BadFilesAreRefusedWithTheKey) {
  expect_error("[agent]\ngama = 0.9\n", "agent.gama");
  expect_error("[agent]\ngamma = \"high\"\n", "agent.gamma");
  expect_error("[agent]\ngamma = 1.5\n", "gamma");
  expect_error("[agent]\nalgo = \"deep-q\"\n", "deep-q");
  expect_error("[env]\nversion = \"v5\"\n", "v5");
  expect_error("[train]\nepisodes = 0\n", "episodes");
  expect_error("[train]\nenv_seed = -3\n", "env_seed");
  expect_error("[nonsense]\n", "nonsense");
  expect_error("[agent\n", "line 1");
  expect_error("[agent]\nepsilon = { kind = \"cosine\" }\n", "cosine");
  expect_error("[train]\nstart_order = \"sorted\"\n", "sorted");
  expect_error("[env]\nkind = \"weather\"\n[train]\nstart_order = \"shuffled\"\n", "taxi env");
  // A kind other than the one below it takes none of its settings: over the constant default an
  // exponential kept decay 1 (it never decayed), a linear one episode.
  expect_error("[agent]\nepsilon = { kind = \"exponential\", start = 0.5 }\n", "agent.epsilon is exponential here and the preset's is not: give its decay");
  expect_error("[agent]\nalpha = { kind = \"linear\", start = 0.5 }\n", "agent.alpha is linear here and the preset's is not: give its episodes");
  RunConfig c;
  ASSERT_EQ(c.agent.epsilon.kind, Schedule::Kind::constant);
  apply_toml(c, "[agent]\nepsilon = { kind = \"exponential\", start = 0.5, decay = 0.9 }\n", "ok.toml");
  EXPECT_EQ(c.agent.epsilon.floor, 0.0) << "the new kind's floor, not the constant's value";
  EXPECT_EQ(c.agent.epsilon.decay, 0.9);
}

TEST(RunConfig, MissingFileIsOneLine) {
  RunConfig c;
  EXPECT_THROW(load_toml(c, "/nonexistent/smart-taxi.toml"), Error);
}

TEST(RunConfig, EnvIdNamesTheVariant) {
  RunConfig c;
  EXPECT_EQ(c.env_id(), "taxi-v3");
  c.taxi.version = TaxiVersion::v4;
  c.taxi.is_rainy = true;
  c.taxi.fickle_passenger = true;
  EXPECT_EQ(c.env_id(), "taxi-v4-rainy-fickle");
  c.env_kind = EnvKind::weather;
  EXPECT_EQ(c.env_id(), "weather-1500");
}

}  // namespace
}  // namespace smarttaxi
