// smart-taxi report: tables and plots from run folders, or from a group of runs in the store.
#include <algorithm>
#include <filesystem>
#include <numeric>
#include <memory>

#include <fmt/format.h>

#include "batch_report.hpp"
#include "cli.hpp"
#include "report_folder.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/error.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/plot.hpp"

namespace smarttaxi::cli {

namespace fs = std::filesystem;

namespace {

// The points a sweep's report shows in its table and its learning curves (the best first).
constexpr std::size_t kBestPoints = 10;

struct ReportOpts {
  std::vector<std::string> runs;
  std::string group;
  std::string db = kDefaultDb;
  std::string out;
  bool no_plots = false;
};

void report_folders(const ReportOpts& o) {
  std::vector<ReportRow> rows;
  for (const std::string& r : o.runs) {
    const fs::path dir = find_run_folder(r);
    if (!fs::exists(dir / "summary.json")) throw Error(fmt::format("run '{}' has not finished (no summary.json): resume it first", r));
    rows.push_back(read_report_row(dir));
  }
  // The output folder checked before the table is printed (not an error after it).
  const fs::path dir = o.out.empty() ? fs::path("runs") / "report" : fs::path(o.out);
  ensure_writable_dir(dir);
  check_batch_outputs_are_ours(dir);
  std::size_t w = 4, we = 14;
  bool dollars = false, rewards = false;  // returns in US dollars (--reward income) and in Gymnasium's rewards
  for (const auto& r : rows) {
    w = std::max(w, r.name.size());
    we = std::max(we, r.env.size());
    (r.env.ends_with("+income") ? dollars : rewards) = true;
  }
  fmt::print("{:<{}}  {:<22} {:<{}} {:>8} {:>12} {:>12} {:>12} {:>10} {:>12}\n", "run", w, "algo", "env", we, "episodes",
             "mean return", "last-100", "exact greedy", "gap", "net income");
  std::string csv = "run,algo,env,episodes,mean_return,last100_mean_return,exact_return,optimum,gap,optimal,net_income\n";
  for (const auto& r : rows) {
    fmt::print("{:<{}}  {:<22} {:<{}} {:>8} {:>12.3f} {:>12.3f} {:>12.4f} {:>10.4f} {:>12.2f}\n", r.name, w, r.algo, r.env,
               we, r.episodes, r.mean, r.last100, r.greedy, r.gap, r.net);
    csv += fmt::format("{},{},{},{},{},{},{},{},{},{:d},{}\n", csv_field(r.name), r.algo, r.env, r.episodes, python_float_repr(r.mean),
                       python_float_repr(r.last100), python_float_repr(r.greedy), python_float_repr(r.optimum),
                       python_float_repr(r.gap), r.optimal, python_float_repr(r.net));
  }
  write_file_atomic(dir / "report.csv", csv);
  std::string written = "report.csv";
  if (!o.no_plots) {
    LinePlot p;
    p.footnote = g_command_line;
    p.title = "learning curves";
    p.xlabel = "episode";
    // An income run's returns are dollars: where the runs mix the two, the legend says whose.
    p.ylabel = dollars && rewards ? "return (mean of 20 episodes; US $ where marked $)"
               : dollars          ? "return in US dollars (mean of 20 episodes)"
                                  : "return (moving average of 20 episodes)";
    for (const auto& r : rows) {
      PlotSeries s;
      s.label = fmt::format("{} ({}, {}{})", r.name, r.algo, r.env, dollars && rewards && r.env.ends_with("+income") ? ", $" : "");
      for (std::size_t i = 0; i < r.returns.size(); ++i) s.x.push_back(static_cast<double>(i + 1));
      s.y = moving_average(r.returns, 20);
      p.series.push_back(std::move(s));
    }
    draw_line_plot(p, dir / "learning_curves.png");
    written += " learning_curves.png";
  }
  fmt::print("\nwrote {}/: {}{}\n", dir.string(), written, remove_stale_batch_outputs(dir, written));
}

void report_group(const ReportOpts& o) {
  if (!fs::exists(o.db)) throw Error(fmt::format("no store at '{}' (train, compare or sweep create it; or give --db)", o.db));
  const std::unique_ptr<Store> store_ptr = open_store_to_read(o.db);
  Store& store = *store_ptr;
  std::vector<RunRecord> recs = store.list_runs(o.group);
  if (recs.empty()) {
    // A sharded sweep's runs are in its shard stores until `merge` folds them in.
    std::error_code ec;
    if (fs::is_directory(fs::path("runs") / o.group / "shards", ec)) {
      throw Error(fmt::format("the store '{}' has no runs in group '{}' yet: its shards in runs/{}/shards/ are not merged "
                              "(smart-taxi merge --name {}{})",
                              o.db, o.group, o.group, o.group, o.db == kDefaultDb ? "" : " --db " + o.db));
    }
    throw Error(fmt::format("the store '{}' has no runs in group '{}' (see 'smart-taxi runs')", o.db, o.group));
  }
  std::reverse(recs.begin(), recs.end());  // oldest first: the order they were planned in
  std::vector<BatchRun> runs;
  std::vector<BatchResult> results;
  std::size_t unfinished = 0;
  for (const RunRecord& r : recs) {
    if (r.status != "finished") {
      ++unfinished;
      continue;
    }
    BatchRun b;
    b.name = r.name;
    b.label = r.label.empty() ? r.algo : r.label;
    apply_toml(b.config, r.config_toml, r.name);
    BatchResult res = batch_result_from_summary(r.summary_json);
    if (!o.no_plots) {
      res.curve = stored_curve(store, r);
    }
    runs.push_back(std::move(b));
    results.push_back(std::move(res));
  }
  if (runs.empty()) throw Error(fmt::format("no run of group '{}' has finished yet", o.group));
  const auto groups = group_by_label(runs);
  const auto stats = group_stats(groups, results);
  fmt::print("group '{}' in {}: {} finished runs{} on {}\n", o.group, o.db, runs.size(),
             unfinished ? fmt::format(" ({} not finished: interrupted or still running)", unfinished) : "",
             runs.front().config.env_id());
  const bool deterministic = !runs.front().config.stochastic();
  // A sweep's runs are labelled with their point ("alpha=0.5 gamma=1"): then what sweep writes,
  // from the store (the best points, points.csv, one column per swept parameter, the heatmap),
  // and the curves of the best points; otherwise what compare writes.
  std::vector<SweepAxis> axes;
  std::vector<std::vector<double>> run_params;
  const bool sweep = sweep_points_from_labels(runs, axes, run_params);
  std::vector<std::size_t> order(stats.size());
  std::iota(order.begin(), order.end(), 0);
  if (sweep) order = rank_points(stats);
  const std::size_t shown = sweep ? std::min<std::size_t>(order.size(), kBestPoints) : order.size();
  std::vector<GroupStats> ranked;
  std::vector<BatchGroup> best;
  for (std::size_t k = 0; k < order.size(); ++k) {
    ranked.push_back(stats[order[k]]);
    if (k < shown) best.push_back(groups[order[k]]);
  }
  if (sweep) {
    fmt::print("\nbest {} of {} points, ranked by the median exact return of the greedy policy", shown, ranked.size());
  }
  print_group_table(stdout, std::vector<GroupStats>(ranked.begin(), ranked.begin() + static_cast<std::ptrdiff_t>(shown)),
                    deterministic);
  const BatchOutputDir out_dir(o.out, "report-" + o.group);
  const fs::path& dir = out_dir.path();
  std::vector<std::string> names;
  for (const SweepAxis& a : axes) names.push_back(a.name);
  write_file_atomic(dir / "results.csv", results_csv(runs, results, names, run_params));
  write_file_atomic(dir / "summary.csv", groups_csv(stats, deterministic));
  std::string written = "results.csv summary.csv";
  if (sweep) {
    write_file_atomic(dir / "points.csv", groups_csv(ranked, deterministic));  // as sweep writes it: the best first
    written += " points.csv";
  }
  if (!o.no_plots) {
    const std::string what = fmt::format("{} on {}", runs.front().config.agent.algo, runs.front().config.env_id());
    if (sweep && axes.size() >= 2 && is_full_grid(axes, groups.size())) {
      const int seeds = static_cast<int>(groups.front().runs.size());
      draw_sweep_heatmap(axes, 0, 1, groups, stats, run_params, what, seeds, dir / "heatmap.png");
      written += " heatmap.png";
    }
    draw_learning_curves(best, results,
                         sweep && shown < groups.size() ? fmt::format("group {}: the best {} of {} points", o.group, shown, groups.size())
                                                        : fmt::format("group {}", o.group),
                         dir / "learning_curves.png");
    written += " learning_curves.png";
  }
  fmt::print("\nwrote {}/: {}{}\n", dir.string(), written, remove_stale_batch_outputs(dir, written));
}

}  // namespace

void add_report(CLI::App& app) {
  auto o = std::make_shared<ReportOpts>();
  CLI::App* cmd = app.add_subcommand(
      "report",
      "Tables and plots from finished runs: give run folders (or names under runs/) for a table of\n"
      "their summaries and their learning curves in one plot, or --group NAME for a comparison or\n"
      "sweep in the store (all its shards): per label the medians with 95% intervals, as compare and\n"
      "sweep print them, and the learning curves with bands; of a sweep what sweep writes (the best\n"
      "points, points.csv, results.csv with a column per swept parameter, heatmap.png) and the\n"
      "learning curves of its best 10 points.\n\n"
      "Examples:\n"
      "  smart-taxi report runs/sarsa-run runs/dyna-run\n"
      "  smart-taxi report --group my-sweep");
  cmd->add_option("runs", o->runs, "Run folders (or names under runs/)");
  cmd->add_option("--group", o->group, "A compare or sweep group in the store");
  cmd->add_option("--db", o->db, "The experiment store (SQLite)")->capture_default_str()->check(non_empty_check());
  cmd->add_option("--out", o->out, "Folder for the report's files (default runs/report or runs/report-<group>)")->check(non_empty_check());
  cmd->add_flag("--no-plots", o->no_plots, "Do not draw plots");
  cmd->callback([o] {
    if (o->runs.empty() == o->group.empty()) throw Error("give run folders or --group NAME (one of the two)");
    if (!o->group.empty()) report_group(*o);
    else report_folders(*o);
  });
}

}  // namespace smarttaxi::cli
