// Pieces shared by the commands that train and report (train, eval, compare, sweep, report).
#pragma once

#include <signal.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "smarttaxi/agents/qtable.hpp"
#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/env.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/store.hpp"
#include "smarttaxi/weather.hpp"

namespace smarttaxi::cli {

/// The exit status of a command stopped by SIGINT/SIGTERM (128 + SIGINT, as a shell reports a
/// Ctrl-C).
inline constexpr int kInterruptedStatus = 130;
/// The exit status of a usage error (an unknown command or flag, a bad or missing value of a
/// flag): 1, as for every other refused input (README; CLI11's own codes are 101-114).
inline constexpr int kUsageStatus = 1;

/// While it lives, SIGINT and SIGTERM ask for a stop (requested() turns true) instead of killing
/// the process; the command stops at its next safe point (an episode boundary, the next run of a
/// batch). A second signal gets the default action (SA_RESETHAND): it kills, which the commands
/// survive like any kill. The previous handlers come back after. One at a time.
class StopSignals {
 public:
  StopSignals();
  ~StopSignals();
  StopSignals(const StopSignals&) = delete;
  StopSignals& operator=(const StopSignals&) = delete;
  /// A stop was asked for (safe from any thread).
  static bool requested();

 private:
  struct sigaction old_int_ {};
  struct sigaction old_term_ {};
};

/// Thrown by `exit_with` and caught in main: a command's exit status other than 0 that is not an
/// error (a stop asked for by a signal), returned after main's usual end-of-run checks.
struct ExitStatus {
  int status;
};
/// Ends the command with `status` if it is not 0 (through main, so its output checks still run).
inline void exit_with(int status) {
  if (status != 0) throw ExitStatus{status};
}

/// "1 trip", "3 trips": `n` and `noun`, with an "s" unless n is 1.
inline std::string count_of(long long n, std::string_view noun) {
  return std::to_string(n) + " " + std::string(noun) + (n == 1 ? "" : "s");
}

/// What compare and sweep say when a signal stopped them (one stderr line: how many runs are
/// finished, and that the same command continues if the runs are `stored`); returns
/// kInterruptedStatus.
int report_interrupted(std::size_t finished, std::size_t total, bool stored);

/// Where the store is: --db, else runs/smart-taxi.db.
inline constexpr const char* kDefaultDb = "runs/smart-taxi.db";

/// Finds a run folder from what the user typed: a folder path, or a run name under runs/.
/// Throws smarttaxi::Error if there is no such run folder.
std::filesystem::path find_run_folder(const std::string& run);

/// Whether the file at `path` begins with `start` (false if it cannot be read or is shorter): how
/// an output checks that the file it would replace is one this tool wrote (a CSV's header, a
/// PNG's or GIF's signature).
bool file_starts_with(const std::filesystem::path& path, std::string_view start);

/// Whether `folder` holds a run: its config.toml and one of the files a run writes beside it
/// (summary.json, metrics.csv or its .part, checkpoint.bin, .store); a config.toml alone may be
/// the user's own.
bool is_run_folder(const std::filesystem::path& folder);

/// Refuses an output (`flag` `value`) that would write into `folder` where it holds a run: a
/// run's files are replaced only by the run itself. Throws smarttaxi::Error.
void refuse_output_in_run_folder(std::string_view flag, const std::string& value, const std::filesystem::path& folder);

/// A new folder name under `parent` from `base`: the first of base, base-2, base-3, ... that
/// does not exist and that `taken` (if given) does not claim. With `claim`, the folder is made
/// here, and a name another process made first is passed over (two processes started in the
/// same second get two folders); throws smarttaxi::Error if it cannot be made.
std::filesystem::path fresh_folder(const std::filesystem::path& parent, const std::string& base, bool claim = false,
                                   const std::function<bool(const std::filesystem::path&)>& taken = {});

/// Prints the summary table of a run (what `train` and `eval` end with). `heading` replaces the
/// first line ("sarsa (tuned preset) on taxi-v3, 1000 episodes") when given.
void print_summary(std::FILE* out, const RunConfig& config, const RunSummary& s, std::string_view heading = {});

/// A CLI11 check for a count or size: a whole number in [lo, hi] (`bounds` as the message and the
/// help say it, "[1, 10^4]"), refused as typed: "must be a whole number in [1, 10^4], got 'x'"
/// (a number beyond 64 bits too, rather than saturated).
inline CLI::Validator count_check(std::int64_t lo, std::int64_t hi, std::string bounds) {
  return CLI::Validator(
      [lo, hi, bounds](std::string& s) -> std::string {
        try {
          (void)parse_whole_number(s, lo, hi, bounds);
        } catch (const Error& e) {
          return e.what();
        }
        return {};
      },
      "");
}
/// A path or name that must not be empty: '' named nothing (an SQLite temporary store that
/// vanished with the process, a folder ''), so it is refused as typed.
inline CLI::Validator non_empty_check() {
  return CLI::Validator([](std::string& s) -> std::string { return s.empty() ? "names nothing (an empty value)" : ""; }, "");
}
/// A decimal number as typed ("2.50", "1e3"): '' (taken as the default before), hexadecimal
/// ("0x10", which strtod reads as 16) and words refused.
inline CLI::Validator decimal_check() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        char* end = nullptr;
        (void)std::strtod(s.c_str(), &end);
        const bool plain = !s.empty() && s.find_first_not_of("0123456789.eE+-") == std::string::npos;
        if (!plain || end != s.c_str() + s.size()) return "must be a decimal number, got '" + s + "'";
        return {};
      },
      "");
}
/// A number in (0, 1] (a step size), NaN refused.
inline CLI::Validator step_size_check() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        char* end = nullptr;
        const double v = std::strtod(s.c_str(), &end);
        if (s.empty() || end != s.c_str() + s.size() || !(v > 0 && v <= 1)) return "must be a number in (0, 1], got '" + s + "'";
        return {};
      },
      "");
}
/// Throws unless the seeds first + extra .. first + extra + count − 1 (a batch's, `extra` the
/// agent seeds' offset) are all below 2^63: `flag` and its value named, before anything runs
/// (a seed that wrapped was a refused config in the middle of the batch, or no error at all).
inline void check_seed_range(const char* flag, std::uint64_t first, std::int64_t count, std::uint64_t extra = 0) {
  constexpr std::uint64_t kLimit = std::uint64_t{1} << 63;
  const auto n = static_cast<std::uint64_t>(count);
  if (first >= kLimit || extra >= kLimit - first || n > kLimit - first - extra) {
    throw Error(fmt::format("{} {}: its {} seeds{} go past 2^63 - 1", flag, first, count,
                            extra > 0 ? fmt::format(" (and the agent seeds, {} above)", extra) : std::string()));
  }
}
/// A seed: a whole number in [0, 2^63).
inline CLI::Validator seed_check() { return count_check(0, INT64_MAX, "[0, 2^63)"); }

/// Bounds of the batch and evaluation counts (the help texts say them).
inline constexpr std::int64_t kMaxSeeds = 10'000;             ///< compare / sweep / bench learning --seeds
inline constexpr std::int64_t kMaxJobs = 1'024;               ///< --jobs
inline constexpr std::int64_t kMaxBatchRuns = 1'000'000;      ///< runs of one compare or sweep
inline constexpr std::int64_t kMaxEvalEpisodes = 1'000'000'000;  ///< eval --episodes
inline constexpr std::int64_t kMaxPlayEpisodes = 1'000'000;   ///< play --episodes

/// The env a run trains on.
using RunEnv = std::variant<TaxiEnv, WeatherEnv, WeatherBlindEnv>;
/// A fresh env of a run's config. Throws smarttaxi::Error for a combination no env supports.
RunEnv make_run_env(const RunConfig& config);
/// The Taxi model of an env's geometry (the sunny map of a weather env).
const TaxiModel& run_geometry(const RunEnv& env);

/// A finished run loaded from its folder: config.toml and q_table.bin, and the greedy policy the
/// agent acts on (lowest-index ties over the run's exploit mask, as TrainingSession::greedy).
struct LoadedRun {
  std::filesystem::path dir;
  RunConfig config;
  QTable q;
  Policy policy;
};
/// Loads `run` (a folder path or a name under runs/). Throws smarttaxi::Error if the folder, its
/// config or its Q-table is missing, corrupt or for another environment.
LoadedRun load_run(const std::string& run);

/// a / b (b > 0) to the nearest integer, halves away from zero: money per trip, in cents.
Cents rounded_div(Cents a, std::int64_t b);

/// "12.3 ms", "4.56 s".
std::string format_seconds(double s);

/// A rate for people: "38.9k", "72.4M", "950".
std::string format_rate(double per_second);

/// A value-iteration sweep callback (WorldSolveOptions::on_sweep) that fills `bar` with the
/// states the last sweep left unchanged (full at the fixed point); `bar` counts `states`.
std::function<void(int, std::uint64_t, double)> settle_bar(Progress& bar, std::uint32_t states);

/// CLI11's check of a batch's --name (compare, sweep, merge): the group's name in the store and
/// its folder runs/<name>, so one path component: no '/', not empty, '.' or '..' (a name
/// '../../etc/x' wrote outside runs/).
CLI::Validator group_name_check();

/// One batch at a time writes a group of a store (compare, sweep, merge): an advisory lock
/// (FolderLock's) on `<db>.groups/<name>.lock`, taken before the batch reads what the store has of
/// the group. Two batches of one --name in two --out folders ran side by side and mixed their
/// runs in the group; the second is now refused in one line naming the first.
class GroupLock {
 public:
  /// `advice`: what the refusal tells the user to do.
  GroupLock(const std::filesystem::path& db, const std::string& group, const std::string& command_line,
            const char* advice = "wait for it to end, or give another --name");

 private:
  std::unique_ptr<FolderLock> lock_;
};

/// A store opened to read (Store::Access::read), with one line on stderr where it was opened
/// without locks (this user may not write it): what it shows may miss a run being written.
std::unique_ptr<Store> open_store_to_read(const std::filesystem::path& db);

}  // namespace smarttaxi::cli
