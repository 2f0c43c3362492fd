// smart-taxi train: one agent on one environment, with a run folder, the store, checkpoints
// and --resume.
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents/evaluate.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/run_folder.hpp"
#include "smarttaxi/session.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

namespace {

struct TrainOpts {
  RunFlags run;
  std::string out;
  std::string db = kDefaultDb;
  bool db_given = false;  // --db was on the command line
  bool no_db = false;
  std::string resume;
  bool quiet = false;
  bool no_plots = false;
};

// "runs/x/" and "runs/x" are one run: the path without trailing separators.
fs::path without_trailing_slash(const std::string& p) {
  std::string s = p;
  while (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

std::string store_name(const fs::path& dir) {
  fs::path abs = fs::absolute(dir).lexically_normal();
  if (!abs.has_filename() && abs.has_parent_path()) abs = abs.parent_path();
  const fs::path runs = fs::absolute("runs").lexically_normal();
  if (abs.parent_path() == runs) return abs.filename().string();
  return abs.string();
}

// Where a run is stored: its folder's .store (the store's absolute path and the run's name in
// it), written when the run starts, so that --resume from another working directory or without
// the run's --db finds the same record instead of making a new store or a second record. A
// "plots=no" line says it was started with --no-plots, which its --resume keeps.
struct StoredAs {
  std::string db;
  std::string name;
  bool none = false;      ///< trained with --no-db ("db=none"): its --resume records nothing either
  bool no_plots = false;  ///< trained with --no-plots ("plots=no"): its --resume draws none either
};
constexpr const char* kStoredAsFile = ".store";

std::optional<StoredAs> read_stored_as(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_regular_file(dir / kStoredAsFile, ec)) return std::nullopt;
  StoredAs r;
  std::istringstream in(read_file(dir / kStoredAsFile));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("db=", 0) == 0) r.db = line.substr(3);
    if (line.rfind("name=", 0) == 0) r.name = line.substr(5);
    if (line == "plots=no") r.no_plots = true;
  }
  if (r.db == "none" && r.name.empty()) {
    r.none = true;
    return r;
  }
  if (r.db.empty() || r.name.empty()) {
    throw Error(fmt::format("'{}' is damaged: it names no store and run (db=PATH, name=NAME lines)",
                            (dir / kStoredAsFile).string()));
  }
  return r;
}

// A run folder with its summary.json whose store record is not finished (killed in between):
// the store gets its rows and summary from the folder. False if the store has no such record.
bool complete_stored_run(const fs::path& dir, const std::string& db, const std::string& name) {
  std::error_code ec;
  if (!fs::exists(db, ec)) return false;
  Store store(db);
  const std::optional<RunRecord> r = store.find_run(name);
  if (!r || r->status == "finished") return false;
  const std::string summary = read_file(dir / "summary.json");
  double train_seconds = 0;
  try {
    train_seconds = nlohmann::json::parse(summary).at("train_seconds").get<double>();
  } catch (const nlohmann::json::exception&) {
    throw Error(fmt::format("'{}' is damaged: it is not a run summary", (dir / "summary.json").string()));
  }
  store.finish_run(r->id, "finished", train_seconds, summary, store_rows(dir / "metrics.csv", dir / "trips.csv"));
  fmt::print("run '{}' had finished; its record in {} is now complete\n", r->name, db);
  return true;
}

// What is wrong with a finished run folder (summary.json there): a final file missing, or a
// summary.json that is not a run summary; "" if nothing.
std::string finished_run_damage(const fs::path& dir) {
  std::error_code ec;
  // The logs are the run's record, not written from the checkpoint: without one, nothing is rebuilt.
  for (const char* f : {"metrics.csv", "trips.csv"}) {
    if (!fs::exists(dir / f, ec)) {
      throw Error(fmt::format("run '{}' has finished but its {} is missing, which its checkpoint cannot write again: "
                              "train it anew",
                              dir.string(), f));
    }
  }
  for (const char* f : {"q_table.csv", "q_table.npy", "q_table.bin", "policy.csv"}) {
    if (!fs::exists(dir / f, ec)) return fmt::format("its {} is missing", f);
  }
  try {
    const nlohmann::json j = nlohmann::json::parse(read_file(dir / "summary.json"));
    if (!j.is_object() || !j.contains("train_seconds")) return "its summary.json is not a run summary";
  } catch (const nlohmann::json::exception&) {
    return "its summary.json is damaged";
  }
  return {};
}

// Returns 0, or kInterruptedStatus if a signal stopped it (the run checkpointed, the store's run
// marked interrupted).
int train_main(TrainOpts o) {
  const StopSignals stop_signals;
  std::unique_ptr<FolderLock> lock;  // the run folder's, held until the end
  RunConfig config;
  fs::path dir;
  std::unique_ptr<TrainingSession> session;
  std::unique_ptr<RunWriter> writer;  // the run's logs and checkpoints
  RunMeta meta;
  meta.command_line = g_command_line;
  meta.started_at = utc_now();
  // Plots are drawn at the end: a missing gnuplot is found before any training or file (a
  // resumed run's once its folder says whether it draws them, below).
  if (o.resume.empty() && !o.no_plots) require_gnuplot("train");

  if (!o.resume.empty()) {
    if (o.run.any_given()) throw Error("--resume continues a run exactly as it was: give no other run settings");
    if (!o.out.empty()) throw Error("--resume continues a run in its own folder: give no --out");
    dir = without_trailing_slash(find_run_folder(o.resume).string());
    load_complete_toml(config, (dir / "config.toml").string());
    // The store and name the run started with, unless --db names another store.
    const std::optional<StoredAs> at = read_stored_as(dir);
    if (at && at->no_plots) o.no_plots = true;  // started with --no-plots: it draws none at its end either
    if (at && at->none) {
      if (!o.db_given) o.no_db = true;  // trained with --no-db: resumed without a store too, unless --db names one
    } else if (at) {
      if (!o.db_given) o.db = at->db;
      if (!o.db_given || fs::absolute(o.db).lexically_normal() == fs::path(at->db).lexically_normal()) meta.name = at->name;
    }
    if (meta.name.empty()) meta.name = store_name(dir);
    if (!o.no_plots) require_gnuplot("train");
    lock = std::make_unique<FolderLock>(dir, g_command_line);
    std::error_code ec;
    bool repair = false;
    // A write killed between its temporary file and the rename (write_file_atomic's
    // .NAME.tmp-PID-XXXXXXXX, up to a checkpoint's size) left it behind; the lock says none of
    // the run's is under way. Only the run's own files' names: a user's file is left alone.
    static const std::set<std::string, std::less<>> kOwn = {
        "config.toml", "summary.json", "checkpoint.bin", "q_table.csv", "q_table.npy", "q_table.bin",
        "policy.csv", "learning_curve.png", "steps.png", "income.png", "network.pt", ".store"};
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
      if (kOwn.count(atomic_temp_target(e.path().filename().string())) > 0) fs::remove(e.path(), ec);
    }
    if (fs::exists(dir / "summary.json", ec)) {
      // A final file lost or damaged since (summary.json, written last, says the others were
      // whole): written again from the final checkpoint, as a run killed before summary.json.
      if (const std::string damage = finished_run_damage(dir); !damage.empty()) {
        if (!fs::exists(dir / "checkpoint.bin", ec)) {
          throw Error(fmt::format("run '{}' has finished but {}, and its checkpoint.bin is gone: train it anew",
                                  dir.string(), damage));
        }
        fmt::print(stderr, "smart-taxi: note: run '{}' has finished but {}: its files are written again from its "
                           "checkpoint\n", dir.string(), damage);
        repair = true;  // summary.json stays until the run's files are written again (its last)
      }
    }
    if (!repair && fs::exists(dir / "summary.json", ec)) {
      // Killed after its last file and before the store had it finished: the store catches up.
      if (!o.no_db && complete_stored_run(dir, o.db, meta.name)) return 0;
      // Nothing left to do, as a batch run again skips its finished runs: said, not an error.
      fmt::print("run '{}' has already finished: nothing to resume (see {}/summary.json)\n", o.resume, dir.string());
      return 0;
    }
    if (std::optional<ResumedRun> r = resume_run(dir, config)) {
      if (!r->note.empty()) fmt::print(stderr, "smart-taxi: note: {}\n", r->note);
      session = std::make_unique<TrainingSession>(std::move(r->session));
      writer = std::make_unique<RunWriter>(std::move(r->writer));
    } else {
      session = std::make_unique<TrainingSession>(config);  // killed before its first checkpoint
    }
  } else {
    config = o.run.resolve();
    o.run.check_read_by({config.agent.algo});
    if (!is_learning_algo(config.agent.algo)) {
      throw Error(fmt::format("{} does not learn from episodes: use 'smart-taxi solve' (value/policy iteration) or "
                              "'smart-taxi bench learning --algos {}'",
                              config.agent.algo, config.agent.algo));
    }
    if (o.out.empty()) {
      // The folder is claimed below, once the store is open (a name of its own, not taken by
      // another train started in the same second).
      std::string name = fmt::format("{}-{}-seed{}-{}", config.agent.algo, config.env_id(), config.train.env_seed,
                                     utc_now().substr(0, 19));
      for (char& ch : name) {
        if (ch == ':') ch = '-';
      }
      dir = fs::path("runs") / name;
    } else {
      dir = without_trailing_slash(o.out);
      std::error_code ec;
      if (fs::exists(dir / "config.toml", ec)) {
        throw Error(fmt::format("'{}' already holds a run: continue it with --resume {} or choose another --out",
                                dir.string(), dir.string()));
      }
      // A folder of other files is not overwritten: a run's files (metrics.csv, summary.json,
      // ...) would replace the user's of the same names. Empty, or holding only hidden files, it
      // is taken: the lock file and the temporary file of config.toml that a run killed before
      // config.toml was in place leaves (.lock, .config.toml.tmp-PID-N), and a user's hidden
      // files, which no run file replaces.
      if (fs::is_directory(dir, ec)) {
        for (const fs::directory_entry& e : fs::directory_iterator(dir, ec)) {
          if (e.path().filename().string().rfind('.', 0) != 0) {
            throw Error(fmt::format("'{}' holds other files and no run (no config.toml): give --out a new or empty "
                                    "folder",
                                    dir.string()));
          }
        }
      }
    }
    session = std::make_unique<TrainingSession>(config);
  }
  // The session and the store come first, the new run folder after: a bad config or --db leaves
  // no half-made folder that a retry with the same --out would find taken.
  std::unique_ptr<Store> store;
  if (!o.no_db) {
    std::error_code ec;
    if (!o.resume.empty() && !fs::exists(o.db, ec)) {
      fmt::print(stderr, "smart-taxi: note: no store at {}: the resumed run is recorded in a new one (give --db if it "
                         "was stored elsewhere)\n",
                 o.db);
    }
    store = std::make_unique<Store>(o.db);
  }
  if (o.resume.empty() && o.out.empty()) {
    // A generated name: the first of NAME, NAME-2, ... that is neither a folder nor a run in the
    // store, claimed by creating the folder (which fails where another process made it first).
    dir = fresh_folder(dir.parent_path(), dir.filename().string(), /*claim=*/true,
                       [&](const fs::path& p) { return store && store->find_run(store_name(p)).has_value(); });
  }
  if (o.resume.empty()) meta.name = store_name(dir);
  if (store) {
    // The store's run of this name must be this folder's: a fresh train does not take over a
    // finished run of the same name (another folder runs/NAME of a store shared by several
    // projects, or one whose folder was removed) or one that another folder may still resume;
    // --resume does not take over another folder's run.
    if (const std::optional<RunRecord> r = store->find_run(meta.name)) {
      std::error_code ec;
      const std::string here = fs::absolute(dir).lexically_normal().string();
      const bool same_folder =
          r->folder.empty() || fs::path(r->folder).lexically_normal().string() == here ||
          (fs::exists(r->folder, ec) && fs::exists(dir, ec) && fs::equivalent(r->folder, dir, ec));
      const bool other_alive = !same_folder && fs::exists(fs::path(r->folder) / "config.toml", ec);
      const std::string db_flag = o.db != kDefaultDb ? " --db " + o.db : "";
      if (o.resume.empty() && r->status == "finished") {
        throw Error(fmt::format("the store {} already has a finished run '{}' (folder {}): remove it with "
                                "'smart-taxi runs rm {}{}', or give --out another folder",
                                o.db, meta.name, r->folder.empty() ? "-" : r->folder, meta.name, db_flag));
      }
      if (other_alive) {
        throw Error(fmt::format("the store {} has run '{}' of another folder, {}: continue that one with "
                                "'smart-taxi train --resume {}{}', or give --out another folder",
                                o.db, meta.name, r->folder, r->folder, db_flag));
      }
    }
  }
  if (o.resume.empty()) {
    ensure_writable_dir(dir);
    // One writer per folder, from before its first file: a second train with the same --out
    // started at the same moment is refused here (the lock goes with this process, however it ends).
    lock = std::make_unique<FolderLock>(dir, g_command_line);
    std::error_code ec;
    if (fs::exists(dir / "config.toml", ec)) {
      throw Error(fmt::format("'{}' already holds a run: continue it with --resume {} or choose another --out",
                              dir.string(), dir.string()));
    }
    write_file_atomic(dir / "config.toml", to_toml(config));
    const char* plots = o.no_plots ? "plots=no\n" : "";  // --no-plots, for --resume
    if (store) {
      write_file_atomic(dir / kStoredAsFile, fmt::format("db={}\nname={}\n{}", fs::absolute(o.db).lexically_normal().string(),
                                                         meta.name, plots));
    } else {
      write_file_atomic(dir / kStoredAsFile, fmt::format("db=none\n{}", plots));  // --no-db, for --resume
    }
  }
  if (!writer) writer = std::make_unique<RunWriter>(RunWriter::start(dir));

  std::int64_t run_id = 0;
  bool stored_finished = false;  // the store has it finished (the run folder was not complete)
  if (store) {
    std::optional<RunRecord> r;
    if (!o.resume.empty()) r = store->find_run(meta.name);  // a fresh run replaces an unfinished one (begin_run)
    if (r) {
      run_id = r->id;
      meta.started_at = r->started_at;
      stored_finished = r->status == "finished";
      if (!stored_finished && r->status != "running") store->set_status(run_id, "running");  // resumed
    } else {
      RunRecord rec = new_run_record(config, meta, "train");
      rec.folder = fs::absolute(dir).string();
      run_id = store->begin_run(rec);
    }
  }
  // An error (a full disk, ...) before the store has the run finished marks it failed there, if
  // the store can still take it; --resume continues it as after a kill.
  struct MarkFailed {
    Store* store;
    std::int64_t id;
    int exceptions = std::uncaught_exceptions();
    ~MarkFailed() {
      if (store == nullptr || std::uncaught_exceptions() <= exceptions) return;
      try {
        store->set_status(id, "failed");
      } catch (...) {
      }
    }
  } mark_failed{stored_finished ? nullptr : store.get(), run_id};

  // Exact check of the greedy policy after each episode (deterministic env only; incremental).
  session->track_first_optimal(1);
  session->track_exact_curve();  // metrics.csv's greedy_exact
  const std::int64_t total = config.train.episodes;
  Progress progress(total, "train", "episodes", !o.quiet);
  progress.add(session->episodes_done());
  writer->train(*session, total, [&](const EpisodeMetrics&) {
    progress.add(1);
    return !StopSignals::requested();
  });
  progress.finish();
  if (!session->finished()) {  // stopped by SIGINT/SIGTERM at an episode boundary
    writer->checkpoint(*session, true);
    if (store && !stored_finished) store->set_status(run_id, "interrupted");
    mark_failed.store = nullptr;
    std::string again = "smart-taxi train --resume " + dir.string();
    if (o.no_db) again += " --no-db";
    else if (o.db != kDefaultDb) again += " --db " + o.db;
    std::fflush(stdout);
    fmt::print(stderr, "smart-taxi: interrupted after episode {}; continue with: {}\n", session->episodes_done(), again);
    return kInterruptedStatus;
  }

  meta.finished_at = utc_now();
  const RunSummary summary = summarize(*session);
  writer->checkpoint(*session, true);
  // The run folder first (summary.json last), the store after: the store says "finished" only
  // when every file is written. A kill in between leaves the store's run "running" with its lock
  // free ("stale" in `runs`), which --resume completes from the folder. The store's rows are
  // read back from the logs as a stream.
  write_run_outputs(dir, *session, *writer, meta, summary, !o.no_plots);
  if (store) {
    if (!stored_finished) {
      store->finish_run(run_id, "finished", summary.train_seconds, summary_json(config, meta, summary),
                        store_rows(writer->metrics_path(), writer->trips_path()));
    }
    mark_failed.store = nullptr;
  }
  print_summary(stdout, config, summary);
  std::string extra;  // the agent's own files (a deep agent's network.pt)
  for (const auto& f : session->learner_files()) extra += " " + f.first;
  fmt::print("\nwrote {}/: config.toml metrics.csv summary.json q_table.csv q_table.npy q_table.bin policy.csv trips.csv checkpoint.bin{}{}\n",
             dir.string(), extra, o.no_plots ? "" : " learning_curve.png steps.png income.png");
  if (store) fmt::print("stored as run '{}' in {}\n", meta.name, o.db);
  return 0;
}

}  // namespace

void add_train(CLI::App& app) {
  auto o = std::make_shared<TrainOpts>();
  CLI::App* cmd = app.add_subcommand(
      "train",
      "Train one agent on one environment. Values come from the preset of the algorithm (tuned or\n"
      "paper), then the --config file, then the flags. Writes a run folder (config, metrics, summary,\n"
      "Q-table, trips, plots, checkpoint), records the run in the store, and prints a summary with\n"
      "the exact evaluation of the greedy policy against the optimum. A killed run continues with\n"
      "--resume and ends bit-identical to an uninterrupted one.\n\n"
      "Examples:\n"
      "  smart-taxi train                                  # tuned SARSA on Taxi-v3, 1000 episodes\n"
      "  smart-taxi train --preset paper                   # the study's setup, reported honestly\n"
      "  smart-taxi train --algo dyna-q --planning-steps 50 --episodes 300 --seed 7\n"
      "  smart-taxi train --algo q-learning --version v4 --rainy --episodes 20000 --out runs/rainy\n"
      "  smart-taxi train --resume runs/rainy              # after a crash or Ctrl-C");
  o->run.add_to(*cmd);
  cmd->add_option("--out", o->out, "Run folder (default: a new folder under runs/)")->check(non_empty_check());
  CLI::Option* db_opt =
      cmd->add_option("--db", o->db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  cmd->add_flag("--no-db", o->no_db, "Do not record the run in the store")->excludes(db_opt);
  cmd->add_option("--resume", o->resume, "Continue the run in this folder (or runs/NAME) from its checkpoint")
      ->check(CLI::Validator([](std::string& v) { return v.empty() ? std::string("names no run (an empty value)") : std::string(); },
                             "RUN"));
  cmd->add_flag("--quiet,-q", o->quiet, "No progress display");
  cmd->add_flag("--no-plots", o->no_plots, "Do not draw the PNG plots (kept by its --resume)");
  cmd->callback([o, cmd] {
    o->db_given = cmd->count("--db") > 0;
    exit_with(train_main(*o));
  });
}

}  // namespace smarttaxi::cli
