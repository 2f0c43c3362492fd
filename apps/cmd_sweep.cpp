// smart-taxi sweep: a grid (or random search) over hyperparameters x seeds, in parallel, ranked
// with intervals, a heatmap for two parameters, shards for cluster job arrays.
#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <set>
#include <filesystem>
#include <map>
#include <memory>
#include <numeric>
#include <optional>
#include <sstream>

#include <fmt/format.h>

#include "batch_report.hpp"
#include "cli.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "sweep_cluster.hpp"
#include "value_list.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/batch.hpp"
#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/run_lock.hpp"
#include "smarttaxi/rng.hpp"
#include "smarttaxi/store_merge.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

namespace {

struct SweepOpts {
  RunFlags run;
  // The swept parameters, as comma-separated lists, by axis (the flag without "--").
  std::map<std::string, std::string> lists;
  int random = 0;
  std::uint64_t sweep_seed = 0;
  int seeds = 10;
  int jobs = 0;
  std::string shard;
  ClusterFlags cluster;
  std::string name;
  std::string heatmap;
  std::string out;
  std::string db = kDefaultDb;
  bool no_db = false;
  bool no_plots = false;
  bool quiet = false;
  int top = 10;
};

// The sweep axes: the fields of the table (config_fields.hpp) with a sweep_param, in its order.
std::vector<const ConfigField*> sweep_axes() {
  std::vector<const ConfigField*> out;
  for (const ConfigField& f : config_fields()) {
    if (*f.sweep_param != '\0') out.push_back(&f);
  }
  return out;
}

struct Param {
  std::string name;  // as the flag: alpha, gamma, epsilon, epsilon-decay, planning-steps, initial-q
  const ConfigField* field = nullptr;
  std::vector<double> values;
};

// Applies a value of axis `field` as its flag does.
void apply_axis(RunConfig& c, const ConfigField& field, double v) {
  if (field.flag_type() == FieldType::integer) field.apply_flag(c, static_cast<std::int64_t>(v));
  else field.apply_flag(c, v);
}

std::string point_label(const std::vector<Param>& params, const std::vector<double>& point) {
  std::string s;
  for (std::size_t k = 0; k < params.size(); ++k) {
    if (k) s += ' ';
    s += fmt::format("{}={}", params[k].name, number_repr(point[k]));
  }
  return s;
}

// Returns 0, or kInterruptedStatus if SIGINT/SIGTERM stopped it (no result files written).
int sweep_main(const SweepOpts& o) {
  if (o.seeds < 1) throw Error(fmt::format("--seeds must be >= 1, got {}", o.seeds));
  if (o.random < 0) throw Error("--random must be >= 0");
  std::vector<Param> params;
  std::string axes;
  for (const ConfigField* f : sweep_axes()) {
    const std::string name = std::string(f->flag).substr(2);
    axes += (axes.empty() ? "" : ", ") + std::string(f->flag);
    const auto it = o.lists.find(name);
    if (it != o.lists.end() && !it->second.empty()) params.push_back({name, f, parse_value_list(*f, name, it->second)});
  }
  if (params.empty()) throw Error(fmt::format("nothing to sweep: give at least one of {} (comma-separated values)", axes));
  // The runs of one sweep are bounded (each is a config in memory and a row in the store).
  double grid = o.random > 0 ? static_cast<double>(o.random) : 1.0;
  if (o.random == 0) {
    for (const Param& q : params) grid *= static_cast<double>(q.values.size());
  }
  if (grid * o.seeds > static_cast<double>(kMaxBatchRuns)) {
    throw Error(fmt::format("{} points x {} seeds is more than the 10^6 runs a sweep may have: split it (--name per part)",
                            number_repr(grid), o.seeds));
  }
  // The points: the full grid, or --random N points uniform in each parameter's [min, max].
  std::vector<std::vector<double>> points;
  if (o.random > 0) {
    for (const Param& q : params) {
      if (q.values.size() < 2) {
        throw Error(fmt::format("--random draws each parameter from its [min, max]: {} gives one value; give two "
                                "(min,max) or leave it out",
                                q.field->flag));
      }
    }
    // N distinct points: a point drawn again would be the same runs counted as more seeds. An
    // integer parameter is uniform over the integers of its range (rounding gave the ends half
    // the weight of the others).
    FastRng rng(o.sweep_seed);
    std::set<std::vector<double>> seen;
    for (std::int64_t tries = 0; static_cast<int>(points.size()) < o.random && tries < 100LL * o.random; ++tries) {
      std::vector<double> p;
      for (const Param& q : params) {
        const auto [lo, hi] = std::minmax_element(q.values.begin(), q.values.end());
        double v = *lo + (*hi - *lo) * rng.uniform();
        if (q.field->flag_type() == FieldType::integer) {
          v = std::min(*hi, std::floor(std::ceil(*lo) + (std::floor(*hi) - std::ceil(*lo) + 1) * rng.uniform()));
        }
        p.push_back(v);
      }
      if (seen.insert(p).second) points.push_back(std::move(p));
    }
    if (static_cast<int>(points.size()) < o.random) {
      throw Error(fmt::format("--random {}: the parameters' ranges hold only {} distinct points; ask for at most that "
                              "many, or use the grid",
                              o.random, points.size()));
    }
  } else {
    points.emplace_back();
    for (const Param& q : params) {
      std::vector<std::vector<double>> next;
      for (const auto& p : points) {
        for (double v : q.values) {
          auto x = p;
          x.push_back(v);
          next.push_back(std::move(x));
        }
      }
      points = std::move(next);
    }
  }
  if (o.top < 1) throw Error(fmt::format("--top must be >= 1, got {}", o.top));
  // The heatmap's axes (the first two swept, or --heatmap A,B), checked before any run trains.
  std::size_t ka = 0, kb = 1;
  if (!o.heatmap.empty()) {
    // Said, not ignored: the heatmap is of the grid, drawn where the whole sweep finishes.
    if (o.random > 0) throw Error("--heatmap draws the grid's cells: a random search (--random) has none: drop --heatmap");
    if (o.no_plots) throw Error("--heatmap names the heatmap's axes and --no-plots draws none: give one of them");
    const auto comma = o.heatmap.find(',');
    auto find = [&](const std::string& n) {
      for (std::size_t k = 0; k < params.size(); ++k) {
        if (params[k].name == n) return k;
      }
      throw Error(fmt::format("--heatmap: '{}' is not a swept parameter", n));
    };
    if (comma == std::string::npos) throw Error("--heatmap takes two swept parameters, e.g. alpha,gamma");
    ka = find(o.heatmap.substr(0, comma));
    kb = find(o.heatmap.substr(comma + 1));
    if (ka == kb) throw Error("--heatmap takes two different parameters");
  }
  // Plain variables, not a structured binding: the progress lambda below captures them, which
  // clang 14 (the ASan+UBSan and fuzz builds) does not allow for bindings.
  o.cluster.check(o.shard);
  const ShardChoice shard = o.cluster.submit.empty() ? choose_shard(o.shard, o.cluster.shards) : ShardChoice{};
  if (!o.heatmap.empty() && (shard.sharded || !o.cluster.submit.empty())) {
    throw Error("--heatmap: a sharded sweep draws no heatmap (merge folds its shards, report --group reads them): drop --heatmap");
  }
  const int shard_i = shard.index;
  const int shard_n = shard.count;
  const RunConfig base = o.run.resolve();
  if (!is_learning_algo(base.agent.algo)) throw Error("sweep takes a learning algorithm (--algo)");
  // Each axis must be a parameter the algorithm reads (its registry entry's parameters).
  for (const Param& q : params) check_field_read_by(*q.field, {base.agent.algo});
  for (const Param& q : params) {
    if (q.name == "epsilon-decay" && base.agent.epsilon.start == 0 && (!o.lists.count("epsilon") || o.lists.at("epsilon").empty())) {
      fmt::print(stderr, "smart-taxi: note: the {} preset of {} starts with epsilon 0, so --epsilon-decay has no effect; "
                         "give --epsilon (or --preset paper)\n", base.preset, base.agent.algo);
    }
  }
  const std::string group = o.name.empty() ? default_batch_name("sweep") : o.name;
  const std::uint64_t base_seed = o.run.seed_or(0);
  check_seed_range("--seed", base_seed, o.seeds);
  std::vector<BatchRun> runs;
  std::vector<std::vector<double>> run_params;
  for (std::size_t p = 0; p < points.size(); ++p) {
    RunConfig c = base;
    for (std::size_t k = 0; k < params.size(); ++k) apply_axis(c, *params[k].field, points[p][k]);
    try {
      c.validate();
      c.check_new_run();
    } catch (const Error& e) {
      throw Error(fmt::format("point {} ({}): {}", p, point_label(params, points[p]), e.what()));
    }
    for (int s = 0; s < o.seeds; ++s) {
      BatchRun r = seeded_run(c, base_seed, s);
      r.name = fmt::format("{}/p{:04d}-seed{}", group, p, r.config.train.env_seed);
      r.label = point_label(params, points[p]);
      runs.push_back(std::move(r));
      run_params.push_back(points[p]);
    }
  }
  if (!o.no_plots && params.size() >= 2 && o.random == 0) require_gnuplot("sweep");
  const BatchOutputDir out_dir(o.out, group);
  const fs::path& dir = out_dir.path();
  // One writer per batch folder (each shard of a sharded sweep its own), before anything is written.
  const FolderLock lock(dir, g_command_line,
                        shard_n > 1 ? fmt::format("{}-shard{}of{}", FolderLock::kFileName, shard_i, shard_n)
                                    : std::string(FolderLock::kFileName));
  if (!o.cluster.submit.empty()) {
    if (o.no_db) throw Error("--submit needs the store (the shards' results merge there): drop --no-db");
    // A finished run of another config under these names: refused now, not by the merge at the end.
    if (fs::exists(o.db)) {
      Store main(o.db);
      check_stored_runs(runs, main, group, "sweep");
    }
    submit_sweep(o.cluster, {group, dir, o.db, runs.size(), o.jobs, o.no_plots});
    return 0;
  }
  // gnuplot's start-up and font set-up while the runs train (the heatmap is drawn at the end;
  // a shard draws none).
  const bool heatmap = !o.no_plots && params.size() >= 2 && o.random == 0 && !shard.sharded;
  std::optional<GnuplotWarm> warm_gnuplot;
  if (heatmap) warm_gnuplot.emplace();
  // A shard writes its own store (one writer per file, whatever the filesystem); `merge` folds
  // the shard stores into the main store.
  const fs::path shard_db = shard.sharded ? shard_store_path(dir, shard_i, shard_n) : fs::path();
  std::unique_ptr<Store> store;
  if (shard.sharded && o.no_db) throw Error("a shard needs its store (the shards' results merge from there): drop --no-db");
  if (!o.no_db) store = std::make_unique<Store>(shard.sharded ? shard_db : fs::path(o.db));
  std::optional<GroupLock> group_lock;
  if (store) group_lock.emplace(store->path(), group, g_command_line);

  BatchOptions bo;
  bo.jobs = o.jobs;
  bo.group = group;
  bo.kind = "sweep";
  bo.command_line = g_command_line;
  bo.shard_index = shard_i;
  bo.shard_count = shard_n;
  if (shard_n == 1) bo.folder = fs::absolute(dir).lexically_normal().string();
  const auto mine = static_cast<std::int64_t>((runs.size() + static_cast<std::size_t>(shard_n - 1 - shard_i)) /
                                              static_cast<std::size_t>(shard_n));
  if (store) check_stored_runs(runs, *store, bo.group, bo.kind);
  // Heatmap of two parameters (the first two swept, or --heatmap A,B): the median exact return
  // per cell, averaged over the other parameters. Drawn while the store writes its last runs,
  // into a folder of its own, and moved into place once the store holds them.
  const auto groups = group_by_label(runs);  // the points, for the heatmap and the ranking
  std::optional<TempDir> heatmap_drawn;
  if (heatmap) {
    bo.while_storing = [&](const std::vector<BatchResult>& res) {
      if (std::none_of(res.begin(), res.end(), [](const BatchResult& r) { return r.done; })) return;
      std::vector<SweepAxis> heat_axes;
      for (const Param& q : params) heat_axes.push_back({q.name, q.values});
      heatmap_drawn.emplace();
      draw_sweep_heatmap(heat_axes, ka, kb, groups, group_stats(groups, res), run_params,
                         fmt::format("{} on {}", base.agent.algo, base.env_id()), o.seeds,
                         heatmap_drawn->path() / "heatmap.png");
    };
  }
  note_short_budgets({base});
  Progress progress(mine, shard_n > 1 ? fmt::format("sweep {}/{}", shard_i, shard_n) : "sweep", "runs", !o.quiet);
  const auto t0 = std::chrono::steady_clock::now();
  const StopSignals stop_signals;
  bo.stop_requested = [] { return StopSignals::requested(); };
  std::vector<BatchResult> results;
  try {
    results = run_batch(runs, bo, store.get(), [&](std::size_t i) {
      if (static_cast<int>(i % static_cast<std::size_t>(shard_n)) == shard_i) progress.add(1);
    });
  } catch (const BatchInterrupted& e) {
    progress.finish();
    return report_interrupted(e.finished(), e.total(), store != nullptr);
  }
  progress.finish();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::size_t done = static_cast<std::size_t>(std::count_if(results.begin(), results.end(), [](const BatchResult& r) { return r.done; }));
  const std::size_t skipped =
      static_cast<std::size_t>(std::count_if(results.begin(), results.end(), [](const BatchResult& r) { return r.skipped; }));

  // Rank the points: median exact return (higher first), then median episodes to the optimum.
  auto stats = group_stats(groups, results);
  const std::vector<std::size_t> order = rank_points(stats);
  std::vector<GroupStats> ranked;
  for (std::size_t i : order) ranked.push_back(stats[i]);
  const bool deterministic = !base.stochastic();
  fmt::print("sweep '{}' of {}: {} x {} = {} runs on {}, {} in this process in {} ({} done in all{})\n", group,
             base.agent.algo, count_of(static_cast<long long>(points.size()), "point"),
             count_of(o.seeds, "seed"), runs.size(), base.env_id(), mine, format_seconds(wall), done,
             store ? fmt::format(", {} taken from the store", skipped) : "");
  std::vector<GroupStats> top(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(ranked.size(), static_cast<std::size_t>(o.top))));
  fmt::print("\nbest {} of {} points, ranked by the median exact return of the greedy policy", top.size(), ranked.size());
  print_group_table(stdout, top, deterministic);
  if (shard.sharded) {
    // The sweep's files (results.csv, points.csv, the heatmap) come from the merged store.
    const std::string db_flag = o.db == kDefaultDb ? "" : fmt::format(" --db {}", o.db);
    fmt::print("\nshard {} of {}: {} of its {} runs finished, stored in {}\nonce every shard has finished: smart-taxi merge "
               "--name {}{}{}, then smart-taxi report --group {}{}\n",
               shard_i, shard_n, done, mine, shard_db.string(), group, o.out.empty() ? "" : fmt::format(" --out {}", o.out),
               db_flag, group, db_flag);
    return 0;
  }

  std::vector<std::string> names;
  for (const Param& q : params) names.push_back(q.name);
  write_file_atomic(dir / "results.csv", results_csv(runs, results, names, run_params));
  write_file_atomic(dir / "points.csv", groups_csv(ranked, deterministic));
  std::string written = "results.csv points.csv";

  if (heatmap_drawn) {
    write_file_atomic(dir / "heatmap.png", read_file(heatmap_drawn->path() / "heatmap.png"));
    written += " heatmap.png";
  }
  fmt::print("\nwrote {}/: {}{}\n", dir.string(), written, remove_stale_batch_outputs(dir, written));
  if (store) {
    // As compare says it: an earlier sweep of the same --name may have put other points there.
    fmt::print("stored in {} (group '{}'{})\n", o.db, group, group_holds_more(*store, group, dir, runs.size()));
  }
  return 0;
}

}  // namespace

void add_sweep(CLI::App& app) {
  auto o = std::make_shared<SweepOpts>();
  CLI::App* cmd = app.add_subcommand(
      "sweep",
      "Sweep hyperparameters x seeds in parallel: the grid of the given lists (or --random N points\n"
      "drawn uniformly between each list's min and max), each point trained with --seeds seeds,\n"
      "ranked by the median exact return of the greedy policy with 95% intervals, and a heatmap of\n"
      "two parameters. Every run goes to the store; the same --name again skips finished runs.\n"
      "--shard I/N (or a Slurm array task: SLURM_ARRAY_TASK_ID is the shard, 0..N-1) runs one part\n"
      "into its own store runs/<name>/shards/shard-I-of-N.db, which `merge` folds into --db;\n"
      "--submit slurm --shards N submits the whole sweep as a job array with a merge job after it\n"
      "(docs/cluster.md).\n\n"
      "Example (800 runs: the study's SARSA, whose paper preset explores from epsilon 0.1, so each\n"
      "epsilon-decay is another run; the tuned preset starts at epsilon 0):\n"
      "  smart-taxi sweep --algo sarsa --preset paper --alpha 0.1,0.3,0.5,0.7,0.9 --gamma 0.9,0.95,0.99,1 \\\n"
      "      --epsilon-decay 0.9,0.95,0.99,0.999 --seeds 10 --episodes 1000\n"
      "  (the same with --name big --submit slurm --shards 4 --max-concurrent 2: on a Slurm cluster)");
  o->run.add_to(*cmd, /*with_algo=*/true, /*with_hyper=*/false);
  // One list flag per sweep axis of the field table, its values checked as the flag's.
  for (const ConfigField* f : sweep_axes()) {
    const std::string name = std::string(f->flag).substr(2);
    auto check = CLI::Validator(
        [f](std::string& text) -> std::string {
          try {
            for (const std::string& item : split_list(text, "")) (void)axis_value(*f, item);
          } catch (const Error& e) {
            return e.what();
          }
          return {};
        },
        "");
    // Given twice, refused as every flag is (the first list was dropped): one list per axis.
    cmd->add_option(f->flag, o->lists[name], fmt::format("Values to sweep, comma-separated: {}", f->help))->check(check);
  }
  CLI::Option* random_opt =
      cmd->add_option("--random", o->random, "Random search: N points instead of the grid, in [0, 10^6] (0 = grid)")
      ->capture_default_str()
      ->check(count_check(0, kMaxBatchRuns, "[0, 10^6]"));
  cmd->add_option("--sweep-seed", o->sweep_seed, "Seed of the random search's points, in [0, 2^63)")
      ->capture_default_str()
      ->check(seed_check())
      ->needs(random_opt);
  cmd->add_option("--seeds", o->seeds, "Seeds per point, in [1, 10^4]")
      ->capture_default_str()
      ->check(count_check(1, kMaxSeeds, "[1, 10^4]"));
  cmd->add_option("--jobs,-j", o->jobs,
                  "Worker threads, in [0, 1024] (0 = all cores); with --submit, the CPUs of each array task "
                  "(default 1 there)")
      ->capture_default_str()
      ->check(count_check(0, kMaxJobs, "[0, 1024]"));
  cmd->add_option("--shard", o->shard,
                  "Run only shard I of N (I/N, 0-based) into its own store; default: Slurm's array task, else all");
  o->cluster.add_to(*cmd);
  cmd->add_option("--name", o->name, "Name of this sweep in the store (default: sweep-<time>)")->check(group_name_check());
  cmd->add_option("--heatmap", o->heatmap, "Two swept parameters for the heatmap, e.g. alpha,gamma (default: the first two; a grid on one machine only: not with --random or shards)");
  cmd->add_option("--top", o->top, "How many points the table shows, in [1, 10^6]")
      ->capture_default_str()
      ->check(count_check(1, kMaxBatchRuns, "[1, 10^6]"));
  cmd->add_option("--out", o->out, "Folder for results.csv, points.csv and heatmap.png (default runs/<name>)")->check(non_empty_check());
  CLI::Option* db_opt =
      cmd->add_option("--db", o->db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  cmd->add_flag("--no-db", o->no_db, "Do not record the runs in the store")->excludes(db_opt);
  cmd->add_flag("--no-plots", o->no_plots, "Do not draw the heatmap");
  cmd->add_flag("--quiet,-q", o->quiet, "No progress display");
  cmd->callback([o] { exit_with(sweep_main(*o)); });
}

}  // namespace smarttaxi::cli
