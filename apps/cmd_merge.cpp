// smart-taxi merge: folds the shard stores of a sweep (one per Slurm array task) into the store.
#include <algorithm>
#include <filesystem>
#include <map>
#include <memory>

#include <fmt/format.h>

#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/store_merge.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

namespace {

struct MergeOpts {
  std::vector<std::string> stores;
  std::string name;
  std::string out;
  std::string db = kDefaultDb;
  long long expect_runs = -1;
};

// The shard stores of the sweep folder `dir` (dir/shards/shard-I-of-N.db), ordered by N then I,
// and a note per shard count with stores missing (a task that has not run yet).
std::vector<fs::path> find_shard_stores(const fs::path& dir, std::vector<std::string>& notes) {
  const fs::path shards = dir / "shards";
  std::error_code ec;
  if (!fs::is_directory(shards, ec)) {
    throw Error(fmt::format("no shard stores in '{}' (a sharded sweep writes them there: sweep --shards N, or --shard I/N)",
                            shards.string()));
  }
  std::map<int, std::map<int, fs::path>> by_count;
  for (const auto& e : fs::directory_iterator(shards)) {
    if (const auto ix = parse_shard_store_name(e.path().filename().string()); ix && e.is_regular_file()) {
      by_count[ix->second][ix->first] = e.path();
    }
  }
  if (by_count.empty()) throw Error(fmt::format("no shard stores (shard-I-of-N.db) in '{}'", shards.string()));
  if (by_count.size() > 1) {
    // Two shardings of one sweep split its runs two ways: their stores overlap and miss runs.
    std::string counts;
    for (const auto& kv : by_count) counts += fmt::format("{}{}", counts.empty() ? "" : " and ", kv.first);
    throw Error(fmt::format("'{}' holds shard stores of {} shards: one sweep's shards are of one --shards N (remove "
                            "the others' stores, or merge them by file)",
                            shards.string(), counts));
  }
  std::vector<fs::path> out;
  for (const auto& [n, stores] : by_count) {
    std::string missing;
    int missing_count = 0;
    for (int i = 0; i < n; ++i) {
      if (stores.count(i)) continue;
      if (++missing_count <= 8) missing += fmt::format("{}{}", missing.empty() ? "" : ", ", i);
    }
    if (missing_count > 8) missing += ", ...";
    if (missing_count > 0) {
      notes.push_back(fmt::format("{} of the {} shards have no store yet (not started): {}", missing_count, n, missing));
    }
    for (const auto& [i, p] : stores) out.push_back(p);
  }
  return out;
}

void merge_main(const MergeOpts& o) {
  // Before anything is merged (the check came after the stores were written).
  if (o.expect_runs >= 0 && o.name.empty()) throw Error("--expect-runs needs --name (the group to count)");
  std::vector<fs::path> stores;
  std::vector<std::string> notes;
  if (!o.name.empty() || !o.out.empty()) {
    const fs::path dir = o.out.empty() ? fs::path("runs") / o.name : fs::path(o.out);
    stores = find_shard_stores(dir, notes);
  }
  for (const std::string& s : o.stores) stores.emplace_back(s);
  if (stores.empty()) throw Error("nothing to merge: give --name NAME (the sweep's shard stores) or shard store files");
  for (const fs::path& p : stores) {
    std::error_code ec;
    if (!fs::is_regular_file(p, ec)) throw Error(fmt::format("no shard store '{}'", p.string()));
  }
  Store main(o.db);
  const GroupLock group_lock(o.db, o.name, g_command_line);
  const MergeCounts c = merge_stores(stores, main);
  fmt::print("merged {} into {}: {} new, {} already there (skipped){}\n", count_of(static_cast<long long>(stores.size()), "shard store"),
             o.db, count_of(static_cast<long long>(c.merged), "run"), c.skipped,
             c.unfinished ? fmt::format("; {} not finished in the shards (not merged: run the sweep again to finish them)",
                                        count_of(static_cast<long long>(c.unfinished), "run"))
                          : "");
  for (const std::string& n : notes) fmt::print("note: {}\n", n);
  if (!o.name.empty()) {
    std::size_t finished = 0;
    for (const RunRecord& r : main.list_runs(o.name)) finished += r.status == "finished";
    fmt::print("group '{}' now has {} finished in the store: smart-taxi report --group {}{}\n", o.name,
               count_of(static_cast<long long>(finished), "run"), o.name,
               o.db == kDefaultDb ? "" : fmt::format(" --db {}", o.db));
    if (o.expect_runs >= 0 && finished < static_cast<std::size_t>(o.expect_runs)) {
      throw Error(fmt::format("group '{}' has {} finished runs in '{}', expected {}: a shard did not finish (run the sweep again)",
                              o.name, finished, o.db, o.expect_runs));
    }
    if (o.expect_runs >= 0 && finished > static_cast<std::size_t>(o.expect_runs)) {
      // More than this sweep's runs: the group also holds runs of another sweep under its name.
      throw Error(fmt::format("group '{}' has {} finished runs in '{}', more than the {} expected: it holds runs of "
                              "another sweep of the same name (give this one another --name, or remove them with "
                              "'smart-taxi runs rm')",
                              o.name, finished, o.db, o.expect_runs));
    }
  }
}

}  // namespace

void add_merge(CLI::App& app) {
  auto o = std::make_shared<MergeOpts>();
  CLI::App* cmd = app.add_subcommand(
      "merge",
      "Fold the shard stores of a sharded sweep into the store: each shard (a Slurm array task,\n"
      "or --shard I/N) writes its own store runs/<name>/shards/shard-I-of-N.db, so no two processes\n"
      "ever write one SQLite file; this copies their finished runs, with episodes and trips, into\n"
      "--db. Merging again is harmless: runs already there with the same config are skipped, a run\n"
      "there with another config is an error (nothing is written then). Then `report --group NAME`.\n\n"
      "Examples:\n"
      "  smart-taxi merge --name my-sweep\n"
      "  smart-taxi merge runs/my-sweep/shards/shard-0-of-2.db runs/my-sweep/shards/shard-1-of-2.db");
  cmd->add_option("stores", o->stores, "Shard store files (besides those of --name)");
  cmd->add_option("--name", o->name, "The sweep: merge every runs/<name>/shards/shard-*-of-*.db")->check(group_name_check());
  cmd->add_option("--out", o->out, "The sweep's folder, if not runs/<name> (the sweep's --out)")->check(non_empty_check());
  cmd->add_option("--db", o->db, "The store to merge into (SQLite)")->capture_default_str()->check(non_empty_check());
  cmd->add_option("--expect-runs", o->expect_runs, "Fail unless group --name then has this many finished runs, in [0, 10^6]")
      ->check(count_check(0, kMaxBatchRuns, "[0, 10^6]"));
  cmd->callback([o] { merge_main(*o); });
}

}  // namespace smarttaxi::cli
