/// @file assess.hpp
/// How good a trained policy is, measured exactly: on a deterministic table, the greedy policy
/// from every start state against value iteration's optimum; on a stochastic one, the policy's
/// exact expected return by policy evaluation on the table, with a sampled estimate beside it.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/run_config.hpp"

namespace smarttaxi {

/// The optimum of an env (value iteration, undiscounted), computed once per env id and cached.
/// On stochastic envs V* is the optimum within the env's time limit (exactly that many
/// backups), the horizon every policy is evaluated with; on Taxi's rainy tables it agrees with
/// the infinite-horizon optimum (4.4349 v3, 3.9546 v4) to about 1e-6.
struct Optimum {
  /// V* per state: the optimum within the time limit (the horizon the policies are evaluated
  /// with) on stochastic envs, and on deterministic ones where the limit binds (within_limit);
  /// else the infinite-horizon optimum, which is then the same from every start.
  std::vector<double> v;
  Policy policy;             ///< optimal policy (lowest-index ties) of the infinite horizon
  double mean = 0;           ///< Σ initial(s) V*(s)
  bool deterministic = false;
  /// Deterministic, and some start's optimal tour is longer than the time limit: `v` is the
  /// optimum within it (from such a start, any path that is cut at the limit with the most
  /// return is optimal).
  bool within_limit = false;
};
/// The optimum of `config`'s env, whose table is `env_table` (thread-safe cache keyed by
/// config.env_id() and its settings). On the fickle env it is the optimum of
/// `assessed_table`'s 2·S states (v and policy hold both halves: settled s, pending s + S): the
/// best return of a policy that sees whether the change of mind is still to come, an upper
/// bound for a policy of the observation, which reaches it on Taxi-v3 (docs/agents.md).
const Optimum& optimum_for(const RunConfig& config, const TabularMdp& env_table);

/// The table the assessment evaluates on: `env_table` itself, except on the fickle env
/// (Gymnasium's P has no fickle outcomes), where it is a table of 2·S states, s with the
/// passenger's change of mind settled and s + S with it pending (cached per env).
const TabularMdp& assessed_table(const RunConfig& config, const TabularMdp& env_table);

/// The assessment of one policy.
struct Assessment {
  bool deterministic = false;
  double optimum = 0;        ///< mean optimal return over the start distribution
  /// Deterministic, and the optimum is the one within the time limit (Optimum::within_limit):
  /// `limit` steps.
  int within_limit = 0;
  double exact_return = 0;   ///< the policy's exact mean return
  double gap = 0;            ///< optimum − exact_return
  std::uint32_t num_starts = 0;
  std::uint32_t num_optimal = 0;  ///< deterministic: starts where the policy is optimal
  SampledEstimate sampled;   ///< sampled episodes on the real env (stochastic envs)
  /// Greedy policy is optimal from every start (deterministic) / within 1e-9 (stochastic).
  bool optimal() const;
};

/// Assesses `policy` (over the agent's observations: 500 or 1,500) on `config`'s env, whose
/// table is `env_table` (evaluated on assessed_table: exact on the fickle env too). `sample_episodes` episodes (seeded with `sample_seed`) give the sampled
/// estimate on stochastic envs (0 = none).
Assessment assess_policy(const RunConfig& config, const TabularMdp& env_table, const Policy& policy,
                         std::int64_t sample_episodes = 1000, std::uint64_t sample_seed = 20261214);

}  // namespace smarttaxi
