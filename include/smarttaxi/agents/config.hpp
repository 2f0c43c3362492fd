/// @file config.hpp
/// Typed configuration of every agent: one `AgentConfig` (the algorithm's registered name, all
/// hyperparameters, documented defaults, `validate()`) and one `TrainConfig` (budget and seeds). Plain structs, so the tool
/// can write them to and read them from TOML.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <string_view>

#include "smarttaxi/agents/schedule.hpp"
#include "smarttaxi/agents/start_order.hpp"

namespace smarttaxi {

/// The largest counts and sizes a run config accepts (config_fields.hpp's help lines say them).
inline constexpr std::int64_t kMaxEpisodes = 1'000'000'000;  ///< train.episodes, checkpoint_every, schedule episodes
inline constexpr std::int64_t kMaxEpisodeSteps = 1'000'000;  ///< env.max_episode_steps, train.step_cap
inline constexpr std::int64_t kMaxPlanningSteps = 100'000;   ///< agent.planning_steps
inline constexpr double kMaxAbsInitialQ = 1e6;               ///< |agent.initial_q|

/// Which actions a policy may choose in a state.
enum class MaskKind : std::uint8_t {
  all,    ///< "all": every action
  gym,    ///< "gym": Gymnasium's info["action_mask"] (actions that change the state)
  study,  ///< "study": the study's allowed set (see study_allowed_masks)
};
/// "all" / "gym" / "study". Throws smarttaxi::Error otherwise.
MaskKind parse_mask_kind(std::string_view text);
const char* mask_kind_name(MaskKind k);

/// The model a Dyna-Q / prioritized-sweeping agent learns.
enum class ModelKind : std::uint8_t {
  deterministic,  ///< "deterministic": the last outcome seen for (s, a) (S&B's tabular Dyna-Q)
  counts,         ///< "counts": outcome counts per (s, a); planning does expected updates over them
};
/// "deterministic" / "counts". Throws smarttaxi::Error otherwise.
ModelKind parse_model_kind(std::string_view text);
/// "env" or "shuffled"; throws smarttaxi::Error for anything else.
StartOrder parse_start_order(std::string_view text);
const char* start_order_name(StartOrder o);
const char* model_kind_name(ModelKind k);

/// Every hyperparameter of every algorithm family, with defaults. Fields an algorithm does not
/// use are ignored by it.
struct AgentConfig {
  /// The algorithm: a name in the registry (registry.hpp), e.g. "q-learning".
  std::string algo = "q-learning";
  /// Step size α per episode, in (0, 1].
  Schedule alpha = Schedule::constant(0.1);
  /// Exploration rate ε per episode, in [0, 1].
  Schedule epsilon = Schedule::constant(0.1);
  /// Discount γ in [0, 1] (1 is fine for this episodic task).
  double gamma = 0.99;
  /// Initial value of every Q entry (optimistic if above the returns), |initial_q| <= kMaxAbsInitialQ.
  double initial_q = 0.0;
  /// Actions drawn when exploring.
  MaskKind explore = MaskKind::all;
  /// Actions the greedy choice ranges over (also in targets: max over this mask).
  MaskKind exploit = MaskKind::all;
  /// Break argmax ties at random (else the lowest index, as NumPy).
  bool random_ties = false;
  /// SARSA only: trace decay λ in [0, 1) of SARSA(λ) with replacing traces (S&B §12.7);
  /// 0 = one-step SARSA.
  double lambda = 0.0;
  /// Dyna-Q / prioritized sweeping: model updates per real step, in [0, kMaxPlanningSteps].
  int planning_steps = 50;
  /// Dyna-Q / prioritized sweeping: which model is learnt.
  ModelKind model = ModelKind::deterministic;
  /// Dyna-Q+: exploration bonus κ·sqrt(τ) in planning (τ = real steps since (s,a) was tried);
  /// 0 = plain Dyna-Q. >= 0.
  double kappa = 0.0;
  /// Prioritized sweeping: minimum priority θ >= 0 for a pair to enter the queue.
  double priority_threshold = 1e-9;
  /// Value / policy iteration: stop when the largest change of a sweep is <= this (0 = exact
  /// fixed point). >= 0.
  double tolerance = 1e-12;
  /// The algorithm's own parameters (those it declares with ParamInfo::own), by name; an absent
  /// one has its registered default (own_param in registry.hpp).
  std::map<std::string, double, std::less<>> params;

  /// Throws smarttaxi::Error naming the first out-of-range value, an unregistered algorithm
  /// (listing the registered ones) or a parameter the algorithm does not declare.
  void validate() const;
};

/// Budget and seeds of one training run.
struct TrainConfig {
  /// Episodes to train, in [1, kMaxEpisodes].
  std::int64_t episodes = 1000;
  /// Training only: each training episode is cut (truncated) after this many steps, below the
  /// env's own TimeLimit, in [0, kMaxEpisodeSteps]; 0 = only the env's limit (the paper preset:
  /// 30). The exact evaluation and `eval` keep the env's time limit. TOML `train.step_cap`
  /// (`train.max_steps` in older files).
  int step_cap = 0;
  /// Seed of the env's first reset (later resets continue the generator, as Gymnasium).
  std::uint64_t env_seed = 0;
  /// Seed of the agent's own generator (exploration, tie-breaks, planning draws).
  std::uint64_t agent_seed = 0;
  /// Where episodes start: the env's reset (Gymnasium's) or a shuffled cycle through all start
  /// states (runner.hpp's StartOrder; its order is seeded with env_seed).
  StartOrder start_order = StartOrder::env;
  /// Throws smarttaxi::Error on an out-of-range value.
  void validate() const;
};

}  // namespace smarttaxi
