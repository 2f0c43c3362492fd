// TaxiEnv: reset/step draws, time limit, errors, snapshot/restore, fickle passenger.
#include <gtest/gtest.h>

#include <deque>
#include <ostream>
#include <string>
#include <vector>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

// Shortest action sequence from `s` to a successful dropoff in the default table (BFS).
std::vector<int> plan_to_dropoff(const TaxiModel& m, std::uint32_t s) {
  std::vector<int> prev_action(500, -1);
  std::vector<std::uint32_t> prev(500, 0);
  std::vector<bool> seen(500, false);
  std::deque<std::uint32_t> queue{s};
  seen[s] = true;
  while (!queue.empty()) {
    const std::uint32_t x = queue.front();
    queue.pop_front();
    for (std::uint32_t a = 0; a < 6; ++a) {
      const Outcome& o = m.mdp().at(x, a)[0];
      if (o.terminated) {
        std::vector<int> plan{static_cast<int>(a)};
        for (std::uint32_t y = x; y != s; y = prev[y]) plan.insert(plan.begin(), prev_action[y]);
        return plan;
      }
      if (!seen[o.next]) {
        seen[o.next] = true;
        prev[o.next] = x;
        prev_action[o.next] = static_cast<int>(a);
        queue.push_back(o.next);
      }
    }
  }
  return {};
}

bool same(const StepResult& x, const StepResult& y) {
  return x.obs == y.obs && x.reward == y.reward && x.terminated == y.terminated && x.truncated == y.truncated &&
         x.prob == y.prob && x.action_mask == y.action_mask;
}

std::vector<int> actions_from(std::uint64_t seed, int n) {
  FastRng rng(seed);
  std::vector<int> out;
  for (int i = 0; i < n; ++i) out.push_back(static_cast<int>(rng.below(6)));
  return out;
}

TEST(TaxiEnv, ResetDrawsOnceAndStepDrawsOnceEvenWhenDeterministic) {
  TaxiEnv env;
  const ResetResult r = env.reset(Seed(7));
  Pcg64 ref(Seed(7));
  EXPECT_EQ(r.obs, sample_cumulative(env.mdp().initial_cum, ref.random()));
  EXPECT_EQ(env.rng().get_state(), ref.get_state());
  for (int i = 0; i < 10; ++i) {
    env.step(kPickup);
    ref.next_u64();
    EXPECT_EQ(env.rng().get_state(), ref.get_state()) << "step " << i;
  }
  // Unseeded reset continues the same generator.
  const ResetResult r2 = env.reset();
  EXPECT_EQ(r2.obs, sample_cumulative(env.mdp().initial_cum, ref.random()));
  EXPECT_EQ(env.rng().get_state(), ref.get_state());
}

TEST(TaxiEnv, FickleResetDrawsTwice) {
  TaxiConfig c;
  c.fickle_passenger = true;
  TaxiEnv env(c);
  env.reset(Seed(3));
  Pcg64 ref(Seed(3));
  ref.random();
  const bool fickle = ref.random() < 0.3;
  EXPECT_EQ(env.rng().get_state(), ref.get_state());
  EXPECT_EQ(env.fickle_pending(), fickle);
}

TEST(TaxiEnv, ResetResultAndLastAction) {
  TaxiEnv env;
  const ResetResult r = env.reset(Seed(0));
  EXPECT_EQ(r.prob, 1.0);
  EXPECT_EQ(r.action_mask, env.model().action_mask(r.obs));
  EXPECT_EQ(env.state(), r.obs);
  EXPECT_EQ(env.last_action(), -1);
  env.step(kWest);
  EXPECT_EQ(env.last_action(), kWest);
  env.reset();
  EXPECT_EQ(env.last_action(), -1);
  EXPECT_EQ(env.elapsed_steps(), 0);
}

TEST(TaxiEnv, UnseededFirstResetWorks) {
  TaxiEnv env;
  const ResetResult r = env.reset();
  EXPECT_GT(env.mdp().initial[r.obs], 0.0);
  EXPECT_NO_THROW(env.step(kSouth));
}

// Before any reset or seed, the generator is seeded from OS entropy on first use (Gymnasium's
// np_random): two envs draw different numbers (it was Pcg64's default, the same in every env),
// and one given a generator from outside continues it in reset() (Python's np_random = ...).
TEST(TaxiEnv, AGeneratorBeforeAnyResetIsFromEntropyOrTheOneGiven) {
  TaxiEnv a, b;
  a.ensure_generator();
  b.ensure_generator();
  EXPECT_NE(a.rng().next_u64(), b.rng().next_u64());
  TaxiEnv c, d;
  c.rng() = Pcg64(Seed(5));
  c.adopt_generator();
  d.rng() = Pcg64(Seed(5));
  d.adopt_generator();
  EXPECT_EQ(c.reset().obs, d.reset().obs);
  EXPECT_EQ(c.reset().obs, d.reset().obs);
  EXPECT_THROW(TaxiEnv(TaxiModelPtr{}), Error);  // one clear error, not an internal one
}

TEST(TaxiEnv, TruncatedExactlyOnStep200AndCounterContinues) {
  TaxiEnv env;
  env.reset(Seed(11));
  for (int t = 1; t <= 250; ++t) {
    const StepResult r = env.step(kDropoff);  // no passenger aboard: -10, never terminates
    ASSERT_FALSE(r.terminated);
    EXPECT_EQ(r.truncated, t >= 200) << "step " << t;
    EXPECT_EQ(env.elapsed_steps(), t);
  }
  env.reset();
  EXPECT_EQ(env.elapsed_steps(), 0);
  EXPECT_FALSE(env.step(kDropoff).truncated);
}

TEST(TaxiEnv, TerminatedAndTruncatedTogetherOnStep200) {
  TaxiEnv env;
  const std::uint32_t start = env.reset(Seed(5)).obs;
  const std::vector<int> plan = plan_to_dropoff(env.model(), start);
  ASSERT_GE(plan.size(), 6U);
  ASSERT_LE(plan.size(), 18U);
  // Waste steps with Dropoff (a no-op before pickup), then follow the plan to end on step 200.
  for (std::size_t t = 0; t < 200 - plan.size(); ++t) {
    const StepResult r = env.step(kDropoff);
    ASSERT_EQ(r.obs, start);
    ASSERT_FALSE(r.truncated);
  }
  StepResult last;
  for (std::size_t i = 0; i < plan.size(); ++i) {
    last = env.step(plan[i]);
    if (i + 1 < plan.size()) {
      ASSERT_FALSE(last.terminated);
      ASSERT_FALSE(last.truncated);
    }
  }
  EXPECT_EQ(env.elapsed_steps(), 200);
  EXPECT_TRUE(last.terminated);
  EXPECT_TRUE(last.truncated);
  EXPECT_EQ(last.reward, 20);
}

TEST(TaxiEnv, MaxEpisodeStepsZeroMeansNoLimit) {
  TaxiConfig c;
  c.max_episode_steps = 0;
  TaxiEnv env(c);
  env.reset(Seed(1));
  for (int t = 1; t <= 1000; ++t) ASSERT_FALSE(env.step(kDropoff).truncated) << t;
  EXPECT_EQ(env.elapsed_steps(), 1000);
}

TEST(TaxiEnv, CustomTimeLimit) {
  TaxiConfig c;
  c.max_episode_steps = 3;
  TaxiEnv env(c);
  env.reset(Seed(1));
  EXPECT_FALSE(env.step(kDropoff).truncated);
  EXPECT_FALSE(env.step(kDropoff).truncated);
  EXPECT_TRUE(env.step(kDropoff).truncated);
  EXPECT_TRUE(env.step(kDropoff).truncated);
}

TEST(TaxiEnv, StepBeforeResetIsAnError) {
  TaxiEnv env;
  EXPECT_THROW(env.step(kSouth), Error);
  EXPECT_FALSE(env.has_reset());
  env.reset(Seed(0));
  EXPECT_TRUE(env.has_reset());
  EXPECT_NO_THROW(env.step(kSouth));
}

TEST(TaxiEnv, ActionOutside0To5IsAnErrorAndChangesNothing) {
  TaxiEnv env;
  env.reset(Seed(9));
  env.step(kNorth);
  const TaxiEnv::Snapshot before = env.snapshot();
  for (int a : {-1, 6, 7, 100, -100, 1 << 30}) {
    EXPECT_THROW(env.step(a), Error) << a;
    const TaxiEnv::Snapshot after = env.snapshot();
    EXPECT_EQ(after.rng, before.rng) << "no draw for a bad action";
    EXPECT_EQ(after.state, before.state);
    EXPECT_EQ(after.elapsed, before.elapsed);
    EXPECT_EQ(after.last_action, before.last_action);
  }
  // The error message names the action.
  try {
    env.step(6);
    ADD_FAILURE() << "no throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find('6'), std::string::npos) << e.what();
  }
}

struct SnapshotCase {
  const char* name;
  TaxiConfig config;
};
void PrintTo(const SnapshotCase& c, std::ostream* os) { *os << c.name; }

class SnapshotTest : public ::testing::TestWithParam<SnapshotCase> {};

TEST_P(SnapshotTest, RestoreContinuesIdentically) {
  TaxiEnv env(GetParam().config);
  env.reset(Seed(2024));
  const auto warmup = actions_from(1, 37);
  for (int a : warmup) {
    const StepResult r = env.step(a);
    if (r.terminated || r.truncated) env.reset();
  }
  env.rng().next_u32();  // leave a buffered half in the generator: it is part of the state
  const TaxiEnv::Snapshot snap = env.snapshot();
  const auto actions = actions_from(2, 300);
  auto play = [&](TaxiEnv& e) {
    std::vector<StepResult> out;
    for (int a : actions) {
      out.push_back(e.step(a));
      if (out.back().terminated || out.back().truncated) {
        const ResetResult r = e.reset();
        out.push_back({r.obs, 0, false, false, r.prob, r.action_mask});
      }
    }
    return out;
  };
  const auto first = play(env);
  env.restore(snap);
  const auto second = play(env);
  TaxiEnv other(env.model_ptr());
  other.restore(snap);
  const auto third = play(other);
  ASSERT_EQ(first.size(), second.size());
  ASSERT_EQ(first.size(), third.size());
  for (std::size_t i = 0; i < first.size(); ++i) {
    EXPECT_TRUE(same(first[i], second[i])) << i;
    EXPECT_TRUE(same(first[i], third[i])) << i;
  }
}

TaxiConfig make_config(TaxiVersion v, bool rainy, bool fickle) {
  TaxiConfig c;
  c.version = v;
  c.is_rainy = rainy;
  c.fickle_passenger = fickle;
  return c;
}

INSTANTIATE_TEST_SUITE_P(Variants, SnapshotTest,
                         ::testing::Values(SnapshotCase{"v3_default", make_config(TaxiVersion::v3, false, false)},
                                           SnapshotCase{"v3_rainy_fickle", make_config(TaxiVersion::v3, true, true)},
                                           SnapshotCase{"v4_rainy_fickle", make_config(TaxiVersion::v4, true, true)}),
                         [](const auto& p) { return std::string(p.param.name); });

TEST(TaxiEnv, RestoreRejectsABadState) {
  TaxiEnv env;
  env.reset(Seed(0));
  TaxiEnv::Snapshot snap = env.snapshot();
  snap.state = 500;
  EXPECT_THROW(env.restore(snap), Error);
}

// Fickle passenger with probability 1 (v4): every episode changes destination exactly once, on
// the first step that moves the taxi with the passenger aboard, to a different destination.
TEST(TaxiEnv, FickleFiresAtMostOncePerEpisodeWithANewDestination) {
  for (bool rainy : {false, true}) {
    TaxiConfig c = make_config(TaxiVersion::v4, rainy, true);
    c.fickle_probability = 1.0;
    c.max_episode_steps = 400;
    TaxiEnv env(c);
    const TaxiModel& m = env.model();
    FastRng policy(99);
    int episodes_fired = 0;
    for (int ep = 0; ep < 300; ++ep) {
      env.reset(Seed(static_cast<std::uint64_t>(ep)));
      ASSERT_TRUE(env.fickle_pending());
      int changes = 0;
      for (int t = 0; t < 400; ++t) {
        const std::uint32_t before = env.state();
        const bool pending = env.fickle_pending();
        // Bias towards pickups so the passenger gets aboard often.
        const int a = policy.below(3) == 0 ? kPickup : static_cast<int>(policy.below(6));
        const StepResult r = env.step(a);
        const bool moved_aboard = m.on_board(before) && m.cell(before) != m.cell(r.obs);
        const bool changed = m.dest(before) != m.dest(r.obs);
        if (changed) {
          ++changes;
          EXPECT_TRUE(pending);
          EXPECT_TRUE(moved_aboard) << "fires only on a move with the passenger aboard";
          EXPECT_FALSE(env.fickle_pending());
        }
        if (pending && moved_aboard) {
          EXPECT_TRUE(changed) << "probability 1: the first such move fires";
        }
        if (r.terminated || r.truncated) break;
      }
      EXPECT_LE(changes, 1) << "episode " << ep;
      episodes_fired += changes;
    }
    EXPECT_GT(episodes_fired, 50) << "rainy=" << rainy;
  }
}

TEST(TaxiEnv, FickleProbabilityZeroNeverFires) {
  TaxiConfig c = make_config(TaxiVersion::v4, false, true);
  c.fickle_probability = 0.0;
  TaxiEnv env(c);
  FastRng policy(5);
  for (int ep = 0; ep < 100; ++ep) {
    env.reset(Seed(static_cast<std::uint64_t>(ep)));
    EXPECT_FALSE(env.fickle_pending());
    const int dest = env.model().dest(env.state());
    for (int t = 0; t < 200; ++t) {
      const StepResult r = env.step(static_cast<int>(policy.below(6)));
      EXPECT_EQ(env.model().dest(r.obs), dest);
      if (r.terminated || r.truncated) break;
    }
  }
}

// The redraw is integers(0, 3) on the buffered 32-bit path, after the step's random() draw.
TEST(TaxiEnv, FickleRedrawUsesTheBuffered32BitPathAfterTheStepDraw) {
  TaxiConfig c = make_config(TaxiVersion::v4, false, true);
  c.fickle_probability = 1.0;
  TaxiEnv env(c);
  const TaxiModel& m = env.model();
  // Passenger in the taxi at (2,2), destination 1; set up through restore.
  env.reset(Seed(17));
  TaxiEnv::Snapshot snap = env.snapshot();
  snap.state = m.encode({2, 2, 4, 1});
  snap.fickle_step = true;
  env.restore(snap);
  Pcg64 ref;
  ref.set_state(snap.rng);
  ref.random();                                    // the step's draw
  const std::uint32_t pick = ref.integers_u32(3);  // then the redraw
  const int expected_dest = pick >= 1 ? static_cast<int>(pick) + 1 : static_cast<int>(pick);
  const StepResult r = env.step(kSouth);
  EXPECT_EQ(r.obs, m.encode({3, 2, 4, expected_dest}));
  EXPECT_EQ(env.rng().get_state(), ref.get_state());
  EXPECT_TRUE(env.rng().get_state().has_u32) << "the upper half stays buffered";
  EXPECT_EQ(r.reward, -1);
  EXPECT_EQ(r.prob, 1.0);
}

}  // namespace
}  // namespace smarttaxi
