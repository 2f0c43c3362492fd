/// @file runner.hpp
/// The one episode loop every learning agent runs in, and the agent concept it needs (the
/// environment concept is environment.hpp's). Templates, so the env step and the agent update inline into one loop: no virtual
/// calls, no allocation per step.
#pragma once

#include <concepts>
#include <cstdint>
#include <optional>
#include <type_traits>
#include <vector>

#include "smarttaxi/agents/start_order.hpp"
#include "smarttaxi/environment.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// A learning agent as the runner drives it.
template <class A>
concept LearningAgent = requires(A& ag, std::uint32_t s, double r, bool b, std::int64_t ep, std::uint64_t seed) {
  ag.seed(seed);                                              // reseed its own generator
  ag.begin_episode(ep);                                       // schedules for episode ep
  { ag.begin(s) } -> std::convertible_to<std::uint32_t>;      // first action
  { ag.step(s, s, r, s, b, b) } -> std::convertible_to<std::uint32_t>;  // learn, next action
  ag.end_episode();
  { ag.epsilon() } -> std::convertible_to<double>;
  { ag.alpha() } -> std::convertible_to<double>;
};

/// Start `episode` of the shuffled order: cycle c = episode / n of the n `starts` is a
/// Fisher–Yates shuffle drawn from a FastRng seeded with splitmix64 of `seed` and c, so any
/// episode's start follows from (seed, episode) alone and a resumed run continues the order.
/// `cycle` (size n) caches the shuffle of `cached_cycle`; pass -1 to force a refill.
std::uint32_t shuffled_start(const std::vector<std::uint32_t>& starts, std::uint64_t seed, std::int64_t episode,
                             std::vector<std::uint32_t>& cycle, std::int64_t& cached_cycle);

/// How `train` runs.
struct TrainOptions {
  std::int64_t episodes = 1000;  ///< episodes to run
  int max_steps = 0;             ///< extra cap on steps per episode (0 = only the env's TimeLimit)
  /// Seed of the first reset; later resets continue the env's generator. nullopt = no seeded
  /// reset at all (for a resumed run).
  std::optional<Seed> env_seed = Seed(0);
  /// Reseed the agent's generator before the first episode; nullopt = keep its state.
  std::optional<std::uint64_t> agent_seed = 0;
  std::int64_t first_episode = 0;  ///< schedule index of the first episode (resumed runs)
  StartOrder start_order = StartOrder::env;  ///< where episodes start
  std::uint64_t start_seed = 0;  ///< seed of the shuffled order (StartOrder::shuffled)
};

/// What happened in one episode.
struct EpisodeRecord {
  std::int64_t episode = 0;      ///< schedule index
  std::uint32_t start = 0;       ///< start state
  double ret = 0;                ///< undiscounted return
  int steps = 0;                 ///< env steps
  int penalties = 0;             ///< number of −10 rewards (illegal pickup / dropoff)
  bool success = false;          ///< ended by termination (passenger delivered)
  bool truncated = false;        ///< ended by the time limit
  double epsilon = 0;            ///< ε used in the episode
  double alpha = 0;              ///< α used in the episode
  std::int64_t total_steps = 0;  ///< env steps since the start of this `train` call
};

/// Totals of a `train` call.
struct TrainSummary {
  std::int64_t episodes = 0;
  std::int64_t steps = 0;
  bool stopped = false;  ///< the callback asked to stop
};

/// Runs `options.episodes` episodes of `agent` on `env`. After each episode `callback(record)`
/// is called; if it returns false (a bool-returning callback), training stops.
/// Truncation (time limit or `max_steps`) is passed to the agent as `truncated`, which
/// bootstraps from the next state; only termination cuts the return (S&B §3.4, time limits
/// are not part of the task).
template <Environment Env, LearningAgent Agent, class Callback>
TrainSummary train(Env& env, Agent& agent, const TrainOptions& options, Callback&& callback) {
  TrainSummary sum;
  if (options.agent_seed) agent.seed(*options.agent_seed);
  const int cap = options.max_steps > 0 ? options.max_steps : 0x7fffffff;
  const bool shuffled = options.start_order == StartOrder::shuffled;
  constexpr bool kCanSetStart = StartSettable<Env>;
  std::vector<std::uint32_t> starts;
  std::vector<std::uint32_t> cycle;
  std::int64_t cached_cycle = -1;
  if (shuffled) {
    if constexpr (!kCanSetStart) {
      throw Error("start order 'shuffled' needs an environment that can set its start state");
    }
    starts = env.mdp().start_states();
  }
  for (std::int64_t i = 0; i < options.episodes; ++i) {
    const std::int64_t ep = options.first_episode + i;
    agent.begin_episode(ep);
    std::uint32_t s = (i == 0 && options.env_seed) ? env.reset(*options.env_seed).obs : env.reset().obs;
    if constexpr (kCanSetStart) {
      if (shuffled) s = env.set_start(shuffled_start(starts, options.start_seed, ep, cycle, cached_cycle)).obs;
    }
    std::uint32_t a = agent.begin(s);
    EpisodeRecord rec;
    rec.episode = ep;
    rec.start = s;
    rec.epsilon = agent.epsilon();
    rec.alpha = agent.alpha();
    double ret = 0;
    int steps = 0;
    int penalties = 0;
    for (;;) {
      const StepResult x = env.step_unchecked(a);
      ret += x.reward;
      penalties += x.reward == -10.0 ? 1 : 0;
      ++steps;
      const bool trunc = x.truncated || steps >= cap;
      const std::uint32_t a2 = agent.step(s, a, x.reward, x.obs, x.terminated, trunc);
      if (x.terminated || trunc) {
        rec.success = x.terminated;
        rec.truncated = trunc;
        break;
      }
      s = x.obs;
      a = a2;
    }
    agent.end_episode();
    sum.steps += steps;
    ++sum.episodes;
    rec.ret = ret;
    rec.steps = steps;
    rec.penalties = penalties;
    rec.total_steps = sum.steps;
    if constexpr (std::is_same_v<std::invoke_result_t<Callback&, const EpisodeRecord&>, bool>) {
      if (!callback(static_cast<const EpisodeRecord&>(rec))) {
        sum.stopped = true;
        break;
      }
    } else {
      callback(static_cast<const EpisodeRecord&>(rec));
    }
  }
  return sum;
}

/// `train` without a callback.
template <Environment Env, LearningAgent Agent>
TrainSummary train(Env& env, Agent& agent, const TrainOptions& options) {
  return train(env, agent, options, [](const EpisodeRecord&) {});
}

}  // namespace smarttaxi
