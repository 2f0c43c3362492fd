// smart-taxi runs: the runs recorded in the experiment store, as a table or as CSV.
#include <algorithm>
#include <array>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/run_config.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi::cli {

namespace {

struct RunsOpts {
  std::string db = kDefaultDb;
  std::string group;
  bool csv = false;
};

// What a row shows, taken from the record, its config and its summary.
struct RunRow {
  const RunRecord* rec = nullptr;
  std::string env;                       // "" if the config cannot be read
  std::optional<std::int64_t> episodes;  // finished runs: episodes trained
  std::optional<double> exact, optimum;  // the greedy policy's exact return and the optimum
  std::optional<bool> optimal;
};

RunRow describe(const RunRecord& r) {
  RunRow row;
  row.rec = &r;
  try {
    RunConfig c;
    apply_toml(c, r.config_toml, "the stored config");
    row.env = c.env_id();
  } catch (const Error&) {
    // A config this version cannot read: the row shows "?".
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

// One CSV field, quoted when it holds a comma, a quote or a line break (RFC 4180).
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) {
    if (ch == '"') q += '"';
    q += ch;
  }
  return q + '"';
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
        r.status,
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

void print_table(const std::vector<RunRow>& rows, const std::string& db) {
  std::vector<std::array<std::string, 10>> cells;
  cells.push_back({"name", "kind", "algo", "env", "seed", "status", "episodes", "exact / optimum", "train time", "started"});
  for (const RunRow& w : rows) {
    const RunRecord& r = *w.rec;
    std::string exact = "-";
    if (w.exact && w.optimum) {
      exact = fmt::format("{:.3f} / {:.3f}{}", *w.exact, *w.optimum, w.optimal && *w.optimal ? " (optimal)" : "");
    }
    cells.push_back({r.name, r.kind.empty() ? "-" : r.kind, r.algo, w.env.empty() ? "?" : w.env, r.seed, r.status,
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
  fmt::print("{} run{} in {}\n", rows.size(), rows.size() == 1 ? "" : "s", db);
}

void runs_main(const RunsOpts& o) {
  std::error_code ec;
  if (!std::filesystem::exists(o.db, ec)) {
    throw Error(fmt::format("no store at {} (train a run first, or choose one with --db)", o.db));
  }
  Store store(o.db);
  const std::vector<RunRecord> runs = store.list_runs(o.group);
  std::vector<RunRow> rows;
  rows.reserve(runs.size());
  for (const RunRecord& r : runs) rows.push_back(describe(r));
  if (o.csv) {
    print_csv(rows);
  } else {
    print_table(rows, o.db);
  }
}

}  // namespace

void add_runs(CLI::App& app) {
  auto o = std::make_shared<RunsOpts>();
  CLI::App* cmd = app.add_subcommand(
      "runs",
      "List the runs recorded in the experiment store, newest first: name, kind (train, compare,\n"
      "sweep), algorithm, env, seed, status (running, finished, failed, interrupted), episodes, the\n"
      "greedy policy's exact return beside the optimum, the training time (the learning itself, as\n"
      "in summary.json's train_seconds: without writing files or checkpoints, so less than from\n"
      "started to finished) and the start time (UTC). --csv gives the same with full precision (the\n"
      "training time as wall_seconds) and the group, label, finish time and folder, for pandas\n"
      "(pd.read_csv). No run is changed.\n\n"
      "Examples:\n"
      "  smart-taxi runs\n"
      "  smart-taxi runs --group sweep-alpha --db /scratch/smart-taxi.db\n"
      "  smart-taxi runs --csv > runs.csv");
  cmd->add_option("--db", o->db, "The experiment store (SQLite)")->capture_default_str();
  cmd->add_option("--group", o->group, "Only the runs of this compare or sweep group");
  cmd->add_flag("--csv", o->csv, "Print CSV (header row, one row per run) instead of the table");
  cmd->callback([o] { runs_main(*o); });
}

}  // namespace smarttaxi::cli
