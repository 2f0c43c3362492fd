#include "batch_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <numeric>
#include <span>

#include <fmt/format.h>

#include "smarttaxi/agents/presets.hpp"
#include "run_common.hpp"
#include "run_flags.hpp"
#include "smarttaxi/atomic_file.hpp"
#include "smarttaxi/config_fields.hpp"
#include "smarttaxi/format.hpp"
#include "smarttaxi/plot.hpp"
#include "smarttaxi/store.hpp"

namespace smarttaxi::cli {

BatchRun seeded_run(const RunConfig& config, std::uint64_t base_seed, int index) {
  BatchRun r;
  r.config = config;
  r.config.train.env_seed = base_seed + static_cast<std::uint64_t>(index);
  r.config.train.agent_seed = base_seed + static_cast<std::uint64_t>(index);
  return r;
}

std::string default_batch_name(const std::string& prefix) {
  std::string name = prefix + "-" + utc_now();
  std::replace(name.begin(), name.end(), ':', '-');
  return fresh_folder("runs", name).filename().string();
}

namespace {

// The files a batch or report writes, with the start of each as this tool writes it: a CSV's
// header up to its first varying column (the writers' own, on no rows), a PNG's signature.
std::span<const std::pair<const char*, std::string_view>> batch_outputs() {
  static const std::string kResults = results_csv({}, {}).substr(0, std::string_view("name,label,algo,env,").size());
  static const std::string kGroups = groups_csv({}, true).substr(0, std::string_view("label,seeds,optimal,").size());
  static const std::pair<const char*, std::string_view> kOurs[] = {
      {"results.csv", kResults}, {"summary.csv", kGroups}, {"points.csv", kGroups}, {"report.csv", "run,algo,env,"},
      {"learning_curves.png", "\x89PNG"}, {"heatmap.png", "\x89PNG"}};
  return kOurs;
}

}  // namespace

std::string remove_stale_batch_outputs(const std::filesystem::path& dir, const std::string& written) {
  std::string removed;
  std::error_code ec;
  for (const auto& [name, start] : batch_outputs()) {
    const std::string n = name;
    if (fmt::format(" {} ", written).find(" " + n + " ") != std::string::npos) continue;
    if (std::filesystem::remove(dir / n, ec)) removed += (removed.empty() ? "" : " ") + n;
  }
  return removed.empty() ? "" : fmt::format(" (removed {} of an earlier command)", removed);
}

std::string group_holds_more(Store& store, const std::string& group, const std::filesystem::path& dir, std::size_t runs) {
  const std::size_t held = store.list_runs(group).size();
  if (held <= runs) return "";
  return fmt::format("; it holds {} runs: {}/ has this command's {}, 'smart-taxi report --group {}' all {}", held,
                     dir.string(), runs, group, held);
}

void check_batch_outputs_are_ours(const std::filesystem::path& dir) {
  std::error_code ec;
  for (const auto& [name, start] : batch_outputs()) {
    const std::filesystem::path f = dir / name;
    if (!std::filesystem::exists(f, ec)) continue;
    if (!file_starts_with(f, start)) {
      throw Error(fmt::format("'{}' holds a {} this tool did not write: give --out a new folder, or one of this "
                              "tool's own",
                              dir.string(), name));
    }
  }
}

BatchOutputDir::BatchOutputDir(const std::string& out, const std::string& default_name) {
  path_ = out.empty() ? std::filesystem::path("runs") / default_name : std::filesystem::path(out);
  std::error_code ec;
  made_ = !std::filesystem::exists(path_, ec) && !ec;
  refuse_output_in_run_folder("--out", path_.string(), path_);
  ensure_writable_dir(path_);
  check_batch_outputs_are_ours(path_);
}

BatchOutputDir::~BatchOutputDir() {
  std::error_code ec;
  // A folder made for the batch that holds nothing but lock files (nothing was written): removed.
  if (made_) {
    bool only_locks = true;
    std::vector<std::filesystem::path> locks;
    for (const auto& e : std::filesystem::directory_iterator(path_, ec)) {
      if (e.path().filename().string().rfind(".lock", 0) != 0) only_locks = false;
      locks.push_back(e.path());
    }
    if (only_locks && !ec) {
      for (const auto& p : locks) std::filesystem::remove(p, ec);
    }
  }
  if (made_ && std::filesystem::is_empty(path_, ec) && !ec) std::filesystem::remove(path_, ec);
}

void note_short_budgets(const std::vector<RunConfig>& configs) {
  std::string which;
  std::string preset;
  std::int64_t episodes = 0;
  std::size_t n = 0;
  for (const RunConfig& c : configs) {
    if (c.preset == "custom") continue;
    const std::int64_t budget = c.preset_episodes(c.preset, c.agent.algo);  // grown with the world
    if (c.train.episodes >= budget) continue;
    which += fmt::format("{}{} ({})", which.empty() ? "" : ", ", c.agent.algo, budget);
    preset = c.preset;
    episodes = c.train.episodes;
    ++n;
  }
  if (n == 0) return;
  fmt::print(stderr,
             "smart-taxi: note: {} episodes is below the budget of the {} preset{} of {}: {} results fall short of what "
             "the preset reaches (see --algo in --help)\n",
             episodes, preset, n > 1 ? "s" : "", which, n > 1 ? "their" : "its");
}

std::vector<BatchGroup> group_by_label(const std::vector<BatchRun>& runs) {
  std::vector<BatchGroup> groups;
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    auto [it, fresh] = index.emplace(runs[i].label, groups.size());
    if (fresh) groups.push_back({runs[i].label, {}});
    groups[it->second].runs.push_back(i);
  }
  return groups;
}

std::vector<GroupStats> group_stats(const std::vector<BatchGroup>& groups, const std::vector<BatchResult>& results) {
  std::vector<GroupStats> out;
  for (const BatchGroup& g : groups) {
    GroupStats s;
    s.label = g.label;
    std::vector<double> ret, eps, steps, last, trip;
    for (std::size_t i : g.runs) {
      const BatchResult& r = results[i];
      if (!r.done) continue;
      ++s.seeds;
      s.optimal += r.optimal ? 1 : 0;
      ret.push_back(r.exact_return);
      last.push_back(r.last100_mean_return);
      if (!std::isnan(r.net_per_trip)) trip.push_back(r.net_per_trip);  // NaN: no trips
      s.seconds += r.train_seconds;
      // A run that never got there counts as beyond the budget (+inf), so the median is over
      // every seed, not only over the lucky ones.
      const bool got = r.first_optimal_episode >= 0;
      eps.push_back(got ? static_cast<double>(r.first_optimal_episode + 1) : HUGE_VAL);
      steps.push_back(got ? static_cast<double>(r.steps_to_optimal) : HUGE_VAL);
    }
    s.exact_return = median_ci(ret);
    s.episodes_to_optimal = median_ci(eps);
    s.steps_to_optimal = median_ci(steps);
    s.last100 = median_ci(last);
    s.net_per_trip = median_ci(trip);
    out.push_back(std::move(s));
  }
  return out;
}

namespace {

std::string ci(const MedianCi& m, const char* f) {
  if (m.n == 0) return "-";
  // +inf: beyond the training budget (runs that never got there).
  auto v = [f](double x) { return std::isinf(x) ? std::string(">budget") : fmt::format(fmt::runtime(f), x); };
  if (std::isinf(m.lo)) return ">budget";
  return fmt::format("{} [{}, {}]", v(m.median), v(m.lo), v(m.hi));
}

}  // namespace

void print_group_table(std::FILE* out, const std::vector<GroupStats>& stats, bool deterministic) {
  // median_ci gives a 95% interval from 6 seeds on; below that its bounds are the min and max.
  std::size_t few = 0, many = 0;
  for (const auto& s : stats) {
    if (s.seeds == 0) continue;
    (s.seeds < 6 ? few : many) += 1;
  }
  if (few > 0 && many == 0) fmt::print(out, "\nmedians over seeds [min, max] (fewer than 6 seeds: the range, not a 95% CI)\n");
  else if (few > 0) fmt::print(out, "\nmedians over seeds [95% CI of the median; the min-max range for rows of fewer than 6 seeds]\n");
  else fmt::print(out, "\nmedians over seeds [95% CI of the median]\n");
  std::vector<std::vector<std::string>> rows;
  rows.push_back({"", "optimal", "exact return (greedy)",
                  deterministic ? "episodes to exact optimum" : "last-100 mean return", "env steps to exact optimum",
                  "net income per trip ($)"});
  for (const auto& s : stats) {
    rows.push_back({s.label, fmt::format("{}/{}", s.optimal, s.seeds), ci(s.exact_return, "{:.4f}"),
                    deterministic ? ci(s.episodes_to_optimal, "{:.0f}") : ci(s.last100, "{:.3f}"),
                    deterministic ? ci(s.steps_to_optimal, "{:.0f}") : "-", ci(s.net_per_trip, "{:.2f}")});
  }
  // Every column as wide as its widest cell (header included), so no cell shifts the rest.
  std::vector<std::size_t> w(rows.front().size(), 0);
  for (const auto& r : rows) {
    for (std::size_t c = 0; c < r.size(); ++c) w[c] = std::max(w[c], r[c].size());
  }
  w[0] = std::max<std::size_t>(w[0], 5);
  for (const auto& r : rows) {
    std::string line;
    for (std::size_t c = 0; c < r.size(); ++c) {
      if (c) line += "  ";
      line += c == 1 ? fmt::format("{:>{}}", r[c], w[c]) : fmt::format("{:<{}}", r[c], w[c]);
    }
    while (!line.empty() && line.back() == ' ') line.pop_back();
    fmt::print(out, "{}\n", line);
  }
}

std::string results_csv(const std::vector<BatchRun>& runs, const std::vector<BatchResult>& results,
                        const std::vector<std::string>& param_names, const std::vector<std::vector<double>>& params) {
  std::string out = "name,label,algo,env,env_seed,agent_seed";
  // A whole-number axis (planning-steps) as integers, so pandas reads it as int64: 20, not 20.0.
  std::vector<bool> whole;
  for (const auto& p : param_names) {
    out += "," + p;
    const std::string flag = "--" + p;
    const auto& fields = config_fields();
    whole.push_back(std::any_of(fields.begin(), fields.end(), [&](const ConfigField& f) {
      return f.flag == flag && f.flag_type() == FieldType::integer;
    }));
  }
  out += ",exact_return,optimum,optimal,first_optimal_episode,steps_to_optimal,mean_return,last100_mean_return,"
         "total_steps,net_income,net_per_trip,train_seconds\n";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const BatchRun& b = runs[i];
    const BatchResult& r = results[i];
    if (!r.done) continue;
    out += fmt::format("{},{},{},{},{},{}", csv_field(b.name), csv_field(b.label), b.config.agent.algo, b.config.env_id(),
                       b.config.train.env_seed, b.config.train.agent_seed);
    for (std::size_t k = 0; k < param_names.size(); ++k) {
      out += "," + (whole[k] ? fmt::format("{:.0f}", params[i][k]) : python_float_repr(params[i][k]));
    }
    out += fmt::format(",{},{},{:d},{},{},{},{},{},{},{},{}\n", python_float_repr(r.exact_return), python_float_repr(r.optimum),
                       r.optimal, r.first_optimal_episode, r.steps_to_optimal, python_float_repr(r.mean_return),
                       python_float_repr(r.last100_mean_return), r.total_steps, python_float_repr(r.net_income),
                       std::isnan(r.net_per_trip) ? std::string() : python_float_repr(r.net_per_trip),
                       python_float_repr(r.train_seconds));
  }
  return out;
}

std::string groups_csv(const std::vector<GroupStats>& stats, bool deterministic) {
  std::string out =
      "label,seeds,optimal,exact_return_median,exact_return_lo,exact_return_hi,episodes_to_optimal_median,"
      "episodes_to_optimal_lo,episodes_to_optimal_hi,steps_to_optimal_median,last100_median,net_per_trip_median,"
      "train_seconds\n";
  auto n = [](double x) { return std::isnan(x) ? std::string() : python_float_repr(x); };
  // Not applicable (no first optimum on a stochastic env): empty, not the inf of "beyond the budget".
  auto first = [&](double x) { return deterministic ? n(x) : std::string(); };
  for (const auto& s : stats) {
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{}\n", csv_field(s.label), s.seeds, s.optimal, n(s.exact_return.median),
                       n(s.exact_return.lo), n(s.exact_return.hi), first(s.episodes_to_optimal.median),
                       first(s.episodes_to_optimal.lo), first(s.episodes_to_optimal.hi), first(s.steps_to_optimal.median),
                       n(s.last100.median), n(s.net_per_trip.median), python_float_repr(s.seconds));
  }
  return out;
}

std::vector<std::size_t> rank_points(const std::vector<GroupStats>& stats) {
  std::vector<std::size_t> order(stats.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const auto& x = stats[a];
    const auto& y = stats[b];
    if (x.seeds == 0 || y.seeds == 0) return x.seeds > y.seeds;
    if (x.exact_return.median != y.exact_return.median) return x.exact_return.median > y.exact_return.median;
    if (x.optimal != y.optimal) return x.optimal > y.optimal;
    const double ex = x.episodes_to_optimal.n ? x.episodes_to_optimal.median : INFINITY;
    const double ey = y.episodes_to_optimal.n ? y.episodes_to_optimal.median : INFINITY;
    return ex < ey;
  });
  return order;
}

bool sweep_points_from_labels(const std::vector<BatchRun>& runs, std::vector<SweepAxis>& axes,
                              std::vector<std::vector<double>>& run_params) {
  std::vector<SweepAxis> ax;
  std::vector<std::vector<double>> params;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    std::vector<double> point;
    std::size_t k = 0;
    std::size_t at = 0;
    const std::string& label = runs[i].label;
    while (at <= label.size()) {
      std::size_t end = label.find(' ', at);
      if (end == std::string::npos) end = label.size();
      const std::string item = label.substr(at, end - at);
      const std::size_t eq = item.find('=');
      if (eq == std::string::npos || eq == 0) return false;
      const std::string name = item.substr(0, eq);
      const std::string text = item.substr(eq + 1);
      char* stop = nullptr;
      const double v = std::strtod(text.c_str(), &stop);
      if (text.empty() || stop != text.c_str() + text.size() || !std::isfinite(v)) return false;
      if (i == 0) ax.push_back({name, {}});
      if (k >= ax.size() || ax[k].name != name) return false;
      if (std::find(ax[k].values.begin(), ax[k].values.end(), v) == ax[k].values.end()) ax[k].values.push_back(v);
      point.push_back(v);
      ++k;
      at = end + 1;
    }
    if (k != ax.size()) return false;
    params.push_back(std::move(point));
  }
  if (ax.empty()) return false;
  // Ascending, whatever order the runs were stored in (the heatmap's ticks).
  for (SweepAxis& a : ax) std::sort(a.values.begin(), a.values.end());
  axes = std::move(ax);
  run_params = std::move(params);
  return true;
}

bool is_full_grid(const std::vector<SweepAxis>& axes, std::size_t points) {
  std::size_t n = 1;
  for (const SweepAxis& a : axes) n *= a.values.size();
  return n == points;
}

void draw_sweep_heatmap(const std::vector<SweepAxis>& axes, std::size_t ka, std::size_t kb,
                        const std::vector<BatchGroup>& groups, const std::vector<GroupStats>& stats,
                        const std::vector<std::vector<double>>& run_params, const std::string& what, int seeds,
                        const std::filesystem::path& png) {
  Heatmap h;
  h.footnote = g_command_line;
  // A cell pools the points that differ only in the parameters off the axes: say so.
  std::string others;
  for (std::size_t k = 0; k < axes.size(); ++k) {
    if (k != ka && k != kb) others += (others.empty() ? "" : ", ") + axes[k].name;
  }
  h.title = fmt::format("{}: median exact return of the greedy policy ({}){}", what, count_of(seeds, "seed"),
                        others.empty() ? "" : ", mean over " + others);
  h.xlabel = axes[ka].name;
  h.ylabel = axes[kb].name;
  h.zlabel = "median exact return";
  for (double v : axes[ka].values) h.xticks.push_back(number_repr(v));
  for (double v : axes[kb].values) h.yticks.push_back(number_repr(v));
  std::vector<std::vector<double>> sum(axes[kb].values.size(), std::vector<double>(axes[ka].values.size(), 0));
  auto cnt = sum;
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (stats[g].seeds == 0) continue;
    const auto& pt = run_params[groups[g].runs.front()];
    const auto& xs = axes[ka].values;
    const auto& ys = axes[kb].values;
    const auto xa = static_cast<std::size_t>(std::find(xs.begin(), xs.end(), pt[ka]) - xs.begin());
    const auto yb = static_cast<std::size_t>(std::find(ys.begin(), ys.end(), pt[kb]) - ys.begin());
    sum[yb][xa] += stats[g].exact_return.median;
    cnt[yb][xa] += 1;
  }
  h.values = sum;
  for (std::size_t r = 0; r < sum.size(); ++r) {
    for (std::size_t c = 0; c < sum[r].size(); ++c) h.values[r][c] = cnt[r][c] > 0 ? sum[r][c] / cnt[r][c] : NAN;
  }
  draw_heatmap(h, png);
}

void draw_learning_curves(const std::vector<BatchGroup>& groups, const std::vector<BatchResult>& results,
                          const std::string& title, const std::filesystem::path& png) {
  LinePlot p;
  p.footnote = g_command_line;
  p.title = title;
  p.xlabel = "episode";
  bool binned = false;
  for (const BatchGroup& g : groups) {
    std::vector<std::vector<double>> smooth;
    std::size_t len = 0;
    std::int64_t bin = 1;
    for (std::size_t i : g.runs) {
      const ReturnCurve& c = results[i].curve;
      if (c.empty()) continue;
      smooth.push_back(moving_average(c.means, 20));
      len = std::max(len, smooth.back().size());
      bin = std::max(bin, c.bin);
    }
    if (smooth.empty()) continue;
    binned = binned || bin > 1;
    PlotSeries s;
    s.label = fmt::format("{} (median of {} seeds, band: 25-75%{})", g.label, smooth.size(),
                          bin > 1 ? fmt::format("; a point: {} episodes", bin) : "");
    std::vector<double> col;
    for (std::size_t e = 0; e < len; ++e) {
      col.clear();
      for (const auto& v : smooth) {
        if (e < v.size()) col.push_back(v[e]);
      }
      // A point stands for episodes e*bin+1 .. (e+1)*bin: drawn at the last of them.
      s.x.push_back(static_cast<double>((static_cast<std::int64_t>(e) + 1) * bin));
      s.y.push_back(quantile(col, 0.5));
      s.lo.push_back(quantile(col, 0.25));
      s.hi.push_back(quantile(col, 0.75));
    }
    p.series.push_back(std::move(s));
  }
  p.ylabel = binned ? "return (moving average of 20 points, a point the mean of its episodes)"
                    : "return (moving average of 20 episodes)";
  if (!p.series.empty()) draw_line_plot(p, png);
}

}  // namespace smarttaxi::cli
