#include "smarttaxi/deep/replay.hpp"

#include <cmath>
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
  b.load_state(r);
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
  EXPECT_THROW(other.load_state(r2), Error);
  ByteReader r3(std::string_view(w.bytes()).substr(0, w.bytes().size() / 2), "test state");
  NStepReplay c(o);
  EXPECT_THROW(c.load_state(r3), Error);
}

TEST(Replay, RefusesBadOptions) {
  EXPECT_THROW(NStepReplay(opts(0, 0.9)), Error);
  EXPECT_THROW(NStepReplay(opts(65, 0.9)), Error);
  EXPECT_THROW(NStepReplay(opts(1, 0.9, 0)), Error);
}

}  // namespace
}  // namespace smarttaxi
