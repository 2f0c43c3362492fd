// Shared pieces of the smart-taxi command-line tool: each subcommand lives in its own file and
// registers itself through one of the add_* functions below.
#pragma once

#include <CLI/CLI.hpp>

#include <optional>
#include <string>
#include <vector>

#include "smarttaxi/fare.hpp"
#include "smarttaxi/taxi.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi::cli {

/// Environment flags shared by every command that builds a Taxi env.
struct EnvFlags {
  std::string version = "v3";
  bool rainy = false;
  bool fickle = false;
  double rainy_probability = 0.8;
  double fickle_probability = 0.3;
  int max_steps = 200;
  bool rainy_probability_set = false;
  bool fickle_probability_set = false;
  std::string map = "taxi5x5";  ///< --map (the field table's), one passenger

  /// Adds --version, --rainy, --fickle, --rainy-probability, --fickle-probability, --map and (if
  /// `with_time_limit`) --max-steps to `cmd`.
  void add_to(CLI::App& cmd, bool with_fickle = true, bool with_time_limit = true);
  /// The validated config. Throws smarttaxi::Error on a bad combination.
  TaxiConfig config() const;
  /// The model of `config()` on --map with one passenger. Throws smarttaxi::Error with one line.
  TaxiModelPtr model() const { return make_taxi_model(config(), resolve_map_spec(map), 1); }
};

void add_rollout(CLI::App& app);
void add_render(CLI::App& app);
void add_table(CLI::App& app);
/// Adds the `bench` subcommand (with its `learning` sub-subcommand) and returns it, so other
/// benchmarks can add their own sub-subcommands.
CLI::App* add_bench(CLI::App& app);

/// Fare, weather and reward flags (apps/fare_flags.cpp): --weather, --weather-fixed,
/// --weather-change, --reward, --config FILE ([fare] and [weather] TOML tables) and the tariff
/// flags. Flags override the file; the file overrides the defaults.
struct BusinessFlags {
  bool weather = false;
  std::string weather_fixed;
  std::string weather_change;
  std::string reward = "gym";
  std::string config_file;
  std::optional<double> flag_drop, per_cell, per_idle_step, tip_share, cost_per_move, illegal_fine;
  std::optional<double> surcharge_rainy, surcharge_snowy;
  bool reward_set = false;

  /// Adds --weather, --weather-fixed, --weather-change, --reward and --config.
  void add_env_options(CLI::App& cmd);
  /// Adds --config (if not added yet) and the tariff flags.
  void add_tariff_options(CLI::App& cmd);
  /// True if any of these options was given (the base commands' output is then extended).
  bool active() const {
    return weather || !weather_fixed.empty() || !weather_change.empty() || reward_set || !config_file.empty() ||
           tariff_flag_given();
  }
  /// True if a tariff flag (--flag-drop, ...) was given.
  bool tariff_flag_given() const {
    return flag_drop || per_cell || per_idle_step || tip_share || cost_per_move || illegal_fine || surcharge_rainy ||
           surcharge_snowy;
  }
  /// The tariff: defaults, then the config file, then the flags. Validated.
  Tariff tariff() const;
  /// The weather config (tariff and reward mode included), time limit `max_steps`. Validated.
  WeatherConfig weather_config(int max_steps) const;
  /// The reward mode.
  RewardMode reward_mode() const { return parse_reward_mode(reward); }

 private:
  bool config_added_ = false;
};

/// `rollout` with --weather and/or --reward income (apps/fare_flags.cpp).
void run_business_rollout(const EnvFlags& env, const BusinessFlags& biz);
/// `table` with --weather and/or --reward income (apps/fare_flags.cpp).
void run_business_table(const EnvFlags& env, const BusinessFlags& biz);
/// Writes `m` to standard output as `table` prints it: s,a,prob,next_s,reward,terminated, one row
/// per entry of Gymnasium's P[s][a] list, in its order (apps/cmd_env.cpp).
void print_transition_table(const TabularMdp& m);
/// The `fare` subcommand (apps/cmd_fare.cpp).
void add_fare(CLI::App& app);
/// `bench weather` (apps/cmd_bench_weather.cpp), added to the `bench` subcommand.
void add_bench_weather(CLI::App& bench);
/// `bench worlds` (apps/cmd_bench_worlds.cpp), added to the `bench` subcommand.
void add_bench_worlds(CLI::App& bench);
/// A world of a bench list: a map (as --map takes it) and its passengers.
struct WorldSpec {
  std::string map;
  int passengers = 1;
};
/// "MAP/K,MAP/K,..." (apps/cmd_bench_worlds.cpp). Throws smarttaxi::Error with one line.
std::vector<WorldSpec> parse_world_list(const std::string& text);
/// `bench deep` (apps/cmd_bench_deep.cpp), added to the `bench` subcommand.
void add_bench_deep(CLI::App& bench);
/// `train` (apps/cmd_train.cpp).
void add_train(CLI::App& app);
/// `compare` (apps/cmd_compare.cpp).
void add_compare(CLI::App& app);
/// `sweep` (apps/cmd_sweep.cpp).
void add_sweep(CLI::App& app);
/// `report` (apps/cmd_report.cpp).
void add_report(CLI::App& app);
/// `eval` (apps/cmd_eval.cpp).
void add_eval(CLI::App& app);
/// `solve` (apps/cmd_solve.cpp).
void add_solve(CLI::App& app);
/// `play` (apps/cmd_play.cpp).
void add_play(CLI::App& app);
/// `runs` and `runs rm` (apps/cmd_runs.cpp).
void add_runs(CLI::App& app);
/// `merge` (apps/cmd_merge.cpp).
void add_merge(CLI::App& app);
/// `store check` and `store vacuum` (apps/cmd_runs.cpp).
void add_store(CLI::App& app);

}  // namespace smarttaxi::cli
