/// @file session.hpp
/// One training run that can stop and go on: the env (Taxi, weather or weather-blind), the
/// agent, the fare meter and running sums over the episodes, with a checkpoint of everything
/// that changes (Q-tables, every generator's state, the learnt model, counters, sums, and where
/// the run's append-only logs stood). Training N episodes, checkpointing, and resuming the rest
/// gives a Q-table bit-identical to training all at once. The session keeps no history: each
/// episode's record (and its trips) goes to the caller as the episode ends, so its memory is
/// bounded by the agent and the world, not by the episodes.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "smarttaxi/agents/masks.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/binfile.hpp"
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
  /// The greedy policy's exact mean return after this episode (as `assess_policy` gives it at the
  /// end), NaN where it was not computed (TrainingSession::track_first_optimal says where).
  double greedy_exact = std::numeric_limits<double>::quiet_NaN();
};

/// Sums over a run's episodes, in episode order: what a summary needs of the history (the same
/// additions in the same order as summing the records afterwards).
class EpisodeStats {
 public:
  /// Episodes whose returns `tail_sum` adds up.
  static constexpr std::size_t kTail = 100;
  void add(const EpisodeRecord& r);
  std::int64_t episodes() const { return episodes_; }
  /// Sum of the returns, first episode first.
  double return_sum() const { return return_sum_; }
  std::int64_t steps() const { return steps_; }
  std::int64_t successes() const { return successes_; }
  std::int64_t penalties() const { return penalties_; }
  /// Episodes in the tail: min(100, episodes).
  std::size_t tail_size() const;
  /// Sum of the last tail_size() returns, oldest first (0.0 plus each in turn).
  double tail_sum() const;

  /// Checkpoint payload.
  void save_state(ByteWriter& w) const;
  /// Reads what save_state wrote; throws smarttaxi::Error (naming `what`) unless it is sane.
  void load_state(ByteReader& r, const std::string& what);

 private:
  std::int64_t episodes_ = 0;
  double return_sum_ = 0;
  std::int64_t steps_ = 0;
  std::int64_t successes_ = 0;
  std::int64_t penalties_ = 0;
  std::array<double, kTail> tail_{};  // ring: episode e's return at e % kTail
};

/// Where one append-only log of a run stood: its length in bytes and its data rows.
struct LogMark {
  std::uint64_t bytes = 0;
  std::uint64_t rows = 0;
  /// CRC-32 of those `bytes` bytes (a resume checks the log against it); `has_crc` false for a
  /// checkpoint written before 2026-12-25, which kept none.
  std::uint32_t crc = 0;
  bool has_crc = false;
  bool operator==(const LogMark&) const = default;
};
/// Where a run's logs (metrics.csv: one row per episode, trips.csv: one per trip) stood when a
/// checkpoint was taken, so that a resume cuts them back there and appends.
struct LogPositions {
  bool kept = false;  ///< the run keeps logs (false: both marks are zero)
  LogMark metrics;
  LogMark trips;
  bool operator==(const LogPositions&) const = default;
};

/// A training run in progress.
class TrainingSession {
 public:
  /// A fresh run of `config` (validated); the agent is the learner its registry entry makes
  /// (registry.hpp). Planners and heuristics are not sessions: their registry entry's `solve`
  /// gives their policy. Throws smarttaxi::Error on a bad config.
  explicit TrainingSession(const RunConfig& config);
  ~TrainingSession();
  TrainingSession(TrainingSession&&) noexcept;
  TrainingSession& operator=(TrainingSession&&) noexcept;

  /// Trains up to `max_episodes` more episodes (never past config.train.episodes); calls
  /// `on_episode` after each (meter().episode_trips() then holds the episode's trips). Returns
  /// the number run.
  std::int64_t run(std::int64_t max_episodes, const std::function<void(const EpisodeMetrics&)>& on_episode = {});
  /// As `run`, but stops after the first episode for which `keep_going` returns false (an
  /// episode boundary: a checkpoint then resumes to the same result). Returns the number run.
  /// A callback (here or `run`'s) that throws stops it the same way, after that episode, and its
  /// exception is rethrown: the session is whole, its checkpoint and a further `run` go on from
  /// there.
  std::int64_t run_while(std::int64_t max_episodes, const std::function<bool(const EpisodeMetrics&)>& keep_going);
  /// On a deterministic env, checks after every `every`-th episode (episode index + 1 a
  /// multiple of `every`) whether the greedy policy is exactly optimal from every start, until it
  /// is; 0 = no checks (the default; stochastic envs are never checked). The check is
  /// incremental (GreedyOptimalityTracker: only the starts whose greedy path an update changed
  /// are rolled out again) with the answer of a full check. Its time is not training time. The result is kept in checkpoints, so a resumed run reports what the
  /// uninterrupted one would (call this again after `resume`).
  void track_first_optimal(int every = 1);
  /// Turns on the exact learning curve (EpisodeMetrics::greedy_exact; `train` writes it to
  /// metrics.csv): on a deterministic env with track_first_optimal after every checked episode
  /// until the first optimum (each check then rolls out every start whose greedy path changed
  /// instead of stopping at the first short one), and after that every K-th episode, K =
  /// ceil(episodes / 1000); on a stochastic env of at most 500 observations (rainy, fickle) the
  /// exact expected return by policy evaluation every ceil(episodes / 20) episodes; on the
  /// weather envs never (a policy evaluation of 1,500 states costs more than the training). Its
  /// time is not training time. Call it again after `resume`.
  void track_exact_curve();
  /// Index of the first checked episode after which the greedy policy was exactly optimal; -1 if
  /// none (yet) or not tracked.
  std::int64_t first_optimal_episode() const;
  /// Env steps up to and including that episode; -1 likewise.
  std::int64_t steps_to_optimal() const;
  /// Episodes trained so far.
  std::int64_t episodes_done() const { return stats().episodes(); }
  /// Sums over the episodes so far.
  const EpisodeStats& stats() const;
  /// All episodes are done.
  bool finished() const { return episodes_done() >= config_.train.episodes; }
  /// Wall time spent training in `run`, callbacks excluded (summed over a resumed run). The
  /// first-optimal checks are timed whenever they run; the callbacks' time is estimated from a
  /// random sample of about one episode in 32 (reading the clock after every episode would cost
  /// about as much as the training of a short episode).
  double train_seconds() const;

  /// The checkpoint file bytes (binfile kind checkpoint, env id and sizes in the header), with
  /// where the run's logs stand (`logs.kept`: their rows must be one per episode and one per
  /// trip so far). Between episodes only.
  std::string checkpoint(const LogPositions& logs = {}) const;
  /// The same bytes into `out` (its capacity reused: no allocation once it has room).
  void checkpoint_to(std::string& out, const LogPositions& logs = {}) const;
  /// Restores a session from a checkpoint of a run with the same `config`, and where its logs
  /// stood (into `logs` if given). Throws smarttaxi::Error if the file is not a checkpoint of
  /// this run (env, sizes, algorithm, config) or is damaged.
  static TrainingSession resume(const RunConfig& config, std::string_view bytes, const std::string& what,
                                LogPositions* logs = nullptr);

  const RunConfig& config() const { return config_; }
  /// The agent's table (what it acts greedily on).
  const QTable& q() const;
  /// The greedy policy (lowest-index ties, exploit mask).
  Policy greedy() const;
  /// Files the agent adds to a run folder, as (name, bytes) (Learner::files: a deep agent's network).
  std::vector<std::pair<std::string, std::string>> learner_files() const;
  /// The record of the last episode trained (all zero before the first).
  const EpisodeMetrics& last_episode() const;
  /// The fare meter (cumulative and per-weather income, the last episode's trips; it keeps no
  /// ledger: the trips go to the caller as episodes end).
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
