// Flags that define a training run (train, compare, sweep), and how they resolve into one
// RunConfig: the preset of the algorithm, then the --config file, then the flags.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "smarttaxi/run_config.hpp"

namespace smarttaxi::cli {

struct RunFlags {
  std::optional<std::string> algo;
  std::optional<std::string> preset;
  std::optional<std::int64_t> episodes;
  std::optional<int> max_steps;
  std::optional<int> time_limit;
  std::optional<double> alpha, gamma, epsilon, epsilon_decay, epsilon_min, initial_q;
  std::optional<int> planning_steps;
  std::optional<std::uint64_t> seed;
  std::optional<std::string> explore, exploit;
  std::optional<std::string> start_order;
  std::optional<std::string> version;
  bool rainy = false;
  bool fickle = false;
  std::optional<double> rainy_probability, fickle_probability;
  bool weather = false;
  bool weather_blind = false;
  std::optional<std::string> weather_fixed;
  std::optional<std::string> reward;
  std::optional<std::int64_t> checkpoint_every;
  std::string config_file;
  /// --param NAME=VALUE (repeatable): an algorithm's own parameter (ParamInfo::own).
  std::vector<std::string> params;

  /// Adds the flags. `with_algo` false leaves out --algo (compare takes --algos);
  /// `with_hyper` false leaves out --alpha, --gamma, --epsilon, --epsilon-decay, --planning-steps
  /// and --initial-q (sweep takes lists of them).
  void add_to(CLI::App& cmd, bool with_algo = true, bool with_hyper = true);
  /// True if any flag that changes the run was given (refused together with --resume).
  bool any_given() const;
  /// The resolved, validated config for algorithm `algo_override` (or --algo / the file's / sarsa).
  RunConfig resolve(const std::optional<std::string>& algo_override = std::nullopt) const;
};

/// The whole command line as one string (for the store and summary.json).
std::string command_line_string(int argc, char** argv);
/// Set by main(): the command line of this process.
extern std::string g_command_line;

}  // namespace smarttaxi::cli
