// Exact evaluation of policies on a known table (Sutton & Barto 2018, §4.1).
#include "smarttaxi/agents/evaluate.hpp"

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

void check_policy(const TabularMdp& mdp, const Policy& policy) {
  if (policy.size() != mdp.num_states) {
    throw Error(fmt::format("a policy of {} states for a table of {}", policy.size(), mdp.num_states));
  }
  for (std::uint32_t s = 0; s < policy.size(); ++s) {
    if (policy[s] >= mdp.num_actions) {
      throw Error(fmt::format("the policy's action in state {} is {}: the table has actions 0..{}", s, policy[s],
                              mdp.num_actions - 1));
    }
  }
}

double rollout_return(const TabularMdp& mdp, const Policy& policy, std::uint32_t start, int max_steps, int* steps) {
  check_policy(mdp, policy);
  if (start >= mdp.num_states) throw Error(fmt::format("start state {} is not one of the table's {}", start, mdp.num_states));
  const PolicyRollout r = follow_policy(mdp, policy, start, max_steps, [](std::uint32_t) {});
  if (steps != nullptr) *steps = r.steps;
  return r.ret;
}

void LoopAwareRollout::add_loop(const TabularMdp& mdp, const Policy& policy, PolicyRollout& r,
                                std::uint32_t cycle_start, int max_steps) const {
  // The cycle's rewards, in order from its first state (the steps since that state's first visit).
  const auto cycle = static_cast<std::size_t>(r.steps) - first_step_[cycle_start];
  const auto outcome = [&](std::uint32_t x) -> const Outcome& { return mdp.outcomes[mdp.begin[x * mdp.num_actions + policy[x]]]; };
  const auto left = static_cast<std::size_t>(max_steps - r.steps);
  // Whole numbers well inside 2^53 (|return| <= 10^6 steps x 10^9): every partial sum exact.
  double sum = 0;
  bool whole = r.ret == std::floor(r.ret) && std::fabs(r.ret) < 1e15;
  std::uint32_t s = cycle_start;
  for (std::size_t k = 0; k < cycle; ++k) {
    const Outcome& o = outcome(s);
    sum += o.reward;
    whole = whole && o.reward == std::floor(o.reward) && std::fabs(o.reward) < 1e9;
    s = o.next;
  }
  const bool at_once = whole && max_steps <= 1000000;
  if (at_once) r.ret += static_cast<double>(left / cycle) * sum;
  const std::size_t one_by_one = at_once ? left % cycle : left;
  s = cycle_start;
  for (std::size_t k = 0; k < one_by_one; ++k) {
    const Outcome& o = outcome(s);
    r.ret += o.reward;
    s = o.next;
  }
  r.steps = max_steps;
}

bool equal_start_probabilities(const TabularMdp& mdp) {
  double first = 0;
  for (std::uint32_t s = 0; s < mdp.num_states; ++s) {
    const double p = mdp.initial[s];
    if (!(p > 0)) continue;
    if (first == 0) {
      first = p;
    } else if (p != first) {
      return false;
    }
  }
  return true;
}

GreedyEvaluation evaluate_deterministic(const TabularMdp& mdp, const Policy& policy, std::span<const double> v_star,
                                        int max_steps) {
  if (!is_deterministic(mdp)) throw Error("evaluate_deterministic needs a deterministic table");
  SMARTTAXI_CHECK(v_star.size() == mdp.num_states);
  check_policy(mdp, policy);
  GreedyEvaluation e;
  double w = 0;
  const bool uniform = equal_start_probabilities(mdp);
  LoopAwareRollout rollout;
  for (std::uint32_t s = 0; s < mdp.num_states; ++s) {
    const double p = mdp.initial[s];
    if (!(p > 0)) continue;
    const double ret = rollout.run(mdp, policy, s, max_steps, [](std::uint32_t) {}).ret;
    e.returns.push_back(ret);
    ++e.num_starts;
    if (ret == v_star[s]) ++e.num_optimal;
    const double weight = uniform ? 1.0 : p;
    e.mean_return += weight * ret;
    e.optimal_mean += weight * v_star[s];
    w += weight;
  }
  if (w > 0) {
    e.mean_return /= w;
    e.optimal_mean /= w;
  }
  e.gap = e.optimal_mean - e.mean_return;
  return e;
}

bool is_exactly_optimal(const TabularMdp& mdp, const Policy& policy, std::span<const double> v_star,
                        const std::vector<std::uint32_t>& starts, int max_steps) {
  check_policy(mdp, policy);
  LoopAwareRollout rollout;  // a looping start fails at its first repeat, not after max_steps
  for (std::uint32_t s0 : starts) {
    const PolicyRollout r = rollout.run(mdp, policy, s0, max_steps, [](std::uint32_t) {});
    // The return is what counts, cut at the limit or not: where the limit binds (optimum_for's
    // within_limit) a start's optimum within it may be a path that is cut; where it does not,
    // a cut path returns less than V* (optimum_within).
    if (r.ret != v_star[s0]) return false;
  }
  return true;
}

std::vector<double> policy_values(const TabularMdp& mdp, const Policy& policy, const PolicyEvalOptions& o) {
  check_policy(mdp, policy);
  const std::uint32_t S = mdp.num_states;
  std::vector<double> v(S, 0.0);
  std::vector<double> next(S);
  const int limit = o.horizon > 0 ? o.horizon : o.max_sweeps;
  for (int it = 0; it < limit; ++it) {
    double delta = 0;
    for (std::uint32_t s = 0; s < S; ++s) {
      const std::uint32_t k = s * mdp.num_actions + policy[s];
      double x = 0;
      for (std::uint32_t i = mdp.begin[k]; i < mdp.begin[k + 1]; ++i) {
        const Outcome& out = mdp.outcomes[i];
        x += out.prob * (out.terminated ? out.reward : out.reward + o.gamma * v[out.next]);
      }
      delta = std::max(delta, std::fabs(x - v[s]));
      next[s] = x;
    }
    v.swap(next);
    if (o.horizon == 0 && delta <= o.tolerance) break;
  }
  return v;
}

double fraction_of_optimum(double r, double optimum) {
  if (optimum == 0.0) return r == 0.0 ? 1.0 : 1.0 + r;
  return 1.0 - (optimum - r) / std::fabs(optimum);
}

double initial_mean(const TabularMdp& mdp, std::span<const double> v) {
  // Normalised by the total weight (Taxi's initial probabilities sum to 0.9999999999999961).
  const bool uniform = equal_start_probabilities(mdp);
  double x = 0;
  double w = 0;
  for (std::uint32_t s = 0; s < mdp.num_states; ++s) {
    if (mdp.initial[s] > 0) {
      const double weight = uniform ? 1.0 : mdp.initial[s];
      x += weight * v[s];
      w += weight;
    }
  }
  return w > 0 ? x / w : 0.0;
}

double expected_return(const TabularMdp& mdp, const Policy& policy, const PolicyEvalOptions& options) {
  const std::vector<double> v = policy_values(mdp, policy, options);
  return initial_mean(mdp, v);
}

}  // namespace smarttaxi
