/// @file run_folder.hpp
/// What a training run leaves behind, in its folder: the resolved config (config.toml), the
/// per-episode metrics (metrics.csv), a summary (summary.json), the Q-table (q_table.csv, its
/// argmax-safe view, and q_table.bin, the real values), the greedy policy (policy.csv), the trip
/// ledger (trips.csv), plots (learning_curve.png, steps.png, income.png) and the latest
/// checkpoint (checkpoint.bin). Every file is written whole or not at all.
///
/// While a run trains, its records go as episodes end to two append-only logs,
/// metrics.csv.part and trips.csv.part (the rows so far; a reader of a run in progress reads
/// those), renamed to metrics.csv and trips.csv when the run has finished. A checkpoint holds
/// where the logs stood; a resume cuts them back there and appends, so a run killed at any
/// moment and resumed writes the same files as an uninterrupted one.
#pragma once

#include <array>
#include <chrono>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <limits>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "smarttaxi/assess.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi {

/// Facts about a run that are not in its config.
struct RunMeta {
  std::string name;          ///< the run's name (its folder's name)
  std::string command_line;  ///< how it was started
  std::string started_at;    ///< ISO 8601 UTC
  std::string finished_at;
};

/// The store's record of a run starting now: name, algorithm, seed, config, command line, tool
/// version and start time from `config` and `meta`, with the store's `kind` ("train", "compare",
/// "sweep"); group, label and folder are the caller's.
RunRecord new_run_record(const RunConfig& config, const RunMeta& meta, const std::string& kind);

/// The figures of a finished run, as the summary table and summary.json show them.
struct RunSummary {
  std::int64_t episodes = 0;
  std::int64_t total_steps = 0;
  double mean_return = 0;
  double last100_mean_return = 0;
  double mean_steps = 0;
  std::int64_t penalties = 0;
  double success_rate = 0;
  Assessment exact;
  IncomeTotals income;
  PerWeather<IncomeTotals> income_by_weather{};
  double train_seconds = 0;
  /// Episodes until the greedy policy was first exactly optimal (-1 if not recorded / never).
  std::int64_t first_optimal_episode = -1;
  /// Env steps until then (-1 if not recorded / never).
  std::int64_t steps_to_optimal = -1;
};

/// Computes the summary of a session (its assessment included; the first optimal episode and its
/// steps as the session tracked them, see TrainingSession::track_first_optimal), from its running
/// sums.
RunSummary summarize(const TrainingSession& session);

/// The version string of this build ("smart-taxi 0.1.0").
std::string tool_version();

/// summary.json's text.
std::string summary_json(const RunConfig& config, const RunMeta& meta, const RunSummary& s);
/// summary.json's "exact_evaluation" object without its sampled_* keys, as compact JSON text
/// (`eval --json` shows the same object).
std::string exact_evaluation_json(const Assessment& a);
/// summary.json's "income" object (the totals; per weather on a weather env), as compact JSON
/// text (`eval --json` shows the same object).
std::string income_json(const RunConfig& config, const RunSummary& s);
/// metrics.csv's text: episode,return,steps,penalties,success,truncated,epsilon,alpha,fare,income,weather,start
std::string metrics_csv(const std::vector<EpisodeMetrics>& episodes);
/// What q_table.csv and q_table.npy hold: the session's exploit_view (actions outside the exploit
/// mask are -inf), so that the lowest-index argmax of each row is the session's greedy policy.
/// The .npy (encode_npy_f64) is read by np.load bit for bit; pandas' default CSV parser can read
/// a value one unit in the last place off.
QTable argmax_safe_q(const TrainingSession& session);
/// policy.csv's text: header `s,action`, one row per observation, the greedy action.
std::string policy_csv(const Policy& policy);
/// metrics.csv's header line (with its line break).
std::string_view metrics_csv_header();
/// Appends metrics.csv rows to a string, fast (the formatted ε and α of the previous row are
/// reused while they stay the same).
class MetricsRowWriter {
 public:
  void append(std::string& out, const EpisodeMetrics& m);
  /// Room `write` needs at its pointer: a row's 13 fields of at most 32 characters each, and the
  /// scratch bytes the number writers may store past a row's end.
  static constexpr std::size_t kRowRoom = 512;
  /// Writes append's row at `p` (room for kRowRoom bytes); returns its end.
  char* write(char* p, const EpisodeMetrics& m);

 private:
  /// A field's text and its comma in a fixed block, so a row copies it with one fixed-size
  /// copy (a std::string's copy of its few bytes was a call of memmove).
  struct Field {
    std::array<char, 32> text{};  ///< the text, then the comma
    std::uint8_t size = 0;        ///< with the comma
    void set(std::string_view t);
  };
  /// A float column (ε, α): its text kept while the value's bits stay the same, since
  /// python_float_repr is slow and the values change rarely (+0.0 and -0.0 differ in bits, so
  /// are never mixed up).
  struct FloatField {
    double value = 0;
    Field field = make_field("0.0");
    const Field& of(double v);
  };
  DecimalCounter episode_;
  FloatField epsilon_, alpha_;
  static Field make_field(std::string_view t) {
    Field f;
    f.set(t);
    return f;
  }
};

/// A row of metrics.csv as read back (money in cents).
struct MetricsRow {
  std::int64_t episode = 0;
  double ret = 0;
  std::int64_t steps = 0;
  std::int64_t penalties = 0;
  bool success = false;
  bool truncated = false;
  double epsilon = 0;
  double alpha = 0;
  Cents fare = 0;
  Cents income = 0;
  std::string weather;
  std::int64_t start = 0;
  double greedy_exact = 0;  ///< NaN where the row's cell is empty
};
/// Calls `f` with each row of the metrics log or file at `path`, in order. Throws
/// smarttaxi::Error naming the file and line on a row this tool does not write.
void for_each_metrics_row(const std::filesystem::path& path, const std::function<void(const MetricsRow&)>& f);
/// Calls `f` with each row of the trips log or file at `path` (as a store row), in order.
void for_each_trip_row(const std::filesystem::path& path, const std::function<void(const TripRow&)>& f);

/// The logs and checkpoints of a run training in its folder. Checkpoints between durable ones
/// are written in place to checkpoint.bin.part, through a shared mapping of the file (a copy in
/// memory, no system call: replacing a file by a rename costs about 100 microseconds of the
/// system's time on ext4, a write of it a few); durable ones (flushed to disk) go to
/// checkpoint.bin. A resume takes the newer of the two that is whole (resume_run). The logs'
/// rows are written out in batches: the rows a checkpoint.bin.part counts that are not in the
/// logs yet are in that file with it (the log tails), and a resume from it appends them to the
/// logs; a durable checkpoint writes every row out first.
class RunWriter {
 public:
  /// Durable checkpoints (logs, checkpoint and folder flushed to disk) at most this far apart
  /// while training (and the first one); every checkpoint survives a kill of the process.
  static constexpr std::chrono::seconds kDurableEvery{5};

  /// Starts the logs of a fresh run in `dir` (which must exist); logs of an earlier start that
  /// was killed before its first checkpoint are replaced.
  static RunWriter start(const std::filesystem::path& dir);
  /// Continues the logs of a run resumed from a checkpoint that recorded `at`: they are cut back
  /// to it. Throws smarttaxi::Error if a log is missing or does not hold what the checkpoint says.
  static RunWriter resume(const std::filesystem::path& dir, const LogPositions& at);
  RunWriter(RunWriter&& o) noexcept;
  RunWriter& operator=(RunWriter&&) = delete;
  ~RunWriter();

  /// Appends an episode's records (its metrics row and its trips).
  void append(const EpisodeMetrics& m, std::span<const TripRecord> trips);
  /// Where the logs stand, rows not yet written out included.
  LogPositions positions() const;
  /// Writes the rows kept in memory out to the logs.
  void flush();
  /// Flushes the logs and writes `session`'s checkpoint with their positions. `durable`: on disk
  /// (checkpoint.bin) before returning, else only if the last durable one is kDurableEvery old.
  void checkpoint(const TrainingSession& session, bool durable);
  /// Trains up to `max_episodes` more episodes of `session`, every record appended, a checkpoint
  /// after each config.checkpoint_every episodes (none if 0); stops after an episode for which
  /// `keep_going` returns false. Returns the episodes run.
  std::int64_t train(TrainingSession& session, std::int64_t max_episodes,
                     const std::function<bool(const EpisodeMetrics&)>& keep_going = {});
  /// The run has finished (its final checkpoint written durable): the logs are flushed to disk
  /// and become metrics.csv and trips.csv; checkpoint.bin.part is removed.
  void finish();
  /// The logs' current paths (metrics.csv.part / trips.csv.part, after finish metrics.csv / trips.csv).
  std::filesystem::path metrics_path() const;
  std::filesystem::path trips_path() const;

 private:
  /// A log's rows not yet written out: bytes the row writers write into in place (through a
  /// std::string each row would be copied from the stack once more).
  class RowBuffer {
   public:
    RowBuffer() = default;
    RowBuffer(RowBuffer&& o) noexcept
        : data_(std::move(o.data_)), size_(std::exchange(o.size_, 0)), capacity_(std::exchange(o.capacity_, 0)) {}
    RowBuffer& operator=(RowBuffer&& o) noexcept {
      data_ = std::move(o.data_);
      size_ = std::exchange(o.size_, 0);
      capacity_ = std::exchange(o.capacity_, 0);
      return *this;
    }
    /// The end of the rows, with at least n bytes free after it.
    char* room(std::size_t n) {
      if (capacity_ - size_ < n) grow(size_ + n);
      return data_.get() + size_;
    }
    /// The rows now end at `end` (written after room()'s pointer, within its room).
    void commit(const char* end) { size_ = static_cast<std::size_t>(end - data_.get()); }
    void append(std::string_view text) {
      std::memcpy(room(text.size()), text.data(), text.size());
      size_ += text.size();
    }
    std::string_view view() const { return {data_.get(), size_}; }
    std::size_t size() const { return size_; }
    void clear() { size_ = 0; }

   private:
    void grow(std::size_t need);
    std::unique_ptr<char[]> data_;
    std::size_t size_ = 0;
    std::size_t capacity_ = 0;
  };
  struct Log {
    std::filesystem::path part, final;
    int fd = -1;
    RowBuffer buffer;  // rows not yet written to fd
    LogMark mark;        // buffer included
    std::uint64_t checkpointed = 0;  // bytes the last durable checkpoint counts
    std::size_t in_slot = 0;         // bytes of buffer copied to its tail in checkpoint.bin.part
    std::uint32_t slot_crc = 0;      // their CRC-32
    // CRC-32 of the log's bytes up to crc_in_buffer bytes of buffer (the ones written to fd
    // before them), carried forward as rows come (advance_crc): a checkpoint's is then the new
    // rows' alone, not its whole buffer's again.
    mutable std::uint32_t crc = 0;
    mutable std::size_t crc_in_buffer = 0;
    bool finished = false;
  };
  explicit RunWriter(const std::filesystem::path& dir);
  void write_out(Log& log);
  static void advance_crc(const Log& log);
  void write_checkpoint(const TrainingSession& session, bool durable);
  void write_slot();
  void cut_back();

  std::filesystem::path dir_;
  Log metrics_, trips_;
  MetricsRowWriter rows_;
  LedgerRowWriter trip_rows_;
  std::chrono::steady_clock::time_point last_durable_;
  bool durable_once_ = false;
  void unmap_slot();
  int slot_fd_ = -1;  // checkpoint.bin.part
  std::size_t slot_size_ = 0;
  char* slot_map_ = nullptr;  // its shared mapping (slot_size_ bytes), if mapped
  std::string bytes_;         // the last checkpoint's bytes (the buffer reused)
};

/// A run resumed from its folder: the session and its logs.
struct ResumedRun {
  TrainingSession session;
  RunWriter writer;
  /// Empty, or a line for the user when one of the two checkpoints did not resume and the run
  /// continues from the other: which, why, and from which episode.
  std::string note;
};
/// Resumes the run of `config` in `dir` from the newer whole checkpoint of checkpoint.bin and
/// checkpoint.bin.part; nullopt if it has none (killed before its first checkpoint). Throws
/// smarttaxi::Error (checkpoint.bin's, else checkpoint.bin.part's) if none resumes.
std::optional<ResumedRun> resume_run(const std::filesystem::path& dir, const RunConfig& config);

/// Writes every output file of a finished session into `dir` (which must exist) except the
/// logs, which `writer` finishes (metrics.csv, trips.csv). With `plots` false the PNG plots are
/// skipped (sweeps of many runs).
void write_run_outputs(const std::filesystem::path& dir, const TrainingSession& session, RunWriter& writer,
                       const RunMeta& meta, const RunSummary& summary, bool plots = true);

/// Writes the learning curve, steps and income plots of the metrics file `metrics` into `dir`.
/// The learning curve draws the greedy policy's exact mean return (the greedy_exact column, where
/// present) beside the sampled returns, and `optimum` (the optimal mean return; NaN = none) as a line.
/// `command`: the command line that made them, shown on each (LinePlot::footnote). `income_returns`:
/// the returns are the metered income (`--reward income`), said on the learning curve's axis.
void write_run_plots(const std::filesystem::path& dir, const std::string& title, const std::filesystem::path& metrics,
                     double optimum = std::numeric_limits<double>::quiet_NaN(), const std::string& command = "",
                     bool income_returns = false);

/// The store rows of a run from its logs, in the store's compact form (read as a stream: no
/// row object per episode is kept).
StoreRows store_rows(const std::filesystem::path& metrics, const std::filesystem::path& trips);
/// The store rows of a run from its logs (episodes and trips).
std::vector<EpisodeRow> episode_rows(const std::filesystem::path& metrics);
std::vector<TripRow> trip_rows(const std::filesystem::path& trips);
/// A store row of an episode's metrics, and of a trip.
EpisodeRow episode_row(const EpisodeMetrics& m);
TripRow trip_row(const TripRecord& t);

}  // namespace smarttaxi
