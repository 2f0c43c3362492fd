/// @file rollout.hpp
/// The rollout command stream (`smart-taxi rollout`): one command a line drives a TaxiEnv and
/// each command writes one CSV row. Commands: `reset SEED` (a new generator from SEED, as
/// Gymnasium's `reset(seed=SEED)`), `reset` (the generator continues), or an action 0..5.
/// Blank lines are skipped; spaces, tabs and a trailing CR around a command are ignored.
#pragma once

#include <iosfwd>
#include <string>
#include <string_view>

#include "smarttaxi/env.hpp"

namespace smarttaxi {

/// The CSV header the stream starts with (reset rows have t 0 and action -1).
inline constexpr std::string_view kRolloutHeader = "t,action,obs,reward,terminated,truncated,prob,action_mask\n";

/// Applies one command line to `env` and appends its CSV row to `out`. Returns false (and does
/// nothing) for a blank line. Throws smarttaxi::Error on a malformed command, an action out of
/// range or a seed that is not a non-negative integer.
bool rollout_command(TaxiEnv& env, std::string_view line, std::string& out);

/// Runs a whole command stream: writes the header, then one row per command, to `out` (in
/// chunks of about 64 KiB, flushed). On a malformed line, writes the rows before it and throws
/// smarttaxi::Error "line N: <reason>".
void run_rollout(TaxiEnv& env, std::istream& in, std::ostream& out);

}  // namespace smarttaxi
