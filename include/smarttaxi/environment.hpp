/// @file environment.hpp
/// The env interface (a concept) and the plain tabular env. Every env here is a small mutable
/// episode state (a TableSim and a generator) over a constant model: TaxiEnv (env.hpp),
/// WeatherEnv and WeatherBlindEnv (weather.hpp), TabularEnv (any TabularMdp, below). Observation
/// encoders for function approximation are in encoders.hpp.
#pragma once

#include <concepts>
#include <cstdint>

#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/table_sim.hpp"

namespace smarttaxi {

/// The one env interface that the runner, the agents, the meter and the planners see: discrete
/// observations and actions, Gymnasium's reset/step, and the constant table the dynamics come
/// from (for exact evaluation and planning). TaxiEnv, WeatherEnv, WeatherBlindEnv, TabularEnv
/// and Metered<any of them> model it (static_asserts in environment.cpp). Templates, not virtual
/// calls: the step inlines into the loop that drives it.
template <class E>
concept Environment = requires(E& e, const E& ce, const Seed& seed, std::uint32_t a) {
  { e.reset(seed).obs } -> std::convertible_to<std::uint32_t>;
  { e.reset().obs } -> std::convertible_to<std::uint32_t>;
  { e.step_unchecked(a) } -> std::same_as<StepResult>;
  { ce.num_states() } -> std::convertible_to<std::uint32_t>;
  { ce.num_actions() } -> std::convertible_to<std::uint32_t>;
  { ce.mdp() } -> std::convertible_to<const TabularMdp&>;
};

/// An Environment whose episode can be moved to any start state right after reset (TaxiEnv,
/// TabularEnv): what the shuffled start order needs.
template <class E>
concept StartSettable = Environment<E> && requires(E& e, std::uint32_t s) {
  { e.set_start(s).obs } -> std::convertible_to<std::uint32_t>;
};

/// Simulates any TabularMdp with a NumPy-exact generator (one `random()` per reset and per
/// step, as Gymnasium's toy-text envs) and a time limit. For hand-made MDPs and generic use.
class TabularEnv {
 public:
  /// `mdp` must outlive the env. `max_episode_steps` 0 = no limit.
  explicit TabularEnv(const TabularMdp& mdp, int max_episode_steps = 200)
      : sim_{&mdp, 0, 0, max_episode_steps} {}

  /// New generator from `seed`, then a start state from the initial distribution.
  ResetResult reset(const Seed& seed) {
    rng_ = Pcg64(seed);
    return reset();
  }
  /// Start state from the initial distribution; the generator continues.
  ResetResult reset() { return {sim_.start_from_initial(rng_), 1.0, all_mask()}; }
  /// Moves the episode just reset to state s (s < num_states()).
  ResetResult set_start(std::uint32_t s) {
    SMARTTAXI_CHECK(s < sim_.mdp->num_states);
    sim_.state = s;
    return {s, 1.0, all_mask()};
  }
  /// One step; the caller guarantees a < num_actions().
  StepResult step_unchecked(std::uint32_t a) {
    const Outcome& o = sim_.advance(a, rng_);
    return {sim_.state, o.reward, o.terminated, sim_.truncated(), o.prob, all_mask()};
  }
  /// The table the runner may step on directly (runner.hpp's DirectEnv), if deterministic.
  const TabularMdp* direct_table() const { return sim_.mdp->one_outcome_each ? sim_.mdp : nullptr; }
  /// The time limit (0 = none).
  int time_limit() const { return sim_.max_steps; }
  /// After n steps on the table directly, ending in s: the state, elapsed steps and draws.
  void took_direct_steps(std::uint32_t s, std::uint32_t, int n) {
    sim_.state = s;
    sim_.elapsed += n;
    rng_.skip(static_cast<std::uint64_t>(n));
  }
  std::uint32_t state() const { return sim_.state; }
  int elapsed_steps() const { return sim_.elapsed; }
  std::uint32_t num_states() const { return sim_.mdp->num_states; }
  std::uint32_t num_actions() const { return sim_.mdp->num_actions; }
  const TabularMdp& mdp() const { return *sim_.mdp; }

 private:
  std::uint8_t all_mask() const { return static_cast<std::uint8_t>((1U << sim_.mdp->num_actions) - 1U); }
  TableSim sim_;
  Pcg64 rng_{Seed(0)};
};

}  // namespace smarttaxi
