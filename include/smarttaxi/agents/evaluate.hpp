/// @file evaluate.hpp
/// Exact evaluation of a deterministic policy on a known table, with a sampled estimate beside it.
///
/// * Deterministic table: the policy is rolled out from every start state (each start is one
///   exact return); compared start by start with V*.
/// * Stochastic table: iterative policy evaluation (S&B §4.1), undiscounted by default, mean
///   over the initial distribution. The infinite-horizon value is the default; pass a horizon
///   (e.g. the TimeLimit, 200) for the expected return of at most that many steps. The issue's
///   rainy optima 4.4349 (v3) and 3.9546 (v4) are the infinite-horizon figures; the 200-step
///   values agree with them to about 1e-9 (docs/agents.md).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <type_traits>
#include <vector>

#include <fmt/format.h>

#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// Where following a policy on a deterministic table ended.
struct PolicyRollout {
  double ret = 0;           ///< undiscounted return
  int steps = 0;            ///< steps taken
  bool terminated = false;  ///< ended by termination (else by the step limit)
};

/// Follows `policy` from `start` on a deterministic table (each pair's first outcome) for at
/// most `max_steps` steps or until termination, calling `visit(s)` for each state it acts in;
/// a `visit` that returns bool stops the walk before acting in s when it returns false.
/// The one rollout of the exact evaluation, the optimality check and its incremental tracker.
template <class Visit>
PolicyRollout follow_policy(const TabularMdp& mdp, const Policy& policy, std::uint32_t start, int max_steps,
                            Visit&& visit) {
  PolicyRollout r;
  std::uint32_t s = start;
  while (r.steps < max_steps) {
    if constexpr (std::is_same_v<std::invoke_result_t<Visit&, std::uint32_t>, bool>) {
      if (!visit(s)) break;
    } else {
      visit(s);
    }
    const Outcome& o = mdp.outcomes[mdp.begin[s * mdp.num_actions + policy[s]]];
    r.ret += o.reward;
    ++r.steps;
    if (o.terminated) {
      r.terminated = true;
      break;
    }
    s = o.next;
  }
  return r;
}

/// `follow_policy` that sees a loop: a state met again means the policy cycles until the step
/// limit, so the rest of the return is the cycle's rewards repeated, added up at once. The
/// result is the one of `follow_policy`, bit for bit: with whole-number rewards and return (as
/// Taxi's), every partial sum is an exact integer, so the cycle's sum times its repeats is the
/// same number as adding the steps one by one; otherwise the remaining steps are added one by
/// one, in order. `visit(s)` is called once for each distinct state it acts in, in order.
/// Holds its scratch (per-state marks): one per thread, reused.
class LoopAwareRollout {
 public:
  template <class Visit>
  PolicyRollout run(const TabularMdp& mdp, const Policy& policy, std::uint32_t start, int max_steps, Visit&& visit) {
    if (seen_.size() != mdp.num_states) {
      seen_.assign(mdp.num_states, 0);
      first_step_.assign(mdp.num_states, 0);
      stamp_ = 0;
    }
    if (++stamp_ == 0) {  // wrapped: no state may look seen by this rollout
      std::fill(seen_.begin(), seen_.end(), 0);
      stamp_ = 1;
    }
    int steps = 0;
    std::int64_t loop_at = -1;  // the state met again, where the cycle starts
    PolicyRollout r = follow_policy(mdp, policy, start, max_steps, [&](std::uint32_t s) {
      if (seen_[s] == stamp_) {
        loop_at = s;
        return false;
      }
      seen_[s] = stamp_;
      first_step_[s] = static_cast<std::uint32_t>(steps++);
      visit(s);
      return true;
    });
    if (loop_at >= 0) add_loop(mdp, policy, r, static_cast<std::uint32_t>(loop_at), max_steps);
    return r;
  }

 private:
  // The steps left after the walk came back to `cycle_start`: the cycle repeated.
  void add_loop(const TabularMdp& mdp, const Policy& policy, PolicyRollout& r, std::uint32_t cycle_start,
                int max_steps) const;
  std::vector<std::uint32_t> seen_;        // per state: the rollout (stamp_) that last acted in it
  std::vector<std::uint32_t> first_step_;  // per state: the step at which that rollout did
  std::uint32_t stamp_ = 0;
};

/// Throws smarttaxi::Error (one line) unless `policy` has one action per state of `mdp`, each
/// below its number of actions: the check of every evaluation function here (a wrong-sized
/// policy read past its end, an action of 9 read other states' entries).
void check_policy(const TabularMdp& mdp, const Policy& policy);

/// Undiscounted return of following `policy` from `start` on a deterministic table for at
/// most `max_steps` steps (or until termination). `steps`, if given, receives the length.
double rollout_return(const TabularMdp& mdp, const Policy& policy, std::uint32_t start, int max_steps = 200,
                      int* steps = nullptr);

/// Greedy policy against the optimum on a deterministic table, start by start.
struct GreedyEvaluation {
  double mean_return = 0;     ///< exact mean return over the start states (weighted by `initial`; equal weights: the plain mean, as initial_mean)
  double optimal_mean = 0;    ///< mean of V* over the same starts
  double gap = 0;             ///< optimal_mean − mean_return (>= 0 up to rounding)
  std::uint32_t num_starts = 0;
  std::uint32_t num_optimal = 0;  ///< starts whose return equals V*(start) exactly
  std::vector<double> returns;    ///< return per start, in start_states() order
  /// True if the policy's return equals V* from every start.
  bool optimal() const { return num_optimal == num_starts; }
};

/// Rolls `policy` out from every start state of a deterministic table (checked) and compares
/// with `v_star` (one value per state, undiscounted). `max_steps` is the TimeLimit.
GreedyEvaluation evaluate_deterministic(const TabularMdp& mdp, const Policy& policy, std::span<const double> v_star,
                                        int max_steps = 200);

/// Fast check: true iff the policy's undiscounted return equals v_star from every start state
/// (stops at the first start that falls short). Deterministic tables only.
bool is_exactly_optimal(const TabularMdp& mdp, const Policy& policy, std::span<const double> v_star,
                        const std::vector<std::uint32_t>& starts, int max_steps = 200);

/// Options of exact policy evaluation.
struct PolicyEvalOptions {
  double gamma = 1.0;        ///< discount
  int horizon = 0;           ///< 0 = infinite horizon, else exactly `horizon` backups from V = 0
  double tolerance = 1e-12;  ///< infinite horizon: stop when max |ΔV| <= tolerance
  int max_sweeps = 1000000;  ///< cap (an improper policy with γ = 1 never converges)
};

/// V^π for every state by iterative policy evaluation.
std::vector<double> policy_values(const TabularMdp& mdp, const Policy& policy, const PolicyEvalOptions& options = {});

/// The exact expected return of `policy`: Σ_s initial(s) V^π(s).
double expected_return(const TabularMdp& mdp, const Policy& policy, const PolicyEvalOptions& options = {});

/// A return as a fraction of the optimum: 1 − (optimum − r) / |optimum| (r / optimum for a
/// positive optimum; still "1 = optimal, lower = worse" for a negative one). For optimum 0: 1 if
/// r is 0, else 1 + r.
double fraction_of_optimum(double r, double optimum);

/// True where every start has the same probability (Taxi's 300 starts: each 1/300, one rounded
/// double). A mean over the starts (initial_mean, evaluate_deterministic, the greedy tracker's
/// exact curve) is then their plain mean, the sum divided by the count: one rounding where the
/// values are whole numbers (2379 / 300, printed 7.93), where the sum of the 300 rounded
/// products p·v gave 7.93000000000003 (and a looping policy's -200.00000000000009).
bool equal_start_probabilities(const TabularMdp& mdp);

/// Σ_s initial(s) v(s) / Σ_s initial(s). Where every start has the same probability (Taxi's) it
/// is the plain mean over the starts, Σ v / n: for whole-number values one rounding, so Taxi-v3's
/// optimum is the double nearest 7.93 (2379 / 300), not a sum of 300 rounded products.
double initial_mean(const TabularMdp& mdp, std::span<const double> v);

/// Mean and 95% confidence interval of sampled episode returns.
struct SampledEstimate {
  double mean = 0;
  double half_width = 0;  ///< 1.96 · sample sd / sqrt(n)
  std::int64_t episodes = 0;
};

/// Runs `episodes` episodes of `policy` on a real env (first reset seeded with `seed`, then
/// unseeded resets) and returns the mean undiscounted return with a 95% normal CI.
template <class Env>
SampledEstimate sample_return(Env& env, const Policy& policy, std::int64_t episodes, const Seed& seed) {
  if (policy.size() != env.num_states()) {
    throw Error(fmt::format("a policy of {} states for an env of {}", policy.size(), env.num_states()));
  }
  for (std::uint32_t a : policy) {
    if (a >= env.num_actions()) throw Error(fmt::format("a policy's action {} is not one of the env's {}", a, env.num_actions()));
  }
  double sum = 0;
  double sq = 0;
  for (std::int64_t i = 0; i < episodes; ++i) {
    std::uint32_t s = i == 0 ? env.reset(seed).obs : env.reset().obs;
    double ret = 0;
    for (;;) {
      const StepResult x = env.step_unchecked(policy[s]);
      ret += x.reward;
      s = x.obs;
      if (x.terminated || x.truncated) break;
    }
    sum += ret;
    sq += ret * ret;
  }
  SampledEstimate e;
  e.episodes = episodes;
  if (episodes == 0) return e;
  const auto n = static_cast<double>(episodes);
  e.mean = sum / n;
  const double var = episodes > 1 ? std::max(0.0, (sq - n * e.mean * e.mean) / (n - 1)) : 0.0;
  e.half_width = 1.96 * std::sqrt(var / n);
  return e;
}

}  // namespace smarttaxi
