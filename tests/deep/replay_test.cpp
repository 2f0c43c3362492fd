#include "smarttaxi/deep/replay.hpp"

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "smarttaxi/error.hpp"

namespace smarttaxi {
namespace {

ReplayOptions opts(std::uint32_t n, double gamma, std::uint32_t capacity = 100, std::uint32_t envs = 1) {
  ReplayOptions o;
  o.capacity = capacity;
  o.n_step = n;
  o.gamma = gamma;
  o.num_envs = envs;
  return o;
}

// Observation ids that say their episode and step: 100 * episode + t.
std::uint32_t id(std::uint32_t episode, std::uint32_t t) { return 100 * episode + t; }

// Steps 0..len-1 of `episode` on `env`, rewards 1, 2, 4, 8, ... (distinct powers of two, so every
// sum says which rewards it holds); the last step terminates or truncates.
void episode(NStepReplay& m, std::uint32_t env, std::uint32_t ep, std::uint32_t len, bool terminal) {
  for (std::uint32_t t = 0; t < len; ++t) {
    const bool last = t + 1 == len;
    m.add(env, id(ep, t), t % 6, std::ldexp(1.0, static_cast<int>(t)), id(ep, t + 1), last && terminal, last && !terminal);
  }
}

TEST(Replay, NStepReturnsStopAtTermination) {
  NStepReplay m(opts(3, 0.5));
  episode(m, 0, 0, 5, true);
  ASSERT_EQ(m.size(), 5u);
  // Rows in the order completed: s0 and s1 when their windows filled, then s2, s3, s4 at the end.
  const std::uint32_t from[] = {0, 1, 2, 3, 4}, to[] = {3, 4, 5, 5, 5}, steps[] = {3, 3, 3, 2, 1};
  const float ret[] = {1 + 0.5f * 2 + 0.25f * 4, 2 + 0.5f * 4 + 0.25f * 8, 4 + 0.5f * 8 + 0.25f * 16, 8 + 0.5f * 16,
                       16};
  const bool term[] = {false, false, true, true, true};
  for (std::uint32_t r = 0; r < 5; ++r) {
    SCOPED_TRACE(r);
    EXPECT_EQ(m.obs(r), id(0, from[r]));
    EXPECT_EQ(m.next(r), id(0, to[r]));
    EXPECT_EQ(m.steps(r), steps[r]);
    EXPECT_FLOAT_EQ(m.ret(r), ret[r]);
    EXPECT_EQ(m.terminated(r), term[r]);
    EXPECT_FALSE(m.truncated(r));
    EXPECT_FLOAT_EQ(m.discount(r), term[r] ? 0.0f : 0.125f);
  }
}

// A discount schedule: the stored rows bootstrap with the new discount, the rows stored after
// sum their rewards with it.
TEST(Replay, SetGammaChangesTheBootstrapAndLaterReturns) {
  NStepReplay m(opts(2, 0.5));
  episode(m, 0, 0, 3, false);  // truncated: every row bootstraps
  ASSERT_EQ(m.size(), 3u);
  EXPECT_FLOAT_EQ(m.discount(0), 0.25f);
  EXPECT_FLOAT_EQ(m.ret(0), 1 + 0.5f * 2);
  m.set_gamma(0.25);
  EXPECT_FLOAT_EQ(m.discount(0), 0.0625f);  // 0.25^2, the row's two steps
  EXPECT_FLOAT_EQ(m.discount(2), 0.25f);    // one step
  EXPECT_FLOAT_EQ(m.ret(0), 1 + 0.5f * 2);  // summed with the old discount
  episode(m, 0, 1, 2, false);
  ASSERT_EQ(m.size(), 5u);
  EXPECT_FLOAT_EQ(m.ret(3), 1 + 0.25f * 2);
}

TEST(Replay, TruncationBootstrapsFromTheLastObservation) {
  NStepReplay m(opts(3, 0.5));
  episode(m, 0, 0, 5, false);
  ASSERT_EQ(m.size(), 5u);
  // The time limit is no terminal state: the cut transitions bootstrap from the episode's last
  // observation with gamma^k for their k steps.
  const float disc[] = {0.125f, 0.125f, 0.125f, 0.25f, 0.5f};
  for (std::uint32_t r = 0; r < 5; ++r) {
    SCOPED_TRACE(r);
    EXPECT_FALSE(m.terminated(r));
    EXPECT_EQ(m.truncated(r), r >= 2);
    EXPECT_FLOAT_EQ(m.discount(r), disc[r]);
  }
  EXPECT_EQ(m.next(4), id(0, 5));
}

TEST(Replay, NoTransitionSpansTwoEpisodesOrTwoEnvs) {
  // Two envs stepping in lockstep, each resetting (autoreset) after its own episodes of
  // different lengths, ended by termination or truncation.
  NStepReplay m(opts(4, 0.9, 1000, 2));
  std::uint32_t ep[2] = {0, 50}, t[2] = {0, 0};
  const std::uint32_t len[2] = {3, 7};
  for (int k = 0; k < 60; ++k) {
    for (std::uint32_t e = 0; e < 2; ++e) {
      const bool last = t[e] + 1 == len[e];
      m.add(e, id(ep[e], t[e]), 0, -1.0, id(ep[e], t[e] + 1), last && ep[e] % 2 == 0, last && ep[e] % 2 == 1);
      if (last) {
        ++ep[e];
        t[e] = 0;
      } else {
        ++t[e];
      }
    }
  }
  ASSERT_GT(m.size(), 50u);
  for (std::uint32_t r = 0; r < m.size(); ++r) {
    SCOPED_TRACE(r);
    EXPECT_EQ(m.obs(r) / 100, m.next(r) / 100);  // the same episode
    EXPECT_EQ(m.next(r) - m.obs(r), m.steps(r));  // n steps on, or fewer at the end
    EXPECT_LE(m.steps(r), 4u);
  }
}

TEST(Replay, RingOverwritesTheOldest) {
  NStepReplay m(opts(1, 0.9, 4));
  episode(m, 0, 0, 6, true);
  EXPECT_EQ(m.size(), 4u);
  EXPECT_EQ(m.added(), 6u);
  // Rows 0 and 1 now hold steps 4 and 5, rows 2 and 3 steps 2 and 3.
  EXPECT_EQ(m.obs(0), id(0, 4));
  EXPECT_EQ(m.obs(1), id(0, 5));
  EXPECT_EQ(m.obs(2), id(0, 2));
}

TEST(Replay, PrioritizedSamplesInProportionAndWeightsTheRare) {
  ReplayOptions o = opts(1, 0.9, 4);
  o.prioritized = true;
  o.priority_alpha = 1.0;
  o.priority_beta = 1.0;
  o.priority_eps = 0.0;
  NStepReplay m(o);
  episode(m, 0, 0, 4, true);
  const std::uint32_t rows[] = {0, 1, 2, 3};
  const float td[] = {1, 1, 1, 7};  // priorities 0.1, 0.1, 0.1, 0.7
  m.update_priorities(rows, td);
  FastRng rng(5);
  ReplayBatch b;
  int hits = 0, total = 0;
  for (int k = 0; k < 2000; ++k) {
    m.sample(10, rng, b);
    for (std::size_t i = 0; i < b.rows.size(); ++i) {
      hits += b.rows[i] == 3 ? 1 : 0;
      ++total;
      // (N P)^-1 normalized by the largest: 1 for the rare rows, 0.1/0.7 for row 3.
      EXPECT_FLOAT_EQ(b.weights[i], b.rows[i] == 3 ? 1.0f / 7.0f : 1.0f) << b.rows[i];
    }
  }
  // Stratified over ten slices of the mass: exactly 7 of every 10 draws land on row 3.
  EXPECT_EQ(hits * 10, total * 7);
}

TEST(Replay, UniformSamplesEveryRow) {
  NStepReplay m(opts(1, 0.9, 8));
  episode(m, 0, 0, 8, true);
  FastRng rng(1);
  ReplayBatch b;
  std::vector<int> seen(8, 0);
  m.sample(4000, rng, b);
  for (std::uint32_t r : b.rows) ++seen.at(r);
  for (int c : seen) EXPECT_NEAR(c, 500, 100);
  for (float w : b.weights) EXPECT_EQ(w, 1.0f);
}

TEST(Replay, StateRoundTripsAndRefusesDamage) {
  ReplayOptions o = opts(2, 0.9, 16);
  o.prioritized = true;
  NStepReplay a(o);
  episode(a, 0, 0, 5, true);
  a.add(0, id(1, 0), 2, -1, id(1, 1), false, false);  // a pending window
  const std::uint32_t rows[] = {1};
  const float td[] = {3};
  a.update_priorities(rows, td);
  ByteWriter w;
  a.save_state(w);
  NStepReplay b(o);
  ByteReader r(w.bytes(), "test state");
  b.load_state(r, 200, 6);
  EXPECT_TRUE(r.at_end());
  // Both go on alike: the pending window completes, samples agree.
  for (NStepReplay* m : {&a, &b}) m->add(0, id(1, 1), 3, -1, id(1, 2), true, false);
  ASSERT_EQ(a.size(), b.size());
  FastRng ra(3), rb(3);
  ReplayBatch ba, bb;
  a.sample(32, ra, ba);
  b.sample(32, rb, bb);
  EXPECT_EQ(ba.rows, bb.rows);
  EXPECT_EQ(ba.weights, bb.weights);
  EXPECT_EQ(b.obs(5), id(1, 0));
  EXPECT_EQ(b.next(5), id(1, 2));

  // Other options, a cut payload, a bad step count: one smarttaxi::Error each.
  NStepReplay other(opts(3, 0.9, 16));
  ByteReader r2(w.bytes(), "test state");
  EXPECT_THROW(other.load_state(r2, 200, 6), Error);
  ByteReader r3(std::string_view(w.bytes()).substr(0, w.bytes().size() / 2), "test state");
  NStepReplay c(o);
  EXPECT_THROW(c.load_state(r3, 200, 6), Error);
}

// Where save_state puts each field (capacity 16, n_step 2, one env, prioritized): the layout of
// replay.cpp's save_state, written out by hand.
struct Layout {
  static constexpr std::size_t kHeader = 4 + 4 + 4 + 1 + 4 + 4 + 8;  // options, size, head, added
  static constexpr std::size_t kCap = 16, kN = 2, kLeaves = 16;
  static constexpr std::size_t kHead = 4 + 4 + 4 + 1 + 4;
  static constexpr std::size_t obs(std::size_t row) { return kHeader + 8 + 4 * row; }
  static constexpr std::size_t next_start = kHeader + 8 + 4 * kCap;
  static constexpr std::size_t action(std::size_t row) { return next_start + (8 + 4 * kCap) + (8 + 4 * kCap) + 8 + row; }
  static constexpr std::size_t window = next_start + 2 * (8 + 4 * kCap) + 3 * (8 + kCap);
  static constexpr std::size_t pending_s(std::size_t slot) { return window + 8 + 16 * slot; }
  static constexpr std::size_t tree(std::size_t i) { return window + 8 + 16 * kN + 8 + 8 * i; }
};

TEST(Replay, LoadRefusesStepsOutOfRangeAndABrokenSumTree) {
  ReplayOptions o = opts(2, 0.9, 16);
  o.prioritized = true;
  NStepReplay a(o);
  episode(a, 0, 0, 5, true);                          // rows 0..4: observations 0..4, actions 0..4
  a.add(0, id(1, 0), 2, -1, id(1, 1), false, false);  // pending in slot 0: observation 100
  ByteWriter w;
  a.save_state(w);
  const std::string good = w.bytes();
  const auto load = [&](const std::string& bytes, std::uint32_t num_obs) {
    NStepReplay m(o);
    ByteReader r(bytes, "test state");
    m.load_state(r, num_obs, 6);
    return r.at_end();
  };
  ASSERT_TRUE(load(good, 200));
  // The layout is the one save_state wrote: the fields read back where Layout says.
  const auto u32_at = [&](std::size_t at) {
    std::uint32_t v;
    std::memcpy(&v, good.data() + at, 4);
    return v;
  };
  ASSERT_EQ(u32_at(Layout::obs(3)), 3u);
  ASSERT_EQ(static_cast<unsigned char>(good[Layout::action(4)]), 4u);
  ASSERT_EQ(u32_at(Layout::pending_s(0)), 100u);
  const auto with = [&](std::size_t at, auto value) {
    std::string bytes = good;
    std::memcpy(bytes.data() + at, &value, sizeof value);
    return bytes;
  };
  // The largest observation is 100 (pending): 101 observations suffice, 100 do not.
  EXPECT_TRUE(load(good, 101));
  EXPECT_THROW(load(good, 100), Error);
  EXPECT_THROW(load(with(Layout::obs(3), std::uint32_t{200}), 200), Error);
  EXPECT_THROW(load(with(Layout::action(4), std::uint8_t{6}), 200), Error);
  EXPECT_THROW(load(with(Layout::pending_s(0), std::uint32_t{200}), 200), Error);
  // A stale slot past the pending one is not read: any value passes.
  EXPECT_TRUE(load(with(Layout::pending_s(1), std::uint32_t{999}), 200));
  // The sum tree: a priority on an empty row (row 9), a zero on a filled one (row 2), each with
  // every inner sum above it mended (so only the leaf rule refuses it); a root that is not the
  // sum of its children.
  const auto node = [&](const std::string& bytes, std::size_t i) {
    double v;
    std::memcpy(&v, bytes.data() + Layout::tree(i), 8);
    return v;
  };
  const auto set_leaf = [&](std::size_t row, double p) {
    std::string bytes = good;
    const double delta = p - node(good, Layout::kLeaves + row);
    for (std::size_t i = Layout::kLeaves + row; i >= 1; i /= 2) {
      const double v = node(bytes, i) + delta;
      std::memcpy(bytes.data() + Layout::tree(i), &v, 8);
    }
    return bytes;
  };
  const double root = node(good, 1);
  ASSERT_GT(root, 0);
  EXPECT_TRUE(load(set_leaf(2, 0.5), 200));  // a mended change of a filled row's priority is fine
  EXPECT_THROW(load(set_leaf(9, 1.0), 200), Error);
  EXPECT_THROW(load(set_leaf(2, 0.0), 200), Error);
  EXPECT_THROW(load(with(Layout::tree(1), 2 * root), 200), Error);
  EXPECT_TRUE(load(with(Layout::tree(1), root * (1 + 1e-9)), 200));  // rounding drift is not damage
  // Found by fuzz/replay_state_fuzz.cpp: a ring not yet full whose next row is not the first
  // empty one (its next store would make an unread row count); a pending reward whose return
  // overflows the stored float; priorities beyond what TD errors give (the largest below 1, a
  // leaf far above the largest: weights then overflow to NaN).
  EXPECT_THROW(load(with(Layout::kHead, std::uint32_t{3}), 200), Error);
  EXPECT_THROW(load(with(Layout::pending_s(0) + 8, 1e300), 200), Error);
  EXPECT_THROW(load(with(Layout::tree(2 * Layout::kLeaves), 0.5), 200), Error);
  EXPECT_THROW(load(set_leaf(2, 1e300), 200), Error);
}

TEST(Replay, RefusesBadOptions) {
  EXPECT_THROW(NStepReplay(opts(0, 0.9)), Error);
  EXPECT_THROW(NStepReplay(opts(65, 0.9)), Error);
  EXPECT_THROW(NStepReplay(opts(1, 0.9, 0)), Error);
}

}  // namespace
}  // namespace smarttaxi
