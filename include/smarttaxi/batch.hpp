/// @file batch.hpp
/// Many training runs at once (compare, sweep): a pool of worker threads takes runs in order,
/// each run is one TrainingSession from its own seeds, so the results do not depend on how many
/// workers there are. Finished runs stream to the store as they end (memory stays flat), and a
/// batch started again skips the runs the store already has as finished.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi {

/// One run of a batch.
struct BatchRun {
  RunConfig config;
  std::string name;   ///< unique in the store, e.g. "sweep1/p003-seed7"
  std::string label;  ///< what it stands for in reports ("sarsa", "alpha=0.1 gamma=0.99")
};

/// A run's learning curve in at most kMaxPoints points of equal width (the mean return of each
/// `bin` episodes, the last bin possibly shorter), so that a batch's memory does not grow with the
/// episodes. Up to kMaxPoints episodes, each point is one episode's return.
struct ReturnCurve {
  static constexpr std::int64_t kMaxPoints = 2000;
  std::int64_t bin = 1;       ///< episodes per point
  std::vector<double> means;  ///< one per bin, in episode order

  /// An empty curve for a run of `episodes` episodes.
  explicit ReturnCurve(std::int64_t episodes = 0);
  /// The next episode's return.
  void add(double ret) {
    sum_ += ret;
    if (++count_ == bin) flush();
  }
  /// Closes a partial last bin (after the last episode).
  void finish() {
    if (count_ > 0) flush();
  }
  bool empty() const { return means.empty(); }

 private:
  void flush() {
    means.push_back(sum_ / static_cast<double>(count_));
    sum_ = 0;
    count_ = 0;
  }
  double sum_ = 0;
  std::int64_t count_ = 0;
};

/// The learning curve of a run of the store (its episodes read once).
ReturnCurve stored_curve(Store& store, const RunRecord& run);

/// The figures a batch keeps of each run.
struct BatchResult {
  bool done = false;                   ///< the run finished (now or in an earlier batch)
  bool skipped = false;                ///< it was finished in the store already
  double exact_return = 0;             ///< exact mean return of the final greedy policy
  double optimum = 0;
  bool optimal = false;                ///< the final greedy policy is exactly optimal
  std::int64_t first_optimal_episode = -1;  ///< deterministic envs: first episode after which it was optimal
  std::int64_t steps_to_optimal = -1;  ///< env steps until then
  double mean_return = 0;
  double last100_mean_return = 0;
  std::int64_t total_steps = 0;
  double net_income = 0;               ///< dollars
  double net_per_trip = 0;             ///< dollars; NaN if the run made no trips
  double train_seconds = 0;
  ReturnCurve curve;                   ///< the learning curve (only with keep_returns)
};

/// How a batch runs.
struct BatchOptions {
  int jobs = 0;                 ///< worker threads; 0 = all cores
  std::string group;            ///< the store group of these runs
  std::string kind = "compare"; ///< the store's kind column
  bool keep_returns = false;    ///< keep each run's ReturnCurve (learning curves)
  int optimal_check_every = 1;  ///< check the greedy policy every this many episodes (deterministic envs)
  std::string command_line;
  /// The folder whose lock (FolderLock) this batch holds, kept as each run's folder in the store:
  /// a run left "running" there by a killed batch shows as stale once the lock is free. "" = none.
  std::string folder;
  /// Shards: this process runs only the runs with index % shard_count == shard_index; the others
  /// are taken from the store if another shard finished them.
  int shard_index = 0;
  int shard_count = 1;
  /// Asked (from the workers, so it must be thread-safe) between episodes and before each run:
  /// once it returns true, the runs under way stop at their next episode boundary and are marked
  /// "interrupted" in the store (no results), no further run starts, and run_batch throws
  /// BatchInterrupted. Empty: never stop.
  std::function<bool()> stop_requested;
  /// Called on the calling thread once every run of this process has finished (not after an
  /// error or a stop), while the store writes its last runs: work on the results that must not
  /// publish anything the store does not yet hold (a plot drawn into a temporary folder, moved
  /// into place once run_batch returned). What it throws, run_batch throws, after the store is
  /// written.
  std::function<void(const std::vector<BatchResult>&)> while_storing;
};

/// What run_batch throws when BatchOptions::stop_requested stopped it before all of its runs
/// (of this shard) finished. The finished runs are in the store; the same batch run again takes
/// them from there and runs the others from scratch.
class BatchInterrupted : public Error {
 public:
  BatchInterrupted(std::size_t finished, std::size_t total);
  std::size_t finished() const { return finished_; }  ///< runs finished (now or before), of all
  std::size_t total() const { return total_; }        ///< runs of the batch, of all shards

 private:
  std::size_t finished_;
  std::size_t total_;
};

/// Throws smarttaxi::Error (one line naming the run) if a run of `runs` is finished in `store`
/// with another config than the one asked for (run_batch refuses such a batch the same way, before
/// starting any run). For a refusal before anything else is shown, such as a progress line.
/// With a `group`: also if the group holds runs of another `kind` (a compare's and a sweep's
/// under one --name mixed in its report), or runs of one of these labels whose config differs in
/// more than the seeds (a sweep at 100 episodes and one at 300 under one name were pooled as
/// one point).
void check_stored_runs(const std::vector<BatchRun>& runs, Store& store, const std::string& group = "",
                       const std::string& kind = "");

/// Runs `runs` (skipping those finished in `store` already, if a store is given). `on_done` is
/// called (from a worker, serialized) after each run with its index. Throws smarttaxi::Error if
/// a run's config is bad, or a finished run of the same name has another config (before
/// starting any run); BatchInterrupted if options.stop_requested stopped it.
std::vector<BatchResult> run_batch(const std::vector<BatchRun>& runs, const BatchOptions& options, Store* store,
                                   const std::function<void(std::size_t)>& on_done = {});

/// A BatchResult from a run's summary.json text (as the store keeps it). Throws
/// smarttaxi::Error if the text is not such a summary.
BatchResult batch_result_from_summary(const std::string& summary_json);

/// Median and a distribution-free 95% confidence interval of the median (order statistics of
/// the binomial(n, 1/2); for n < 6 the interval is the range).
struct MedianCi {
  double median = 0;
  double lo = 0;
  double hi = 0;
  std::size_t n = 0;
};
MedianCi median_ci(std::vector<double> values);

/// The p-quantile (0..1) of `values` by linear interpolation (NumPy's default).
double quantile(std::vector<double> values, double p);

}  // namespace smarttaxi
