/// @file env.hpp
/// The Taxi simulator: Gymnasium's `gymnasium.make("Taxi-v3")` (TimeLimit → OrderEnforcing →
/// TaxiEnv), step for step and seed for seed. The dynamics come from the constant TaxiModel;
/// the env holds only the small mutable episode state and its NumPy-exact generator.
#pragma once

#include <cstdint>
#include <optional>

#include "smarttaxi/binfile.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/table_sim.hpp"
#include "smarttaxi/taxi.hpp"

namespace smarttaxi {

/// What `step` returns (Gymnasium's 5-tuple; info = prob and action_mask).
struct StepResult {
  std::uint32_t obs = 0;
  double reward = 0;
  bool terminated = false;
  bool truncated = false;
  double prob = 1.0;            ///< info["prob"]: probability of the drawn table entry
  std::uint8_t action_mask = 0;  ///< info["action_mask"], bit a = action a
};

/// What `reset` returns.
struct ResetResult {
  std::uint32_t obs = 0;
  double prob = 1.0;
  std::uint8_t action_mask = 0;
};

/// The Taxi environment with its time limit. Cheap to copy; shares the model.
class TaxiEnv {
 public:
  explicit TaxiEnv(const TaxiConfig& config = {});
  explicit TaxiEnv(TaxiModelPtr model);

  /// `reset(seed=seed)`: a new generator from the seed, then one episode start.
  ResetResult reset(const Seed& seed);
  /// `reset()`: the generator continues. Before any seeded reset the generator is seeded from
  /// OS entropy (as Gymnasium does); pass a seed for reproducible runs.
  ResetResult reset() {
    if (!has_rng_) [[unlikely]] seed_from_entropy();
    return start_episode();
  }

  /// `step(action)`. Throws smarttaxi::Error for an action outside 0..5 or a step before reset.
  StepResult step(int action) {
    if (static_cast<unsigned>(action) >= kNumActions) [[unlikely]] throw_bad_action(action);
    if (!has_reset_) [[unlikely]] throw_reset_needed();
    return step_unchecked(static_cast<std::uint32_t>(action));
  }

  /// `step` without the argument checks (the caller guarantees 0 <= a < 6 and a prior reset).
  StepResult step_unchecked(std::uint32_t a) {
    const std::uint32_t before = sim_.state;
    const Outcome& o = sim_.advance(a, rng_);
    if (fickle_step_) [[unlikely]] sim_.state = apply_fickle(before, sim_.state);
    last_action_ = static_cast<int>(a);
    return {sim_.state, o.reward, o.terminated, sim_.truncated(), o.prob, model_->action_mask(sim_.state)};
  }

  /// The table the runner may step on directly this episode (runner.hpp's DirectEnv): the
  /// deterministic table while no fickle change is pending, else nullptr.
  const TabularMdp* direct_table() const {
    return sim_.mdp->one_outcome_each && !fickle_step_ ? sim_.mdp : nullptr;
  }
  /// The TimeLimit (0 = none).
  int time_limit() const { return sim_.max_steps; }
  /// After n steps taken on the table directly, ending in s after action a: what the n steps
  /// would have left (state, last action, elapsed steps, n generator draws skipped).
  void took_direct_steps(std::uint32_t s, std::uint32_t a, int n) {
    sim_.state = s;
    sim_.elapsed += n;
    rng_.skip(static_cast<std::uint64_t>(n));
    last_action_ = static_cast<int>(a);
  }

  /// Sets the current state to s (Gymnasium's `env.unwrapped.s = s`); meant right after
  /// `reset()`, to start the episode elsewhere. Only the state changes: the generator, the step
  /// counter and a pending fickle change stay as they are. Throws smarttaxi::Error for a state
  /// outside the model or before any reset.
  ResetResult set_start(std::uint32_t s);

  /// Current state (Gymnasium's `env.unwrapped.s`).
  std::uint32_t state() const { return sim_.state; }
  /// Last action, or -1 after reset (Gymnasium's `lastaction = None`).
  int last_action() const { return last_action_; }
  /// Steps since the last reset (TimeLimit's counter).
  int elapsed_steps() const { return sim_.elapsed; }
  bool has_reset() const { return has_reset_; }
  /// Fickle destination change still pending this episode.
  bool fickle_pending() const { return fickle_step_; }

  const TaxiModel& model() const { return *model_; }
  const TaxiModelPtr& model_ptr() const { return model_; }
  const TabularMdp& mdp() const { return *sim_.mdp; }
  std::uint32_t num_states() const { return sim_.mdp->num_states; }
  std::uint32_t num_actions() const { return kNumActions; }

  /// The env's generator (for checkpoints and tests).
  Pcg64& rng() { return rng_; }
  const Pcg64& rng() const { return rng_; }
  /// Gymnasium's np_random before any reset: an env without a generator yet seeds it from OS
  /// entropy on first use (it was Pcg64's default, the same numbers in every process).
  void ensure_generator() {
    if (!has_rng_) seed_from_entropy();
  }
  /// The generator was set from outside (Python's np_random = ...): reset() without a seed
  /// continues it instead of seeding from entropy.
  void adopt_generator() { has_rng_ = true; }

  /// Everything that changes, for checkpoints.
  struct Snapshot {
    Pcg64::State rng;
    std::uint32_t state = 0;
    int last_action = -1;
    int elapsed = 0;
    bool fickle_step = false;
    bool has_reset = false;
    bool has_rng = false;
  };
  Snapshot snapshot() const;
  /// Restores a snapshot. Throws smarttaxi::Error if it names a state outside the model.
  void restore(const Snapshot& s);
  /// Appends the snapshot to a checkpoint payload.
  void save_state(ByteWriter& w) const;
  /// Reads what save_state wrote. Throws smarttaxi::Error on a damaged payload.
  void load_state(ByteReader& r);

 private:
  /// A new episode: the start state, then (fickle) whether the destination will change.
  ResetResult start_episode() {
    sim_.start_from_initial(rng_);
    last_action_ = -1;
    fickle_step_ = fickle_ && rng_.random() < fickle_threshold_;
    has_reset_ = true;
    return {sim_.state, 1.0, model_->action_mask(sim_.state)};
  }
  void seed_from_entropy();
  /// The fickle passenger's destination change on the step from `before` to `next`.
  std::uint32_t apply_fickle(std::uint32_t before, std::uint32_t next);
  [[noreturn]] static void throw_bad_action(int action);
  [[noreturn]] static void throw_reset_needed();

  TaxiModelPtr model_;
  TableSim sim_;
  Pcg64 rng_;
  int last_action_ = -1;
  double fickle_threshold_ = 0.3;
  bool fickle_ = false;
  bool fickle_step_ = false;
  bool has_reset_ = false;
  bool has_rng_ = false;
};

}  // namespace smarttaxi
