/// @file run_folder.hpp
/// What a training run leaves behind, in its folder: the resolved config (config.toml), the
/// per-episode metrics (metrics.csv), a summary (summary.json), the Q-table (q_table.csv, its
/// argmax-safe view, and q_table.bin, the real values), the greedy policy (policy.csv), the trip
/// ledger (trips.csv), plots (learning_curve.png, steps.png, income.png) and the latest
/// checkpoint (checkpoint.bin). Every file is written whole or not at all.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "smarttaxi/assess.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi {

/// Facts about a run that are not in its config.
struct RunMeta {
  std::string name;          ///< the run's name (its folder's name)
  std::string command_line;  ///< how it was started
  std::string started_at;    ///< ISO 8601 UTC
  std::string finished_at;
};

/// The figures of a finished run, as the summary table and summary.json show them.
struct RunSummary {
  std::int64_t episodes = 0;
  std::int64_t total_steps = 0;
  double mean_return = 0;
  double last100_mean_return = 0;
  double mean_steps = 0;
  std::int64_t penalties = 0;
  double success_rate = 0;
  Assessment exact;
  IncomeTotals income;
  PerWeather<IncomeTotals> income_by_weather{};
  double train_seconds = 0;
  /// Episodes until the greedy policy was first exactly optimal (-1 if not recorded / never).
  std::int64_t first_optimal_episode = -1;
  /// Env steps until then (-1 if not recorded / never).
  std::int64_t steps_to_optimal = -1;
};

/// Computes the summary of a session (its assessment included; the first optimal episode and its
/// steps as the session tracked them, see TrainingSession::track_first_optimal).
RunSummary summarize(const TrainingSession& session);

/// The version string of this build ("smart-taxi 0.1.0").
std::string tool_version();

/// summary.json's text.
std::string summary_json(const RunConfig& config, const RunMeta& meta, const RunSummary& s);
/// summary.json's "exact_evaluation" object without its sampled_* keys, as compact JSON text
/// (`eval --json` shows the same object).
std::string exact_evaluation_json(const Assessment& a);
/// summary.json's "income" object (the totals; per weather on a weather env), as compact JSON
/// text (`eval --json` shows the same object).
std::string income_json(const RunConfig& config, const RunSummary& s);
/// metrics.csv's text: episode,return,steps,penalties,success,truncated,epsilon,alpha,fare,income,weather
std::string metrics_csv(const std::vector<EpisodeMetrics>& episodes);
/// trips.csv's text (the fare meter's ledger).
std::string trips_csv(const FareMeter& meter);
/// q_table.csv's text: the session's exploit_view (actions outside the exploit mask are -inf),
/// so that the lowest-index argmax of each row is the session's greedy policy.
std::string q_table_csv(const TrainingSession& session);
/// policy.csv's text: header `s,action`, one row per observation, the greedy action.
std::string policy_csv(const Policy& policy);

/// Writes every output file of a finished session into `dir` (which must exist). With `plots`
/// false the PNG plots are skipped (sweeps of many runs).
void write_run_outputs(const std::filesystem::path& dir, const TrainingSession& session, const RunMeta& meta,
                       const RunSummary& summary, bool plots = true);

/// Writes the learning curve, steps and income plots of `episodes` into `dir`.
void write_run_plots(const std::filesystem::path& dir, const std::string& title, const std::vector<EpisodeMetrics>& episodes);

/// The store rows of a session (episodes and trips).
std::vector<EpisodeRow> episode_rows(const TrainingSession& session);
std::vector<TripRow> trip_rows(const TrainingSession& session);

}  // namespace smarttaxi
