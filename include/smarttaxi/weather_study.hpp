/// @file weather_study.hpp
/// What the weather observation is worth (`smart-taxi bench weather`): the exact optimum of the
/// weather MDP, a weather-aware and a weather-blind agent trained the same way (through
/// TrainingSession), each policy's exact expected return and income by weather, the best blind
/// policy a local search finds, and a sampled check through the fare meter.
/// See docs/fares-and-weather.md, "Benchmark".
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "smarttaxi/agents/config.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/fare.hpp"
#include "smarttaxi/mdp.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi {

/// Exact figures of one policy on the weather MDP over a horizon (the TimeLimit).
struct PolicyFigures {
  double ret = 0;     ///< expected return (the table's reward)
  double income = 0;  ///< expected metered net income per episode, dollars
  double trips = 0;   ///< expected completed trips (terminations) per episode
  double steps = 0;   ///< expected steps per episode
  PerWeather<double> ret_by_weather{};   ///< expected return of episodes starting in that weather
  PerWeather<double> income_per_trip{};  ///< expected income / expected trips, by starting weather
  /// Net per 100 steps (the "hourly" rate): expected income / expected steps × 100.
  double net_per_100_steps() const { return steps > 0 ? 100.0 * income / steps : 0.0; }
};

/// The table with `m`'s outcomes, reward 1 on terminations and 0 elsewhere: its value is the
/// expected number of completed trips.
TabularMdp trips_table(const TabularMdp& m);
/// The table with `m`'s outcomes, reward 1 on every outcome: its value is the expected number of
/// steps.
TabularMdp steps_table(const TabularMdp& m);

/// Exact evaluation of policies on one weather model over `horizon` steps (policy evaluation of the
/// model's table, its metered table and the two counting tables).
class WeatherEvaluator {
 public:
  /// Keeps a reference to `model` (which must outlive the evaluator). Throws smarttaxi::Error if
  /// horizon < 1.
  WeatherEvaluator(const WeatherModel& model, int horizon);
  /// The figures of `policy` (one action per weather state, 1,500; a blind policy through
  /// `lift_blind_policy`). By starting weather: the start distribution of that weather, or the
  /// base one for a weather the episode never starts in (e.g. with a fixed weather).
  PolicyFigures evaluate(const Policy& policy) const;
  int horizon() const { return horizon_; }

 private:
  const WeatherModel& model_;
  int horizon_;
  TabularMdp trips_;
  TabularMdp steps_;
};

/// A policy run through the fare meter and trip ledger.
struct SampledIncome {
  std::int64_t episodes = 0;
  double income_per_trip = 0;       ///< net income per completed trip, dollars
  double income_per_episode = 0;    ///< mean net income per episode, dollars
  double income_per_episode_se = 0; ///< its standard error (sample sd / sqrt(episodes))
  double trips_per_episode = 0;
  double steps_per_episode = 0;
  double net_per_100_steps = 0;     ///< dollars
  PerWeather<double> fare_per_trip{};  ///< by drop-off weather, dollars
  PerWeather<long long> trips{};       ///< by drop-off weather
};

/// Runs `policy` (1,500 actions) for `episodes` episodes on a WeatherEnv of `model` (first reset
/// seeded with `seed`, then continuing) through a FareMeter. A blind policy lifted by
/// `lift_blind_policy` gives exactly the figures of the blind env (same env, same draws).
SampledIncome sample_income(const WeatherModelPtr& model, const Policy& policy, std::int64_t episodes, std::uint64_t seed);

/// The best weather-blind policy a local search finds (a reference, not a learner).
struct BlindSearch {
  Policy policy;  ///< 500 actions
  double ret = 0; ///< exact expected return of the lifted policy over the horizon
  int rounds = 0; ///< improving rounds
};

/// Policy iteration restricted to blind policies: each round evaluates the lifted policy exactly
/// (`horizon` steps), weights Q^π of the three weather copies of a taxi state by how often π
/// visits them in the first `horizon` steps, and takes the best action per taxi state (ties keep
/// the current action). Aliasing makes it a local search, so it stops at the first round that does
/// not improve (or after `max_rounds`) and returns the best policy seen, never worse than `start`.
/// A lower bound on the best blind policy, not a proof of optimality.
BlindSearch search_blind_policy(const WeatherModel& model, Policy start, int horizon, int max_rounds = 100);

/// The median (mean of the two middle values for an even count). `v` must not be empty.
double median(std::vector<double> v);
/// The index of the lower median element of `v` (the ((n − 1) / 2)-th smallest; stable ties).
std::size_t median_index(const std::vector<double>& v);

/// Settings of the study.
struct WeatherStudyConfig {
  /// The env; its `max_episode_steps` (>= 1) is the TimeLimit and the exact evaluation horizon;
  /// its `tariff` and `reward` are the runs' too.
  WeatherConfig weather;
  /// The agent and budget of both views (the seeds are set per run: `study_run_config`).
  AgentConfig agent;
  TrainConfig train;
  int seeds = 5;                        ///< runs per view, seeds 0..seeds-1
  std::int64_t sample_episodes = 20000; ///< episodes of the sampled meter check (0 = skip)
  std::uint64_t sample_seed = 7;
  int threads = 0;                      ///< worker threads for the runs (0 = one per core)
  /// Throws smarttaxi::Error on a bad value (seeds < 1, horizon < 1, threads < 0, bad env or agent).
  void validate() const;
};

/// The run of seed `seed` in view `view` (weather or weather-blind): env seed `seed`, agent seed
/// 1000 + `seed`, preset "custom", no checkpoints.
RunConfig study_run_config(const WeatherStudyConfig& config, EnvKind view, int seed);

/// One trained agent of the study.
struct StudyRun {
  Policy policy;         ///< greedy policy over its observations (1,500 aware, 500 blind)
  PolicyFigures exact;   ///< of the policy (blind: lifted) on the 1,500-state table
  double train_seconds = 0;
  std::int64_t steps = 0;  ///< env steps of training
};

/// Everything the study finds.
struct WeatherStudy {
  WeatherModelPtr model;
  double v_star = 0;      ///< value iteration, infinite horizon, mean over the start distribution
  Policy optimal_policy;  ///< value iteration's (1,500)
  PolicyFigures optimum;
  std::vector<StudyRun> aware, blind;  ///< one per seed
  std::size_t aware_median = 0, blind_median = 0;  ///< seed of each view's median return
  BlindSearch best_blind;  ///< from the best learnt blind policy and each weather's optimal slice
  PolicyFigures best_blind_exact;
  bool sampled = false;
  SampledIncome sampled_optimal, sampled_aware, sampled_blind;  ///< median seeds
  double wall_seconds = 0;

  /// Exact returns of the runs of a view, by seed.
  std::vector<double> returns(EnvKind view) const;
  /// Exact incomes per episode of the runs of a view, by seed.
  std::vector<double> incomes(EnvKind view) const;
  /// Aware runs at >= `fraction` of the optimum.
  int aware_at(double fraction) const;
};

/// Runs the study (the (seed, view) runs on worker threads; the figures do not depend on their
/// number). Throws smarttaxi::Error on a bad config or a failed run.
WeatherStudy run_weather_study(const WeatherStudyConfig& config);

}  // namespace smarttaxi
