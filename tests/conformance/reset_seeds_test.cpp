// reset(seed=seed) for seeds 0..999 gives Gymnasium's initial observation, info prob 1.0 and the
// action mask of that state.
#include <gtest/gtest.h>

#include "smarttaxi/env.hpp"
#include "support/csv.hpp"

namespace smarttaxi::test {
namespace {

void check_reset_seeds(TaxiVersion version) {
  const CsvFile file(gymnasium_data("reset_seeds.csv"), {"seed", "obs"});
  ASSERT_EQ(file.size(), 1000U);
  TaxiConfig config;
  config.version = version;
  TaxiEnv env(config);
  for (std::size_t i = 0; i < file.size(); ++i) {
    const CsvRow& r = file[i];
    ASSERT_EQ(r.integer(0), static_cast<long long>(i)) << "seeds are 0..999 in order";
    const ResetResult got = env.reset(Seed::parse(r[0]));
    EXPECT_EQ(got.obs, r.integer(1)) << "seed " << r[0];
    EXPECT_EQ(got.prob, 1.0);
    EXPECT_EQ(got.action_mask, env.model().action_mask(got.obs));
    EXPECT_EQ(env.last_action(), -1);
    EXPECT_EQ(env.elapsed_steps(), 0);
    // A seeded reset does not depend on what the env did before.
    TaxiEnv fresh(env.model_ptr());
    EXPECT_EQ(fresh.reset(Seed(static_cast<std::uint64_t>(i))).obs, got.obs);
  }
}

TEST(ResetSeeds, V3Seeds0To999) { check_reset_seeds(TaxiVersion::v3); }
// The semantics doc: reset is identical in v4, which has no file of its own.
TEST(ResetSeeds, V4Seeds0To999) { check_reset_seeds(TaxiVersion::v4); }

// Fickle adds a second draw after the state draw, so the initial observation is unchanged.
TEST(ResetSeeds, FickleAndRainyDoNotChangeTheInitialObservation) {
  const CsvFile file(gymnasium_data("reset_seeds.csv"), {"seed", "obs"});
  TaxiConfig config;
  config.is_rainy = true;
  config.fickle_passenger = true;
  TaxiEnv env(config);
  for (const CsvRow& r : file) EXPECT_EQ(env.reset(Seed::parse(r[0])).obs, r.integer(1)) << "seed " << r[0];
}

}  // namespace
}  // namespace smarttaxi::test
