/// @file store.hpp
/// The experiment store: one SQLite database (WAL mode, every write in a transaction) with the
/// runs (config, seed, command line, version, status, timings; indexed by name, group, kind and
/// status), and their per-episode metrics and trips kept compact: chunks of StoreRows::kChunk
/// rows, each one blob of varint-coded rows with a CRC-32 (about 20 bytes per episode instead of
/// a SQLite row of about 90). Several processes (sweep shards) may write to one database at once;
/// within one process, share one Store between threads (its methods lock).
///
/// The integrity check (PRAGMA quick_check) runs only where it is needed: on opening a store
/// that a process left with its write-ahead log behind (a crash: a clean close removes it) when
/// no other process has it open (a lock file `<db>.lock` tells), and in `check()`.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

struct sqlite3;

namespace smarttaxi {

class StmtCache;

/// One row of per-episode metrics.
struct EpisodeRow {
  std::int64_t episode = 0;
  double ret = 0;
  std::int64_t steps = 0;
  std::int64_t penalties = 0;
  bool success = false;
  bool truncated = false;
  double epsilon = 0;
  double fare = 0;
  double income = 0;
  std::string weather;  ///< empty when the env has no weather
};

/// One completed trip, as the ledger writes it (the columns that the store keeps).
struct TripRow {
  std::int64_t episode = 0;
  std::int64_t pickup_step = 0;
  std::int64_t dropoff_step = 0;
  std::string origin;
  std::string destination;
  std::string original_destination;
  std::int64_t cells = 0;
  std::int64_t steps_on_board = 0;
  double fare = 0;  ///< total fare in dollars
  std::string weather;  ///< weather of the drop-off
};

/// A run's episodes and trips in the store's compact form, built as the episodes end (about 20
/// bytes per episode and per trip in memory, not a row object each).
class StoreRows {
 public:
  /// Rows per chunk (one blob in the store).
  static constexpr std::uint32_t kChunk = 4096;
  void add(const EpisodeRow& e);
  void add(const TripRow& t);
  /// Ends the open chunks (of episodes and of trips), so that the store writes them as they
  /// are instead of a sealed copy; rows added afterwards start new chunks.
  void seal();
  std::int64_t num_episodes() const { return episodes_.rows; }
  std::int64_t num_trips() const { return trips_.rows; }

  /// The rows of one chunk blob (`what` names it in errors). Throws smarttaxi::Error if the blob
  /// is damaged (its CRC, its length or a value).
  static std::vector<EpisodeRow> decode_episodes(std::string_view blob, const std::string& what);
  static std::vector<TripRow> decode_trips(std::string_view blob, const std::string& what);

 private:
  friend class Store;
  static constexpr std::size_t kHeader = 12;  // a chunk's magic, row count and CRC-32
  struct Chunks {
    std::vector<std::string> sealed;      // whole chunks, encoded with their header
    std::string open = std::string(kHeader, '\0');  // the chunk being filled: room for its header, then its rows
    std::uint32_t open_rows = 0;
    std::int64_t rows = 0;
    std::int64_t last_episode = -1;
    void seal();
    // Writes the header of `chunk` (its rows after kHeader bytes of room) into that room.
    static void write_header(std::string& chunk, std::uint32_t rows);
  };
  Chunks episodes_, trips_;
};

/// Which runs `Store::list_runs` gives.
struct RunFilter {
  std::string group_name;  ///< "" = any
  std::string kind;        ///< "" = any
  std::string status;      ///< "" = any
  std::int64_t limit = 0;  ///< the newest `limit` runs; 0 = all
};

/// What the store knows of a run.
struct RunRecord {
  std::int64_t id = 0;
  std::string name;         ///< unique, e.g. the run folder's name
  std::string kind;         ///< train, compare, sweep
  std::string group_name;   ///< the compare/sweep it belongs to ("" for a lone run)
  std::string algo;
  std::string seed;
  std::string config_toml;  ///< the complete resolved config
  std::string command_line;
  std::string tool_version;
  std::string status;       ///< running, finished, failed
  std::string started_at;   ///< ISO 8601 UTC
  std::string finished_at;
  double wall_seconds = 0;  ///< wall-clock time of the training itself (summary.json's train_seconds)
  std::string summary_json;
  std::string folder;
  std::string label;        ///< what the run stands for in its group ("sarsa", "alpha=0.1 gamma=0.99")
};

/// The SQLite experiment store.
class Store {
 public:
  /// How a store is opened: to write (created if needed, its schema brought up to date), or only
  /// to read (an existing store: a missing one is an error, not created).
  enum class Access : std::uint8_t { write, read };
  /// Opens the database at `path` (creating it if needed, where `access` is write). Throws
  /// smarttaxi::Error if it cannot be opened or is not a Smart Taxi store (e.g. a corrupt file or
  /// another database). To read, a store this user may write is opened as to write; one it may
  /// not write (a shared store in another user's folder) is opened read-only, and where SQLite
  /// cannot read it so (a store's write-ahead log needs a writable `-shm` file even to read),
  /// without locks (SQLite's `immutable`): `unlocked()` then says so, and a run another process
  /// is writing at that moment may be missing from what it reads. Nothing is written to a store
  /// opened read-only.
  explicit Store(const std::filesystem::path& path, Access access = Access::write);
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  /// Records a new run with status "running"; returns its id. A run of the same name that did
  /// not finish (killed) is replaced; a finished one makes this throw smarttaxi::Error.
  std::int64_t begin_run(const RunRecord& run);
  /// Adds episodes and trips of a run and marks it finished (or failed), in one transaction.
  /// Throws smarttaxi::Error if the run is no longer in the store (removed by another process).
  void finish_run(std::int64_t id, const std::string& status, double wall_seconds, const std::string& summary_json,
                  const StoreRows& rows);
  void finish_run(std::int64_t id, const std::string& status, double wall_seconds, const std::string& summary_json,
                  const std::vector<EpisodeRow>& episodes, const std::vector<TripRow>& trips);
  /// begin_run and finish_run at once, in one transaction: the run is stored with its status and
  /// rows by one insert (an update after the begin rewrites the whole row, its config with it).
  /// Returns its id; throws as begin_run and finish_run do.
  std::int64_t add_run(const RunRecord& run, const std::string& status, double wall_seconds,
                       const std::string& summary_json, const StoreRows& rows);
  /// Sets the status of a run (e.g. "failed" when its process met an error before it finished).
  void set_status(std::int64_t id, const std::string& status);
  /// Calls `writes` (begin_run, add_run, finish_run and set_status of this store, on this thread) inside
  /// one transaction, so that they cost one commit: all of them are kept, or, if one throws,
  /// none (the exception propagates).
  void write_together(const std::function<void()>& writes);
  /// Calls `reads` (find_run and the other reads of this store, on this thread) inside one read
  /// transaction, so that many lookups take the store's read lock once instead of once each.
  void read_together(const std::function<void()>& reads);
  /// The run named `name`, if any.
  std::optional<RunRecord> find_run(const std::string& name);
  /// All runs, newest first (optionally of one group).
  std::vector<RunRecord> list_runs(const std::string& group_name = "");
  /// The runs `filter` selects, newest first.
  std::vector<RunRecord> list_runs(const RunFilter& filter);
  /// Removes the run named `name` with its episodes and trips; false if there is none.
  bool remove_run(const std::string& name);
  /// Reclaims the space of removed runs (VACUUM), after moving the rows of a store written by an
  /// older smart-taxi (one SQLite row per episode) into the compact form.
  void vacuum();
  /// A consistent copy of the whole store at `to` (SQLite's VACUUM INTO: compacted, read in one
  /// transaction, so writes of other processes meanwhile are in it whole or not at all), written
  /// whole or not at all. Throws smarttaxi::Error if `to` exists (nothing is overwritten) or the
  /// copy fails (then no file is left at `to`).
  void backup(const std::filesystem::path& to);
  /// The full integrity check (SQLite's integrity_check, then every chunk's CRC and rows): the
  /// problems found, empty if none.
  std::vector<std::string> check();
  /// The integrity check ran when the store was opened (a process had crashed with it open).
  bool checked_on_open() const { return checked_on_open_; }
  /// Opened to read without locks (Access::read on a store this process may not write).
  bool unlocked() const { return unlocked_; }
  /// Per-episode metrics of a run, in episode order.
  std::vector<EpisodeRow> episodes(std::int64_t run_id);
  /// Trips of a run.
  std::vector<TripRow> trips(std::int64_t run_id);
  /// Marks runs still "running" whose process is gone as "interrupted"; returns how many.
  int mark_interrupted(const std::string& group_name);

  const std::filesystem::path& path() const { return path_; }

 private:
  void exec(const char* sql);
  // The writes of begin_run (with the status and finish given) and of a finish's rows, inside
  // the caller's transaction.
  std::int64_t insert_run(const RunRecord& run, const std::string& status, const std::string& finished_at,
                          double wall_seconds, const std::string& summary_json);
  void insert_rows(std::int64_t id, const StoreRows& rows);
  bool has_legacy_rows_table(const char* table);
  std::filesystem::path path_;
  sqlite3* db_ = nullptr;
  int lock_fd_ = -1;  // <db>.lock, shared while open
  bool checked_on_open_ = false;
  bool unlocked_ = false;
  // Access::read on a store this user may not write: opens it read-only, without locks where it
  // cannot be read with them, and checks its schema version.
  void open_to_read();
  // write_together (writes) and read_together: `calls` inside one transaction, held by mu_.
  void in_one_transaction(bool writes, const std::function<void()>& calls);
  // Begins, ends, undoes one write's transaction (nothing inside write_together: its own).
  void begin_write();
  void commit_write();
  void rollback_write();
  std::unique_ptr<StmtCache> stmts_;  // prepared statements kept across calls
  std::recursive_mutex mu_;  // recursive: write_together holds it around the writes
  bool together_ = false;    // inside write_together
};

/// Current time in ISO 8601 UTC ("2026-12-14T01:02:03Z").
std::string utc_now();

}  // namespace smarttaxi
