/// @file table_sim.hpp
/// The one table simulator under every env (TaxiEnv, WeatherEnv, TabularEnv): the episode state
/// (current state, steps taken, time limit) over a constant TabularMdp, stepped as Gymnasium's
/// toy-text envs step (`categorical_sample` with one `random()` per step). An env owns one, with
/// its generator, and adds only what is its own (the fickle passenger, the weather draw, masks).
#pragma once

#include <cstdint>

#include "smarttaxi/mdp.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// The mutable episode state over a shared constant table. A small value type: copying it copies
/// the episode, never the table.
struct TableSim {
  const TabularMdp* mdp = nullptr;  ///< the table (owned elsewhere, outlives the simulator)
  std::uint32_t state = 0;          ///< current state
  int elapsed = 0;                  ///< steps since the episode started (TimeLimit's counter)
  int max_steps = 200;              ///< TimeLimit; 0 = no limit

  /// Starts an episode in `s` (the env drew it).
  void start(std::uint32_t s) {
    state = s;
    elapsed = 0;
  }
  /// Starts an episode in a state drawn from the table's initial distribution: one `random()`.
  std::uint32_t start_from_initial(Pcg64& rng) {
    start(mdp->initial_index.sample53(mdp->initial_cum, rng.random53()));
    return state;
  }
  /// Takes action a (< num_actions, unchecked): draws the outcome with one `random()` (skipped,
  /// the stream unchanged, where the pair has one outcome), moves to its next state and counts the
  /// step. Returns the outcome; the caller may then replace `state` (the fickle passenger).
  const Outcome& advance(std::uint32_t a, Pcg64& rng) {
    const TabularMdp& m = *mdp;
    const std::uint32_t k = state * m.num_actions + a;
    const std::uint32_t b = m.one_outcome_each ? k : m.begin[k];
    const std::uint32_t n = m.one_outcome_each ? 1U : m.begin[k + 1] - b;
    const Outcome* o = step_outcome(m.outcomes.data() + b, n, rng);
    state = o->next;
    ++elapsed;
    return *o;
  }
  /// The time limit has cut the episode (Gymnasium's `truncated`).
  bool truncated() const { return max_steps > 0 && elapsed >= max_steps; }
};

}  // namespace smarttaxi
