/// @file replay.hpp
/// The DQN agents' replay memory (torch-free, so it is tested and built without libtorch): a ring
/// of n-step transitions, uniform or prioritized sampling (Schaul et al. 2016, proportional
/// variant over a sum tree).
///
/// Episode bookkeeping lives here, written once: each env (index `env`) has its own window of
/// the last n steps. A transition's n-step return never reaches past the end of its episode: at
/// termination the window is flushed as terminal transitions (no bootstrap), at truncation (the
/// time limit or a step cap: not a state of the task, S&B §3.4) as bootstrapping ones whose next
/// observation is the last one of the episode, never the observation after a reset. So no
/// transition mixes two episodes, whatever the envs' reset or autoreset order.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "smarttaxi/binfile.hpp"
#include "smarttaxi/rng.hpp"

namespace smarttaxi {

/// How the replay memory stores and samples.
struct ReplayOptions {
  std::uint32_t capacity = 100'000;  ///< transitions kept (the oldest is overwritten)
  std::uint32_t n_step = 1;          ///< steps per return, in [1, 64]
  double gamma = 0.99;               ///< discount of the n-step return
  std::uint32_t num_envs = 1;        ///< envs whose steps it receives (one window each)
  bool prioritized = false;          ///< proportional prioritized replay, else uniform
  double priority_alpha = 0.6;       ///< p_i = (|δ_i| + eps)^alpha
  double priority_beta = 0.4;        ///< importance weight (N P(i))^-beta, normalized by the batch's max
  double priority_eps = 1e-3;        ///< keeps every priority above zero
};

/// A sampled batch: rows into the memory and their importance weights (1 when uniform).
struct ReplayBatch {
  std::vector<std::uint32_t> rows;
  std::vector<float> weights;
};

/// The replay memory.
class NStepReplay {
 public:
  /// Throws smarttaxi::Error on a capacity of 0, n_step outside [1, 64], num_envs of 0 or
  /// priority exponents outside [0, 1].
  explicit NStepReplay(const ReplayOptions& options);

  /// Receives one env step of env `env`: from observation s with action a, reward r, to s2.
  /// Completes (and stores) the transitions this step finishes; at the end of an episode
  /// (terminated or truncated) all of its pending ones.
  void add(std::uint32_t env, std::uint32_t s, std::uint32_t a, double r, std::uint32_t s2, bool terminated,
           bool truncated);

  /// The discount from now on (a schedule's): the bootstrap factors of every stored transition
  /// and the returns of those stored after. A stored return keeps the discount it was summed
  /// with (over n - 1 steps at most: the difference is below (n - 1) * |change| * max |r|).
  void set_gamma(double gamma);

  /// Stored transitions (at most capacity).
  std::uint32_t size() const { return size_; }
  /// Transitions stored so far (also those overwritten since).
  std::uint64_t added() const { return added_; }
  const ReplayOptions& options() const { return o_; }

  /// A stored transition's fields (row < size()).
  std::uint32_t obs(std::uint32_t row) const { return obs_[row]; }
  std::uint32_t action(std::uint32_t row) const { return action_[row]; }
  /// The discounted sum of its (up to n) rewards.
  float ret(std::uint32_t row) const { return ret_[row]; }
  /// The observation it bootstraps from: n steps on, or the episode's last one.
  std::uint32_t next(std::uint32_t row) const { return next_[row]; }
  /// Rewards summed (n, fewer at the end of an episode).
  std::uint32_t steps(std::uint32_t row) const { return steps_[row]; }
  /// The episode ended by termination within it: the target is the return alone.
  bool terminated(std::uint32_t row) const { return flags_[row] & kTerminated; }
  /// The episode was cut by the time limit at its end: the target still bootstraps.
  bool truncated(std::uint32_t row) const { return flags_[row] & kTruncated; }
  /// The bootstrap factor gamma^steps, or 0 for a terminal transition.
  float discount(std::uint32_t row) const { return terminated(row) ? 0.0f : static_cast<float>(discount_[steps_[row]]); }

  /// Draws `n` rows (size() > 0) into `out`: uniform with replacement, or prioritized
  /// (stratified: one draw in each of n equal slices of the priority mass).
  void sample(std::uint32_t n, FastRng& rng, ReplayBatch& out) const;
  /// Prioritized: sets the priorities of `rows` from their TD errors.
  void update_priorities(std::span<const std::uint32_t> rows, std::span<const float> td_errors);

  /// Every stored byte (transitions, windows, priorities).
  void save_state(ByteWriter& w) const;
  /// Reads what save_state wrote; throws smarttaxi::Error on damage or other options: a stored
  /// or pending step with an observation >= `num_observations` or an action >= `num_actions`, a
  /// step count or flag out of range, a value that is not finite, or (prioritized) a sum tree
  /// whose filled rows are not all positive, whose empty rows are not zero, or whose inner sums
  /// do not add up (to a relative 1e-6 of the total, the drift of its incremental updates).
  void load_state(ByteReader& r, std::uint32_t num_observations, std::uint32_t num_actions);

 private:
  static constexpr std::uint8_t kTerminated = 1, kTruncated = 2;
  struct Pending {
    std::uint32_t s;
    std::uint32_t a;
    double r;
  };
  void store(std::uint32_t s, std::uint32_t a, double ret, std::uint32_t next, std::uint32_t steps, std::uint8_t flags);
  void flush_oldest(std::uint32_t env, std::uint32_t next, std::uint8_t flags);
  void set_priority(std::uint32_t row, double p);

  ReplayOptions o_;
  std::vector<double> discount_;  // gamma^k, k = 0..n
  // The ring, a column per field.
  std::vector<std::uint32_t> obs_, next_;
  std::vector<float> ret_;
  std::vector<std::uint8_t> action_, steps_, flags_;
  std::uint32_t size_ = 0, head_ = 0;
  std::uint64_t added_ = 0;
  // Per env: the window of steps whose returns are not complete yet (oldest first, a ring).
  std::vector<std::vector<Pending>> window_;
  std::vector<std::uint32_t> window_start_, window_len_;
  // Prioritized: a sum tree over the rows (leaves at tree_leaves_ + row).
  std::uint32_t tree_leaves_ = 0;
  std::vector<double> tree_;
  double max_priority_ = 1.0;
};

}  // namespace smarttaxi
