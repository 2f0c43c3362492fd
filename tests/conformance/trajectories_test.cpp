// Every row of trajectories.csv (Taxi-v3, Gymnasium 1.2.3) and taxi_v4/trajectories.csv
// (Taxi-v4, Gymnasium main) is reproduced through the library API: 4 variants x 3 policies x
// seeds 0..29, including the greedy80_chain episodes whose resets 1..4 are unseeded.
#include <gtest/gtest.h>

#include <map>
#include <ostream>
#include <string>

#include "smarttaxi/env.hpp"
#include "smarttaxi/format.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

TaxiConfig variant_config(const std::string& variant, TaxiVersion version) {
  TaxiConfig c;
  c.version = version;
  if (variant == "default") {
  } else if (variant == "rainy") {
    c.is_rainy = true;
  } else if (variant == "fickle") {
    c.fickle_passenger = true;
  } else if (variant == "rainy_fickle") {
    c.is_rainy = true;
    c.fickle_passenger = true;
  } else {
    throw std::runtime_error("unknown variant " + variant);
  }
  return c;
}

struct TrajectoryCase {
  const char* name;
  const char* file;
  TaxiVersion version;
  std::size_t rows;  // manifest row count
};

void PrintTo(const TrajectoryCase& c, std::ostream* os) { *os << c.name; }

class TrajectoryTest : public ::testing::TestWithParam<TrajectoryCase> {};

TEST_P(TrajectoryTest, EveryRowEveryField) {
  const TrajectoryCase& c = GetParam();
  const CsvFile file(gymnasium_data(c.file), kTrajectoryHeader);
  ASSERT_EQ(file.size(), c.rows);

  // One env per variant, kept across seeds: a seeded reset must fully replace the generator
  // (including the buffered 32-bit half), so nothing leaks from the previous seed.
  std::map<std::string, TaxiEnv> envs;
  std::map<std::string, int> resets_per_policy;
  std::map<std::string, int> fickle_changes;
  int failures = 0;
  bool episode_over = true;
  for (const CsvRow& r : file) {
    const std::string variant = r.str(0);
    auto it = envs.find(variant);
    if (it == envs.end()) it = envs.emplace(variant, TaxiEnv(variant_config(variant, c.version))).first;
    TaxiEnv& env = it->second;
    const long long t = r.integer(4);
    const long long action = r.integer(5);
    std::uint32_t obs = 0;
    double reward = 0, prob = 0;
    bool terminated = false, truncated = false;
    std::uint8_t mask = 0;
    long long got_t = 0;
    if (t == 0) {
      ASSERT_TRUE(episode_over) << c.file << ":" << r.line_no << ": reset row before the episode ended";
      ASSERT_EQ(action, -1);
      const long long episode = r.integer(3);
      const ResetResult res = episode == 0 ? env.reset(Seed::parse(r[2])) : env.reset();
      obs = res.obs;
      prob = res.prob;
      mask = res.action_mask;
      ++resets_per_policy[variant + "/" + r.str(1)];
      episode_over = false;
    } else {
      ASSERT_FALSE(episode_over) << c.file << ":" << r.line_no << ": step row after the episode ended";
      const std::uint32_t before = env.state();
      const StepResult res = env.step(static_cast<int>(action));
      obs = res.obs;
      reward = res.reward;
      terminated = res.terminated;
      truncated = res.truncated;
      prob = res.prob;
      mask = res.action_mask;
      got_t = env.elapsed_steps();
      if (env.model().dest(before) != env.model().dest(obs) && !terminated) ++fickle_changes[variant];
      episode_over = terminated || truncated;
    }
    const bool ok = got_t == t && obs == r.integer(6) && reward == r.number(7) && number_repr(reward) == r[7] &&
                    terminated == r.flag(8) && truncated == r.flag(9) && prob == r.number(10) &&
                    python_float_repr(prob) == r[10] && mask_string(mask) == r[11] &&
                    (t == 0 || env.last_action() == action);
    if (!ok) {
      ADD_FAILURE() << c.file << ":" << r.line_no << ": expected '" << r.line << "', got t=" << got_t
                    << " obs=" << obs << " reward=" << number_repr(reward) << " terminated=" << terminated
                    << " truncated=" << truncated << " prob=" << python_float_repr(prob)
                    << " mask=" << mask_string(mask);
      if (++failures >= 10) return;
    }
  }
  // Coverage: 4 variants; per variant 30 seeds of random and greedy80, 30 x 5 chained episodes.
  EXPECT_EQ(envs.size(), 4U);
  for (const char* v : {"default", "rainy", "fickle", "rainy_fickle"}) {
    EXPECT_EQ(resets_per_policy[std::string(v) + "/random"], 30) << v;
    EXPECT_EQ(resets_per_policy[std::string(v) + "/greedy80"], 30) << v;
    EXPECT_EQ(resets_per_policy[std::string(v) + "/greedy80_chain"], 150) << v;
  }
  // The data exercises the fickle redraw (a destination changes mid-episode without termination).
  EXPECT_GT(fickle_changes["fickle"], 0);
  EXPECT_GT(fickle_changes["rainy_fickle"], 0);
  EXPECT_EQ(fickle_changes["default"], 0);
  EXPECT_EQ(fickle_changes["rainy"], 0);
}

INSTANTIATE_TEST_SUITE_P(Gymnasium, TrajectoryTest,
                         ::testing::Values(TrajectoryCase{"v3", "trajectories.csv", TaxiVersion::v3, 37721},
                                           TrajectoryCase{"v4", "taxi_v4/trajectories.csv", TaxiVersion::v4, 38181}),
                         [](const auto& p) { return std::string(p.param.name); });

// The semantics doc: the default and fickle rows of v4 are identical to v3's.
TEST(Trajectories, V4DefaultAndFickleRowsEqualV3) {
  const CsvFile v3(gymnasium_data("trajectories.csv"), kTrajectoryHeader);
  const CsvFile v4(gymnasium_data("taxi_v4/trajectories.csv"), kTrajectoryHeader);
  auto lines = [](const CsvFile& f, const std::string& variant) {
    std::vector<std::string_view> out;
    for (const CsvRow& r : f) {
      if (r[0] == variant) out.push_back(r.line);
    }
    return out;
  };
  for (const char* v : {"default", "fickle"}) {
    const auto a = lines(v3, v), b = lines(v4, v);
    EXPECT_FALSE(a.empty());
    EXPECT_TRUE(a == b) << v;
  }
  EXPECT_FALSE(lines(v3, "rainy") == lines(v4, "rainy"));
}

}  // namespace
}  // namespace smarttaxi::test
