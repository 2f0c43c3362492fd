/// @file explore.hpp
/// ε-greedy action selection over per-state masks (S&B §2.2, §6.4): with probability ε a uniform
/// action from the explore mask, otherwise the argmax over the exploit mask (lowest-index ties,
/// or random ties as an option). Written once, shared by every learning agent.
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// ε-greedy over masks. `explore` and `exploit` hold one mask per state (resolved, non-empty).
/// ε is set with `set_epsilon`, which also precomputes the integer threshold the coin is
/// compared with (see `explores`).
struct EpsilonGreedy {
  ActionMasks explore;   ///< actions drawn uniformly when exploring
  ActionMasks exploit;   ///< actions the argmax is taken over
  bool random_ties = false;  ///< break argmax ties at random instead of lowest index

  EpsilonGreedy() : threshold_(coin_threshold(0.1)) {}

  /// Sets the probability of exploring, ε in [0, 1].
  void set_epsilon(double eps) {
    if (eps == epsilon_) return;  // every episode of a constant schedule
    epsilon_ = eps;
    threshold_ = coin_threshold(eps);
  }
  /// The probability of exploring.
  double epsilon() const { return epsilon_; }

  /// The integer T with (x >> 11) < T exactly when (x >> 11)·2⁻⁵³ < ε, i.e. when
  /// `FastRng::uniform() < ε` for the same draw x: T = ⌈ε·2⁵³⌉ (ε·2⁵³ is exact, a power-of-two
  /// scaling). Comparing integers skips the int→double conversion and keeps results bit-identical.
  static std::uint64_t coin_threshold(double eps) {
    if (!(eps > 0)) return 0;
    if (eps >= 1) return std::uint64_t{1} << 53;
    return static_cast<std::uint64_t>(std::ceil(eps * 0x1p53));
  }
  /// One coin draw: true with probability ε (the same outcome as `rng.uniform() < ε`).
  bool explores(FastRng& rng) const { return coin(threshold_, rng); }
  /// The coin against a threshold made by `coin_threshold` (for loops that keep it in a value).
  template <class Rng = FastRng>
  static bool coin(std::uint64_t threshold, Rng& rng) {
    return (rng.next_u64() >> 11) < threshold;
  }
  /// The coin's threshold for the current ε.
  std::uint64_t threshold() const { return threshold_; }

  /// The greedy action in s (over the exploit mask).
  std::uint32_t greedy(const QTable& q, std::uint32_t s, FastRng& rng) const {
    if (random_ties) return q.argmax_random(s, exploit[s], rng);
    return q.argmax(s, exploit[s]);
  }
  /// ε-greedy given the greedy action already computed: one coin draw, plus one `below()`
  /// draw when exploring.
  std::uint32_t explore_or(std::uint32_t s, std::uint32_t greedy_action, FastRng& rng) const {
    if (explores(rng)) return uniform_action(explore[s], rng);
    return greedy_action;
  }
  /// ε-greedy action in s. The exploration coin is drawn first; the greedy action (and its
  /// random tie-break, if any) only when not exploring.
  std::uint32_t select(const QTable& q, std::uint32_t s, FastRng& rng) const {
    if (explores(rng)) return uniform_action(explore[s], rng);
    return greedy(q, s, rng);
  }
  /// Expected value of Q(s, ·) under this policy (Expected SARSA's target, S&B §6.6):
  /// ε · mean over the explore mask + (1 − ε) · max over the exploit mask. Tied maxima share the
  /// greedy probability, which leaves the expectation equal to (1 − ε) · max either way.
  double expected_value(const QTable& q, std::uint32_t s) const { return expected_value(q, s, q.argmax(s, exploit[s])); }
  /// `expected_value` given the greedy action of s over the exploit mask.
  double expected_value(const QTable& q, std::uint32_t s, std::uint32_t greedy_action) const {
    const double* row = q.row(s);
    const std::uint8_t m = explore[s];
    double sum = 0;
    for (std::uint32_t a = 0; a < q.num_actions(); ++a) {
      if (((m >> a) & 1U) != 0) sum += row[a];
    }
    const double mean = sum / static_cast<double>(mask_count(m));
    return epsilon_ * mean + (1.0 - epsilon_) * row[greedy_action];
  }

 private:
  double epsilon_ = 0.1;
  std::uint64_t threshold_ = 0;
};

}  // namespace smarttaxi
