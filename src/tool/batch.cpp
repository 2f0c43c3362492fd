#include "smarttaxi/batch.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <map>
#include <set>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>
#include <utility>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/assess.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/run_config_read.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/session.hpp"
#include "smarttaxi/store_merge.hpp"

namespace smarttaxi {

namespace {

BatchResult from_summary(const RunSummary& s) {
  BatchResult r;
  r.done = true;
  r.exact_return = s.exact.exact_return;
  r.optimum = s.exact.optimum;
  r.optimal = s.exact.optimal();
  r.first_optimal_episode = s.first_optimal_episode;
  r.steps_to_optimal = s.steps_to_optimal;
  r.mean_return = s.mean_return;
  r.last100_mean_return = s.last100_mean_return;
  r.total_steps = s.total_steps;
  r.net_income = static_cast<double>(s.income.net()) / 100.0;
  r.net_per_trip = s.income.trips > 0 ? r.net_income / static_cast<double>(s.income.trips) : NAN;
  r.train_seconds = s.train_seconds;
  return r;
}

// A whole number of a summary: nlohmann would convert a float (1e300) to an integer, which is
// undefined behaviour beyond the integer's range.
std::int64_t whole(const nlohmann::json& j, const char* key) {
  const nlohmann::json& v = j.at(key);
  if (!v.is_number_integer()) throw Error(fmt::format("a run summary's field '{}' is not a whole number", key));
  return v.get<std::int64_t>();
}

BatchResult from_json_checked(const nlohmann::json& j) {
  BatchResult r;
  r.done = true;
  r.skipped = true;
  const auto& ex = j.at("exact_evaluation");
  r.exact_return = ex.at("greedy_mean_return").get<double>();
  r.optimum = ex.at("optimal_mean_return").get<double>();
  r.optimal = ex.at("optimal").get<bool>();
  r.first_optimal_episode = whole(j, "first_optimal_episode");
  r.steps_to_optimal = j.contains("steps_to_optimal") ? whole(j, "steps_to_optimal") : -1;
  r.mean_return = j.at("mean_return").get<double>();
  r.last100_mean_return = j.at("last100_mean_return").get<double>();
  r.total_steps = whole(j, "total_steps");
  r.net_income = j.at("income").at("net").get<double>();
  // No trips: no income per trip (the summary writes 0 there).
  r.net_per_trip = (j.at("income").contains("trips") ? whole(j.at("income"), "trips") : 1) > 0 ? j.at("income").at("net_per_trip").get<double>() : NAN;
  r.train_seconds = j.at("train_seconds").get<double>();
  return r;
}

BatchResult from_json(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    throw Error("a run summary is not valid JSON");
  }
  try {
    return from_json_checked(j);
  } catch (const nlohmann::json::exception& e) {
    throw Error(fmt::format("a run summary lacks a field: {}", e.what()));
  }
}

}  // namespace

BatchResult batch_result_from_summary(const std::string& summary_json) { return from_json(summary_json); }

ReturnCurve::ReturnCurve(std::int64_t episodes)
    : bin(std::max<std::int64_t>(1, (episodes + kMaxPoints - 1) / kMaxPoints)) {}

ReturnCurve stored_curve(Store& store, const RunRecord& run) {
  const std::vector<EpisodeRow> rows = store.episodes(run.id);
  ReturnCurve curve(static_cast<std::int64_t>(rows.size()));
  for (const EpisodeRow& e : rows) curve.add(e.ret);
  curve.finish();
  return curve;
}

BatchInterrupted::BatchInterrupted(std::size_t finished, std::size_t total)
    : Error(fmt::format("interrupted: {} of {} runs finished", finished, total)), finished_(finished), total_(total) {}

namespace {

bool stop_asked(const BatchOptions& o) { return o.stop_requested && o.stop_requested(); }

// The batch's writes to the store, by one thread of their own in the order they were posted:
// a commit (and now and then SQLite's checkpoint of its log, with its fsyncs) then never holds
// up a worker's training. A run is "running" in the store from its begin to its finish (or
// "interrupted", "failed") as before; a run whose finish was not yet written when the process
// was killed stays "running", as one killed while training, and the same batch runs it again.
class StoreWriter {
 public:
  StoreWriter(Store& store, std::size_t runs) : store_(store), ids_(runs, 0), thread_([this] { loop(); }) {}
  ~StoreWriter() { close(); }
  StoreWriter(const StoreWriter&) = delete;
  StoreWriter& operator=(const StoreWriter&) = delete;

  void begin(std::size_t run, RunRecord rec) { post(Op{Op::begin_op, run, std::move(rec), {}, 0, {}, {}}); }
  void finish(std::size_t run, double seconds, std::string summary, StoreRows rows) {
    post(Op{Op::finish_op, run, {}, "finished", seconds, std::move(summary), std::move(rows)});
  }
  void set_status(std::size_t run, std::string status) { post(Op{Op::mark_op, run, {}, std::move(status), 0, {}, {}}); }
  /// A write failed: the batch should stop (close() throws the error).
  bool failed() const { return failed_.load(); }
  /// Has the thread write what is posted now and then end, without waiting for it (close waits).
  void begin_close() {
    if (!thread_.joinable()) return;
    {
      std::lock_guard lock(mu_);
      closing_ = true;
    }
    cv_.notify_one();
  }
  /// Writes what is posted, ends the thread; throws the first write's error, if one failed.
  void close() {
    if (thread_.joinable()) {
      {
        std::lock_guard lock(mu_);
        closing_ = true;
      }
      cv_.notify_one();
      thread_.join();
    }
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

 private:
  struct Op {
    enum Kind { begin_op, finish_op, mark_op } kind;
    std::size_t run;
    RunRecord rec;
    std::string status;
    double seconds;
    std::string summary;
    StoreRows rows;
  };
  void post(Op op) {
    bool wake = false;
    {
      std::lock_guard lock(mu_);
      ops_.push_back(std::move(op));
      // The writer is woken by the first op; then it gathers until its commit is due.
      wake = !gathering_;
    }
    if (wake) cv_.notify_one();
  }
  void apply(Op& op) {
    std::int64_t& id = ids_[op.run];
    switch (op.kind) {
      case Op::begin_op: id = store_.begin_run(op.rec); break;
      case Op::finish_op: store_.finish_run(id, op.status, op.seconds, op.summary, op.rows); break;
      case Op::mark_op:
        if (id != 0) store_.set_status(id, op.status);
        break;
    }
  }
  // The batch's ops inside one commit. A run begun and finished in it is written by one insert
  // (Store::add_run) where its begin was: an update of its row after the begin rewrites the
  // whole row, its 4 KB of config with it (6% of the 800-run sweep's time, -j1, one core).
  void apply_together(std::vector<Op>& batch) {
    // next[k]: the index of the next op of batch[k]'s run (batch.size() if none).
    std::vector<std::size_t> next(batch.size(), batch.size());
    std::unordered_map<std::size_t, std::size_t> later;  // run -> its op seen last from the back
    for (std::size_t k = batch.size(); k-- > 0;) {
      auto [it, fresh] = later.try_emplace(batch[k].run, k);
      if (!fresh) {
        next[k] = it->second;
        it->second = k;
      }
    }
    std::vector<bool> taken(batch.size(), false);  // a finish written with its begin
    for (std::size_t k = 0; k < batch.size(); ++k) {
      if (taken[k]) continue;
      Op& op = batch[k];
      const std::size_t j = next[k];
      if (op.kind == Op::begin_op && j < batch.size() && batch[j].kind == Op::finish_op) {
        const Op& fin = batch[j];
        ids_[op.run] = store_.add_run(op.rec, fin.status, fin.seconds, fin.summary, fin.rows);
        taken[j] = true;
        continue;
      }
      apply(op);
    }
  }
  void loop() {
    std::vector<Op> batch;
    for (;;) {
      {
        std::unique_lock lock(mu_);
        cv_.wait(lock, [&] { return !ops_.empty() || closing_; });
        if (ops_.empty()) return;
        // The ops of the next few milliseconds go into the same commit: on one core the writer
        // woke at every post and committed a run's begin and its finish apart (8% of the
        // 800-run sweep -j1). A kill loses at most these milliseconds of finished runs (not
        // yet committed: the same batch runs them again).
        gathering_ = true;
        cv_.wait_for(lock, kGather, [&] { return closing_; });
        gathering_ = false;
        batch.swap(ops_);
      }
      // What came in meanwhile in one commit (the more a commit waits, the more it takes); if
      // one of them fails, none is kept, and they are written one by one, as they would alone.
      if (batch.size() > 1 && !failed_.load()) {
        std::vector<std::int64_t> ids_before;
        for (const Op& op : batch) ids_before.push_back(ids_[op.run]);
        try {
          store_.write_together([&] { apply_together(batch); });
          batch.clear();
          continue;
        } catch (...) {
          for (std::size_t k = 0; k < batch.size(); ++k) ids_[batch[k].run] = ids_before[k];
        }
      }
      for (Op& op : batch) {
        if (failed_.load()) {
          // After a failure only the statuses are still written (a run marked failed).
          if (op.kind != Op::mark_op) continue;
          try {
            apply(op);
          } catch (...) {
          }
          continue;
        }
        try {
          apply(op);
        } catch (...) {
          error_ = std::current_exception();
          failed_ = true;
          // A run whose rows could not be written (a full disk) is marked failed if the store
          // can still take that, as the worker itself did when it wrote them.
          if (op.kind == Op::finish_op) {
            try {
              store_.set_status(ids_[op.run], "failed");
            } catch (...) {
            }
          }
        }
      }
      batch.clear();
    }
  }
  Store& store_;
  std::vector<std::int64_t> ids_;  // per run of the batch: its id in the store (0 = not begun)
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<Op> ops_;
  bool closing_ = false;
  bool gathering_ = false;  // the writer waits for more ops before its commit
  static constexpr std::chrono::milliseconds kGather{20};
  std::atomic<bool> failed_{false};
  std::exception_ptr error_;
  std::thread thread_;  // last: starts once the rest is ready
};

// The result of run `index`, not done (and the store's run marked "interrupted") if
// o.stop_requested stopped it at an episode boundary.
BatchResult run_one(const BatchRun& run, std::size_t index, const BatchOptions& o, StoreWriter* store) {
  const RunConfig& c = run.config;
  RunMeta meta;
  meta.name = run.name;
  meta.command_line = o.command_line;
  meta.started_at = utc_now();
  if (store) {
    RunRecord rec = new_run_record(c, meta, o.kind);
    rec.group_name = o.group;
    rec.label = run.label;
    rec.folder = o.folder;
    store->begin(index, std::move(rec));
  }
  try {
    TrainingSession s(c);
    s.track_first_optimal(std::max(1, o.optimal_check_every));
    ReturnCurve curve(c.train.episodes);
    // The store's rows, as the episodes end (the session keeps no history), in the store's
    // compact form (about 20 bytes an episode).
    StoreRows rows;
    s.run_while(c.train.episodes, [&](const EpisodeMetrics& m) {
      if (o.keep_returns) curve.add(m.rec.ret);
      if (store) {
        rows.add(episode_row(m));
        for (const TripRecord& t : s.meter().episode_trips()) rows.add(trip_row(t));
      }
      return !stop_asked(o) && !(store && store->failed());
    });
    if (!s.finished()) {  // stopped between two episodes: nothing of it is kept
      // Stopped by the user, or because the store failed (the run cannot be kept: failed).
      if (store) store->set_status(index, stop_asked(o) || !store->failed() ? "interrupted" : "failed");
      return BatchResult();
    }
    const RunSummary summary = summarize(s);
    meta.finished_at = utc_now();
    if (store) {
      rows.seal();  // here, so that the writer thread has no chunk to copy
      store->finish(index, summary.train_seconds, summary_json(c, meta, summary), std::move(rows));
    }
    BatchResult r = from_summary(summary);
    curve.finish();
    r.curve = std::move(curve);
    return r;
  } catch (...) {
    // An error (a full disk, ...) before the run finished: marked failed if the store can still
    // take it; the same sweep run again replaces it.
    if (store) store->set_status(index, "failed");
    throw;
  }
}

// A stored run's config is the one asked for: the same text once both are written by this
// smart-taxi (a config stored by an older one may lack keys that have defaults now).
bool same_config(const std::string& stored_toml, const RunConfig& config) {
  RunConfig back;
  try {
    apply_toml(back, stored_toml, "the store");
  } catch (const Error&) {
    return false;
  }
  return to_toml(back) == to_toml(config);
}

// The run of the store with this run's name if it is finished (its results can be taken), or
// nullopt. Throws smarttaxi::Error if it is finished with another config.
std::optional<RunRecord> finished_in_store(Store& store, const BatchRun& run) {
  std::optional<RunRecord> rec = store.find_run(run.name);
  if (!rec || rec->status != "finished") return std::nullopt;
  if (!same_config(rec->config_toml, run.config)) {
    throw Error(fmt::format("run '{}' is already in the store with another config: use another --name (or --db) "
                            "for these settings",
                            run.name));
  }
  return rec;
}

}  // namespace

void check_stored_runs(const std::vector<BatchRun>& runs, Store& store, const std::string& group,
                       const std::string& kind) {
  store.read_together([&] {
    for (const BatchRun& r : runs) (void)finished_in_store(store, r);
    if (group.empty()) return;
    std::map<std::string, std::string> by_label;  // label -> config without seeds
    for (const BatchRun& r : runs) by_label.emplace(r.label, toml_without_seeds(r.config));
    // One stored run per label is compared (every batch that added to the group passed this
    // check, so its runs of a label agree): a re-run of an 800-run sweep parses 80 configs.
    std::set<std::string> checked;
    for (const RunRecord& rec : store.list_runs(group)) {
      if (!kind.empty() && rec.kind != kind) {
        throw Error(fmt::format("the group '{}' of the store holds the runs of a {} (run '{}'): this {} needs another "
                                "--name",
                                group, rec.kind, rec.name, kind));
      }
      const auto it = by_label.find(rec.label);
      if (it == by_label.end() || !checked.insert(rec.label).second) continue;
      if (stored_toml_without_seeds(rec.config_toml) != it->second) {  // "" if unreadable: differs too
        throw Error(fmt::format("the group '{}' holds runs of '{}' with other settings than this {}'s (run '{}'): the "
                                "runs of one label differ only in their seeds, so give these settings another --name",
                                group, rec.label, kind.empty() ? "batch" : kind, rec.name));
      }
    }
  });
}

std::vector<BatchResult> run_batch(const std::vector<BatchRun>& runs, const BatchOptions& o, Store* store,
                                   const std::function<void(std::size_t)>& on_done) {
  for (const BatchRun& r : runs) r.config.validate();
  if (o.shard_count < 1 || o.shard_index < 0 || o.shard_index >= o.shard_count) {
    throw Error(fmt::format("shard {}/{} is out of range: expected I/N with 0 <= I < N", o.shard_index, o.shard_count));
  }
  std::vector<BatchResult> results(runs.size());
  if (store) {
    // A finished run of another config throws here, before any run starts.
    store->read_together([&] {
      for (std::size_t i = 0; i < runs.size(); ++i) {
        if (auto rec = finished_in_store(*store, runs[i])) {
          results[i] = from_json(rec->summary_json);
          if (o.keep_returns) results[i].curve = stored_curve(*store, *rec);
        }
      }
    });
  }
  unsigned jobs = o.jobs > 0 ? static_cast<unsigned>(o.jobs) : std::max(1U, std::thread::hardware_concurrency());
  jobs = std::min<unsigned>(jobs, static_cast<unsigned>(std::max<std::size_t>(1, runs.size())));
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr error;
  std::mutex mu;
  std::optional<StoreWriter> writer;
  if (store) writer.emplace(*store, runs.size());
  auto worker = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= runs.size() || failed.load() || stop_asked(o) || (writer && writer->failed())) return;
      const bool mine = static_cast<int>(i % static_cast<std::size_t>(std::max(1, o.shard_count))) == o.shard_index;
      if (!results[i].done && mine) {
        try {
          results[i] = run_one(runs[i], i, o, writer ? &*writer : nullptr);
          if (!results[i].done) return;  // interrupted
        } catch (...) {
          std::lock_guard lock(mu);
          if (!error) error = std::current_exception();
          failed = true;
          return;
        }
      }
      if (on_done) {
        std::lock_guard lock(mu);
        on_done(i);
      }
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < jobs; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (!error && !stop_asked(o) && o.while_storing) {
    if (writer) writer->begin_close();  // the last commit runs beside the callback
    try {
      o.while_storing(results);
    } catch (...) {
      error = std::current_exception();
    }
  }
  if (writer) {
    // Every write done (the store holds every run finished here) before an error or a stop
    // is reported; a worker's error comes first, else the store's.
    try {
      writer->close();
    } catch (...) {
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
  if (stop_asked(o)) {
    // Stopped before every run of this shard was done: no results, only the count.
    // Counted over this shard's runs (a shard said "5 of 12" for its 6).
    bool all_mine_done = true;
    std::size_t finished = 0;
    std::size_t mine = 0;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      if (static_cast<int>(i % static_cast<std::size_t>(o.shard_count)) != o.shard_index) continue;
      ++mine;
      if (results[i].done) ++finished;
      else all_mine_done = false;
    }
    if (!all_mine_done) throw BatchInterrupted(finished, mine);
  }
  return results;
}

double quantile(std::vector<double> v, double p) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  if (frac == 0 || v[hi] == v[lo]) return v[lo];  // also keeps +inf (a censored value) from giving NaN
  return v[lo] + frac * (v[hi] - v[lo]);
}

MedianCi median_ci(std::vector<double> v) {
  MedianCi m;
  m.n = v.size();
  if (v.empty()) {
    m.median = m.lo = m.hi = NAN;
    return m;
  }
  std::sort(v.begin(), v.end());
  m.median = quantile(v, 0.5);
  const std::size_t n = v.size();
  if (n < 6) {
    m.lo = v.front();
    m.hi = v.back();
    return m;
  }
  // Largest k with P(Binomial(n, 1/2) < k) <= 2.5%: the interval [x_(k), x_(n-k+1)] (1-based)
  // covers the median with probability >= 95%. The probabilities in logs: 0.5^n underflows to 0
  // from n = 1075 on, and the interval came out as [max, min].
  const double log_half_n = static_cast<double>(n) * std::log(0.5);
  double cdf = 0;
  double log_binom = 0;  // log C(n, j)
  std::size_t k = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const double pmf = std::exp(log_binom + log_half_n);  // P(X = j)
    if (cdf + pmf > 0.025) break;
    cdf += pmf;
    log_binom += std::log(static_cast<double>(n - j) / static_cast<double>(j + 1));
    k = j + 1;
  }
  k = std::max<std::size_t>(k, 1);
  m.lo = v[k - 1];
  m.hi = v[n - k];
  return m;
}

}  // namespace smarttaxi
