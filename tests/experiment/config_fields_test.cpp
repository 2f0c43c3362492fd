// The field table (config_fields.hpp) against the TOML reader, to_toml and validate: every field
// round-trips, every key's comment is its help line, and an out-of-range value is refused with
// the table's bounds in one line naming the key.
#include "smarttaxi/config_fields.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <string>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config_read.hpp"

namespace smarttaxi {
namespace {

// A value of `f` other than the default config's, within its bounds.
FieldValue other_value(const ConfigField& f, const RunConfig& c) {
  const FieldValue v = f.get(c);
  switch (f.type) {
    case FieldType::flag:
    case FieldType::boolean: return !std::get<bool>(v);
    case FieldType::integer: {
      const std::int64_t x = std::get<std::int64_t>(v);
      return x < f.bounds.ihi ? x + 1 : x - 1;
    }
    case FieldType::number: {
      const double x = std::get<double>(v);
      const double y = (x + f.bounds.hi) / 2;  // strictly inside unless x is the bound
      return y != x ? y : (x + f.bounds.lo) / 2;
    }
    case FieldType::schedule: return Schedule::exponential(0.5, 0.9, 0.25);
    case FieldType::choice: {
      const std::string now = std::get<std::string>(v);
      if (f.key == std::string("algo")) return std::string(now == "q-learning" ? "expected-sarsa" : "q-learning");
      if (f.key == std::string("map")) return std::string(now == "taxi10x10" ? "city:4x4:3:1" : "taxi10x10");
      std::string choices = f.choices;
      std::string first = choices.substr(0, choices.find('|'));
      std::string second = choices.substr(choices.find('|') + 1);
      second = second.substr(0, second.find('|'));
      return now == first ? second : first;
    }
  }
  return v;
}

// A value just outside `f`'s bounds, as TOML text.
std::string outside_toml(const ConfigField& f) {
  if (f.type == FieldType::integer) {
    if (f.bounds.ihi < std::numeric_limits<std::int64_t>::max()) return std::to_string(f.bounds.ihi + 1);
    return std::to_string(f.bounds.ilo - 1);
  }
  return fmt::format("{}", f.bounds.hi + std::max(1.0, std::abs(f.bounds.hi)));
}

bool bounded(const ConfigField& f) {
  return f.type == FieldType::integer || f.type == FieldType::number || f.type == FieldType::schedule;
}

std::string toml_of(const ConfigField& f, const std::string& value) {
  return *f.table == '\0' ? fmt::format("{} = {}\n", f.key, value) : fmt::format("[{}]\n{} = {}\n", f.table, f.key, value);
}

TEST(ConfigFields, NamesAreUniqueAndEveryEntryHasHelp) {
  std::set<std::string> keys, flags;
  for (const ConfigField& f : config_fields()) {
    EXPECT_TRUE(*f.key != '\0' || *f.flag != '\0') << "an entry with neither key nor flag";
    EXPECT_NE(std::string(f.help), "") << f.name();
    EXPECT_EQ(std::string(f.help).find('\n'), std::string::npos) << f.name() << ": one line";
    if (*f.key) {
      EXPECT_TRUE(keys.insert(f.name()).second) << f.name();
      EXPECT_NE(f.get, nullptr) << f.name();
      EXPECT_NE(f.set, nullptr) << f.name();
    }
    if (*f.flag) {
      EXPECT_TRUE(flags.insert(f.flag).second) << f.flag;
    }
    if (bounded(f)) {
      EXPECT_NE(std::string(f.help).find(f.bounds.text), std::string::npos) << f.name() << ": the help says the bounds";
    }
    for (unsigned char ch : std::string(f.help)) EXPECT_LT(ch, 0x80) << f.name() << ": ASCII (a TOML comment)";
  }
  // The counts and sizes the issue names have their bounds.
  EXPECT_EQ(find_field("train", "episodes")->bounds.ihi, 1'000'000'000);
  EXPECT_EQ(find_field("agent", "initial_q")->bounds.hi, 1e6);
  EXPECT_EQ(find_field("agent", "planning_steps")->bounds.ihi, 100'000);
  EXPECT_EQ(find_flag("--max-steps"), find_field("env", "max_episode_steps"));
}

TEST(ConfigFields, EveryFieldRoundTripsThroughToml) {
  for (const ConfigField& f : config_fields()) {
    if (!f.get) continue;
    SCOPED_TRACE(f.name());
    RunConfig c;
    const std::string key = f.key;
    // Runs take one passenger for now: any other count is refused (WorldsCliTest has the line).
    if (key == "passengers") continue;
    if (key == "rainy_probability" || key == "fickle_probability") c.taxi.version = TaxiVersion::v4;  // v4 only
    if (key == "reward") c.env_kind = EnvKind::weather;  // income: the weather env
    const FieldValue v = other_value(f, c);
    ASSERT_NE(field_toml(v), field_toml(f.get(c))) << "the test needs a value other than the default";
    f.set(c, v);
    const std::string text = to_toml(c);
    RunConfig back;
    apply_toml(back, text, "round-trip.toml");
    EXPECT_EQ(field_toml(f.get(back)), field_toml(v));
    EXPECT_EQ(to_toml(back), text);
  }
}

TEST(ConfigFields, ToTomlWritesEveryKeyWithItsHelpAsTheComment) {
  const RunConfig c;
  const std::string text = to_toml(c);
  for (const ConfigField& f : config_fields()) {
    if (!f.get) continue;
    const std::string line = fmt::format("\n{} = {}  # {}\n", f.key, field_toml(f.get(c)), f.help);
    EXPECT_NE(text.find(line), std::string::npos) << f.name() << "\n" << text;
  }
}

TEST(ConfigFields, OutOfRangeValuesAreRefusedInTomlWithTheTablesBounds) {
  for (const ConfigField& f : config_fields()) {
    if (!f.get || !bounded(f)) continue;
    const std::string text = toml_of(f, outside_toml(f));
    SCOPED_TRACE(text);
    RunConfig c;
    try {
      apply_toml(c, text, "bad.toml");
      ADD_FAILURE() << "accepted";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(fmt::format("bad.toml: {} ", f.name())), std::string::npos) << msg;
      EXPECT_NE(msg.find(fmt::format("must be in {}", f.bounds.text)), std::string::npos) << msg;
      EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
    }
  }
  // validate() says the same of a config built in code.
  RunConfig c;
  c.agent.initial_q = 1e308;
  EXPECT_THROW(c.validate(), Error);
  c = RunConfig{};
  c.train.episodes = kMaxEpisodes + 1;
  try {
    c.validate();
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("train.episodes must be in [1, 10^9]"), std::string::npos) << e.what();
  }
}

TEST(ConfigFields, ParseFieldTextRefusesOverflowAndJunkAsTyped) {
  const ConfigField& episodes = flag_field("--episodes");
  EXPECT_EQ(std::get<std::int64_t>(parse_field_text(episodes, FieldType::integer, "1000000000")), 1'000'000'000);
  for (const char* bad : {"99999999999999999999", "1000000001", "0", "-1", "1e3", "0x10", "12abc", "", "+"}) {
    try {
      (void)parse_field_text(episodes, FieldType::integer, bad);
      ADD_FAILURE() << bad << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()), fmt::format("must be a whole number in [1, 10^9], got '{}'", bad));
    }
  }
  const ConfigField& q0 = flag_field("--initial-q");
  for (const char* bad : {"1e308", "nan", "inf", "-1000001", "x"}) {
    EXPECT_THROW((void)parse_field_text(q0, FieldType::number, bad), Error) << bad;
  }
  EXPECT_EQ(std::get<double>(parse_field_text(q0, FieldType::number, "-1e6")), -1e6);
  EXPECT_THROW((void)parse_field_text(flag_field("--version"), FieldType::choice, "v5"), Error);
}

TEST(ConfigFields, OldMaxStepsKeyLoadsAsTheTrainingStepCap) {
  RunConfig c;
  apply_toml(c, "[train]\nmax_steps = 30\n", "old.toml");
  EXPECT_EQ(c.train.step_cap, 30);
  EXPECT_EQ(c.taxi.max_episode_steps, 200) << "the time limit is another field";
  EXPECT_NE(to_toml(c).find("\nstep_cap = 30  #"), std::string::npos);
  EXPECT_EQ(to_toml(c).find("max_steps ="), std::string::npos);
  RunConfig d;
  EXPECT_THROW(apply_toml(d, "[train]\nmax_steps = 30\nstep_cap = 30\n", "both.toml"), Error);
  EXPECT_THROW(apply_toml(d, "[train]\nmax_steps = -1\n", "neg.toml"), Error);
}

TEST(ConfigFields, TheTimeLimitKeySetsTheWeatherEnvsToo) {
  RunConfig c;
  apply_toml(c, "[env]\nkind = \"weather\"\nmax_episode_steps = 50\n", "w.toml");
  EXPECT_EQ(c.taxi.max_episode_steps, 50);
  EXPECT_EQ(c.weather.max_episode_steps, 50);
}

TEST(ConfigFields, ThePaperPresetCutsTrainingEpisodesAt30UnderGymnasiumsTimeLimit) {
  const Preset p = paper_preset("sarsa");
  EXPECT_EQ(p.train.step_cap, 30);
  RunConfig c;
  EXPECT_EQ(c.taxi.max_episode_steps, 200);
}

TEST(ConfigFields, SweepAxesAreFlagsOfNumbersOrIntegers) {
  std::set<std::string> axes;
  for (const ConfigField& f : config_fields()) {
    if (*f.sweep_param == '\0') continue;
    axes.insert(f.flag);
    EXPECT_TRUE(f.flag_type() == FieldType::number || f.flag_type() == FieldType::integer) << f.flag;
  }
  EXPECT_EQ(axes, (std::set<std::string>{"--alpha", "--gamma", "--epsilon", "--epsilon-decay", "--planning-steps",
                                         "--initial-q"}));
}

TEST(ConfigFields, TheRegistrysParameterRangesAreTheTablesBounds) {
  // An algorithm's parameters that are config fields show the table's bounds in --help.
  for (const AlgorithmInfo* info : algorithms()) {
    for (const ParamInfo& p : info->params) {
      if (p.own) continue;
      const ConfigField* f = find_field("agent", p.name);
      ASSERT_NE(f, nullptr) << info->name << ": " << p.name << " is not an [agent] field";
      if (bounded(*f)) {
        EXPECT_EQ(p.range, f->bounds.text) << info->name << ": " << p.name;
      }
    }
  }
}

}  // namespace
}  // namespace smarttaxi
