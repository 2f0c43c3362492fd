// Shared pieces of the smart-taxi command-line tool: each subcommand lives in its own file and
// registers itself through one of the add_* functions below.
#pragma once

#include <CLI/CLI.hpp>

#include <string>

#include "smarttaxi/taxi.hpp"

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

  /// Adds --version, --rainy, --fickle, --rainy-probability, --fickle-probability and (if
  /// `with_time_limit`) --max-steps to `cmd`.
  void add_to(CLI::App& cmd, bool with_fickle = true, bool with_time_limit = true);
  /// The validated config. Throws smarttaxi::Error on a bad combination.
  TaxiConfig config() const;
};

void add_rollout(CLI::App& app);
void add_render(CLI::App& app);
void add_table(CLI::App& app);
/// Adds the `bench` subcommand (with its `learning` sub-subcommand) and returns it, so other
/// benchmarks can add their own sub-subcommands.
CLI::App* add_bench(CLI::App& app);

}  // namespace smarttaxi::cli
