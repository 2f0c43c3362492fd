// Tables, CSV files and plots of a batch of runs (compare, sweep, report).
#pragma once

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "smarttaxi/batch.hpp"

namespace smarttaxi::cli {

/// Run `index` of a batch over seeds: `config` with the env and the agent seeded base_seed +
/// index (so the results do not depend on --jobs). The caller names and labels it.
BatchRun seeded_run(const RunConfig& config, std::uint64_t base_seed, int index);

/// The default name of a batch: "<prefix>-<UTC time>" with the time's ':' written '-', so the
/// name in the store is also the name of its folder under runs/ (report --group takes either);
/// "<prefix>-<UTC time>-2", -3, ... where runs/<name> exists (a batch started in the same second
/// as the last one wrote its tables over the other's, in one group).
std::string default_batch_name(const std::string& prefix);

/// The folder a batch writes its tables and plots to: `out` if given, else runs/<default_name>.
/// Made at once if missing, so that a batch does not train for an hour to fail on its folder (throws
/// smarttaxi::Error if it is not a writable folder); removed again when this goes out of scope if
/// it was made here and nothing was written to it (an interrupted or failed batch leaves no empty
/// folder behind).
/// Throws unless each file of `dir` that a batch or report writes (results.csv, summary.csv,
/// points.csv, report.csv, the plots) is one this tool wrote (its header or signature): a user's
/// file of the same name was replaced.
void check_batch_outputs_are_ours(const std::filesystem::path& dir);

/// Removes the files of `dir` that a batch or report writes (those check_batch_outputs_are_ours
/// knows, and found to be this tool's) other than `written` (space-separated names): an earlier
/// command's heatmap.png or learning curves beside this one's tables read as this one's. Returns
/// " (removed NAME ... of an earlier command)" for the "wrote" line, or "".
std::string remove_stale_batch_outputs(const std::filesystem::path& dir, const std::string& written);

/// The end of a batch's "stored" line where the store's group holds more runs than this
/// command's `runs` (an earlier command of the same --name): "; it holds N runs: DIR/ has this
/// command's M, 'smart-taxi report --group G' all N", else "".
std::string group_holds_more(Store& store, const std::string& group, const std::filesystem::path& dir, std::size_t runs);

class BatchOutputDir {
 public:
  BatchOutputDir(const std::string& out, const std::string& default_name);
  ~BatchOutputDir();
  BatchOutputDir(const BatchOutputDir&) = delete;
  BatchOutputDir& operator=(const BatchOutputDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  bool made_ = false;
};

/// Prints one note line to stderr if some of `configs` (one per algorithm of a batch) train fewer
/// episodes than their preset's budget (an --episodes below it): their results then fall short
/// of what the preset reaches. Nothing for presets "custom".
void note_short_budgets(const std::vector<RunConfig>& configs);

/// Runs grouped under one label (an algorithm, a parameter point).
struct BatchGroup {
  std::string label;
  std::vector<std::size_t> runs;  ///< indices into the batch
};

/// Groups runs by label, in order of first appearance.
std::vector<BatchGroup> group_by_label(const std::vector<BatchRun>& runs);

/// One row of per-group statistics.
struct GroupStats {
  std::string label;
  std::size_t seeds = 0;
  std::size_t optimal = 0;
  MedianCi exact_return;
  MedianCi episodes_to_optimal;  ///< over the seeds that got there
  MedianCi steps_to_optimal;
  MedianCi last100;
  MedianCi net_per_trip;
  double seconds = 0;
};
std::vector<GroupStats> group_stats(const std::vector<BatchGroup>& groups, const std::vector<BatchResult>& results);

/// The ranking of a sweep's points (indices into `stats`): median exact return (higher first),
/// then seeds optimal, then median episodes to the optimum; points with no finished run last.
std::vector<std::size_t> rank_points(const std::vector<GroupStats>& stats);

/// A swept parameter: its name as the flag without "--" (alpha, epsilon-decay) and its values in
/// the order of the sweep.
struct SweepAxis {
  std::string name;
  std::vector<double> values;
};

/// The axes of a sweep and each run's values on them, read back from the labels sweep gives its
/// runs ("alpha=0.5 gamma=1", values in shortest round-trip form): false (and nothing set) if the
/// labels are not all of that form with the same names, as in a compare.
bool sweep_points_from_labels(const std::vector<BatchRun>& runs, std::vector<SweepAxis>& axes,
                              std::vector<std::vector<double>>& run_params);

/// True if the points are the full grid of the axes' values (every combination once), so a
/// heatmap of two of them has no hole that is not a failed point.
bool is_full_grid(const std::vector<SweepAxis>& axes, std::size_t points);

/// heatmap.png of a sweep over axes `ka` (x) and `kb` (y): the median exact return per cell,
/// averaged over the points that differ in the other axes only. `what` names the sweep ("sarsa
/// on taxi-v3"), `seeds` the seeds per point.
void draw_sweep_heatmap(const std::vector<SweepAxis>& axes, std::size_t ka, std::size_t kb,
                        const std::vector<BatchGroup>& groups, const std::vector<GroupStats>& stats,
                        const std::vector<std::vector<double>>& run_params, const std::string& what, int seeds,
                        const std::filesystem::path& png);

/// Prints the table of groups (median [95% CI], or [min, max] for groups of fewer than 6 seeds,
/// as median_ci gives), each column as wide as its widest cell.
void print_group_table(std::FILE* out, const std::vector<GroupStats>& stats, bool deterministic);
/// results.csv: one row per run.
std::string results_csv(const std::vector<BatchRun>& runs, const std::vector<BatchResult>& results,
                        const std::vector<std::string>& param_names = {}, const std::vector<std::vector<double>>& params = {});
/// summary.csv: one row per group. The medians over its seeds; `_lo`/`_hi` the range below 6
/// seeds, else a 95% interval of the median (median_ci); episodes and steps to the exact optimum
/// `inf` for a seed that never got there (beyond the budget), and empty where the env is not
/// `deterministic` (no first optimum is tracked there); net_per_trip_median over the seeds that
/// made trips; train_seconds the sum over the seeds.
std::string groups_csv(const std::vector<GroupStats>& stats, bool deterministic);
/// Learning curves: per group the median over seeds of the moving-average return, with the
/// interquartile band.
void draw_learning_curves(const std::vector<BatchGroup>& groups, const std::vector<BatchResult>& results,
                          const std::string& title, const std::filesystem::path& png);

}  // namespace smarttaxi::cli
