/// @file session.hpp
/// One training run that can stop and go on: the env (Taxi, weather or weather-blind), the
/// agent, the fare meter and the per-episode records, with a checkpoint of everything that
/// changes (Q-tables, every generator's state, the learnt model, counters, metrics). Training N
/// episodes, checkpointing, and resuming the rest gives a Q-table bit-identical to training all
/// at once.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/agents/runner.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/ledger.hpp"
#include "smarttaxi/run_config.hpp"

namespace smarttaxi {

/// One episode's record with its money.
struct EpisodeMetrics {
  EpisodeRecord rec;
  Cents fare = 0;   ///< fares charged in the episode
  Cents cost = 0;   ///< operating cost of the episode
  int weather = -1; ///< weather at the episode's start (0..2), -1 without weather
};

/// A training run in progress.
class TrainingSession {
 public:
  /// A fresh run of `config` (validated). Planners and shortest-path are not sessions: use
  /// train_taxi / solve for those. Throws smarttaxi::Error on a bad config.
  explicit TrainingSession(const RunConfig& config);
  ~TrainingSession();
  TrainingSession(TrainingSession&&) noexcept;
  TrainingSession& operator=(TrainingSession&&) noexcept;

  /// Trains up to `max_episodes` more episodes (never past config.train.episodes); calls
  /// `on_episode` after each. Returns the number run.
  std::int64_t run(std::int64_t max_episodes, const std::function<void(const EpisodeMetrics&)>& on_episode = {});
  /// As `run`, but stops after the first episode for which `keep_going` returns false (an
  /// episode boundary: a checkpoint then resumes to the same result). Returns the number run.
  std::int64_t run_while(std::int64_t max_episodes, const std::function<bool(const EpisodeMetrics&)>& keep_going);
  /// On a deterministic env, checks after every `every`-th episode (episode index + 1 a
  /// multiple of `every`) whether the greedy policy is exactly optimal from every start, until it
  /// is; 0 = no checks (the default; stochastic envs are never checked). The check's time is not
  /// training time. The result is kept in checkpoints, so a resumed run reports what the
  /// uninterrupted one would (call this again after `resume`).
  void track_first_optimal(int every = 1);
  /// Index of the first checked episode after which the greedy policy was exactly optimal; -1 if
  /// none (yet) or not tracked.
  std::int64_t first_optimal_episode() const;
  /// Env steps up to and including that episode; -1 likewise.
  std::int64_t steps_to_optimal() const;
  /// Episodes trained so far.
  std::int64_t episodes_done() const;
  /// All episodes are done.
  bool finished() const { return episodes_done() >= config_.train.episodes; }
  /// Wall time spent training in `run`, callbacks excluded (summed over a resumed run).
  double train_seconds() const;

  /// The checkpoint file bytes (binfile kind checkpoint, env id and sizes in the header).
  std::string checkpoint() const;
  /// Restores a session from a checkpoint of a run with the same `config`. Throws
  /// smarttaxi::Error if the file is not a checkpoint of this run (env, sizes, algorithm,
  /// config) or is damaged.
  static TrainingSession resume(const RunConfig& config, std::string_view bytes, const std::string& what);

  const RunConfig& config() const { return config_; }
  /// The agent's table (what it acts greedily on).
  const QTable& q() const;
  /// The greedy policy (lowest-index ties, exploit mask).
  Policy greedy() const;
  /// Per-episode records, in order.
  const std::vector<EpisodeMetrics>& episodes() const;
  /// The fare meter (ledger, cumulative and per-weather income).
  const FareMeter& meter() const;
  /// The masks the agent explores and exploits with, one per observation (empty = all actions):
  /// `env_masks` of the env for the config's mask kinds (weather_masks.hpp). q_table.csv is
  /// `exploit_view(q(), exploit_masks())`.
  const ActionMasks& explore_masks() const;
  const ActionMasks& exploit_masks() const;
  /// The env's table (for exact evaluation of the greedy policy).
  const TabularMdp& mdp() const;
  /// Number of observations the agent sees (500 or 1,500).
  std::uint32_t num_states() const;

 private:
  struct Impl;
  explicit TrainingSession(std::unique_ptr<Impl> impl);
  RunConfig config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace smarttaxi
