// The paper and tuned presets of any registered algorithm.
#include "smarttaxi/agents/presets.hpp"

#include <fmt/format.h>

#include "smarttaxi/agents/registry.hpp"

namespace smarttaxi {

Preset paper_preset(std::string_view algo) {
  Preset p;
  p.name = "paper";
  p.description = "the study's setup: eps 0.1 x0.99/episode over the allowed set, argmax over all, "
                  "alpha 0.1, gamma 0.95, 1000 episodes of <= 30 steps";
  AgentConfig& a = p.agent;
  a.algo = find_algorithm(algo).name;
  a.alpha = Schedule::constant(0.1);
  a.epsilon = Schedule::exponential(0.1, 0.99, 0.0);
  a.gamma = 0.95;
  a.initial_q = 0.0;
  a.explore = MaskKind::study;
  a.exploit = MaskKind::all;
  a.planning_steps = 50;
  p.train.episodes = 1000;
  p.train.step_cap = 30;
  return p;
}

Preset tuned_preset(std::string_view algo, bool stochastic) {
  const AlgorithmInfo& info = find_algorithm(algo);
  Preset p;
  p.name = "tuned";
  AgentConfig& a = p.agent;
  a.algo = info.name;
  // Shared by all tuned presets: ε-greedy over Gymnasium's action mask (exploration and
  // exploitation), lowest-index ties, the env's own TimeLimit (200). Each algorithm's own
  // settings are its registry entry's `tune` (registry.cpp).
  a.explore = MaskKind::gym;
  a.exploit = MaskKind::gym;
  a.gamma = 0.99;
  a.alpha = Schedule::constant(0.1);
  a.epsilon = Schedule::constant(0.1);
  p.train.step_cap = 0;
  if (info.tune) info.tune(p, stochastic);
  // The optimum that counts is undiscounted: on noisy tables a discounted agent prefers a
  // different (worse undiscounted) policy, so stochastic presets learn with γ = 1.
  if (stochastic) a.gamma = 1.0;
  p.description = fmt::format("tuned {}{}", info.name, stochastic ? " (stochastic env)" : "");
  return p;
}

Preset make_preset(std::string_view name, std::string_view algo, bool stochastic) {
  if (name == "paper") return paper_preset(algo);
  if (name == "tuned") return tuned_preset(algo, stochastic);
  throw Error(fmt::format("unknown preset '{}': expected paper or tuned", name));
}

std::int64_t world_budget(std::int64_t episodes, std::uint32_t states) {
  const std::int64_t times = (static_cast<std::int64_t>(states) + kTunedWorldStates - 1) / kTunedWorldStates;
  return std::min<std::int64_t>(episodes * std::max<std::int64_t>(1, times), kMaxEpisodes);
}

ActionMasks taxi_masks(const TaxiModel& model, MaskKind k) {
  switch (k) {
    case MaskKind::all: return {};
    case MaskKind::gym: return gym_masks(model);
    case MaskKind::study: return study_allowed_masks(model);
  }
  return {};
}

}  // namespace smarttaxi
