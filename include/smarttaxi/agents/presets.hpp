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

#include <algorithm>
#include <chrono>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/metered.hpp"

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

/// The masks of kind `k` for a Taxi model (empty = all actions).
ActionMasks taxi_masks(const TaxiModel& model, MaskKind k);

// ---------------------------------------------------------------------------------------------
// Transitional, for apps/cmd_bench_weather.cpp only, until it trains through TrainingSession
// (helper "weather" converts it): the former names of the algorithm enum and train_agent, as
// thin wrappers over the registry. Nothing else uses them; remove them with that change.
namespace Algo {
inline const std::string dyna_q = "dyna-q";
inline const std::string prioritized_sweeping = "prioritized-sweeping";
}  // namespace Algo
/// The registered name `name` (throws the registry's error for an unknown one).
inline std::string parse_algo(std::string_view name) { return find_algorithm(name).name; }
inline const std::string& algo_name(const std::string& algo) { return algo; }
/// What train_agent returns.
struct TrainResult {
  std::string algo;
  QTable q;
  Policy policy;
  std::vector<EpisodeRecord> episodes;
  TrainSummary summary;
  double train_seconds = 0;
};
/// Trains `cfg.algo` (a learning agent) on a weather env through the registry's learner.
template <class Env>
TrainResult train_agent(Env& env, const AgentConfig& cfg, const TrainConfig& tc, const ActionMasks& explore,
                        const ActionMasks& exploit) {
  cfg.validate();
  tc.validate();
  const AlgorithmInfo& info = find_algorithm(cfg.algo);
  if (info.kind != AlgoKind::learning) throw Error(cfg.algo + " is not a learning agent");
  auto learner = info.make(LearnerArgs{env.num_states(), env.num_actions(), cfg, explore, exploit, tc.agent_seed});
  const TaxiModel* geometry = nullptr;
  if constexpr (requires { env.inner(); }) geometry = &env.inner().model().geometry();
  else geometry = &env.model().geometry();
  FareMeter meter(*geometry, Tariff{});
  Metered<Env> metered(env, meter);
  TrainOptions o;
  o.episodes = tc.episodes;
  o.max_steps = tc.max_steps;
  o.env_seed = Seed(tc.env_seed);
  o.agent_seed = tc.agent_seed;
  o.start_order = tc.start_order;
  o.start_seed = tc.env_seed;
  TrainResult r;
  r.algo = cfg.algo;
  r.episodes.reserve(static_cast<std::size_t>(std::min<std::int64_t>(tc.episodes, 1 << 20)));
  const auto t0 = std::chrono::steady_clock::now();
  r.summary = learner->train(metered, o, [&](const EpisodeRecord& rec) {
    r.episodes.push_back(rec);
    return true;
  });
  r.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.q = learner->q();
  r.policy = learner->greedy();
  return r;
}
// ---------------------------------------------------------------------------------------------

}  // namespace smarttaxi
