// A sweep past one machine (apps/sweep_cluster.cpp): which shard this process runs (--shard,
// --shards, a Slurm job array's SLURM_ARRAY_* variables), and --submit slurm, which writes an
// sbatch job array of the sweep plus a merge-and-report job and submits both.
#pragma once

#include <CLI/CLI.hpp>

#include <cstddef>
#include <filesystem>
#include <string>

namespace smarttaxi::cli {

/// The shard a sweep process runs.
struct ShardChoice {
  int index = 0;
  int count = 1;
  bool sharded = false;  ///< from --shard or a Slurm array task: writes its own shard store
};

/// The sweep's cluster flags: --shards, --submit, --partition, --time, --max-concurrent, --dry-run.
struct ClusterFlags {
  int shards = 0;  ///< 0: not given
  std::string submit;
  std::string partition;
  std::string time;
  int max_concurrent = 0;
  bool dry_run = false;

  void add_to(CLI::App& cmd);
  /// Checks the flags together with --shard (one line per mistake); call before any run trains.
  void check(const std::string& shard_flag) const;
};

/// The shard of this process: --shard I/N, else the Slurm array task (SLURM_ARRAY_TASK_ID is the
/// shard index, 0..N-1, N from --shards or SLURM_ARRAY_TASK_COUNT; SLURM_ARRAY_TASK_COUNT, MIN
/// and MAX are checked against it, so a sparse or offset array is one clear error), else the
/// whole sweep. Throws smarttaxi::Error.
ShardChoice choose_shard(const std::string& shard_flag, int shards_flag);

/// What --submit needs to know of the sweep.
struct SweepSubmission {
  std::string group;            ///< the sweep's --name (generated once when not given)
  std::filesystem::path dir;    ///< the sweep's folder (runs/<name> or --out)
  std::string db;               ///< the main store (--db)
  std::size_t runs = 0;         ///< runs of the whole sweep
  int jobs = 0;                 ///< --jobs (0: one CPU per task)
  bool no_plots = false;
};

/// Writes dir/slurm/sweep.sbatch (an array of --shards tasks, at most --max-concurrent at once,
/// one log per task under dir/slurm/logs/) and dir/slurm/merge.sbatch (merge, then report),
/// and unless --dry-run submits both with sbatch (the merge --dependency=afterok on the array),
/// printing the job ids and how to follow them. Throws smarttaxi::Error if sbatch fails or an
/// earlier submission of this sweep still has tasks in the queue.
void submit_sweep(const ClusterFlags& flags, const SweepSubmission& sweep);

}  // namespace smarttaxi::cli
