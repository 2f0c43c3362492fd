// smart-taxi compare: several algorithms x N seeds, in parallel, with medians, intervals and
// learning curves.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include <fmt/format.h>

#include "batch_report.hpp"
#include "cli.hpp"
#include "run_common.hpp"
#include "value_list.hpp"
#include "run_flags.hpp"
#include "smarttaxi/agents/registry.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/batch.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/progress.hpp"
#include "smarttaxi/run_lock.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

namespace {

struct CompareOpts {
  RunFlags run;
  std::string algos = "sarsa,q-learning,expected-sarsa,dyna-q";
  int seeds = 30;
  int jobs = 0;
  std::string name;
  std::string out;
  std::string db = kDefaultDb;
  bool no_db = false;
  bool no_plots = false;
  bool quiet = false;
};

// Returns 0, or kInterruptedStatus if SIGINT/SIGTERM stopped it (no result files written).
int compare_main(const CompareOpts& o) {
  if (o.seeds < 1) throw Error(fmt::format("--seeds must be >= 1, got {}", o.seeds));
  if (o.jobs < 0) throw Error(fmt::format("--jobs must be >= 0 (0 = all cores), got {}", o.jobs));
  const std::vector<std::string> algos = split_list(o.algos, "--algos");
  // Each algorithm once: a second entry would train the same runs again under the same names.
  std::vector<std::string> seen;
  for (const std::string& entry : algos) {
    const std::string a = o.run.resolve(entry).agent.algo;
    if (std::find(seen.begin(), seen.end(), a) != seen.end()) throw Error(fmt::format("--algos lists {} twice", a));
    seen.push_back(a);
  }
  o.run.check_read_by(seen);
  const std::string group = o.name.empty() ? default_batch_name("compare") : o.name;
  const std::uint64_t base_seed = o.run.seed_or(0);
  check_seed_range("--seed", base_seed, o.seeds);
  std::vector<BatchRun> runs;
  std::vector<RunConfig> configs;
  for (const std::string& a : algos) configs.push_back(o.run.resolve(a));
  for (RunConfig& c : configs) {
    const std::string& a = c.agent.algo;
    if (!is_learning_algo(c.agent.algo)) throw Error(fmt::format("{} does not learn from episodes: compare takes learning algorithms", a));
    for (int s = 0; s < o.seeds; ++s) {
      BatchRun r = seeded_run(c, base_seed, s);
      r.name = fmt::format("{}/{}-seed{}", group, c.agent.algo, r.config.train.env_seed);
      r.label = c.agent.algo;
      runs.push_back(std::move(r));
    }
  }
  if (!o.no_plots) require_gnuplot("compare");
  // gnuplot's start-up and font set-up while the runs train (the curves are drawn at the end).
  std::optional<GnuplotWarm> warm_gnuplot;
  if (!o.no_plots) warm_gnuplot.emplace();
  const BatchOutputDir out_dir(o.out, group);
  const fs::path& dir = out_dir.path();
  // One writer per batch folder, before anything is written (two compares of one --name started
  // together: the second is refused here, in one line).
  const FolderLock lock(dir, g_command_line);
  std::unique_ptr<Store> store;
  if (!o.no_db) store = std::make_unique<Store>(o.db);
  std::optional<GroupLock> group_lock;
  if (store) group_lock.emplace(o.db, group, g_command_line);

  BatchOptions bo;
  bo.jobs = o.jobs;
  bo.group = group;
  bo.kind = "compare";
  bo.keep_returns = !o.no_plots;
  bo.command_line = g_command_line;
  bo.folder = fs::absolute(dir).lexically_normal().string();
  if (store) check_stored_runs(runs, *store, bo.group, bo.kind);
  // The learning curves are drawn while the store writes its last runs, into a folder of their
  // own, and moved into place once the store holds them.
  const auto groups = group_by_label(runs);  // the algorithms, for the curves and the table
  std::optional<TempDir> curves_drawn;
  if (!o.no_plots) {
    bo.while_storing = [&](const std::vector<BatchResult>& res) {
      curves_drawn.emplace();
      draw_learning_curves(groups, res, fmt::format("{} seeds on {}", o.seeds, runs.front().config.env_id()),
                           curves_drawn->path() / "learning_curves.png");
    };
  }
  note_short_budgets(configs);
  Progress progress(static_cast<std::int64_t>(runs.size()), "compare", "runs", !o.quiet);
  const auto t0 = std::chrono::steady_clock::now();
  const StopSignals stop_signals;
  bo.stop_requested = [] { return StopSignals::requested(); };
  std::vector<BatchResult> results;
  try {
    results = run_batch(runs, bo, store.get(), [&](std::size_t) { progress.add(1); });
  } catch (const BatchInterrupted& e) {
    progress.finish();
    return report_interrupted(e.finished(), e.total(), store != nullptr);
  }
  progress.finish();
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const auto stats = group_stats(groups, results);
  const bool deterministic = !runs.front().config.stochastic();
  const auto skipped = std::count_if(results.begin(), results.end(), [](const BatchResult& r) { return r.skipped; });
  // The episodes of every run, or, where the presets' budgets differ, that each has its own.
  const bool one_budget = std::all_of(runs.begin(), runs.end(), [&](const BatchRun& r) {
    return r.config.train.episodes == runs.front().config.train.episodes;
  });
  fmt::print("compare '{}': {} x {} x {} on {} in {}{}\n", group,
             count_of(static_cast<long long>(algos.size()), "algorithm"), count_of(o.seeds, "seed"),
             one_budget ? fmt::format("{} episodes", runs.front().config.train.episodes)
                        : std::string("each preset's budget of episodes"),
             runs.front().config.env_id(), format_seconds(wall),
             store ? fmt::format(" ({} skipped: already in the store)", count_of(skipped, "run")) : "");
  print_group_table(stdout, stats, deterministic);
  write_file_atomic(dir / "results.csv", results_csv(runs, results));
  write_file_atomic(dir / "summary.csv", groups_csv(stats, deterministic));
  std::string written = "results.csv summary.csv";
  if (curves_drawn) {
    const fs::path png = curves_drawn->path() / "learning_curves.png";
    // draw_learning_curves draws nothing without a curve to draw.
    if (fs::exists(png)) {
      write_file_atomic(dir / "learning_curves.png", read_file(png));
      written += " learning_curves.png";
    }
  }
  fmt::print("\nwrote {}/: {}{}\n", dir.string(), written, remove_stale_batch_outputs(dir, written));
  if (store) {
    // What the store holds for the group: this command's runs (new, or there already) and any
    // an earlier command of the same --name put there, which the files above do not show.
    const auto fresh = static_cast<long long>(runs.size()) - skipped;
    fmt::print("stored {} in {} (group '{}'{}){}\n", count_of(fresh, "new run"), o.db, group,
               skipped > 0 ? fmt::format("; {} there already", count_of(skipped, "run")) : "",
               group_holds_more(*store, group, dir, runs.size()));
  }
  return 0;
}

}  // namespace

void add_compare(CLI::App& app) {
  auto o = std::make_shared<CompareOpts>();
  CLI::App* cmd = app.add_subcommand(
      "compare",
      "Train several algorithms x N seeds in parallel (all cores), each from its tuned preset (or\n"
      "--preset), and report per algorithm the medians with 95% intervals of the exact return of the\n"
      "greedy policy, the episodes and env steps until it was exactly optimal, and the income; plus\n"
      "learning curves with bands in one plot. Run i uses seed --seed + i for the env and the agent,\n"
      "so results are the same whatever --jobs is. Runs go to the store; running the same --name\n"
      "again skips the runs already finished.\n\n"
      "Example:\n"
      "  smart-taxi compare --algos sarsa,q-learning,expected-sarsa,dyna-q --seeds 30 --episodes 1000");
  o->run.add_to(*cmd, /*with_algo=*/false);
  cmd->add_option("--algos", o->algos, "Comma-separated learning algorithms:\n" + algorithm_help(AlgoKind::learning))->capture_default_str();
  cmd->add_option("--seeds", o->seeds, "Seeds per algorithm, in [1, 10^4]")
      ->capture_default_str()
      ->check(count_check(1, kMaxSeeds, "[1, 10^4]"));
  cmd->add_option("--jobs,-j", o->jobs, "Worker threads, in [0, 1024] (0 = all cores)")
      ->capture_default_str()
      ->check(count_check(0, kMaxJobs, "[0, 1024]"));
  cmd->add_option("--name", o->name, "Name of this comparison in the store (default: compare-<time>)")->check(group_name_check());
  cmd->add_option("--out", o->out, "Folder for results.csv, summary.csv and the plot (default runs/<name>)")->check(non_empty_check());
  CLI::Option* db_opt =
      cmd->add_option("--db", o->db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  cmd->add_flag("--no-db", o->no_db, "Do not record the runs in the store")->excludes(db_opt);
  cmd->add_flag("--no-plots", o->no_plots, "Do not draw the learning curves");
  cmd->add_flag("--quiet,-q", o->quiet, "No progress display");
  cmd->callback([o] { exit_with(compare_main(*o)); });
}

}  // namespace smarttaxi::cli
