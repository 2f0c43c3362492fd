// smart-taxi runs: the runs recorded in the experiment store, as a table or as CSV.
#include <algorithm>
#include <array>
#include <map>
#include <string_view>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi::cli {

namespace {

struct RunsOpts {
  std::string db = kDefaultDb;
  std::string group;
  std::string kind;
  std::string status;
  std::int64_t limit = 0;
  bool csv = false;
  std::vector<std::string> remove;  // runs rm NAME...
  std::string export_name;           // runs export NAME
  bool trips = false;                // runs export --trips
};

// What a run's status is now: "running" in the store but the lock of its folder is free means
// its process died (SIGKILL, a crash, a power cut): "stale".
std::string shown_status(const RunRecord& r) {
  if (r.status == "running" && !r.folder.empty()) {
    std::error_code ec;
    if (!std::filesystem::is_directory(r.folder, ec) || !FolderLock::held(r.folder)) return "stale";
  }
  return r.status;
}

std::unique_ptr<Store> open_existing(const std::string& db, Store::Access access) {
  std::error_code ec;
  if (!std::filesystem::exists(db, ec)) {
    throw Error(fmt::format("no store at {} (train a run first, or choose one with --db)", db));
  }
  // SQLite takes an empty file for an empty database and the store would make its tables there:
  // a command that lists or removes runs does not turn the user's file into a store.
  if (std::filesystem::is_regular_file(db, ec) && std::filesystem::file_size(db, ec) == 0 && !ec) {
    throw Error(fmt::format("{} is an empty file, not a store (train a run first, or choose one with --db)", db));
  }
  if (access == Store::Access::read) return open_store_to_read(db);
  return std::make_unique<Store>(db);
}

// What a row shows, taken from the record, its config and its summary.
struct RunRow {
  const RunRecord* rec = nullptr;
  std::string status;                    // the store's, or "stale"
  std::string env;                       // "" if the config cannot be read
  std::optional<std::int64_t> episodes;  // finished runs: episodes trained
  std::optional<double> exact, optimum;  // the greedy policy's exact return and the optimum
  std::optional<bool> optimal;
};

// The parts of a stored config that name its env: every table but [agent] and [train] (the
// runs of a sweep share them, so the config is read once per env, not once per run).
std::string env_part(const std::string& toml) {
  std::string out;
  bool keep = true;
  std::size_t pos = 0;
  while (pos < toml.size()) {
    std::size_t nl = toml.find('\n', pos);
    if (nl == std::string::npos) nl = toml.size();
    const std::string_view line(toml.data() + pos, nl - pos);
    if (line.starts_with("[")) keep = !line.starts_with("[agent]") && !line.starts_with("[train]");
    if (keep) out.append(line).push_back('\n');
    pos = nl + 1;
  }
  return out;
}

RunRow describe(const RunRecord& r) {
  static std::map<std::string, std::string> env_of;  // env_part -> env id
  RunRow row;
  row.rec = &r;
  row.status = shown_status(r);
  const std::string key = env_part(r.config_toml);
  if (const auto it = env_of.find(key); it != env_of.end()) {
    row.env = it->second;
  } else {
    try {
      RunConfig c;
      apply_toml(c, r.config_toml, "the stored config");
      row.env = c.env_id();
      env_of.emplace(key, row.env);
    } catch (const Error&) {
      // A config this version cannot read: the row shows "?".
    }
  }
  if (!r.summary_json.empty()) {
    const nlohmann::json j = nlohmann::json::parse(r.summary_json, nullptr, /*allow_exceptions=*/false);
    if (j.is_object()) {
      if (j.contains("episodes") && j["episodes"].is_number()) row.episodes = j["episodes"].get<std::int64_t>();
      if (j.contains("exact_evaluation") && j["exact_evaluation"].is_object()) {
        const nlohmann::json& e = j["exact_evaluation"];
        if (e.contains("greedy_mean_return") && e["greedy_mean_return"].is_number()) {
          row.exact = e["greedy_mean_return"].get<double>();
        }
        if (e.contains("optimal_mean_return") && e["optimal_mean_return"].is_number()) {
          row.optimum = e["optimal_mean_return"].get<double>();
        }
        if (e.contains("optimal") && e["optimal"].is_boolean()) row.optimal = e["optimal"].get<bool>();
      }
    }
  }
  return row;
}

std::string opt_number(const std::optional<double>& x) { return x ? python_float_repr(*x) : ""; }

void print_csv(const std::vector<RunRow>& rows) {
  fmt::print(
      "name,kind,group,label,algo,env,seed,status,episodes,exact_return,optimum,optimal,wall_seconds,started_at,"
      "finished_at,folder\n");
  for (const RunRow& w : rows) {
    const RunRecord& r = *w.rec;
    const std::array<std::string, 16> f = {
        r.name,
        r.kind,
        r.group_name,
        r.label,
        r.algo,
        w.env,
        r.seed,
        w.status,
        w.episodes ? std::to_string(*w.episodes) : "",
        opt_number(w.exact),
        opt_number(w.optimum),
        w.optimal ? (*w.optimal ? "true" : "false") : "",
        r.status == "finished" ? python_float_repr(r.wall_seconds) : "",
        r.started_at,
        r.finished_at,
        r.folder};
    std::string line;
    for (std::size_t i = 0; i < f.size(); ++i) {
      if (i) line += ',';
      line += csv_field(f[i]);
    }
    fmt::print("{}\n", line);
  }
}

void print_table(const std::vector<RunRow>& rows, const std::string& db, std::int64_t limit) {
  std::vector<std::array<std::string, 10>> cells;
  cells.push_back({"name", "kind", "algo", "env", "seed", "status", "episodes", "exact / optimum", "train time", "started"});
  for (const RunRow& w : rows) {
    const RunRecord& r = *w.rec;
    std::string exact = "-";
    if (w.exact && w.optimum) {
      exact = fmt::format("{:.3f} / {:.3f}{}", *w.exact, *w.optimum, w.optimal && *w.optimal ? " (optimal)" : "");
    }
    cells.push_back({r.name, r.kind.empty() ? "-" : r.kind, r.algo, w.env.empty() ? "?" : w.env, r.seed, w.status,
                     w.episodes ? std::to_string(*w.episodes) : "-", exact,
                     r.status == "finished" ? format_seconds(r.wall_seconds) : "-", r.started_at});
  }
  std::array<std::size_t, 10> width{};
  for (const auto& c : cells) {
    for (std::size_t i = 0; i < c.size(); ++i) width[i] = std::max(width[i], c[i].size());
  }
  for (const auto& c : cells) {
    std::string line;
    for (std::size_t i = 0; i < c.size(); ++i) {
      if (i) line += "  ";
      // Numbers right-aligned, text left-aligned.
      const bool right = i == 4 || i == 6 || i == 8;
      line += right ? fmt::format("{:>{}}", c[i], width[i]) : fmt::format("{:<{}}", c[i], width[i]);
    }
    while (!line.empty() && line.back() == ' ') line.pop_back();
    fmt::print("{}\n", line);
  }
  // A --limit that cut the list says so: "3 runs in DB" read as all the store held.
  const bool cut = limit > 0 && static_cast<std::int64_t>(rows.size()) == limit;
  fmt::print("{} run{} in {}{}\n", rows.size(), rows.size() == 1 ? "" : "s", db,
             cut ? fmt::format(" (--limit {}: the newest; there may be more)", limit) : std::string());
}

void runs_main(const RunsOpts& o) {
  if (o.limit < 0) throw Error(fmt::format("--limit must be >= 0 (0 = all), got {}", o.limit));
  const std::unique_ptr<Store> store = open_existing(o.db, Store::Access::read);
  RunFilter f;
  f.group_name = o.group;
  f.kind = o.kind;
  // "stale" is "running" in the store with its lock free: selected after reading.
  f.status = o.status == "stale" ? "running" : o.status;
  f.limit = o.status == "stale" || o.status == "running" ? 0 : o.limit;
  const std::vector<RunRecord> runs = store->list_runs(f);
  std::vector<RunRow> rows;
  rows.reserve(runs.size());
  for (const RunRecord& r : runs) {
    RunRow row = describe(r);
    if (!o.status.empty() && row.status != o.status) continue;
    if (o.limit > 0 && static_cast<std::int64_t>(rows.size()) >= o.limit) break;
    rows.push_back(std::move(row));
  }
  if (o.csv) {
    print_csv(rows);
  } else {
    print_table(rows, o.db, o.limit);
  }
}

// A stored run by its name, or by the folder it was trained in as the user typed it (a train
// run's name is its folder's absolute path: `runs export r_sarsa` after `train --out r_sarsa`).
std::optional<RunRecord> find_named_run(Store& store, const std::string& name) {
  if (std::optional<RunRecord> r = store.find_run(name)) return r;
  // The folder need not exist any more (a run's folder deleted, then its row removed).
  std::error_code ec;
  const std::filesystem::path abs = std::filesystem::absolute(name, ec);
  if (ec) return std::nullopt;
  for (const std::filesystem::path& p : {abs.lexically_normal(), std::filesystem::weakly_canonical(abs, ec)}) {
    std::string path = p.string();
    while (path.size() > 1 && path.back() == '/') path.pop_back();
    if (path.empty()) continue;
    if (std::optional<RunRecord> r = store.find_run(path)) return r;
  }
  return std::nullopt;
}

void runs_rm_main(const RunsOpts& o) {
  const std::unique_ptr<Store> store = open_existing(o.db, Store::Access::write);
  // All checked first: one unknown or busy name removes nothing. A run of a group that a
  // compare or sweep is writing is busy too (its finished runs were removed under it, and its
  // results.csv then disagreed with the store): the group's lock is held while removing.
  std::map<std::string, std::unique_ptr<GroupLock>> groups;
  std::vector<std::string> names;  // as the store names them
  for (const std::string& name : o.remove) {
    const std::optional<RunRecord> r = find_named_run(*store, name);
    if (!r) throw Error(fmt::format("no run '{}' in {} (see 'smart-taxi runs')", name, o.db));
    if (std::find(names.begin(), names.end(), r->name) != names.end()) continue;  // named twice (r1 and r1/)
    names.push_back(r->name);
    if (r->status == "running" && shown_status(*r) == "running") {
      throw Error(fmt::format("run '{}' is running (its folder {} is in use): stop it first", name, r->folder));
    }
    if (!r->group_name.empty() && groups.count(r->group_name) == 0) {
      groups[r->group_name] = std::make_unique<GroupLock>(o.db, r->group_name, g_command_line, "wait for it to end");
    }
  }
  for (const std::string& name : names) store->remove_run(name);
  fmt::print("removed {} from {}\n", count_of(static_cast<long long>(names.size()), "run"), o.db);
}

// `runs export NAME`: the run's episodes (or trips) as the store keeps them, as CSV on stdout:
// a batch run's per-episode rows are in the store only (compare and sweep write no metrics.csv).
void runs_export_main(const RunsOpts& o) {
  const std::unique_ptr<Store> store = open_existing(o.db, Store::Access::read);
  const std::optional<RunRecord> r = find_named_run(*store, o.export_name);
  if (!r) throw Error(fmt::format("no run '{}' in {} (see 'smart-taxi runs')", o.export_name, o.db));
  // The header, then each row, written out in pieces of about 64 KB (a long run's text is not
  // held whole).
  const auto print = [](const char* header, const auto& rows, const auto& row) {
    fmt::memory_buffer out;
    fmt::format_to(std::back_inserter(out), "{}\n", header);
    for (const auto& x : rows) {
      row(std::back_inserter(out), x);
      if (out.size() >= 65536) {
        std::fwrite(out.data(), 1, out.size(), stdout);
        out.clear();
      }
    }
    std::fwrite(out.data(), 1, out.size(), stdout);
  };
  if (o.trips) {
    print("episode,pickup_step,dropoff_step,origin,destination,original_destination,cells_driven,steps_on_board,fare,"
          "dropoff_weather",
          store->trips(r->id), [](auto it, const TripRow& t) {
            fmt::format_to(it, "{},{},{},{},{},{},{},{},{:.2f},{}\n", t.episode, t.pickup_step, t.dropoff_step, t.origin,
                           t.destination, t.original_destination, t.cells, t.steps_on_board, t.fare, t.weather);
          });
  } else {
    // As metrics.csv writes them: the return as number_repr, dollars with their cents.
    print("episode,return,steps,penalties,success,truncated,epsilon,fare,income,weather", store->episodes(r->id),
          [](auto it, const EpisodeRow& e) {
            fmt::format_to(it, "{},{},{},{},{:d},{:d},{},{:.2f},{:.2f},{}\n", e.episode, number_repr(e.ret), e.steps,
                           e.penalties, e.success, e.truncated, python_float_repr(e.epsilon), e.fare, e.income, e.weather);
          });
  }
}

// `runs rm` and `runs export` run their own callbacks: the listing is skipped then.
bool cmd_rm_given(const std::shared_ptr<RunsOpts>& o) { return !o->remove.empty() || !o->export_name.empty(); }

void store_check_main(const std::string& db) {
  const std::unique_ptr<Store> store = open_existing(db, Store::Access::read);
  const std::vector<std::string> problems = store->check();
  if (problems.empty()) {
    fmt::print("{}: ok ({})\n", db, count_of(static_cast<long long>(store->list_runs().size()), "run"));
    return;
  }
  throw Error(fmt::format("the store '{}' is damaged: {}{}", db, problems.front(),
                          problems.size() > 1 ? fmt::format(" (and {} more problems)", problems.size() - 1) : ""));
}

void store_vacuum_main(const std::string& db) {
  const std::unique_ptr<Store> store = open_existing(db, Store::Access::write);
  std::error_code ec;
  const auto before = std::filesystem::file_size(db, ec);
  store->vacuum();
  const auto after = std::filesystem::file_size(db, ec);
  // In bytes too: a small store's change was "0.9 MB -> 0.9 MB" (905,216 -> 876,544 bytes).
  fmt::print("{}: {:.2f} MB -> {:.2f} MB ({} -> {} bytes)\n", db, static_cast<double>(before) / 1e6,
             static_cast<double>(after) / 1e6, before, after);
}

void store_backup_main(const std::string& db, const std::string& to) {
  const std::unique_ptr<Store> store = open_existing(db, Store::Access::read);
  store->backup(to);
  std::error_code ec;
  const auto size = std::filesystem::file_size(to, ec);
  fmt::print("{} -> {} ({:.1f} MB)\n", db, to, static_cast<double>(size) / 1e6);
}

}  // namespace

void add_store(CLI::App& app) {
  auto db = std::make_shared<std::string>(kDefaultDb);
  CLI::App* cmd = app.add_subcommand(
      "store",
      "Look after the experiment store: `check` runs the full integrity check (SQLite's, and every\n"
      "stored chunk of episodes and trips; opening the store checks it only after a crash),\n"
      "`vacuum` gives the space of removed runs back (and moves the rows of a store written by an\n"
      "older smart-taxi into the compact form), `backup` copies it safely while runs write to it.\n\n"
      "Examples:\n"
      "  smart-taxi store check\n"
      "  smart-taxi store vacuum --db /scratch/smart-taxi.db\n"
      "  smart-taxi store backup --to ~/smart-taxi-2026-12-25.db");
  cmd->require_subcommand(1);
  CLI::App* check = cmd->add_subcommand("check", "Check the store's integrity (exit 1 and one line if damaged).\n\n"
                                                 "Example:\n  smart-taxi store check --db runs/smart-taxi.db");
  check->add_option("--db", *db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  check->callback([db] { store_check_main(*db); });
  CLI::App* vacuum = cmd->add_subcommand("vacuum", "Give the space of removed runs back to the file system.\n\n"
                                                  "Example:\n  smart-taxi runs rm OLD-GROUP/NAME && smart-taxi store vacuum");
  vacuum->add_option("--db", *db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  vacuum->callback([db] { store_vacuum_main(*db); });
  auto to = std::make_shared<std::string>();
  CLI::App* backup = cmd->add_subcommand(
      "backup",
      "Copy the whole store to a new file, consistent while other runs write to it (SQLite's VACUUM\n"
      "INTO: one read transaction, compacted), written whole or not at all; a plain cp of a store\n"
      "being written can copy half a transaction. The copy is a store: --db reads it.\n\n"
      "Example:\n  smart-taxi store backup --to /backup/smart-taxi.db");
  backup->add_option("--db", *db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  backup->add_option("--to", *to, "The new file (refused if it exists)")->required()->check(non_empty_check());
  backup->callback([db, to] { store_backup_main(*db, *to); });
}

void add_runs(CLI::App& app) {
  auto o = std::make_shared<RunsOpts>();
  CLI::App* cmd = app.add_subcommand(
      "runs",
      "List the runs recorded in the experiment store, newest first: name, kind (train, compare,\n"
      "sweep), algorithm, env, seed, status (running, finished, failed, interrupted, or stale:\n"
      "running in the store but its process is gone), episodes, the greedy policy's exact return\n"
      "beside the optimum, the training time (the learning itself, as\n"
      "in summary.json's train_seconds: without writing files or checkpoints, so less than from\n"
      "started to finished) and the start time (UTC). --csv gives the same with full precision (the\n"
      "training time as wall_seconds) and the group, label, finish time and folder, for pandas\n"
      "(pd.read_csv). No run is changed.\n\n"
      "Examples:\n"
      "  smart-taxi runs\n"
      "  smart-taxi runs --group sweep-alpha --db /scratch/smart-taxi.db\n"
      "  smart-taxi runs --csv > runs.csv");
  cmd->add_option("--db", o->db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  cmd->add_option("--group", o->group, "Only the runs of this compare or sweep group");
  cmd->add_option("--kind", o->kind, "Only the runs of this kind")->check(CLI::IsMember({"train", "compare", "sweep"}));
  cmd->add_option("--status", o->status, "Only the runs with this status (stale: running in the store, its process gone)")
      ->check(CLI::IsMember({"running", "stale", "finished", "failed", "interrupted"}));
  cmd->add_option("--limit", o->limit, "Only the newest N runs, in [0, 2^63) (0 = all)")->check(count_check(0, INT64_MAX, "[0, 2^63)"));
  cmd->add_flag("--csv", o->csv, "Print CSV (header row, one row per run) instead of the table");
  cmd->callback([o] {
    if (cmd_rm_given(o)) return;
    runs_main(*o);
  });
  CLI::App* rm = cmd->add_subcommand(
      "rm",
      "Remove runs from the store (with their episodes and trips; their folders stay). A run whose\n"
      "folder is in use by a smart-taxi that is writing it is refused. `smart-taxi store vacuum`\n"
      "gives the space back to the file system.\n\n"
      "Example:\n"
      "  smart-taxi runs rm sweep1/p0003-seed7 my-run");
  rm->fallthrough();  // runs rm NAME --db FILE
  rm->add_option("RUN", o->remove, "Run names, as `smart-taxi runs` lists them")->required();
  rm->callback([o] { runs_rm_main(*o); });
  CLI::App* ex = cmd->add_subcommand(
      "export",
      "Print a run's per-episode rows as the store keeps them, as CSV (a compare or sweep run's\n"
      "episodes are in the store only): episode,return,steps,penalties,success,truncated,epsilon,\n"
      "fare,income,weather (metrics.csv's columns of the same names; docs/files.md), or with\n"
      "--trips its trips: episode,pickup_step,dropoff_step,origin,destination,original_destination,\n"
      "cells_driven,steps_on_board,fare,dropoff_weather.\n\n"
      "Examples:\n"
      "  smart-taxi runs export sweep1/p0003-seed7 > episodes.csv\n"
      "  smart-taxi runs export my-run --trips --db /scratch/smart-taxi.db");
  ex->fallthrough();  // runs export NAME --db FILE
  ex->add_option("RUN", o->export_name, "The run's name, as `smart-taxi runs` lists it")->required();
  ex->add_flag("--trips", o->trips, "Its trips instead of its episodes");
  ex->callback([o] { runs_export_main(*o); });
}

}  // namespace smarttaxi::cli
