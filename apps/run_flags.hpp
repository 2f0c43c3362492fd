// Flags that define a training run (train, compare, sweep), and how they resolve into one
// RunConfig: the preset of the algorithm, then the --config file, then the flags.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/run_config.hpp"

namespace smarttaxi::cli {

/// The CLI11 check of a flag of the field table: its value parsed as `type` (the flag's own by
/// default) within the table's bounds, as typed ("must be a whole number in [1, 10^9], got 'x'").
CLI::Validator field_check(const ConfigField& field, std::optional<FieldType> type = std::nullopt);
/// The type CLI11's help shows for a field's flag: INT, NUM or NAME.
const char* field_type_name(const ConfigField& field);
/// Adds the field table's flag `flag` to `cmd` with the table's help and check, stored in `out`
/// (typed: the command's own storage).
template <class T>
CLI::Option* add_field_option(CLI::App& cmd, std::string_view flag, T& out) {
  const ConfigField& f = flag_field(flag);
  return cmd.add_option(std::string(flag), out, f.help)->check(field_check(f))->type_name(field_type_name(f));
}

struct RunFlags {
  /// The flags of the field table (config_fields.hpp) given, by flag ("--episodes"), as typed
  /// (checked against the table's bounds while parsing; a flag without a value is "true").
  std::map<std::string, std::string, std::less<>> given;
  std::string config_file;
  /// --param NAME=VALUE (repeatable): an algorithm's own parameter (ParamInfo::own).
  std::vector<std::string> params;

  /// Adds the flags: every flag of the field table but those of the sweep axes if `with_hyper`
  /// is false (sweep takes lists of them), and --algo only if `with_algo` (compare takes --algos);
  /// then --param and --config.
  void add_to(CLI::App& cmd, bool with_algo = true, bool with_hyper = true);
  /// Throws unless each agent flag given that sets a parameter (--alpha, --planning-steps, ...:
  /// the field table's sweep parameters) is read by at least one of `algos`: a flag of another
  /// algorithm was kept in config.toml and changed nothing (sweep refused it already).
  void check_read_by(const std::vector<std::string>& algos) const;
  /// True if any flag that changes the run was given (refused together with --resume).
  bool any_given() const { return !given.empty() || !config_file.empty() || !params.empty(); }
  /// --seed, or `otherwise`.
  std::uint64_t seed_or(std::uint64_t otherwise) const;
  /// The resolved, validated config for algorithm `algo_override` (or --algo / the file's / sarsa),
  /// validated for `use` (RunConfig::validate).
  RunConfig resolve(const std::optional<std::string>& algo_override = std::nullopt,
                    RunConfig::Use use = RunConfig::Use::run) const;
};

/// One --param NAME=VALUE: the name and the number. Throws smarttaxi::Error (one line) if it is
/// not NAME=VALUE or VALUE is not a number.
std::pair<std::string, double> parse_param(const std::string& p);

/// The whole command line as one string (for the store and summary.json).
std::string command_line_string(int argc, char** argv);
/// Set by main(): the command line of this process.
extern std::string g_command_line;

}  // namespace smarttaxi::cli
