/// @file planning.hpp
/// Dynamic programming on a known TabularMdp: value iteration (S&B §4.4) and policy iteration
/// (S&B §4.3), any γ in [0, 1] including γ = 1 for episodic tasks (terminal outcomes contribute
/// no future value). Greedy policies use the lowest-index action among the optimal ones.
#pragma once

#include <cstdint>
#include <vector>

#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/mdp.hpp"

namespace smarttaxi {

/// Options of value iteration.
struct ValueIterationOptions {
  double gamma = 1.0;         ///< discount, in [0, 1]
  double tolerance = 1e-12;   ///< stop when max |ΔV| of a sweep <= tolerance (0 = exact fixed point)
  int max_iterations = 1000000;  ///< give up after this many sweeps (converged = false)
  /// Finite horizon: exactly `horizon` backups from V = 0, i.e. the optimal expected return
  /// of at most `horizon` steps (a TimeLimit). 0 = infinite horizon.
  int horizon = 0;
  /// Actions within this distance of the best Q count as optimal (ties, optimal_actions).
  double tie_tolerance = 1e-9;
};

/// Result of a planner.
struct PlanningResult {
  std::vector<double> v;   ///< state values
  QTable q;                ///< Q(s,a) = Σ p (r + γ V(s')), V(s') = 0 after a terminal outcome
  Policy policy;           ///< greedy: lowest-index action within tie_tolerance of max Q
  std::vector<std::uint8_t> optimal_actions;  ///< bitmask of actions within tie_tolerance of max Q
  int iterations = 0;      ///< sweeps (VI) or improvement rounds (PI)
  bool converged = false;
  double residual = 0;     ///< max |ΔV| of the last sweep
};

/// Synchronous (Jacobi) value iteration from V = 0.
PlanningResult value_iteration(const TabularMdp& mdp, const ValueIterationOptions& options = {});

/// Options of policy iteration.
struct PolicyIterationOptions {
  double gamma = 1.0;          ///< discount, in [0, 1]
  double tolerance = 1e-12;    ///< policy evaluation stops when max |ΔV| <= tolerance
  /// Cap on evaluation sweeps per round: with γ = 1 an improper policy (one that never
  /// terminates) has no finite value, and the cap keeps its evaluation finite (very negative).
  int max_eval_sweeps = 5000;
  int max_rounds = 1000;       ///< cap on improvement rounds
  double tie_tolerance = 1e-9; ///< as in ValueIterationOptions
};

/// Policy iteration (S&B §4.3) from the all-zeros policy: iterative policy evaluation, then
/// greedy improvement that keeps the current action when it is among the best (so it cannot
/// cycle between equally good policies). The returned policy is the lowest-index greedy policy
/// of the final values.
PlanningResult policy_iteration(const TabularMdp& mdp, const PolicyIterationOptions& options = {});

/// Q from V: Q(s,a) = Σ_o p_o (r_o + γ V(next_o) [not terminal_o]).
QTable q_from_v(const TabularMdp& mdp, const std::vector<double>& v, double gamma);

/// True if every (s, a) has exactly one outcome.
bool is_deterministic(const TabularMdp& mdp);

}  // namespace smarttaxi
