/// @file presets.hpp
/// Named configurations of any registered algorithm (registry.hpp).
///
/// * `paper`: the study's setup as it describes it (SARSA; ε 0.1 decayed ×0.99 after each
///   episode; exploration uniform over the study's allowed set; exploitation argmax over all
///   actions; α 0.1; γ 0.95; 1000 episodes of at most 30 steps). Measured honestly: a mean return
///   of about −49 per episode and a greedy policy far from the optimum (docs/agents.md).
/// * `tuned`: per algorithm, settings that reach the exact optimum quickly on Taxi (documented
///   in presets.cpp and docs/agents.md).
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"

namespace smarttaxi {

/// A named agent and training configuration.
struct Preset {
  std::string name;         ///< "paper" or "tuned"
  std::string description;  ///< one line for help texts and reports
  AgentConfig agent;
  TrainConfig train;
};

/// The study's setup, applied to `algo` (SARSA in the study). Throws smarttaxi::Error for an
/// unregistered name.
Preset paper_preset(std::string_view algo = "sarsa");
/// The tuned preset of `algo`: the settings every tuned preset shares, then the registry entry's
/// `tune`. `stochastic` (rainy, fickle or weather env) selects the counts model for the
/// model-based agents and settings that average over noise. Throws smarttaxi::Error for an
/// unregistered name.
Preset tuned_preset(std::string_view algo, bool stochastic = false);
/// "paper" or "tuned" by name. Throws smarttaxi::Error on anything else.
Preset make_preset(std::string_view name, std::string_view algo, bool stochastic = false);

/// The states of the world the tuned budgets are for: Gymnasium's Taxi.
inline constexpr std::uint32_t kTunedWorldStates = 500;
/// A tuned preset's episode budget on a world of `states` states: `episodes` (the budget on
/// Gymnasium's 500 states) times ceil(states / 500), so taxi10x10 (7,200 states) gets 15 times
/// the episodes (docs/worlds.md: what Dyna-Q and prioritized sweeping take there).
std::int64_t world_budget(std::int64_t episodes, std::uint32_t states);

/// The masks of kind `k` for a Taxi model (empty = all actions).
ActionMasks taxi_masks(const TaxiModel& model, MaskKind k);

// ---------------------------------------------------------------------------------------------

}  // namespace smarttaxi
