/// @file presets.hpp
/// Named configurations and the one entry point that trains any algorithm by name.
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
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/dyna.hpp"
#include "smarttaxi/agents/planning.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/agents/tabular.hpp"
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

/// The study's setup, applied to `algo` (SARSA in the study).
Preset paper_preset(Algo algo = Algo::sarsa);
/// The tuned preset of `algo`. `stochastic` (rainy or fickle env) selects the counts model
/// for the model-based agents and settings that average over noise.
Preset tuned_preset(Algo algo, bool stochastic = false);
/// "paper" or "tuned" by name. Throws smarttaxi::Error on anything else.
Preset make_preset(std::string_view name, Algo algo, bool stochastic = false);

/// The masks of kind `k` for a Taxi model (empty = all actions).
ActionMasks taxi_masks(const TaxiModel& model, MaskKind k);

/// Called after each episode with the record and the agent's current greedy table; return
/// false to stop training.
using ProgressFn = std::function<bool(const EpisodeRecord&, const QTable&)>;

/// Everything a training run produces.
struct TrainResult {
  Algo algo = Algo::q_learning;
  QTable q;                              ///< the agent's table (planners: Q*; shortest-path: empty)
  Policy policy;                         ///< greedy policy (lowest-index ties, exploit mask)
  std::vector<EpisodeRecord> episodes;   ///< one record per episode (learning algorithms)
  TrainSummary summary;
  double train_seconds = 0;              ///< wall time of training, callback time excluded
};

namespace detail {

template <Environment Env, class Agent>
TrainResult run_learning(Env& env, Agent& agent, Algo algo, const TrainConfig& tc, const ProgressFn& progress) {
  TrainResult r;
  r.algo = algo;
  r.episodes.reserve(static_cast<std::size_t>(std::min<std::int64_t>(tc.episodes, 1 << 20)));
  TrainOptions o;
  o.episodes = tc.episodes;
  o.max_steps = tc.max_steps;
  o.env_seed = Seed(tc.env_seed);
  o.agent_seed = tc.agent_seed;
  o.start_order = tc.start_order;
  o.start_seed = tc.env_seed;
  using Clock = std::chrono::steady_clock;
  Clock::duration in_callback{};
  const auto t0 = Clock::now();
  r.summary = train(env, agent, o, [&](const EpisodeRecord& rec) {
    r.episodes.push_back(rec);
    if (!progress) return true;
    const auto c0 = Clock::now();
    const bool go_on = progress(rec, agent.q());
    in_callback += Clock::now() - c0;
    return go_on;
  });
  r.train_seconds = std::chrono::duration<double>(Clock::now() - t0 - in_callback).count();
  r.q = agent.q();
  r.policy = agent.greedy();
  return r;
}

}  // namespace detail

/// Trains `cfg.algo` on any Environment with the given masks (empty = all actions). The
/// planners (value / policy iteration) solve `env.mdp()` with `cfg.gamma` instead of learning.
/// Throws smarttaxi::Error for shortest-path (Taxi only: use train_taxi) or a bad config.
template <Environment Env>
TrainResult train_agent(Env& env, const AgentConfig& cfg, const TrainConfig& tc, const ActionMasks& explore,
                        const ActionMasks& exploit, const ProgressFn& progress = {}) {
  cfg.validate();
  tc.validate();
  const std::uint32_t S = env.num_states();
  const std::uint32_t A = env.num_actions();
  switch (cfg.algo) {
    case Algo::sarsa: {
      SarsaAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::expected_sarsa: {
      ExpectedSarsaAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::q_learning: {
      QLearningAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::double_q: {
      DoubleQAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::dyna_q: {
      DynaQAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::prioritized_sweeping: {
      PrioritizedSweepingAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::random: {
      RandomAgent ag(S, A, cfg, explore, exploit, tc.agent_seed);
      return detail::run_learning(env, ag, cfg.algo, tc, progress);
    }
    case Algo::value_iteration:
    case Algo::policy_iteration: {
      const auto t0 = std::chrono::steady_clock::now();
      PlanningResult p;
      if (cfg.algo == Algo::value_iteration) {
        ValueIterationOptions vo;
        vo.gamma = cfg.gamma;
        vo.tolerance = cfg.tolerance;
        p = value_iteration(env.mdp(), vo);
      } else {
        PolicyIterationOptions po;
        po.gamma = cfg.gamma;
        po.tolerance = cfg.tolerance;
        p = policy_iteration(env.mdp(), po);
      }
      TrainResult r;
      r.algo = cfg.algo;
      r.q = std::move(p.q);
      r.policy = std::move(p.policy);
      r.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return r;
    }
    case Algo::shortest_path: break;
  }
  throw Error(std::string(algo_name(cfg.algo)) + " works only on the Taxi env");
}

/// Trains `cfg.algo` on a Taxi env, masks taken from `cfg.explore` / `cfg.exploit`; handles
/// shortest-path too. The one entry point for the CLI and comparisons.
TrainResult train_taxi(TaxiEnv& env, const AgentConfig& cfg, const TrainConfig& tc, const ProgressFn& progress = {});

}  // namespace smarttaxi
