/// @file world_env.hpp
/// The env of worlds too large for a table (docs/worlds.md, "WorldEnv"): a WorldSim (state, step
/// counter, time limit; transitions computed on the fly by TaxiModel::outcomes) and one
/// generator, with Gymnasium's reset stream generalised to any world: one `random()` u per
/// reset, and the start is the first start state (in increasing state order) whose running sum
/// of the start weights 1/n (sequential double additions) exceeds u, state 0 if none, as
/// Gymnasium's `categorical_sample` over its initial distribution. On a world that has a table
/// it steps exactly as TaxiEnv (same seed, same states, rewards and draws).
#pragma once

#include <cstdint>
#include <vector>

#include "smarttaxi/env.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/world_vi.hpp"

namespace smarttaxi {

/// A Taxi world simulated on the fly. Models `Environment` (environment.hpp; checked in
/// src/experiment/every_env.cpp); `mdp()` is the
/// model's table, empty on a model built without one. No fickle passenger (refused).
class WorldEnv {
 public:
  /// Throws smarttaxi::Error for a fickle model (not simulated here) or a bad time limit.
  explicit WorldEnv(TaxiModelPtr model);

  /// A new generator from `seed`, then one start (Gymnasium's `reset(seed=...)`).
  ResetResult reset(const Seed& seed) {
    rng_ = Pcg64(seed);
    has_rng_ = true;
    return start_episode();
  }
  /// The generator continues. Throws smarttaxi::Error before any seeded reset (no hidden seed).
  ResetResult reset() {
    if (!has_rng_) [[unlikely]] throw_unseeded();
    return start_episode();
  }
  /// Checked step: throws smarttaxi::Error for an action outside 0..5 or a step before reset.
  StepResult step(int action);
  /// The step without checks (0 <= a < 6, after a reset): one `random()` (skipped where the
  /// pair has one outcome, as the table env), no allocation, no virtual call.
  StepResult step_unchecked(std::uint32_t a) {
    const Outcome o = sim_.step(a, rng_);
    return {sim_.state, o.reward, o.terminated, sim_.truncated(), o.prob, model_->compute_mask(sim_.state)};
  }

  /// The start state Gymnasium's `categorical_sample` picks for the draw u (see the file comment).
  std::uint32_t start_for(double u) const;

  std::uint32_t state() const { return sim_.state; }
  int elapsed_steps() const { return sim_.elapsed; }
  std::uint32_t num_states() const { return model_->num_states(); }
  std::uint32_t num_actions() const { return kNumActions; }
  const TabularMdp& mdp() const { return model_->mdp(); }
  const TaxiModel& model() const { return *model_; }
  Pcg64& rng() { return rng_; }

 private:
  ResetResult start_episode() {
    sim_.state = start_for(rng_.random());
    sim_.elapsed = 0;
    has_reset_ = true;
    return {sim_.state, 1.0, model_->compute_mask(sim_.state)};
  }
  [[noreturn]] static void throw_unseeded();

  static constexpr std::uint64_t kChunk = 4096;  ///< starts between two stored running sums
  TaxiModelPtr model_;
  WorldSim sim_;
  Pcg64 rng_{Seed(0)};
  bool has_rng_ = false;
  bool has_reset_ = false;
  std::uint64_t starts_ = 0;
  double weight_ = 0;             ///< 1.0 / starts_, Gymnasium's normalised weight
  std::vector<double> sum_at_;    ///< running sum before start j * kChunk
};

}  // namespace smarttaxi
