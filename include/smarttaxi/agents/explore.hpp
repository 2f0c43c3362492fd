/// @file explore.hpp
/// ε-greedy action selection over per-state masks (S&B §2.2, §6.4): with probability ε a uniform
/// action from the explore mask, otherwise the argmax over the exploit mask (lowest-index ties,
/// or random ties as an option). Written once, shared by every learning agent.
#pragma once

#include <bit>
#include <cstdint>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// ε-greedy over masks. `explore` and `exploit` hold one mask per state (resolved, non-empty).
struct EpsilonGreedy {
  ActionMasks explore;   ///< actions drawn uniformly when exploring
  ActionMasks exploit;   ///< actions the argmax is taken over
  double epsilon = 0.1;  ///< probability of exploring
  bool random_ties = false;  ///< break argmax ties at random instead of lowest index

  /// The greedy action in s (over the exploit mask).
  std::uint32_t greedy(const QTable& q, std::uint32_t s, FastRng& rng) const {
    if (random_ties) return q.argmax_random(s, exploit[s], rng);
    return q.argmax(s, exploit[s]);
  }
  /// ε-greedy given the greedy action already computed: one `uniform()` draw, plus one
  /// `below()` draw when exploring.
  std::uint32_t explore_or(std::uint32_t s, std::uint32_t greedy_action, FastRng& rng) const {
    if (rng.uniform() < epsilon) return uniform_action(explore[s], rng);
    return greedy_action;
  }
  /// ε-greedy action in s. The exploration coin is drawn first; the greedy action (and its
  /// random tie-break, if any) only when not exploring.
  std::uint32_t select(const QTable& q, std::uint32_t s, FastRng& rng) const {
    if (rng.uniform() < epsilon) return uniform_action(explore[s], rng);
    return greedy(q, s, rng);
  }
  /// Expected value of Q(s, ·) under this policy (Expected SARSA's target, S&B §6.6):
  /// ε · mean over the explore mask + (1 − ε) · max over the exploit mask. Tied maxima share the
  /// greedy probability, which leaves the expectation equal to (1 − ε) · max either way.
  double expected_value(const QTable& q, std::uint32_t s) const {
    const double* row = q.row(s);
    const std::uint8_t m = explore[s];
    double sum = 0;
    for (std::uint32_t a = 0; a < q.num_actions(); ++a) {
      if (((m >> a) & 1U) != 0) sum += row[a];
    }
    const double mean = sum / static_cast<double>(std::popcount(static_cast<unsigned>(m)));
    return epsilon * mean + (1.0 - epsilon) * row[q.argmax(s, exploit[s])];
  }
};

}  // namespace smarttaxi
